"""The physical world alone (no tracker, planner or controller): the partner's throws fly, get
decided once, and parked balls stay out of the mocap's view."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.sim.truth import CAUSE_NO_PLAN
from juggle.sim.world import FREE, PARKED, PARTNER, SPARE_BALLS, World

CFG = load_config()
T_END = 3.5  # [s] one throw at 1 s, down by about 2.1 s, parked about 0.6 s later


def _world(robot, throws=1):
    return World(CFG, robot, 1, True, np.random.default_rng(5), frequency=1.0, throws=throws)


def _step(world):
    world.before_physics(world.time)
    world.set_torque(np.zeros(4))
    world.physics_step()


@pytest.fixture(scope="module")
def played(robot):
    """One ball, one throw, zero torque; the trace of every step until ``T_END``."""
    w = _world(robot)
    decided = []
    w.on_decided = decided.append
    trace = []  # (time after the step, records, where, ball 0 position, visible positions)
    while w.time < T_END:
        _step(w)
        trace.append((w.time, len(w.records), w.where.copy(), w.ball_position(0),
                      w.visible_positions()))
    return w, decided, trace


def test_the_world_starts_with_the_balls_in_the_partners_hand(robot):
    w = _world(robot)
    assert w.time == 0.0 and w.records == [] and not w.active
    assert w.where.tolist() == [PARTNER] + [PARKED] * SPARE_BALLS
    np.testing.assert_array_equal(w.visible_positions(), [w.partner.spot(0)])
    q, qd = w.joint_state()
    np.testing.assert_array_equal(q, CFG.robot.rest_q)
    assert qd.shape == (4,) and not qd.any()
    q[:] = 0.0  # a copy: the simulation state is untouched
    np.testing.assert_array_equal(w.joint_state()[0], CFG.robot.rest_q)
    assert not w.finished()


def test_the_first_throw_launches_at_its_time_and_flies(robot):
    w = _world(robot)
    t_first = w.partner.next_time
    while w.time < t_first:
        _step(w)
        assert not w.records
    held = w.ball_position(0)
    w.before_physics(w.time)  # the throw is due at this step
    (rec,) = w.records
    assert rec.index == 0 and rec.ball == 0
    assert rec.t == pytest.approx(t_first, abs=CFG.sim.timestep)
    assert w.active == {0: rec} and w.where[0] == FREE
    np.testing.assert_allclose(w.ball_position(0), held)  # from the hand it rested in
    w.set_torque(np.zeros(4))
    w.physics_step()
    assert w.time > t_first
    assert w.ball_position(0)[2] > held[2]  # upward


def test_the_ball_rises_then_falls_and_is_decided_once(played):
    w, decided, trace = played
    z = np.array([p[2] for t, n, _, p, _ in trace if n == 1 and t < w.records[0].t_end])
    top = int(np.argmax(z))
    assert 0 < top < z.size - 1 and z[top] > z[0] + 0.5  # an apex well above the hand
    assert np.all(np.diff(z[:top]) > 0) and np.all(np.diff(z[top + 1:]) < 0)
    (rec,) = w.records
    assert decided == [rec]  # on_decided once, with the record
    assert rec.outcome == CAUSE_NO_PLAN and not rec.caught  # nobody planned a catch
    assert rec.t_end is not None and rec.t_target < rec.t_end < T_END
    assert not w.active
    assert w.partner.throws == 1  # the throw count is reached: no more throws
    assert w.finished() and w.finished(settle_time=0.0)


def test_visible_positions_exclude_parked_balls(played):
    w, _, trace = played
    parked = [i for i, (_, n, where, _, _) in enumerate(trace) if n == 1 and where[0] == PARKED]
    assert parked, "the fallen ball was never parked"
    for _, _, where, ball0, visible in trace[parked[0]:]:
        assert visible.shape == (int(np.sum(where != PARKED)), 3)
        assert not np.any(np.all(visible == ball0, axis=1))  # ball 0 is not seen any more
    assert w.where[0] == PARKED and w.where[1] == PARTNER  # a fresh ball filled the hand
    np.testing.assert_array_equal(w.visible_positions(), [w.ball_position(1)])


def _drop_onto_held_ball(robot, held_is_free):
    """Ball 0 falls from 0.3 m onto ball 1, which is held by the partner (or, as a control,
    floats free at the same place); returns ball 0's record and ball 1's shift [m]. The place
    is outside the partner's region, so that the falling ball is not taken into the hand."""
    from juggle.sim.truth import ThrowRecord

    w = World(CFG, robot, 2, True, np.random.default_rng(5), frequency=0.01, throws=1)
    spot = np.array([0.9, 0.0, 1.0])
    w._place(1, spot, np.zeros(3))  # held (kinematic), wherever the simulation puts it
    if held_is_free:
        w.partner.hand.remove(1)
        w._set_where(1, FREE)  # gravity compensated still: it floats where it is
    w.partner.hand.remove(0)
    w._set_where(0, FREE)
    w.model.body_gravcomp[w.scene.ball_body[0]] = 0.0
    w._place(0, spot + np.array([0.0, 0.0, 0.3]), np.zeros(3))
    rec = ThrowRecord(0, 0.0, 0, spot, 1.0)
    w.active[0] = rec
    for _ in range(300):  # 0.3 s: through the held ball's place and below it
        w.set_torque(np.zeros(4))
        w.physics_step()
    return rec, float(np.linalg.norm(w.ball_position(1) - spot))


def test_a_held_ball_takes_no_part_in_contacts(robot):
    """An arriving ball does not bounce off a ball in the partner's hand (it is in the hand,
    not a sphere floating at the throw point); the same two balls both free do collide."""
    rec, shift = _drop_onto_held_ball(robot, held_is_free=False)
    assert rec.outcome is None  # still in play: it fell past the held ball's place
    assert not rec.collided and shift < 1e-9
    held = np.asarray(World(CFG, robot, 2, True, np.random.default_rng(5)).scene.ball_geom)
    rec, shift = _drop_onto_held_ball(robot, held_is_free=True)
    assert rec.collided and shift > 1e-3 and rec.outcome is None
    w = World(CFG, robot, 2, True, np.random.default_rng(5))
    geoms = np.asarray(w.scene.ball_geom)
    assert not w.model.geom_contype[geoms].any()  # held and parked: no contact bits
    assert np.array_equal(held, geoms)

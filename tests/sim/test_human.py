"""The human-like partner: participants drawn from Table II's population, their throws, their
reaction to a late robot, and the trial protocol's attempts in the world."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.sim.human import HumanPartner, draw_participant, population_centre
from juggle.sim.partner import ScriptedPartner, make_partner, protocol
from juggle.tracking.synthetic import flight_time_for_apex

HUMAN = load_config(overrides=("partner.model=human",))


def test_the_same_participant_in_every_condition_and_session():
    h = HUMAN.partner.human
    a, b = draw_participant(HUMAN, 3, 3), draw_participant(HUMAN, 3, 3)
    assert (a.period, a.apex) == (b.period, b.apex)
    np.testing.assert_array_equal(a.td_centre, b.td_centre)
    one = draw_participant(HUMAN, 3, 1)
    np.testing.assert_array_equal(one.td_centre, a.td_centre)  # the same person: z-scores
    assert (one.apex - h.apex[0]) / h.apex_between[0] == pytest.approx(
        (a.apex - h.apex[2]) / h.apex_between[2])
    assert draw_participant(HUMAN, 4, 3).period != a.period


def test_the_population_has_table_ii_spreads():
    """Over many participants the preferences spread as the pooled-minus-averaged rows say."""
    h = HUMAN.partner.human
    ps = [draw_participant(HUMAN, i, 3) for i in range(1, 2001)]
    periods = np.array([p.period for p in ps])
    apexes = np.array([p.apex for p in ps])
    centres = np.array([p.td_centre for p in ps])
    assert periods.mean() == pytest.approx(h.period[2], abs=0.03)
    assert periods.std() == pytest.approx(h.period_between[2], rel=0.1)
    assert apexes.mean() == pytest.approx(h.apex[2], abs=0.02)
    assert apexes.std() == pytest.approx(h.apex_between[2], rel=0.1)
    rms = np.sqrt(((centres - population_centre(HUMAN)) ** 2).sum(axis=1).mean())
    assert rms == pytest.approx(h.td_between, rel=0.1)
    assert ps[0].td_sigma * np.sqrt(2) == pytest.approx(h.td_rms[2])


def test_a_participants_throws_scatter_around_their_aim_and_height():
    partner = HumanPartner(HUMAN, np.random.default_rng(0), 3, participant=2)
    p = partner.person
    throws, t = [], 1.0
    for i in range(600):
        partner.receive(i % 3, t - 1.0)
        th = partner.throw(t)
        throws.append(th)
        t = partner.next_time
    td = np.array([th.target[:2] for th in throws])
    rms = np.sqrt(((td - td.mean(axis=0)) ** 2).sum(axis=1).mean())
    assert rms == pytest.approx(HUMAN.partner.human.td_rms[2], rel=0.1)
    np.testing.assert_allclose(td.mean(axis=0), p.td_centre, atol=0.03)
    origin_z, plane = partner.origin[2], partner.plane_z
    apex = np.array([origin_z + th.velocity[2] ** 2 / (2 * 9.81) for th in throws])
    assert apex.mean() == pytest.approx(p.apex, abs=0.05)  # drag lowers it by a few mm
    flight = [th.t_target - th.t for th in throws[:5]]
    assert flight[0] == pytest.approx(flight_time_for_apex(origin_z, apex[0] + 0.0, plane),
                                      abs=0.02)
    gaps = np.diff([th.t for th in throws])
    assert gaps.mean() == pytest.approx(p.period, rel=0.05)
    assert gaps.std() == pytest.approx(HUMAN.partner.human.period_within[2], rel=0.15)


def test_an_empty_hand_waits_for_the_robots_ball():
    partner = HumanPartner(HUMAN, np.random.default_rng(1), 2, participant=1)
    partner.hand.clear()
    partner.next_time = 5.0
    assert not partner.due(5.0)  # nothing to throw: waits
    partner.receive(0, 5.4)  # the robot's late ball arrives
    dwell = HUMAN.partner.human.min_dwell
    assert partner.next_time == pytest.approx(5.4 + dwell)
    assert not partner.due(5.4 + 0.5 * dwell) and partner.due(5.4 + dwell)
    assert partner.throw(5.4 + dwell, fresh=7).ball == 0  # never a fresh ball


def test_throws_leave_from_the_other_hand_beside_the_robots_aim():
    """The partner catches where the robot aims and throws from release_offset beside it (the
    scripted partner throws from the aim itself); an offset outside the partner's region is a
    configuration error naming the setting."""
    from juggle.config.fields import ConfigError

    partner = HumanPartner(HUMAN, np.random.default_rng(0), 3, participant=1)
    offset = np.array(HUMAN.partner.human.release_offset)
    np.testing.assert_allclose(partner.catch_point, HUMAN.throw.target)
    np.testing.assert_allclose(partner.spot(0), np.array(HUMAN.throw.target) + offset)
    assert np.linalg.norm(offset) == pytest.approx(0.25, abs=0.01)
    partner.receive(0)
    th = partner.throw(1.0)
    np.testing.assert_allclose(th.origin, np.array(HUMAN.throw.target) + offset)
    assert partner.hand_speed == HUMAN.partner.human.hand_speed
    lo, hi = np.array(HUMAN.partner.region_min), np.array(HUMAN.partner.region_max)
    for k in range(4):  # held balls wait between the hands, inside the partner's region
        s = partner.spot(k)
        assert np.all(s >= lo) and np.all(s <= hi)
        if k:
            assert np.linalg.norm(s - partner.spot(k - 1)) == pytest.approx(0.09)
    scripted = ScriptedPartner(load_config(), np.random.default_rng(0), 1.0)
    np.testing.assert_allclose(scripted.spot(0), HUMAN.throw.target)
    with pytest.raises(ConfigError, match=r"partner\.human\.release_offset.*partner region"):
        load_config(overrides=("partner.model=human", "partner.human.release_offset=[0,1,0]"))
    load_config(overrides=("partner.human.release_offset=[0,1,0]",))  # scripted: not used


def test_the_factory_and_the_protocol_settings():
    assert type(make_partner(load_config(), np.random.default_rng(0), 3)) is ScriptedPartner
    assert isinstance(make_partner(HUMAN, np.random.default_rng(0), 3), HumanPartner)
    assert protocol(HUMAN) is None
    cfg = load_config(overrides=("study.condition=2",))
    assert protocol(cfg) == (2, 20)


def test_attempts_in_the_world_one_ball_one_cycle_each(robot):
    """With one ball every attempt is one cycle: three attempts, three throws, numbered."""
    from juggle.sim.session import Session, SessionSettings

    cfg = load_config(overrides=("partner.model=human", "study.condition=1",
                                 "study.attempts=[3,20,50]", "study.pause=0.5",
                                 "sim.throws=2"))  # the protocol counts attempts, not throws
    settings = SessionSettings.from_config(cfg)
    assert (settings.balls, settings.attempts) == (1, 3)
    res = Session(cfg, robot, settings).run(max_time=60.0)
    assert [r.attempt for r in res.records] == [1, 2, 3]
    assert all(r.outcome is not None for r in res.records)


def test_without_the_protocol_the_partner_gathers_dropped_balls_and_goes_on(robot):
    """No fresh balls: after a drop the human-like partner waits until no ball is in play,
    takes them all back and starts again, so a session of K throws always ends."""
    from juggle.sim.session import Session, SessionSettings

    cfg = load_config(overrides=("partner.model=human", "partner.participant=5",
                                 "study.pause=0.3"))
    settings = SessionSettings.from_config(cfg, balls=3, throws=12)
    res = Session(cfg, robot, settings).run(max_time=200.0)
    assert len(res.records) == 12 and all(r.outcome is not None for r in res.records)
    attempts = [r.attempt for r in res.records]
    assert attempts == sorted(attempts) and attempts[0] == 1
    drops = sum(r.outcome != "success" for r in res.records[:-1])
    assert attempts[-1] <= 1 + drops  # a new attempt only after a drop


def test_a_ball_that_stays_in_play_is_taken_out_and_the_attempt_ends(robot):
    """A ball that never comes down (held up here by gravity compensation, as a ball kept in
    the funnel or lodged on the arm would stay) is 'stuck' STUCK_AFTER after its throw: taken
    out of play, the attempt over, the next one begins."""
    from juggle.sim.truth import CAUSE_STUCK
    from juggle.sim.world import PARKED, STUCK_AFTER, World

    cfg = load_config(overrides=("partner.model=human", "study.pause=0.2"))
    w = World(cfg, robot, 1, False, np.random.default_rng(0), attempts=3)
    w.set_torque(np.zeros(4))
    while not w.records:
        w.before_physics(w.time)
        w.physics_step()
    rec = w.records[0]
    w.model.body_gravcomp[w.scene.ball_body[rec.ball]] = 1.0  # it floats
    w._place(rec.ball, np.array([0.9, 0.9, 2.0]), np.zeros(3))
    while rec.outcome is None and w.time < rec.t + STUCK_AFTER + 1.0:
        w.before_physics(w.time)
        w.physics_step()
    assert rec.outcome == CAUSE_STUCK and w.where[rec.ball] == PARKED
    assert w.attempt_over
    while w.attempt == 1 and w.time < rec.t + STUCK_AFTER + 5.0:
        w.before_physics(w.time)
        w.physics_step()
    assert w.attempt == 2 and w.partner.hand  # the ball is back in the partner's hand

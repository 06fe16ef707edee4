"""The scripted partner: its timing noise and target distribution match the settings, and its
throws reach their targets under the simulation's physics."""

import mujoco
import numpy as np
import pytest

from juggle.config import load_config
from juggle.sim.partner import ScriptedPartner, default_frequency, throw_interval
from juggle.sim.scene import build_scene
from juggle.tracking.selection import point_in_polygon

CFG = load_config()


def test_interval_noise_matches_the_setting(rng):
    f, sigma = 1.25, 0.05
    x = np.array([throw_interval(rng, f, sigma) for _ in range(20000)])
    assert x.mean() == pytest.approx(1.0 / f, abs=0.002)
    # a normal clipped at 3 sigma keeps 98.9 % of its standard deviation
    assert x.std() == pytest.approx(0.9866 * sigma, rel=0.03)
    assert np.abs(x - 1.0 / f).max() <= 3.0 * sigma
    assert np.mean(np.abs(x - 1.0 / f) > 2.0 * sigma) == pytest.approx(0.0428, abs=0.006)


def test_interval_without_noise_and_never_negative(rng):
    assert throw_interval(rng, 2.0, 0.0) == 0.5
    fast = [throw_interval(rng, 50.0, 0.05) for _ in range(500)]  # mean 20 ms, sigma 50 ms
    assert min(fast) >= 1e-3


def test_default_frequency():
    assert default_frequency(CFG, 3) == pytest.approx(3 / CFG.partner.cycle_time)
    cfg = load_config(None, ["partner.frequency=0.7"])
    assert default_frequency(cfg, 3) == 0.7


def test_targets_uniform_in_the_partners_target_region(rng):
    no_drag = load_config(None, ["balls.drag_coefficient=0"])  # aims in closed form: fast
    partner = ScriptedPartner(no_drag, rng, frequency=1.0, t_first=0.0)
    poly = np.array(CFG.partner.targets)
    targets = []
    for k in range(4000):
        partner.receive(0)
        throw = partner.throw(partner.next_time)
        assert throw is not None and throw.index == k
        targets.append(throw.target)
        np.testing.assert_array_equal(throw.origin, CFG.throw.target)
        assert throw.t_target == pytest.approx(throw.t + CFG.throw.flight_time)
    pts = np.array(targets)
    assert np.all(pts[:, 2] == CFG.catch.plane_z)
    assert all(point_in_polygon(x, y, poly) for x, y in pts[:, :2])
    # uniform: the mean is the polygon's centroid, the halves left and right of it equally full
    x, y = poly[:, 0], poly[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = cross.sum() / 2.0
    cx = ((x + np.roll(x, -1)) * cross).sum() / (6.0 * area)
    cy = ((y + np.roll(y, -1)) * cross).sum() / (6.0 * area)
    assert pts[:, 0].mean() == pytest.approx(cx, abs=0.005)
    assert pts[:, 1].mean() == pytest.approx(cy, abs=0.01)


def test_empty_hand_takes_a_fresh_ball_or_skips(rng):
    partner = ScriptedPartner(CFG, rng, frequency=1.0, t_first=0.0)
    assert partner.throw(0.0) is None  # nothing to throw: the schedule still moves on
    assert partner.next_time > 0.0
    throw = partner.throw(partner.next_time, fresh=5)
    assert throw is not None and throw.ball == 5


def test_hand_spots_are_apart_and_the_next_ball_sits_at_the_throw_point(rng):
    partner = ScriptedPartner(CFG, rng, frequency=1.0)
    for b in range(5):
        partner.receive(b)
    spots = partner.spots()
    np.testing.assert_array_equal(spots[0], CFG.throw.target)
    pts = np.array(list(spots.values()))
    gaps = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(5)
    assert gaps.min() >= 2 * CFG.balls.radius + 0.01
    lo, hi = np.array(CFG.partner.region_min), np.array(CFG.partner.region_max)
    assert np.all(pts >= lo) and np.all(pts <= hi)


def test_throws_reach_their_targets_in_the_physics(rng, robot):
    """The aim accounts for the simulated air drag: the ball crosses the catch plane at its
    target, within a few mm (semi-implicit Euler at 1 ms: g dt T / 2 = 4.4 mm low)."""
    scene = build_scene(CFG, robot.path, 1)
    m = scene.model
    partner = ScriptedPartner(CFG, rng, frequency=1.0, t_first=0.0)
    k, mass = CFG.balls.drag_k, CFG.balls.mass
    for _ in range(3):
        partner.receive(0)
        throw = partner.throw(partner.next_time)
        d = mujoco.MjData(m)
        d.qpos[:4] = CFG.robot.rest_q
        a, v = scene.ball_qpos[0], scene.ball_qvel[0]
        d.qpos[a:a + 3], d.qvel[v:v + 3] = throw.origin, throw.velocity
        m.body_gravcomp[scene.ball_body[0]] = 0.0
        while d.time < CFG.throw.flight_time - 1e-9:
            vel = d.qvel[v:v + 3]
            d.xfrc_applied[scene.ball_body[0], :3] = -mass * k * np.linalg.norm(vel) * vel
            mujoco.mj_step(m, d)
        assert np.linalg.norm(d.qpos[a:a + 3] - throw.target) < 0.006

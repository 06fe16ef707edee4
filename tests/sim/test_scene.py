"""The simulated world: balls settle in the funnel at its origin, collisions switch, parking."""

import mujoco
import numpy as np

from juggle.config import load_config
from juggle.sim.scene import build_scene, park_position

CFG = load_config()
Q_CATCH = np.array([0.19, -1.94, -1.08, 1.56])  # a catch pose, funnel tilted ~24 deg


def _drop(robot, speed, collisions=True, n=1):
    scene = build_scene(CFG, robot.path, n, collisions)
    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[:4] = Q_CATCH
    mujoco.mj_forward(m, d)
    f = d.site_xpos[scene.funnel_site].copy()
    rot = d.site_xmat[scene.funnel_site].reshape(3, 3).copy()
    return scene, m, d, f, rot


def _settle(scene, m, d, f, rot, start, vel, steps=800):
    a, v = scene.ball_qpos[0], scene.ball_qvel[0]
    d.qpos[a:a + 3], d.qvel[v:v + 3] = start, vel
    m.body_gravcomp[scene.ball_body[0]] = 0.0
    for _ in range(steps):
        d.qpos[:4], d.qvel[:4] = Q_CATCH, 0.0  # the arm held still
        mujoco.mj_step(m, d)
    return rot.T @ (d.qpos[a:a + 3] - f), d.qvel[v:v + 3].copy()


def test_a_dropped_ball_settles_at_the_funnel_origin(robot):
    scene, m, d, f, rot = _drop(robot, 0.0)
    rel, vel = _settle(scene, m, d, f, rot, f + 0.1 * rot[:, 2], np.zeros(3))
    assert np.linalg.norm(rel) < 0.002  # the planner's catch point is where the ball rests
    assert np.linalg.norm(vel) < 1e-3


def test_a_fast_ball_along_the_axis_stays_in_the_funnel(robot):
    """4.4 m/s, a ball from 1 m above: soft, damped contact stops it inside the walls."""
    scene, m, d, f, rot = _drop(robot, 4.4)
    start = f + 0.12 * rot[:, 2]
    rel, vel = _settle(scene, m, d, f, rot, start, -4.4 * rot[:, 2])
    assert np.linalg.norm(rel) < 0.003 and np.linalg.norm(vel) < 1e-2


def test_ball_collisions_switch(robot):
    for on in (True, False):
        scene = build_scene(CFG, robot.path, 2, on)
        m, d = scene.model, mujoco.MjData(scene.model)
        d.qpos[:4] = CFG.robot.rest_q
        for i, (x, vx) in enumerate(((0.0, 1.0), (0.3, -1.0))):
            a, v = scene.ball_qpos[i], scene.ball_qvel[i]
            d.qpos[a:a + 3], d.qvel[v:v + 3] = (1.5 + x, -1.0, 2.0), (vx, 0.0, 0.0)
        touched = False
        for _ in range(400):
            mujoco.mj_step(m, d)
            g = set(scene.ball_geom.tolist())
            touched |= any(d.contact.geom1[k] in g and d.contact.geom2[k] in g
                           for k in range(d.ncon))
        assert touched is on
        a0 = scene.ball_qpos[0]
        passed = bool(d.qpos[a0] > 1.5 + 0.3)  # ball 0 went through where ball 1 started
        assert passed is (not on)


def test_parked_balls_stay_put(robot):
    scene = build_scene(CFG, robot.path, 3)
    m, d = scene.model, mujoco.MjData(scene.model)
    for i in range(3):
        a = scene.ball_qpos[i]
        d.qpos[a:a + 3] = park_position(i)
    for _ in range(500):
        mujoco.mj_step(m, d)
    for i in range(3):
        a = scene.ball_qpos[i]
        np.testing.assert_allclose(d.qpos[a:a + 3], park_position(i), atol=1e-9)

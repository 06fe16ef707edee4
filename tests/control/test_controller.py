"""The joint controller: the PD + inverse-dynamics law, every reaction to bad input, clipping,
and the safe stop, by hand and on the MuJoCo model of the same arm."""

from dataclasses import FrozenInstanceError, replace

import mujoco
import numpy as np
import pytest

from juggle.config import Config
from juggle.control import Command, Controller, ControllerSettings, Fault, Mode, Stage
from juggle.control.controller import HOLDING, TRACKING
from juggle.planning.trajectory import JointTrajectory, transition

CFG = Config()
SET = replace(ControllerSettings.from_config(CFG), friction_speed=None,
              payload_mass=0.0)  # the paper's law: inverse dynamics and PD only
WITH_FRICTION = ControllerSettings.from_config(CFG)  # the default: Coulomb friction feedforward
DT = SET.period  # 0.002 s, the MuJoCo model's timestep too
REST = np.array(CFG.robot.rest_q)
TAU_MAX = SET.limits.tau_max
QD_MAX = SET.limits.qd_max


def swing(q0=REST, h=0.1, t0=0.1, amp=(150.0, 200.0, 250.0, 300.0)):
    """Rest to rest, out and back, piecewise-constant jerk ``±amp`` [rad/s^3] over 8
    intervals of ``h`` [s] from ``t0``: peak speed ``amp h^2`` (1.5 to 3 rad/s at h = 0.1),
    peak acceleration ``amp h``, 0.2 to 0.4 rad out."""
    pattern = np.array([1, -1, -1, 1, -1, 1, 1, -1], dtype=float)
    jerks = pattern[:, None] * np.asarray(amp)[None, :]
    a, b = transition(h)
    states = [np.concatenate([q0, np.zeros(8)])]
    for u in jerks:
        states.append(a @ states[-1] + b @ u)
    return JointTrajectory(t0 + h * np.arange(9), np.array(states), jerks, t0, t0)


class Scripted:
    """A stand-in trajectory: each ``sample`` returns the next scripted setpoint (or raises
    it, if it is an exception)."""

    def __init__(self, *setpoints):
        self.setpoints = list(setpoints)

    def sample(self, t):
        item = self.setpoints.pop(0)
        if isinstance(item, Exception):
            raise item
        return item


GOOD = (REST + 0.1, np.array([0.5, -0.5, 1.0, -1.0]), np.array([5.0, -3.0, 2.0, 1.0]))
Q1, V1 = REST + np.array([0.01, -0.02, 0.03, -0.01]), np.array([0.1, -0.2, 0.3, 0.05])


def _bad(which, j, value):
    sp = [x.copy() for x in GOOD]
    sp[which][j] = value
    return tuple(sp)


BAD = {
    "nan_q": (_bad(0, 1, np.nan), Fault.SETPOINT_NONFINITE),
    "inf_qd": (_bad(1, 2, np.inf), Fault.SETPOINT_NONFINITE),
    "nan_qdd": (_bad(2, 0, np.nan), Fault.SETPOINT_NONFINITE),
    "above_q_max": (_bad(0, 3, SET.limits.q_max[3] + 0.05), Fault.SETPOINT_POSITION),
    "below_q_min": (_bad(0, 0, SET.limits.q_min[0] - 0.05), Fault.SETPOINT_POSITION),
    "too_fast": (_bad(1, 1, -1.1 * QD_MAX[1]), Fault.SETPOINT_SPEED),
    "misshapen": ((REST[:3], GOOD[1], GOOD[2]), Fault.SETPOINT_MALFORMED),
    "raises": (IndexError("knot out of range"), Fault.SETPOINT_MALFORMED),
}


@pytest.fixture
def ctl(robot):
    return Controller(robot, SET)


@pytest.fixture(scope="module")
def inverse(robot):
    """Inverse dynamics by MuJoCo (mj_inverse, friction loss off): the independent reference."""
    model = mujoco.MjModel.from_xml_path(str(robot.path))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    data = mujoco.MjData(model)

    def f(q, qd=None, qdd=None):
        data.qpos[:] = q
        data.qvel[:] = 0.0 if qd is None else qd
        data.qacc[:] = 0.0 if qdd is None else qdd
        mujoco.mj_inverse(model, data)
        return data.qfrc_inverse.copy()

    return f


def _law(inverse, s, setpoint, q, qd):
    q_d, qd_d, qdd_d = setpoint
    return inverse(q_d, qd_d, qdd_d) + s.kp * (q_d - q) + s.kd * (qd_d - qd)


def _hold_law(inverse, s, q_h, q, qd):
    return inverse(q_h) + s.kp * (q_h - q) - s.kd * qd


def _damp_law(inverse, s, q, qd):
    return inverse(q) - s.stop_damping * qd


# -- the control law -------------------------------------------------------------------------


def test_track_is_inverse_dynamics_plus_pd_at_the_sampled_setpoint(robot, inverse):
    s = replace(SET, kp=np.array([100.0, 150.0, 200.0, 50.0]), kd=np.array([5.0, 10.0, 15.0, 2.0]))
    ctl = Controller(robot, s)
    traj = swing()
    t = 0.237  # mid-interval: speed, acceleration and jerk all non-zero
    q_d, qd_d, qdd_d = traj.sample(t)
    assert np.abs(qd_d).min() > 0.3 and np.abs(qdd_d).min() > 1.0
    q = q_d + np.array([0.01, -0.02, 0.03, -0.015])
    qd = qd_d + np.array([0.1, -0.2, 0.05, 0.3])
    cmd = ctl.step(t, q, qd, t, traj)
    # by hand: Kp e = (-1, 3, -6, 0.75), Kd ed = (-0.5, 2, -0.75, -0.6)
    pd = np.array([-1.0, 3.0, -6.0, 0.75]) + np.array([-0.5, 2.0, -0.75, -0.6])
    expected = inverse(q_d, qd_d, qdd_d) + pd
    assert isinstance(cmd, Command) and cmd.mode is Mode.TRACK and cmd.reason == TRACKING
    assert cmd.t == t
    np.testing.assert_allclose(cmd.tau, expected, atol=1e-9)
    assert np.abs(expected - inverse(q_d, qd_d, qdd_d)).max() > 1.0  # the PD part matters
    assert ctl.stats.ticks == 1 and ctl.stats.modes[Mode.TRACK] == 1


def test_command_is_a_read_only_value(ctl):
    cmd = ctl.step(0.0, REST, np.zeros(4), 0.0, None)
    with pytest.raises(ValueError):
        cmd.tau[0] = 1.0
    with pytest.raises(FrozenInstanceError):
        cmd.mode = Mode.IDLE  # type: ignore[misc]


def test_hold_without_trajectory_holds_the_first_measured_pose(ctl, inverse):
    q = Q1.copy()
    cmd = ctl.step(0.0, q, V1, 0.0, None)
    assert cmd.mode is Mode.HOLD and cmd.reason == HOLDING
    np.testing.assert_allclose(cmd.tau, inverse(Q1) - SET.kd * V1, atol=1e-9)
    q += 0.02  # the caller's buffer changes (MuJoCo's qpos does): the held pose must not
    cmd = ctl.step(DT, q, np.zeros(4), DT, None)
    np.testing.assert_allclose(cmd.tau, _hold_law(inverse, SET, Q1, q, np.zeros(4)), atol=1e-9)
    assert np.all(cmd.tau < inverse(Q1))  # pulled back


def test_hold_after_tracking_holds_the_last_good_setpoint(ctl, inverse):
    ctl.step(0.0, Q1, V1, 0.0, Scripted(GOOD))
    cmd = ctl.step(DT, Q1, V1, DT, None)
    assert cmd.mode is Mode.HOLD
    np.testing.assert_allclose(cmd.tau, _hold_law(inverse, SET, GOOD[0], Q1, V1), atol=1e-9)


def test_hold_pose_is_clipped_into_the_joint_limits(ctl, inverse):
    q = REST.copy()
    q[3] = SET.limits.q_max[3] + 0.05
    cmd = ctl.step(0.0, q, np.zeros(4), 0.0, None)
    q_h = q.copy()
    q_h[3] = SET.limits.q_max[3]
    np.testing.assert_allclose(cmd.tau, _hold_law(inverse, SET, q_h, q, np.zeros(4)), atol=1e-9)
    assert cmd.tau[3] < inverse(q_h)[3] - 5.0  # 150 N m/rad * 0.05 rad back inside


def test_torque_is_clipped_and_counted(ctl, inverse):
    q = GOOD[0] - np.array([0.2, 1.0, 1.0, -1.0])  # Kp error of 30, 150, 150, -150 N m
    cmd = ctl.step(0.0, q, GOOD[1], 0.0, Scripted(GOOD))
    raw = _law(inverse, SET, GOOD, q, GOOD[1])
    assert np.abs(raw[0]) < TAU_MAX[0] and np.all(np.abs(raw[1:]) > TAU_MAX[1:])
    np.testing.assert_allclose(cmd.tau, np.clip(raw, -TAU_MAX, TAU_MAX), atol=1e-9)
    assert cmd.mode is Mode.TRACK
    assert ctl.stats.clipped == 1
    np.testing.assert_array_equal(ctl.stats.clipped_joints, [0, 1, 1, 1])
    ctl.step(DT, GOOD[0], GOOD[1], DT, Scripted(GOOD))
    assert ctl.stats.clipped == 1  # a tick inside the limits is not counted


# -- bad setpoints ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", BAD)
def test_one_bad_setpoint_repeats_the_last_good_one(ctl, inverse, name):
    bad, fault = BAD[name]
    ctl.step(0.0, Q1, V1, 0.0, Scripted(GOOD))
    q2, v2 = Q1 + 0.003, V1 - 0.1
    cmd = ctl.step(DT, q2, v2, DT, Scripted(bad))
    assert cmd.mode is Mode.TRACK and fault.value in cmd.reason and "last good" in cmd.reason
    np.testing.assert_allclose(cmd.tau, _law(inverse, SET, GOOD, q2, v2), atol=1e-9)
    assert ctl.stats.rejected == 1 and ctl.stats.rejected_by[fault] == 1
    assert not ctl.stopping
    nxt = (GOOD[0] + 0.01, GOOD[1], GOOD[2])
    cmd = ctl.step(2 * DT, q2, v2, 2 * DT, Scripted(nxt))
    assert cmd.reason == TRACKING
    np.testing.assert_allclose(cmd.tau, _law(inverse, SET, nxt, q2, v2), atol=1e-9)


def test_bad_setpoint_without_a_good_one_holds_the_measured_pose(ctl, inverse):
    cmd = ctl.step(0.0, Q1, V1, 0.0, Scripted(BAD["nan_q"][0]))
    assert cmd.mode is Mode.HOLD and "setpoint rejected" in cmd.reason
    np.testing.assert_allclose(cmd.tau, inverse(Q1) - SET.kd * V1, atol=1e-9)


def test_repeated_bad_setpoints_stop_safely(ctl, inverse):
    n = SET.max_rejected
    bad, fault = BAD["above_q_max"]
    ctl.step(0.0, Q1, V1, 0.0, Scripted(GOOD))
    for k in range(1, n + 1):  # bridged
        cmd = ctl.step(k * DT, Q1, V1, k * DT, Scripted(bad))
        assert cmd.mode is Mode.TRACK and not ctl.stopping
    cmd = ctl.step((n + 1) * DT, Q1, V1, (n + 1) * DT, Scripted(bad))  # one too many
    assert ctl.stopping and cmd.mode is Mode.DAMP
    np.testing.assert_allclose(cmd.tau, _damp_law(inverse, SET, Q1, V1), atol=1e-9)
    assert ctl.stats.safe_stops == 1 and ctl.stats.stop_reasons[fault] == 1
    assert f"{n + 1} setpoints rejected in a row" in ctl.stats.last_stop
    assert ctl.stats.rejected == n + 1


def test_a_good_setpoint_restarts_the_count_of_bad_ones(ctl):
    bad = BAD["too_fast"][0]
    n = SET.max_rejected
    t = 0.0
    for script in ([GOOD] + [bad] * n) * 3:
        ctl.step(t, Q1, V1, t, Scripted(script))
        t += DT
    assert not ctl.stopping and ctl.stats.rejected == 3 * n


# -- bad measured states ---------------------------------------------------------------------


@pytest.mark.parametrize("q, qd, t, ts", [
    (np.array([0.0, np.nan, 0.0, 0.0]), V1, 0.5, 0.5),
    (Q1, np.array([np.inf, 0.0, 0.0, 0.0]), 0.5, 0.5),
    (Q1, V1, 0.5, np.nan),
    (Q1[:3], V1, 0.5, 0.5),
    (None, V1, 0.5, 0.5),
    (Q1, ["x"] * 4, 0.5, 0.5),
    (Q1, V1, np.nan, 0.5),
    (Q1, V1, "noon", 0.5),
])
def test_unusable_state_sends_zero_torque_and_stops(ctl, inverse, q, qd, t, ts):
    cmd = ctl.step(t, q, qd, ts, Scripted(GOOD))
    assert cmd.mode is Mode.IDLE and np.all(cmd.tau == 0.0)
    assert ctl.stopping and ctl.stats.bad_states == 1 and ctl.stats.safe_stops == 1
    fault = Fault.STATE_MALFORMED if "shape" in cmd.reason or "not numbers" in cmd.reason \
        else Fault.STATE_NONFINITE
    assert ctl.stats.stop_reasons[fault] == 1, ctl.stats.stop_reasons
    # the state comes back: the stop damps with it
    cmd = ctl.step(0.5 + DT, Q1, V1, 0.5 + DT, Scripted(GOOD))
    assert cmd.mode is Mode.DAMP
    np.testing.assert_allclose(cmd.tau, _damp_law(inverse, SET, Q1, V1), atol=1e-9)
    assert ctl.stats.errors == 0


@pytest.mark.parametrize("age, counter", [
    (SET.stale_after + 0.001, "stale_states"), (-0.001, "stale_states"),
])
def test_stale_or_future_state_starts_damping(ctl, inverse, age, counter):
    ctl.step(0.0, Q1, V1, 0.0, Scripted(GOOD))
    cmd = ctl.step(DT, Q1, V1, DT - age, Scripted(GOOD))
    assert cmd.mode is Mode.DAMP and ctl.stage is Stage.DAMP
    assert ("state_stale" if age > 0 else "state_future") in cmd.reason
    np.testing.assert_allclose(cmd.tau, _damp_law(inverse, SET, Q1, V1), atol=1e-9)
    assert getattr(ctl.stats, counter) == 1


def test_a_slightly_old_state_is_fine(ctl):
    cmd = ctl.step(0.01, Q1, V1, 0.01 - 0.8 * SET.stale_after, Scripted(GOOD))
    assert cmd.mode is Mode.TRACK and not ctl.stopping


def test_an_old_state_is_carried_to_the_tick_time(robot, inverse):
    """A state measured ``age`` before the tick (within stale_after) is the state at the tick
    moved by ``qd * age``: the PD sees the tracking error, not the setpoint's progress."""
    s = replace(SET, stale_after=0.05)
    traj = swing()
    t, age = 0.237, 0.03
    q_d, qd_d, qdd_d = traj.sample(t)
    qd = qd_d + np.array([0.1, -0.2, 0.05, 0.3])
    q_then = q_d - qd * age + np.array([0.01, -0.02, 0.03, -0.015])  # measured at t - age
    old = Controller(robot, s).step(t, q_then, qd, t - age, traj)
    fresh = Controller(robot, s).step(t, q_then + qd * age, qd, t, traj)
    assert old.mode is Mode.TRACK
    np.testing.assert_allclose(old.tau, fresh.tau, atol=1e-9)
    np.testing.assert_allclose(old.tau, _law(inverse, s, (q_d, qd_d, qdd_d),
                                             q_then + qd * age, qd), atol=1e-9)
    # without the carry the PD would read 0.03 s of the swing as error
    assert np.abs(_law(inverse, s, (q_d, qd_d, qdd_d), q_then, qd) - old.tau).max() > 1.0


def test_overspeed_starts_damping(ctl, inverse):
    qd = V1.copy()
    qd[2] = -1.01 * SET.velocity_margin * QD_MAX[2]
    cmd = ctl.step(0.0, Q1, qd, 0.0, Scripted(GOOD))
    assert cmd.mode is Mode.DAMP and "overspeed" in cmd.reason
    np.testing.assert_allclose(cmd.tau, np.clip(_damp_law(inverse, SET, Q1, qd), -TAU_MAX,
                                                TAU_MAX), atol=1e-9)
    assert ctl.stats.overspeed == 1 and ctl.stats.stop_reasons[Fault.OVERSPEED] == 1
    qd[2] = 0.9 * QD_MAX[2]  # within the limit, but the stop goes on: the first reason stands
    ctl.step(DT, Q1, qd, DT, Scripted(GOOD))
    assert ctl.stopping and ctl.stats.safe_stops == 1


# -- failures inside the controller ----------------------------------------------------------


def test_nonfinite_torque_sends_zero_and_stops(ctl, monkeypatch):
    monkeypatch.setattr(ctl._dyn, "inverse", lambda q, qd, qdd: np.full(4, np.nan))
    cmd = ctl.step(0.0, Q1, V1, 0.0, Scripted(GOOD))
    assert cmd.mode is Mode.IDLE and np.all(cmd.tau == 0.0)
    assert ctl.stage is Stage.DAMP and ctl.stats.bad_torques == 1
    assert ctl.stats.stop_reasons[Fault.TORQUE_NONFINITE] == 1
    assert ctl.step(DT, Q1, V1, DT, None).mode is Mode.DAMP  # gravity still works
    monkeypatch.setattr(ctl._dyn, "gravity", lambda q: np.full(4, np.inf))
    cmd = ctl.step(2 * DT, Q1, V1, 2 * DT, None)  # the stop's own torque is broken: idle
    assert cmd.mode is Mode.IDLE and np.all(cmd.tau == 0.0) and ctl.stage is Stage.IDLE


def test_an_exception_inside_becomes_a_safe_stop(ctl, monkeypatch):
    def broken(q, qd, qdd):
        raise RuntimeError("pinocchio says no")

    monkeypatch.setattr(ctl._dyn, "inverse", broken)
    cmd = ctl.step(0.0, Q1, V1, 0.0, Scripted(GOOD))
    assert cmd.mode is Mode.IDLE and np.all(cmd.tau == 0.0) and "pinocchio says no" in cmd.reason
    assert ctl.stats.errors == 1 and ctl.stopping
    assert ctl.step(DT, Q1, V1, DT, Scripted(GOOD)).mode is Mode.DAMP


# -- the safe stop without physics -----------------------------------------------------------


def test_damping_times_out_then_holds_where_it_stopped_then_idles(ctl, inverse):
    ctl.safe_stop("operator")
    v = np.full(4, 0.5)  # never still
    q = Q1.copy()
    modes = []
    t = 0.0
    while t < SET.stop_timeout + SET.hold_time + 0.1:
        cmd = ctl.step(t, q, v, t, None)
        if not modes or modes[-1][0] is not cmd.mode:
            modes.append((cmd.mode, t, q.copy(), cmd))
        q = q + 1e-4  # it creeps on
        t += DT
    assert [m for m, *_ in modes] == [Mode.DAMP, Mode.HOLD, Mode.IDLE]
    (_, t_damp, _, _), (_, t_hold, q_h, first_hold), (_, t_idle, _, _) = modes
    assert t_hold - t_damp == pytest.approx(SET.stop_timeout, abs=1.5 * DT)
    assert t_idle - t_hold == pytest.approx(SET.hold_time, abs=1.5 * DT)
    assert ctl._stop.timed_out and "operator" in first_hold.reason
    np.testing.assert_allclose(first_hold.tau, _hold_law(inverse, SET, q_h, q_h, v), atol=1e-9)
    assert ctl.stats.safe_stops == 1 and ctl.stats.stop_reasons["operator"] == 1


def test_the_stop_holds_where_the_arm_stopped_not_the_earlier_hold_pose(ctl, inverse):
    ctl.step(0.0, Q1, np.zeros(4), 0.0, None)  # holding Q1
    ctl.safe_stop("test")
    q2 = Q1 + 0.1  # pushed away, then still
    t = DT
    while (cmd := ctl.step(t, q2, np.zeros(4), t, None)).mode is Mode.DAMP:
        t += DT
    assert cmd.mode is Mode.HOLD
    np.testing.assert_allclose(cmd.tau, inverse(q2), atol=1e-9)


def test_idle_until_reset_then_hold_the_measured_pose(ctl, inverse):
    ctl.safe_stop("test")
    t = 0.0
    for _ in range(int((SET.still_time + SET.hold_time) / DT) + 5):
        ctl.step(t, Q1, np.zeros(4), t, None)
        t += DT
    assert ctl.stage is Stage.IDLE
    for _ in range(200):  # good states and a good trajectory change nothing
        cmd = ctl.step(t, Q1, np.zeros(4), t, Scripted(GOOD))
        assert cmd.mode is Mode.IDLE and np.all(cmd.tau == 0.0) and "reset" in cmd.reason
        t += DT
    assert not ctl.safe_stop("again") and ctl.stats.safe_stops == 1
    ctl.reset()
    assert ctl.stage is Stage.RUN and not ctl.stopping
    q2 = Q1 - 0.05  # it sagged while idle: hold here, not at the old pose
    cmd = ctl.step(t, q2, np.zeros(4), t, None)
    assert cmd.mode is Mode.HOLD
    np.testing.assert_allclose(cmd.tau, inverse(q2), atol=1e-9)
    assert ctl.step(t + DT, q2, np.zeros(4), t + DT, Scripted(GOOD)).mode is Mode.TRACK


# -- on the MuJoCo model ---------------------------------------------------------------------


def _simulate(robot, model, traj, duration, event=None, settings=SET):
    """Run the controller in lockstep with MuJoCo from rest at the trajectory's start.
    ``event(ctl, t, q, qd)`` may return a replacement (q, qd, state_time) for one tick.
    Returns the controller and per tick: t, measured q, qd, setpoint q, command."""
    data = mujoco.MjData(model)
    data.qpos[:4] = traj.sample(0.0)[0]
    mujoco.mj_forward(model, data)
    ctl = Controller(robot, settings)
    log = []
    while data.time < duration - 1e-9:
        t = float(data.time)
        q, qd, ts = data.qpos[:4].copy(), data.qvel[:4].copy(), t
        if event is not None:
            q, qd, ts = event(ctl, t, q, qd) or (q, qd, ts)
        cmd = ctl.step(t, q, qd, ts, traj)
        log.append((t, data.qpos[:4].copy(), data.qvel[:4].copy(), traj.sample(t)[0], cmd))
        data.ctrl[:] = cmd.tau
        mujoco.mj_step(model, data)
    return ctl, log


def _tracking_error(log):
    return np.max([np.abs(q - q_d) for _, q, _, q_d, _ in log], axis=0)


def test_tracks_a_fast_swing_on_mujoco(robot, mj_model):
    """The default model has friction loss (1.61 N m on J1: a dead band of 1.61/150 = 11 mrad
    that the controller does not compensate). Measured: max error 12.9, 4.5, 3.5, 5.7 mrad on
    J1..J4 at peak speeds 1.5 to 3 rad/s (PD plus gravity alone: 85, 99, 34, 33 mrad)."""
    traj = swing()
    assert mj_model.opt.timestep == pytest.approx(DT)
    ctl, log = _simulate(robot, mj_model, traj, traj.t_end + 0.3)
    err = _tracking_error(log)
    assert err.max() < 0.026, err  # 2 x the measured 12.9 mrad
    assert all(cmd.mode is Mode.TRACK for *_, cmd in log)
    st = ctl.stats
    assert (st.clipped, st.rejected, st.safe_stops, st.errors) == (0, 0, 0, 0)


def test_friction_feedforward_is_the_smoothed_coulomb_law(robot, inverse):
    ctl = Controller(robot, WITH_FRICTION)
    traj = swing()
    t = 0.237
    q_d, qd_d, qdd_d = traj.sample(t)
    cmd = ctl.step(t, q_d, qd_d, t, traj)  # no tracking error: feedforward only
    f = robot.friction * np.tanh(qd_d / WITH_FRICTION.friction_speed)
    np.testing.assert_allclose(cmd.tau, inverse(q_d, qd_d, qdd_d) + f, atol=1e-9)
    assert np.all(np.abs(f) > 0.9 * robot.friction)  # at speed it is the full friction


def test_friction_feedforward_removes_the_dead_band(robot, mj_model):
    """With the default Coulomb feedforward the same swing on the default model (with friction
    loss) is tracked to within the zero-order hold's error. Measured: max 0.90, 0.63, 0.96,
    1.15 mrad on J1..J4 (12.9 on J1 without it)."""
    traj = swing()
    _, log = _simulate(robot, mj_model, traj, traj.t_end + 0.3, settings=WITH_FRICTION)
    err = _tracking_error(log)
    assert err.max() < 0.0025, err  # 2 x the measured 1.15 mrad


def test_tracks_almost_exactly_without_friction_loss(robot):
    """Without friction loss the feedforward is MuJoCo's own inverse dynamics; what is left
    is the 2 ms zero-order hold. Measured: max error 0.71, 0.80, 1.03, 1.24 mrad."""
    model = mujoco.MjModel.from_xml_path(str(robot.path))
    model.dof_frictionloss[:] = 0.0
    traj = swing()
    _, log = _simulate(robot, model, traj, traj.t_end + 0.3)
    err = _tracking_error(log)
    assert err.max() < 0.0025, err  # 2 x the measured 1.24 mrad


def _external(ctl, t, q, qd):
    if abs(t - 0.3) < DT / 2:
        ctl.safe_stop("operator")


def _stale(ctl, t, q, qd):
    if abs(t - 0.3) < DT / 2:
        return q, qd, t - 2 * SET.stale_after
    return None


def _nan(ctl, t, q, qd):
    if abs(t - 0.3) < DT / 2:
        return np.full(4, np.nan), qd, t
    return None


@pytest.mark.parametrize("event, reason", [
    (_external, "operator"), (_stale, Fault.STATE_STALE), (_nan, Fault.STATE_NONFINITE),
])
def test_safe_stop_at_full_speed_ends_still_then_idle(robot, mj_model, event, reason):
    """Stopped at 0.3 s, the swing's peak speed (1.5 to 3 rad/s): damping brings the arm to
    rest (measured: about 0.33 s), it holds still, then idles."""
    traj = swing()
    ctl, log = _simulate(robot, mj_model, traj, 1.8, event)
    assert ctl.stats.safe_stops == 1 and ctl.stats.stop_reasons[reason] == 1
    stages = {}
    for i, (*_, cmd) in enumerate(log):
        stages.setdefault(cmd.mode, []).append(i)
    first = max(stages[Mode.TRACK]) + 1  # damping, or zero torque for the NaN state
    start = log[first][0]
    assert start == pytest.approx(0.3, abs=DT / 2)
    assert np.abs(log[first][2]).max() > 1.4  # it really was moving
    assert log[first + 1][4].mode is Mode.DAMP
    hold = stages[Mode.HOLD]
    assert hold == list(range(hold[0], hold[-1] + 1))  # one block
    assert max(stages[Mode.DAMP]) < hold[0]
    t_hold = log[hold[0]][0]
    assert t_hold - start < SET.stop_timeout / 2 and not ctl._stop.timed_out
    # nearly still when the damping ends, and still throughout the hold
    assert np.abs(log[hold[0]][2]).max() < SET.still_speed
    q_hold = np.array([log[i][1] for i in hold])
    assert np.abs(q_hold - q_hold[0]).max() < 1e-3
    assert np.abs([log[i][2] for i in hold]).max() < SET.still_speed
    assert log[hold[-1]][0] - t_hold == pytest.approx(SET.hold_time, abs=1.5 * DT)
    # then idle to the end: zero torque
    idle = [i for i in stages[Mode.IDLE] if i > hold[-1]]
    assert idle == list(range(hold[-1] + 1, len(log)))
    assert all(np.all(log[i][4].tau == 0.0) for i in idle) and ctl.stage is Stage.IDLE
    # every command of the run was finite and within the limits
    taus = np.array([cmd.tau for *_, cmd in log])
    assert np.all(np.isfinite(taus)) and np.all(np.abs(taus) <= TAU_MAX)


def test_payload_feedforward_only_during_the_carry(robot):
    """Between the trajectory's catch and release the feedforward also accelerates the seated
    ball: J^T m (xdd - g) at the funnel origin; outside that span it is absent."""
    from juggle.model.kinematics import Kinematics
    from juggle.tracking.ballistics import GRAVITY

    base = swing()
    traj = JointTrajectory(base.knots, base.states, base.jerks, 0.2, 0.5)  # carry 0.2-0.5 s
    loaded = replace(SET, payload_mass=0.115)
    kin = Kinematics(robot)
    for t, inside in ((0.237, True), (0.6, False), (0.15, False)):
        q_d, qd_d, qdd_d = traj.sample(t)
        plain = Controller(robot, SET).step(t, q_d, qd_d, t, traj).tau
        with_ball = Controller(robot, loaded).step(t, q_d, qd_d, t, traj).tau
        extra = with_ball - plain
        if inside:
            jac = kin.fk_jacobian(q_d)[2][:3]
            force = 0.115 * (kin.state(q_d, qd_d, qdd_d).xdd - GRAVITY)
            np.testing.assert_allclose(extra, jac.T @ force, atol=1e-9)
            assert np.abs(extra).max() > 0.1  # [N m]: not negligible at the shoulder
        else:
            np.testing.assert_array_equal(extra, 0.0)

"""Pre-send checks: every fault is found and named, nothing raises, the fast path agrees."""

import math

import numpy as np
import pytest

from juggle.config import Config
from juggle.control.checks import (
    FUTURE_TOLERANCE,
    PASS,
    SETPOINT_SLACK,
    Bounds,
    Fault,
    check_setpoint,
    check_state,
    check_torque,
    clip_torque,
)
from juggle.model.limits import JointLimits

LIMITS = JointLimits.from_config(Config().robot.limits)
MARGIN, STALE = 1.2, 0.006
B = Bounds.from_limits(LIMITS, MARGIN, STALE)
Q = np.array([0.1, -1.5, -1.4, 1.6])
V = np.array([0.5, -1.0, 2.0, -3.0])
A = np.array([10.0, -20.0, 5.0, 0.0])


def _state(t=1.0, q=Q, qd=V, ts=1.0):
    return check_state(t, q, qd, ts, B)


def _with(x, j, value):
    y = np.array(x, dtype=float)
    y[j] = value
    return y


def test_bounds_widen_the_limits_by_the_planners_slack():
    span = LIMITS.q_max - LIMITS.q_min
    np.testing.assert_allclose(B.q_hi, LIMITS.q_max + SETPOINT_SLACK * span)
    np.testing.assert_allclose(B.q_lo, LIMITS.q_min - SETPOINT_SLACK * span)
    np.testing.assert_allclose(B.qd_setpoint, (1 + SETPOINT_SLACK) * LIMITS.qd_max)
    np.testing.assert_allclose(B.qd_state, MARGIN * LIMITS.qd_max)
    np.testing.assert_allclose(B.tau_max, LIMITS.tau_max)
    with pytest.raises(ValueError):
        B.q_hi[0] = 9.0  # read-only


def test_good_state_passes():
    assert _state() is PASS
    assert _state(t=1.0, ts=1.0 - 0.9 * STALE).ok
    assert _state(t=1.0, ts=1.0 + 0.5 * FUTURE_TOLERANCE).ok  # round-off of the same instant


@pytest.mark.parametrize("q, qd", [
    (_with(Q, 2, np.nan), V), (Q, _with(V, 0, np.inf)), (Q, _with(V, 3, -np.inf)),
])
def test_nonfinite_state_is_named(q, qd):
    c = _state(q=q, qd=qd)
    assert c.fault is Fault.STATE_NONFINITE and not c.ok
    assert "[" in c.detail and ("nan" in c.detail or "inf" in c.detail)


@pytest.mark.parametrize("t, ts", [(math.nan, 1.0), (1.0, math.nan), (math.inf, 1.0)])
def test_nonfinite_times_are_nonfinite_states(t, ts):
    assert _state(t=t, ts=ts).fault is Fault.STATE_NONFINITE


@pytest.mark.parametrize("q, qd, ts", [
    (Q[:3], V, 1.0), (Q, V.reshape(2, 2), 1.0), (None, V, 1.0), (["a"] * 4, V, 1.0),
    (Q, V, "now"), (Q, V, None),
])
def test_malformed_state_is_a_fault_not_an_exception(q, qd, ts):
    assert _state(q=q, qd=qd, ts=ts).fault is Fault.STATE_MALFORMED


def test_a_list_of_numbers_is_a_state():
    assert _state(q=Q.tolist(), qd=V.tolist()).ok


def test_stale_and_future_states():
    stale = _state(t=1.0, ts=1.0 - STALE - 1e-6)
    assert stale.fault is Fault.STATE_STALE and "ms old" in stale.detail
    assert _state(t=1.0, ts=1.0 + 1e-6).fault is Fault.STATE_FUTURE
    assert _state(t=1.0, ts=-5.0).fault is Fault.STATE_STALE


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_overspeed(sign):
    j = 1
    limit = MARGIN * LIMITS.qd_max[j]
    assert _state(qd=_with(V, j, sign * 0.999 * limit)).ok
    c = _state(qd=_with(V, j, sign * 1.001 * limit))
    assert c.fault is Fault.OVERSPEED and c.detail.startswith("qd[1]")


def test_a_measured_pose_outside_the_limits_is_not_a_state_fault():
    assert _state(q=_with(Q, 0, LIMITS.q_max[0] + 0.1)).ok  # the arm may overshoot a stop


def test_good_setpoint_passes_including_the_slack():
    assert check_setpoint(Q, V, A, B) is PASS
    span = LIMITS.q_max[3] - LIMITS.q_min[3]
    assert check_setpoint(_with(Q, 3, LIMITS.q_max[3] + 0.5 * SETPOINT_SLACK * span), V, A, B).ok
    assert check_setpoint(Q, _with(V, 2, 1.0005 * LIMITS.qd_max[2]), A, B).ok
    assert check_setpoint(Q, V, _with(A, 0, 1e6), B).ok  # no acceleration bound


@pytest.mark.parametrize("which, j, value", [
    (0, 0, np.nan), (1, 1, np.inf), (2, 2, np.nan), (2, 3, -np.inf),
])
def test_nonfinite_setpoint(which, j, value):
    args = [Q, V, A]
    args[which] = _with(args[which], j, value)
    c = check_setpoint(*args, B)
    assert c.fault is Fault.SETPOINT_NONFINITE
    assert c.detail.startswith(("q[", "qd[", "qdd[")) and f"[{j}]" in c.detail


@pytest.mark.parametrize("j", range(4))
def test_setpoint_outside_the_position_limits(j):
    span = LIMITS.q_max[j] - LIMITS.q_min[j]
    pad = 2 * SETPOINT_SLACK * span
    for q in (LIMITS.q_max[j] + pad, LIMITS.q_min[j] - pad):
        c = check_setpoint(_with(Q, j, q), V, A, B)
        assert c.fault is Fault.SETPOINT_POSITION and c.detail.startswith(f"q[{j}]")


def test_setpoint_too_fast():
    c = check_setpoint(Q, _with(V, 0, -1.01 * LIMITS.qd_max[0]), A, B)
    assert c.fault is Fault.SETPOINT_SPEED and c.detail.startswith("qd[0]")


@pytest.mark.parametrize("args", [(Q[:2], V, A), (Q, V, None), (Q, "fast", A)])
def test_malformed_setpoint(args):
    assert check_setpoint(*args, B).fault is Fault.SETPOINT_MALFORMED


def test_check_text_names_the_fault():
    c = check_setpoint(Q, _with(V, 0, 100.0), A, B)
    assert str(c).startswith("setpoint_speed: qd[0] = 100")
    assert str(PASS) == "ok"


def test_torque_checks_and_clipping():
    assert check_torque(np.array([1.0, -2.0, 3.0, 4.0])) is PASS
    c = check_torque(np.array([1.0, np.nan, 3.0, 4.0]))
    assert c.fault is Fault.TORQUE_NONFINITE and "tau[1]" in c.detail
    tau = np.array([10.0, -5.0, 1.0, 2.0])
    assert clip_torque(tau, B) is None
    np.testing.assert_array_equal(tau, [10.0, -5.0, 1.0, 2.0])
    m = LIMITS.tau_max
    tau = np.array([m[0] + 1.0, -m[1] - 50.0, m[2], -0.5])
    over = clip_torque(tau, B)
    np.testing.assert_array_equal(over, [True, True, False, False])
    np.testing.assert_array_equal(tau, [m[0], -m[1], m[2], -0.5])


def _reference_state_ok(t, q, qd, ts):
    age = t - ts
    return bool(np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and math.isfinite(age)
                and -FUTURE_TOLERANCE <= age <= STALE and np.all(np.abs(qd) <= B.qd_state))


def _reference_setpoint_ok(q, qd, qdd):
    return bool(np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
                and np.all(q >= B.q_lo) and np.all(q <= B.q_hi)
                and np.all(np.abs(qd) <= B.qd_setpoint))


def _wild(rng, scale, n=4):
    """Mostly plausible numbers, sometimes NaN, inf or far out."""
    x = rng.normal(scale=scale, size=n)
    pick = rng.random(n)
    x[pick < 0.05] = np.nan
    x[(pick >= 0.05) & (pick < 0.1)] = np.inf
    x[(pick >= 0.1) & (pick < 0.15)] *= 100.0
    return x


def test_checks_agree_with_a_plain_reference(rng):
    """The fast path must never pass what the plain definition rejects (and vice versa)."""
    seen_state, seen_setpoint = set(), set()
    for _ in range(3000):
        q, qd, qdd = _wild(rng, 1.5), _wild(rng, 5.0), _wild(rng, 50.0)
        t = 1.0
        ts = t - rng.uniform(-0.002, 0.01)
        c = check_state(t, q, qd, ts, B)
        assert c.ok == _reference_state_ok(t, q, qd, ts), (q, qd, ts, c)
        seen_state.add(c.fault)
        c = check_setpoint(q, qd, qdd, B)
        assert c.ok == _reference_setpoint_ok(q, qd, qdd), (q, qd, qdd, c)
        seen_setpoint.add(c.fault)
    assert {None, Fault.STATE_NONFINITE, Fault.STATE_STALE, Fault.STATE_FUTURE,
            Fault.OVERSPEED} <= seen_state
    assert {None, Fault.SETPOINT_NONFINITE, Fault.SETPOINT_POSITION,
            Fault.SETPOINT_SPEED} <= seen_setpoint

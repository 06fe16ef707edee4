"""Pre-send checks of the joint controller: pure functions that say what failed, never raise.

Every tick the controller checks the measured state (well formed, finite, fresh, not over
speed), the setpoint it sampled (finite, inside the position and speed limits) and the torque it
computed (finite), and clips the torque to the limits. A check returns :data:`PASS` or a
:class:`Check` naming the :class:`Fault` and, in words, the joint, the value and what is
allowed, for logs and the dashboard. What the controller does about a fault is its business
(:mod:`juggle.control.controller`); these functions only judge.

The setpoint bounds are the joint limits widened by :data:`SETPOINT_SLACK`, the slack of the
planner's dense check (``juggle/planning/verify.py``): a plan that passed it is never rejected.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from juggle.model.limits import JointLimits

N_JOINTS = 4
# Relative slack of the setpoint limits: position by this fraction of the joint's range, speed
# by this fraction of its limit (the planner's dense check allows the same).
SETPOINT_SLACK = 1e-3
# A state time this far after the tick time [s] is still "now" (round-off of two clocks that
# compute the same instant differently); beyond it the state comes from the future.
FUTURE_TOLERANCE = 1e-9
_SHAPE = (N_JOINTS,)
_INF = math.inf


class Fault(enum.StrEnum):
    """What a check found wrong."""

    STATE_MALFORMED = "state_malformed"  # q or qd not 4 numbers, a time not a number
    STATE_NONFINITE = "state_nonfinite"  # NaN or inf in q, qd, the tick time or the state time
    STATE_STALE = "state_stale"  # older than stale_after at the tick time
    STATE_FUTURE = "state_future"  # stamped after the tick time
    OVERSPEED = "overspeed"  # a measured |qd| above velocity_margin * qd_max
    SETPOINT_MALFORMED = "setpoint_malformed"  # sampling failed or gave no 4-vectors
    SETPOINT_NONFINITE = "setpoint_nonfinite"  # NaN or inf in q_d, qd_d or qdd_d
    SETPOINT_POSITION = "setpoint_position"  # q_d outside the joint limits
    SETPOINT_SPEED = "setpoint_speed"  # |qd_d| above qd_max
    TORQUE_NONFINITE = "torque_nonfinite"  # the control law produced NaN or inf


@dataclass(frozen=True)
class Check:
    """The outcome of one check: ``fault`` None when it passed; ``detail`` says what failed."""

    fault: Fault | None
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.fault is None

    def __str__(self) -> str:
        return "ok" if self.fault is None else f"{self.fault.value}: {self.detail}"


PASS = Check(None)


@dataclass(frozen=True)
class Bounds:
    """What every tick is checked against, built once; arrays read-only, shape (4,).

    Attributes:
        q_lo, q_hi: setpoint positions [rad] (joint limits widened by the slack).
        qd_setpoint: largest setpoint |qd| [rad/s]; qd_state: largest measured |qd| [rad/s].
        tau_max: torque clip [N m]; stale_after: oldest acceptable state [s].
    """

    q_lo: np.ndarray
    q_hi: np.ndarray
    qd_setpoint: np.ndarray
    qd_state: np.ndarray
    tau_max: np.ndarray
    stale_after: float
    # The same as Python floats, for the checks' fast path: on 4 numbers a loop over floats
    # is several times faster than numpy's per-call overhead.
    _fast: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arrays = (self.q_lo, self.q_hi, self.qd_setpoint, self.qd_state, self.tau_max)
        object.__setattr__(self, "_fast", tuple(tuple(a.tolist()) for a in arrays))

    @classmethod
    def from_limits(cls, limits: JointLimits, velocity_margin: float, stale_after: float,
                    slack: float = SETPOINT_SLACK) -> Bounds:
        """Bounds of ``limits``; measured speeds may reach ``velocity_margin * qd_max``."""
        pad = slack * (limits.q_max - limits.q_min)
        arrays = (limits.q_min - pad, limits.q_max + pad, (1.0 + slack) * limits.qd_max,
                  velocity_margin * limits.qd_max, np.array(limits.tau_max, dtype=float))
        for a in arrays:
            a.setflags(write=False)
        return cls(*arrays, stale_after=float(stale_after))


# Each check first tries a fast path on Python floats that only ever answers "passed"; when it
# cannot say so (a fault, or input that is not a float array of shape (4,)), the slow path
# looks closer, names the fault, and is the one that decides.


def check_state(t: float, q: np.ndarray, qd: np.ndarray, state_time: float,
                bounds: Bounds) -> Check:
    """Is the measured state usable at tick time ``t`` [s]? ``q`` [rad], ``qd`` [rad/s] (4,),
    ``state_time`` [s] when it was measured. Faults, in this order: malformed, non-finite, from
    the future, stale, over speed. Accepts anything; garbage is a fault, not an exception."""
    try:
        if q.shape == _SHAPE and qd.shape == _SHAPE:
            age = t - state_time
            if -FUTURE_TOLERANCE <= age <= bounds.stale_after:
                w = bounds._fast[3]
                a, b = q.tolist(), qd.tolist()
                for j in range(N_JOINTS):
                    if not (-_INF < a[j] < _INF and -w[j] <= b[j] <= w[j]):
                        break
                else:
                    return PASS
    except (AttributeError, TypeError, ValueError):
        pass
    return _diagnose_state(t, q, qd, state_time, bounds)


def _diagnose_state(t: float, q: np.ndarray, qd: np.ndarray, state_time: float,
                    bounds: Bounds) -> Check:
    try:
        t, state_time = float(t), float(state_time)
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    except (TypeError, ValueError) as exc:
        return Check(Fault.STATE_MALFORMED, f"not numbers ({exc})")
    if q.shape != _SHAPE or qd.shape != _SHAPE:
        return Check(Fault.STATE_MALFORMED,
                     f"q and qd must have shape ({N_JOINTS},), got {q.shape} and {qd.shape}")
    if not (math.isfinite(t) and math.isfinite(state_time)):
        return Check(Fault.STATE_NONFINITE, f"tick time {t}, state time {state_time}")
    bad = _nonfinite("q", q) or _nonfinite("qd", qd)
    if bad:
        return Check(Fault.STATE_NONFINITE, bad)
    age = t - state_time
    if age < -FUTURE_TOLERANCE:
        return Check(Fault.STATE_FUTURE, f"state time {state_time:.6f} s is {-age * 1e3:.3f} ms "
                                         f"after the tick time {t:.6f} s")
    if age > bounds.stale_after:
        return Check(Fault.STATE_STALE, f"state is {age * 1e3:.3f} ms old (allowed "
                                        f"{bounds.stale_after * 1e3:.3f} ms)")
    over = np.abs(qd) > bounds.qd_state
    if over.any():
        j = int(np.argmax(over))
        return Check(Fault.OVERSPEED, f"qd[{j}] = {qd[j]:.4g} rad/s (allowed |qd| <= "
                                      f"{bounds.qd_state[j]:.4g})")
    return PASS


def check_setpoint(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, bounds: Bounds) -> Check:
    """May the setpoint ``q`` [rad], ``qd`` [rad/s], ``qdd`` [rad/s^2] (4,) be tracked? It must
    be finite, inside the position bounds and below the speed bound (no acceleration bound).
    Accepts anything; garbage is a fault, not an exception."""
    try:
        if q.shape == _SHAPE and qd.shape == _SHAPE and qdd.shape == _SHAPE:
            lo, hi, w = bounds._fast[0], bounds._fast[1], bounds._fast[2]
            a, b, c = q.tolist(), qd.tolist(), qdd.tolist()
            for j in range(N_JOINTS):
                if not (lo[j] <= a[j] <= hi[j] and -w[j] <= b[j] <= w[j]
                        and -_INF < c[j] < _INF):
                    break
            else:
                return PASS
    except (AttributeError, TypeError, ValueError):
        pass
    return _diagnose_setpoint(q, qd, qdd, bounds)


def _diagnose_setpoint(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, bounds: Bounds) -> Check:
    try:
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    except (TypeError, ValueError) as exc:
        return Check(Fault.SETPOINT_MALFORMED, f"not numbers ({exc})")
    if q.shape != _SHAPE or qd.shape != _SHAPE or qdd.shape != _SHAPE:
        return Check(Fault.SETPOINT_MALFORMED, f"shapes {q.shape}, {qd.shape}, {qdd.shape}; "
                                               f"expected ({N_JOINTS},)")
    bad = _nonfinite("q", q) or _nonfinite("qd", qd) or _nonfinite("qdd", qdd)
    if bad:
        return Check(Fault.SETPOINT_NONFINITE, bad)
    outside = (q < bounds.q_lo) | (q > bounds.q_hi)
    if outside.any():
        j = int(np.argmax(outside))
        return Check(Fault.SETPOINT_POSITION, f"q[{j}] = {q[j]:.4g} rad outside "
                                              f"[{bounds.q_lo[j]:.4g}, {bounds.q_hi[j]:.4g}]")
    fast = np.abs(qd) > bounds.qd_setpoint
    if fast.any():
        j = int(np.argmax(fast))
        return Check(Fault.SETPOINT_SPEED, f"qd[{j}] = {qd[j]:.4g} rad/s (allowed |qd| <= "
                                           f"{bounds.qd_setpoint[j]:.4g})")
    return PASS


def check_torque(tau: np.ndarray) -> Check:
    """Is the torque ``tau`` (4,) [N m] finite?"""
    for x in tau.tolist():
        if not -_INF < x < _INF:
            return Check(Fault.TORQUE_NONFINITE, _nonfinite("tau", tau))
    return PASS


def clip_torque(tau: np.ndarray, bounds: Bounds) -> np.ndarray | None:
    """Clip the finite torque ``tau`` (4,) [N m] to ``±bounds.tau_max`` in place; returns the
    joints that were clipped, bool (4,), or None if none was."""
    m = bounds._fast[4]
    for j, x in enumerate(tau.tolist()):
        if not -m[j] <= x <= m[j]:
            break
    else:
        return None
    over = np.abs(tau) > bounds.tau_max
    np.clip(tau, -bounds.tau_max, bounds.tau_max, out=tau)
    return over


def _nonfinite(name: str, x: np.ndarray) -> str:
    """'' if every element of ``x`` is finite, else the first offending one, as text."""
    finite = np.isfinite(x)
    if finite.all():
        return ""
    j = int(np.argmin(finite))
    return f"{name}[{j}] = {x[j]}"

"""Piecewise-constant-jerk joint trajectories: the planner's output, sampled by the controller.

Between knots k and k + 1 (interval length h) the jerk ``u_k`` is constant, so each joint moves
along a cubic and the interval is integrated exactly::

    q(tau)   = q_k + qd_k tau + qdd_k tau^2 / 2 + u_k tau^3 / 6
    qd(tau)  = qd_k + qdd_k tau + u_k tau^2 / 2
    qdd(tau) = qdd_k + u_k tau                              0 <= tau <= h

The knot state is ``s_k = (q_k, qd_k, qdd_k)`` (12,), and ``s_{k+1} = A(h) s_k + B(h) u_k``.
Units: [rad], [rad/s], [rad/s^2], [rad/s^3], [s].
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

NJ = 4  # joints
NS = 3 * NJ  # knot state size: q, qd, qdd


def transition(h: float) -> tuple[np.ndarray, np.ndarray]:
    """A (12, 12) and B (12, 4) with ``s' = A s + B u`` over an interval of length ``h``."""
    i = np.eye(NJ)
    z = np.zeros((NJ, NJ))
    a = np.block([[i, h * i, 0.5 * h * h * i], [z, i, h * i], [z, z, i]])
    b = np.vstack([h**3 / 6.0 * i, 0.5 * h * h * i, h * i])
    return a, b


def interval_cost(h: float, jerk_weight: float) -> np.ndarray:
    """(2, 2) weights of ``(qdd_k, u_k)`` per joint for the exact interval cost.

    ``int_0^h |qdd_k + u_k tau|^2 + lambda |u_k|^2 dtau =
    h qdd^2 + h^2 qdd u + (h^3 / 3 + lambda h) u^2`` (per joint, summed), written as
    ``[qdd, u] W [qdd, u]^T``.
    """
    return np.array([[h, 0.5 * h * h], [0.5 * h * h, h**3 / 3.0 + jerk_weight * h]])


@dataclass(frozen=True)
class JointTrajectory:
    """A planned joint trajectory.

    Attributes:
        knots: (N + 1,) knot times [s]. states: (N + 1, 12) knot states (q, qd, qdd).
        jerks: (N, 4) jerk per interval. t_catch, t_release: key times [s] (t_end = knots[-1]).
    """

    knots: np.ndarray
    states: np.ndarray
    jerks: np.ndarray
    t_catch: float
    t_release: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "_knot_list", self.knots.tolist())

    @property
    def t_start(self) -> float:
        return float(self.knots[0])

    @property
    def t_end(self) -> float:
        return float(self.knots[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (4,) each at time ``t`` [s]; before the start and after the end the
        trajectory holds its first and last state (with zero velocity and acceleration). At
        the start it is the first knot state, velocity and acceleration included (a replan
        starts moving)."""
        kl = self._knot_list  # type: ignore[attr-defined]
        if t < kl[0]:
            s = self.states[0]
            return s[:NJ].copy(), np.zeros(NJ), np.zeros(NJ)
        if t >= kl[-1]:
            s = self.states[-1]
            return s[:NJ].copy(), np.zeros(NJ), np.zeros(NJ)
        k = bisect.bisect_right(kl, t) - 1
        tau = t - kl[k]
        s, u = self.states[k], self.jerks[k]
        q, qd, qdd = s[:NJ], s[NJ:2 * NJ], s[2 * NJ:]
        return (q + tau * (qd + tau * (0.5 * qdd + tau / 6.0 * u)),
                qd + tau * (qdd + 0.5 * tau * u), qdd + tau * u)

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (T, 4) and jerk (T, 4) at times ``t`` (T,) inside [start, end]."""
        t = np.clip(np.asarray(t, dtype=float), self.knots[0], self.knots[-1])
        k = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, len(self.jerks) - 1)
        tau = (t - self.knots[k])[:, None]
        s, u = self.states[k], self.jerks[k]
        q, qd, qdd = s[:, :NJ], s[:, NJ:2 * NJ], s[:, 2 * NJ:]
        return (q + tau * (qd + tau * (0.5 * qdd + tau / 6.0 * u)),
                qd + tau * (qdd + 0.5 * tau * u), qdd + tau * u, u)

    def shifted_to(self, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (len(knots), 12) and jerks (len(knots) - 1, 4) of this trajectory resampled
        at other knot times: the warm start of a re-timed plan. Times past the end hold the
        final state."""
        q, qd, qdd, _ = self.sample_many(knots)
        states = np.hstack([q, qd, qdd])
        late = knots > self.knots[-1]
        states[late, NJ:] = 0.0
        h = np.diff(knots)
        jerks = (states[1:, 2 * NJ:] - states[:-1, 2 * NJ:]) / h[:, None]
        return states, jerks

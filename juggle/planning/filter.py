"""The SQP's step acceptance: Wachter and Biegler's filter line search (IPOPT's).

A trial point is judged by its cost ``f`` and its scaled violation ``theta`` (the sum of each
constraint's violation over its typical magnitude): it is accepted when it sufficiently
reduces one of them and no earlier iterate in the filter dominates it; near feasibility, with a
descent direction, an Armijo decrease of the cost alone (an "f-step"). Reference: A. Wachter,
L. T. Biegler, "On the implementation of an interior-point filter line-search algorithm for
large-scale nonlinear programming", Math. Program. 106 (2006), section 2.3; the constants are
IPOPT's defaults.
"""

from __future__ import annotations

GAMMA_THETA = 1e-5  # required fraction of violation decrease
GAMMA_F = 1e-5  # required cost decrease, per unit of violation
S_F, S_THETA, DELTA = 2.3, 1.1, 1.0  # the switching condition
ARMIJO = 1e-4  # the f-step's sufficient decrease


class Filter:
    """The filter of one solve: :meth:`reset` at its start, :meth:`accepts` per trial."""

    def __init__(self) -> None:
        self.entries: list[tuple[float, float]] = []  # (theta, f) pairs no trial may dominate
        self.theta_max = 1e4
        self.theta_min = 1e-4

    def reset(self, theta0: float) -> None:
        """A new solve from a point with scaled violation ``theta0``: an empty filter, and the
        violation's ceiling (1e4 of it) and the f-step threshold (1e-4 of it)."""
        self.entries = []
        self.theta_max = 1e4 * max(1.0, theta0)
        self.theta_min = 1e-4 * max(1.0, theta0)

    def accepts(self, f: float, theta: float, f_t: float, theta_t: float, alpha: float,
                gd: float) -> bool:
        """The test for a trial point with cost ``f_t`` and scaled violation ``theta_t``,
        reached with step ``alpha`` from ``(f, theta)``; ``gd``: the full step's first-order
        cost change. Records the iterate in the filter when the step is accepted for its
        violation decrease."""
        if theta_t > self.theta_max:
            return False
        for th_j, f_j in self.entries:
            if theta_t >= th_j and f_t >= f_j:
                return False
        if gd < 0.0 and alpha * (-gd) ** S_F > DELTA * theta ** S_THETA and (
                theta <= self.theta_min):
            return f_t <= f + ARMIJO * alpha * gd  # an f-step: Armijo on the cost alone
        if theta_t <= (1.0 - GAMMA_THETA) * theta or f_t <= f - GAMMA_F * theta:
            self.entries.append(((1.0 - GAMMA_THETA) * theta, f - GAMMA_F * theta))
            return True
        return False


__all__ = ["Filter"]

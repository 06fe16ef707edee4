"""The multiple-shooting NLP of the catch-and-throw problem, as stated (and as IPOPT solves it).

Variables, for N intervals::

    z = [s_0, s_1, ..., s_N, u_0, ..., u_{N-1}]      s_k = (q_k, qd_k, qdd_k) (12,), u_k (4,)

Constraints:

========== ======== =========================================================================
block      rows     meaning
========== ======== =========================================================================
init       12       s_0 = the start state
continuity 12 N     s_{k+1} = A(h_k) s_k + B(h_k) u_k (exact integration: linear)
final      12       s_N = (rest_q, 0, 0)
box        bounds   joint position (0.005 rad inside), speed (98.5 %) and acceleration
                    limits at knots 1 .. N - 1, jerk limits on every interval
hull       12 (N-1) the inner Bernstein points of each joint's position (within the limits)
                    and speed (98.5 % of the limit) at knots 1 .. N - 1
                    (:mod:`juggle.planning.hull`): with the knots, the limits hold between
                    the knots too
task       m        the nonlinear rows of :mod:`juggle.planning.constraints` (catch, catch
                    alignment, carry, release, cone and separation, torque)
========== ======== =========================================================================

and the cost ``sum_k int |qdd|^2 + lambda |u_k|^2 dt``, integrated exactly. The SQP solves this
NLP in condensed form (:mod:`juggle.planning.condensing`): its iterates satisfy the init and
continuity rows exactly. :class:`Transcription` packs and unpacks z and measures a candidate
against every row, e.g. IPOPT's solution (:mod:`juggle.planning.reference`).
"""

from __future__ import annotations

import numpy as np

from juggle.planning import hull
from juggle.planning.constraints import TaskRows
from juggle.planning.grid import GridShape, TimeGrid
from juggle.planning.problem import Q_MARGIN, SPEED_MARGIN, CatchThrowProblem, PlannerSettings
from juggle.planning.trajectory import NJ, NS, transition


class Transcription:
    """Layout and evaluation of the multiple-shooting NLP for one grid shape."""

    def __init__(self, shape: GridShape, settings: PlannerSettings, rows: TaskRows) -> None:
        self.shape = shape
        self.settings = settings
        self.rows = rows
        self.n_intervals = n = shape.n_intervals
        self.n_vars = NS * (n + 1) + NJ * n

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (N + 1, 12) and jerks (N, 4) of a variable vector (views)."""
        cut = NS * (self.n_intervals + 1)
        return z[:cut].reshape(-1, NS), z[cut:].reshape(-1, NJ)

    def join(self, states: np.ndarray, jerks: np.ndarray) -> np.ndarray:
        return np.concatenate([states.ravel(), jerks.ravel()])

    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on z: the box rows (the first and last knots are fixed by their own rows)."""
        lim, n = self.settings.limits, self.n_intervals
        box_lo = np.concatenate([lim.q_min + Q_MARGIN, -SPEED_MARGIN * lim.qd_max, -lim.qdd_max])
        box_hi = np.concatenate([lim.q_max - Q_MARGIN, SPEED_MARGIN * lim.qd_max, lim.qdd_max])
        lo = np.concatenate([np.tile(box_lo, n + 1), np.tile(-lim.qddd_max, n)])
        hi = np.concatenate([np.tile(box_hi, n + 1), np.tile(lim.qddd_max, n)])
        for k in (0, n):
            lo[NS * k:NS * (k + 1)], hi[NS * k:NS * (k + 1)] = -np.inf, np.inf
        return lo, hi

    def cost(self, z: np.ndarray, grid: TimeGrid) -> float:
        """The objective [rad^2/s^3]: exact integral of |qdd|^2 + lambda |qddd|^2."""
        states, jerks = self.split(z)
        qdd = states[:-1, 2 * NJ:]
        h = grid.h[:, None]
        lam = self.settings.jerk_weight
        return float((h * qdd * qdd + h * h * qdd * jerks
                      + (h**3 / 3.0 + lam * h) * jerks * jerks).sum())

    def violations(self, z: np.ndarray, grid: TimeGrid,
                   problem: CatchThrowProblem) -> dict[str, float]:
        """Largest violation of each block, physical units (0: holds)."""
        states, jerks = self.split(z)
        out: dict[str, float] = {}
        out["init"] = float(np.abs(states[0] - problem.start_state).max())
        cont = 0.0
        for k, h in enumerate(grid.h):
            a, b = transition(float(h))
            cont = max(cont, float(np.abs(states[k + 1] - a @ states[k] - b @ jerks[k]).max()))
        out["continuity"] = cont
        rest = np.concatenate([self.settings.rest_q, np.zeros(2 * NJ)])
        out["final"] = float(np.abs(states[-1] - rest).max())
        lo, hi = self.variable_bounds()
        out["box"] = float(np.max(np.maximum(lo - z, 0.0) + np.maximum(z - hi, 0.0)))
        pts = hull.points(states, grid.h)
        hlo, hhi = hull.bounds(self.settings.limits, SPEED_MARGIN)
        out["hull"] = float(np.max(np.maximum(hlo - pts, 0.0) + np.maximum(pts - hhi, 0.0),
                                   initial=0.0))
        taus = grid.knots[list(self.shape.cone_knots)] - grid.knots[self.shape.k_release]
        c = self.rows.evaluate(states[self.rows.knots], taus, problem, order=0).c
        rlo, rhi = self.rows.bounds(problem)
        v = np.maximum(rlo - c, 0.0) + np.maximum(c - rhi, 0.0)
        for name in ("catch", "align", "carry", "release", "cone", "torque"):
            out[name] = float(v[getattr(self.rows.rows, name)].max(initial=0.0))
        return out

    def violation(self, z: np.ndarray, grid: TimeGrid, problem: CatchThrowProblem) -> float:
        """The largest violation of any row (physical units)."""
        return max(self.violations(z, grid, problem).values())

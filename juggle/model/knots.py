"""The funnel's kinematics and the arm's inverse dynamics at many joint states, with derivatives.

The planner's nonlinear rows (:mod:`juggle.planning.constraints`) and its dense check
(:mod:`juggle.planning.verify`) need, at every knot state ``s = (q, qd, qdd)`` (12,):

- the values ``v`` (22,): funnel origin x, velocity xd, acceleration xdd, the frame's z axis
  e_h (the cone axis) and its x and y axes (3 each), and the joint torques tau (4);
- their Jacobian ``dv / ds`` (22, 12);
- for weights ``w`` (18,) on the kinematic values, the weighted Hessian
  ``sum_k w_k d2 v_k / ds2`` (12, 12) (the torques enter the planner without curvature).

:class:`KnotModel` computes them with one of two backends that agree to rounding
(``tests/model/test_knots.py``):

- ``compiled``: CasADi expressions (:mod:`juggle.model.casadi_model`) generated as C for the
  loaded model, compiled once per machine and cached (:mod:`juggle.model.codegen`), called
  through ctypes; 13 knots with their Jacobians in about 60 us;
- ``numpy``: :class:`~juggle.model.chain.ChainKinematics` (batched exact derivatives) and
  Pinocchio's RNEA and its derivatives; about 1.5 ms for the same knots. It is used where no C
  compiler or casadi is installed, or with ``JUGGLE_NO_CODEGEN=1``.

Layout of ``v``: :data:`X`, :data:`XD`, :data:`XDD`, :data:`EZ`, :data:`EX`, :data:`EY`,
:data:`TAU` (slices). Units: [m], [m/s], [m/s^2], unit vectors, [N m].
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from juggle.model import codegen
from juggle.model.chain import ChainKinematics
from juggle.model.dynamics import Dynamics
from juggle.model.robot import RobotModel

NJ, NS = 4, 12
X, XD, XDD = slice(0, 3), slice(3, 6), slice(6, 9)
EZ, EX, EY = slice(9, 12), slice(12, 15), slice(15, 18)
TAU = slice(18, 22)
N_VALUES, N_KIN = 22, 18
JAC_CHUNK = 16  # knots per call of the compiled Jacobian and Hessian kernels (padded)
VAL_CHUNK = 64  # states per call of the compiled values kernel
BACKENDS = ("auto", "compiled", "numpy")


class KnotModel:
    """Values, Jacobians and weighted Hessians of the knot quantities of one robot.

    ``backend``: ``auto`` (compiled if it can be built, else numpy), ``compiled`` (an error if
    it cannot) or ``numpy``. :attr:`backend` is the one in use, :attr:`reason` why the
    compiled one is not.
    """

    def __init__(self, robot: RobotModel, backend: str = "auto") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
        self.robot = robot
        self.chain = ChainKinematics(robot)
        self.dyn = Dynamics(robot)
        self.reason = ""
        self._kernels = None
        if backend != "numpy":
            self._kernels = codegen.load("knots", model_key(robot),
                                         ("knot_jac", "knot_hess", "knot_values"),
                                         lambda: _casadi_functions(robot))
            if self._kernels is None:
                self.reason = codegen.last_error
                if backend == "compiled":
                    raise RuntimeError(f"compiled knot kernels unavailable: {self.reason}")
        self.backend = "compiled" if self._kernels is not None else "numpy"

    # ------------------------------------------------------------------ public
    def values(self, states: np.ndarray) -> np.ndarray:
        """Values (N, 22) at the states (N, 12)."""
        states = np.asarray(states, dtype=float).reshape(-1, NS)
        if self._kernels is None:
            return self._values_numpy(states)
        kern = self._kernels["knot_values"]
        out = np.empty((states.shape[0], N_VALUES))
        for a in range(0, states.shape[0], VAL_CHUNK):
            chunk = states[a:a + VAL_CHUNK]
            buf = np.zeros((NS, VAL_CHUNK), order="F")
            buf[:, :chunk.shape[0]] = chunk.T
            out[a:a + chunk.shape[0]] = kern(buf)[0][:, :chunk.shape[0]].T
        return out

    def jacobians(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values (K, 22) and Jacobians (K, 22, 12) at the states (K, 12)."""
        states = np.asarray(states, dtype=float).reshape(-1, NS)
        if self._kernels is None:
            return self._jacobians_numpy(states)
        assert self._kernels is not None
        kern = self._kernels["knot_jac"]
        k = states.shape[0]
        vals = np.empty((k, N_VALUES))
        jac = np.empty((k, N_VALUES, NS))
        for a in range(0, k, JAC_CHUNK):
            chunk = states[a:a + JAC_CHUNK]
            c = chunk.shape[0]
            buf = np.zeros((NS, JAC_CHUNK), order="F")
            buf[:, :c] = chunk.T
            v, j = kern(buf)
            vals[a:a + c] = v[:, :c].T
            jac[a:a + c] = np.moveaxis(j.reshape(N_VALUES, JAC_CHUNK, NS), 1, 0)[:c]
        return vals, jac

    def weighted_hessians(self, states: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_k w_k d2 v_k / ds2`` (K, 12, 12) at the states (K, 12) for the weights
        (K, 18) on the kinematic values (x, xd, xdd, e_h, e_x, e_y)."""
        states = np.asarray(states, dtype=float).reshape(-1, NS)
        weights = np.asarray(weights, dtype=float).reshape(-1, N_KIN)
        if self._kernels is None:
            return self._hessians_numpy(states, weights)
        kern = self._kernels["knot_hess"]
        k = states.shape[0]
        out = np.empty((k, NS, NS))
        for a in range(0, k, JAC_CHUNK):
            c = min(JAC_CHUNK, k - a)
            sbuf = np.zeros((NS, JAC_CHUNK), order="F")
            wbuf = np.zeros((N_KIN, JAC_CHUNK), order="F")
            sbuf[:, :c] = states[a:a + c].T
            wbuf[:, :c] = weights[a:a + c].T
            h = kern(sbuf, wbuf)[0]
            out[a:a + c] = np.moveaxis(h.reshape(NS, JAC_CHUNK, NS), 1, 0)[:c]
        return out

    # ------------------------------------------------------------------ numpy
    def _split(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return states[:, :NJ], states[:, NJ:2 * NJ], states[:, 2 * NJ:]

    def _values_numpy(self, states: np.ndarray) -> np.ndarray:
        q, qd, qdd = self._split(states)
        m = self.chain.motion(q, qd, qdd, jacobians=False)
        out = np.empty((states.shape[0], N_VALUES))
        out[:, X], out[:, XD], out[:, XDD], out[:, EZ] = m.x, m.xd, m.xdd, m.axis
        out[:, EX], out[:, EY] = m.lateral[:, 0], m.lateral[:, 1]
        out[:, TAU] = self.dyn.inverse_batch(q, qd, qdd)
        return out

    def _jacobians_numpy(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, qd, qdd = self._split(states)
        m = self.chain.motion(q, qd, qdd, jacobians=True)
        k = states.shape[0]
        vals = np.empty((k, N_VALUES))
        vals[:, X], vals[:, XD], vals[:, XDD], vals[:, EZ] = m.x, m.xd, m.xdd, m.axis
        vals[:, EX], vals[:, EY] = m.lateral[:, 0], m.lateral[:, 1]
        jac = np.zeros((k, N_VALUES, NS))
        qs, vs, as_ = slice(0, NJ), slice(NJ, 2 * NJ), slice(2 * NJ, NS)
        jac[:, X, qs] = m.x_q
        jac[:, XD, qs], jac[:, XD, vs] = m.xd_q, m.xd_qd
        jac[:, XDD, qs], jac[:, XDD, vs], jac[:, XDD, as_] = m.xdd_q, m.xdd_qd, m.xdd_qdd
        jac[:, EZ, qs] = m.axis_q
        assert m.lateral_q is not None
        jac[:, EX, qs], jac[:, EY, qs] = m.lateral_q[:, 0], m.lateral_q[:, 1]
        for i in range(k):
            tau, dq, dv, da = self.dyn.inverse_derivatives(q[i], qd[i], qdd[i])
            vals[i, TAU] = tau
            jac[i, TAU] = np.hstack([dq, dv, da])
        return vals, jac

    def _hessians_numpy(self, states: np.ndarray, weights: np.ndarray) -> np.ndarray:
        q, qd, qdd = self._split(states)
        cv = self.chain.curvature(q, qd, qdd)
        wx, wv, wa = weights[:, X], weights[:, XD], weights[:, XDD]
        we = weights[:, EZ]
        wl = np.stack([weights[:, EX], weights[:, EY]], axis=1)  # (K, 2, 3)
        hq = cv.x_qq  # (K, 3, 4, 4) the position Hessian H
        qq = (np.einsum("ni,nilj->nlj", wx, hq) + np.einsum("ni,nilj->nlj", wv, cv.xd_qq)
              + np.einsum("ni,nilj->nlj", wa, cv.xdd_qq)
              + np.einsum("ni,nilj->nlj", we, cv.axis_qq)
              + np.einsum("nai,nailj->nlj", wl, cv.lateral_qq))
        q_qd = np.einsum("ni,nilj->nlj", wv, hq) + np.einsum("ni,nilj->nlj", wa, cv.xdd_qqd)
        q_qdd = np.einsum("ni,nilj->nlj", wa, hq)
        out = np.zeros((states.shape[0], NS, NS))
        out[:, :NJ, :NJ] = qq
        out[:, :NJ, NJ:2 * NJ] = q_qd
        out[:, NJ:2 * NJ, :NJ] = q_qd.transpose(0, 2, 1)
        out[:, :NJ, 2 * NJ:] = q_qdd
        out[:, 2 * NJ:, :NJ] = q_qdd.transpose(0, 2, 1)
        out[:, NJ:2 * NJ, NJ:2 * NJ] = 2.0 * q_qdd
        return out


def model_key(robot: RobotModel) -> str:
    """Everything the generated kernels depend on: the model's numbers and this module's
    layout (a change of either builds new kernels)."""
    m: Any = robot.pin_model
    parts = {
        "placements": [np.asarray(m.jointPlacements[i].homogeneous).round(15).tolist()
                       for i in range(1, NJ + 1)],
        "joints": [m.joints[i].shortname() for i in range(1, NJ + 1)],
        "inertias": [[float(x.mass), *np.asarray(x.lever).tolist(),
                      *np.asarray(x.inertia).ravel().tolist()]
                     for x in (m.inertias[i] for i in range(1, NJ + 1))],
        "armature": np.asarray(m.armature).tolist(),
        "damping": np.asarray(m.damping).tolist(),
        "funnel": np.asarray(m.frames[robot.funnel_frame].placement.homogeneous).tolist(),
        "gravity": np.asarray(m.gravity.linear).tolist(),
        "layout": [N_VALUES, N_KIN, JAC_CHUNK, VAL_CHUNK, 1],
    }
    text = json.dumps(parts, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _casadi_functions(robot: RobotModel) -> list:
    """The three kernels as CasADi functions (dense inputs and outputs), mapped over their
    chunks of knots."""
    import casadi as ca

    from juggle.model.casadi_model import CasadiModel

    model = CasadiModel(robot)
    s = ca.SX.sym("s", NS)
    w = ca.SX.sym("w", N_KIN)
    q, qd, qdd = s[:NJ], s[NJ:2 * NJ], s[2 * NJ:]
    x, xd, xdd, _ = model.motion(q, qd, qdd)
    rot = model.frame(q)
    kin = ca.vertcat(x, xd, xdd, rot[:, 2], rot[:, 0], rot[:, 1])
    vals = ca.vertcat(kin, model.inverse(q, qd, qdd))
    jac = ca.densify(ca.jacobian(vals, s))
    hess = ca.densify(ca.hessian(ca.dot(w, kin), s)[0])
    one_jac = ca.Function("one_jac", [s], [vals, jac])
    one_hess = ca.Function("one_hess", [s, w], [hess])
    one_val = ca.Function("one_val", [s], [vals])
    return [one_jac.map("knot_jac", "serial", JAC_CHUNK, [], []),
            one_hess.map("knot_hess", "serial", JAC_CHUNK, [], []),
            one_val.map("knot_values", "serial", VAL_CHUNK, [], [])]


__all__ = ["BACKENDS", "EX", "EY", "EZ", "TAU", "XD", "XDD", "KnotModel", "X"]

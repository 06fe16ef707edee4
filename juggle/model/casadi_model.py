"""The robot model's funnel kinematics and inverse dynamics as CasADi expressions.

The ``pin`` wheel has no ``pinocchio.casadi``, so the kinematics and the recursive Newton-Euler
dynamics are written here in CasADi from the same model parameters (the joint placements,
axes, funnel placement, link inertias, armature and damping that Pinocchio read from the MJCF
file); tests hold them to Pinocchio. Two users: the IPOPT reference solver
(:mod:`juggle.planning.reference`) and the generated C of the planner's per-knot kernels
(:mod:`juggle.model.knots`).
"""

from __future__ import annotations

import numpy as np

from juggle.model.robot import RobotModel
from juggle.tracking.ballistics import GRAVITY

NJ = 4


def _ca():
    import casadi

    return casadi


def _rot_z(ca, q):
    c, s = ca.cos(q), ca.sin(q)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


class CasadiModel:
    """Funnel kinematics and inverse dynamics of a :class:`RobotModel` as CasADi functions."""

    def __init__(self, robot: RobotModel) -> None:
        ca = _ca()
        m = robot.pin_model
        for i in range(1, NJ + 1):
            if m.joints[i].shortname() != "JointModelRZ":  # type: ignore[attr-defined]
                raise ValueError("the CasADi model assumes revolute joints about z")
        place = [m.jointPlacements[i] for i in range(1, NJ + 1)]  # type: ignore[attr-defined]
        self._rot = [np.array(p.rotation) for p in place]
        self._pos = [np.array(p.translation) for p in place]
        fr = m.frames[robot.funnel_frame]  # type: ignore[attr-defined]
        self._f_rot = np.array(fr.placement.rotation)
        self._f_pos = np.array(fr.placement.translation)
        inert = [m.inertias[i] for i in range(1, NJ + 1)]  # type: ignore[attr-defined]
        self._mass = [float(x.mass) for x in inert]
        self._com = [np.array(x.lever) for x in inert]
        self._inertia = [np.array(x.inertia) for x in inert]
        self._armature = np.array(m.armature)  # type: ignore[attr-defined]
        self._damping = np.array(m.damping)  # type: ignore[attr-defined]
        q, qd, qdd = ca.SX.sym("q", NJ), ca.SX.sym("qd", NJ), ca.SX.sym("qdd", NJ)
        x, rot = self._pose(ca, q)
        e = rot[:, 2]
        jac = ca.jacobian(x, q)
        xd = jac @ qd
        xdd = jac @ qdd + ca.jacobian(xd, q) @ qd
        self.motion = ca.Function("motion", [q, qd, qdd], [x, xd, xdd, e])
        self.frame = ca.Function("frame", [q], [rot])
        self.inverse = ca.Function("rnea", [q, qd, qdd], [self._rnea(ca, q, qd, qdd)])

    def _pose(self, ca, q):
        rot, pos = ca.DM.eye(3), ca.DM.zeros(3)
        for i in range(NJ):
            pos = pos + rot @ self._pos[i]
            rot = rot @ self._rot[i] @ _rot_z(ca, q[i])
        x = pos + rot @ self._f_pos
        return x, rot @ self._f_rot

    def _rnea(self, ca, q, qd, qdd):
        """Recursive Newton-Euler in the joint frames (gravity as a base acceleration)."""
        zax = ca.DM([0.0, 0.0, 1.0])
        w = ca.DM.zeros(3)
        wd = ca.DM.zeros(3)
        a = -ca.DM(GRAVITY)  # the base accelerates upward at g: gravity on every link
        rots, forces, moments = [], [], []
        for i in range(NJ):
            r = self._rot[i] @ _rot_z(ca, q[i])  # frame i in its parent
            p = ca.DM(self._pos[i])
            a = r.T @ (a + ca.cross(wd, p) + ca.cross(w, ca.cross(w, p)))
            w_par = r.T @ w
            w = w_par + zax * qd[i]
            wd = r.T @ wd + ca.cross(w_par, zax * qd[i]) + zax * qdd[i]
            c = ca.DM(self._com[i])
            ac = a + ca.cross(wd, c) + ca.cross(w, ca.cross(w, c))
            inertia = ca.DM(self._inertia[i])
            forces.append(self._mass[i] * ac)
            moments.append(inertia @ wd + ca.cross(w, inertia @ w))
            rots.append(r)
        f, n = ca.DM.zeros(3), ca.DM.zeros(3)
        tau: list = []
        for i in reversed(range(NJ)):
            if i < NJ - 1:
                r_next, p_next = rots[i + 1], ca.DM(self._pos[i + 1])
                f_child = r_next @ f
                n = r_next @ n + ca.cross(p_next, f_child)
                f = f_child
            c = ca.DM(self._com[i])
            f = f + forces[i]
            n = n + moments[i] + ca.cross(c, forces[i])
            tau.insert(0, n[2] + self._armature[i] * qdd[i] + self._damping[i] * qd[i])
        return ca.vertcat(*tau)

"""Batched funnel kinematics with exact derivatives, for the planner's knots.

The funnel pose of a serial revolute chain is the product
``T(q) = P1 R1(q1) P2 R2(q2) P3 R3(q3) P4 R4(q4) F`` of the joint placements ``Pi``, the joint
rotations ``Ri`` and the funnel frame placement ``F``, all read from the Pinocchio model (so the
MJCF file stays the only source). Since ``d^n Ri / dqi^n = Ri Gi^n`` with the constant generator
``Gi`` of joint i, every mixed partial derivative of ``T`` is the same product with ``Gi^ni``
inserted: one batched product over all multi-indices gives the position derivatives up to third
order, and from them exactly (no finite differences):

    xd  = J qd                     d xd / dq_l  = H[:, j, l] qd_j
    xdd = J qdd + H(qd, qd)        d xdd / dq_l = H[:, j, l] qdd_j + T3[:, j, k, l] qd_j qd_k
                                   d xdd / dqd  = 2 H(qd, .),   d xdd / dqdd = J

with J, H, T3 the first, second and third derivatives of the position map. The same product
applied to the axis direction gives e_h and its Jacobian. :meth:`ChainKinematics.curvature`
goes one order further (the fourth derivatives T4 of the position) for the second derivatives
of x, xd, xdd and e_h that the planner's Lagrangian Hessian needs. Shapes: N knots, 4 joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.model.robot import RobotModel

_NJ = 4
_NP = 5  # derivative powers 0..4 per joint


@dataclass(frozen=True)
class FunnelMotion:
    """Funnel kinematics at N joint states, with Jacobians (``None`` if not requested).

    Attributes:
        x, xd, xdd: position [m], velocity [m/s], acceleration [m/s^2] of the funnel origin, (N, 3).
        axis: cone axis e_h (the funnel frame's z axis), (N, 3).
        lateral: the funnel frame's x and y axes, (N, 2, 3).
        x_q: dx/dq (N, 3, 4). xd_q, xd_qd: dxd/dq, dxd/dqd (N, 3, 4).
        xdd_q, xdd_qd, xdd_qdd: dxdd/dq, dxdd/dqd, dxdd/dqdd (N, 3, 4). axis_q: de_h/dq (N, 3, 4).
        lateral_q: d lateral / dq (N, 2, 3, 4).
    """

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    axis: np.ndarray
    lateral: np.ndarray
    x_q: np.ndarray | None = None
    xd_q: np.ndarray | None = None
    xd_qd: np.ndarray | None = None
    xdd_q: np.ndarray | None = None
    xdd_qd: np.ndarray | None = None
    xdd_qdd: np.ndarray | None = None
    axis_q: np.ndarray | None = None
    lateral_q: np.ndarray | None = None


@dataclass(frozen=True)
class FunnelCurvature:
    """Second derivatives of the funnel kinematics at N joint states (all (N, 3, 4, 4)).

    Index order ``[n, i, l, j]``: component i, differentiated by the l-th variable of the first
    group and the j-th of the second. The remaining second derivatives follow from ``x_qq`` (the
    position Hessian H): ``d2 xd / dq_l dqd_j = H[i, j, l]``, ``d2 xdd / dq_l dqdd_j =
    H[i, j, l]``, ``d2 xdd / dqd_l dqd_j = 2 H[i, l, j]``; all others are zero.

    Attributes:
        motion: values and Jacobians (:class:`FunnelMotion`).
        x_qq: d2 x / dq dq. xd_qq: d2 xd / dq dq. xdd_qq: d2 xdd / dq dq.
        xdd_qqd: d2 xdd / dq_l dqd_j. axis_qq: d2 e_h / dq dq.
        lateral_qq: d2 (x and y axes) / dq dq, (N, 2, 3, 4, 4).
    """

    motion: FunnelMotion
    x_qq: np.ndarray
    xd_qq: np.ndarray
    xdd_qq: np.ndarray
    xdd_qqd: np.ndarray
    axis_qq: np.ndarray
    lateral_qq: np.ndarray


def _skew4(axis: np.ndarray) -> np.ndarray:
    """4x4 generator of a rotation about ``axis`` (through the origin)."""
    ax, ay, az = axis
    g = np.zeros((4, 4))
    g[:3, :3] = [[0.0, -az, ay], [az, 0.0, -ax], [-ay, ax, 0.0]]
    return g


def _levels(max_order: int) -> tuple[list[tuple[np.ndarray, np.ndarray]], dict]:
    """Gather tables of the suffix products for all multi-indices of total order <= max_order.

    Going from the last joint to the first, level i turns each suffix multi-index
    (n_{i+1}, .., n_4) into (k, n_{i+1}, .., n_4) for every power k that keeps the total order
    within ``max_order``. Returns per level (power index, source suffix index) arrays, and the
    position of every full multi-index (n1, .., n4) in the final list.
    """
    suffixes: list[tuple[int, ...]] = [()]
    levels = []
    for _ in range(_NJ):
        new = [(k, *sfx) for sfx in suffixes for k in range(max_order - sum(sfx) + 1)]
        where = {sfx: i for i, sfx in enumerate(suffixes)}
        levels.append((np.array([c[0] for c in new]), np.array([where[c[1:]] for c in new])))
        suffixes = new
    return levels, {c: i for i, c in enumerate(suffixes)}


class ChainKinematics:
    """Funnel position, axis, velocity and acceleration of many joint states at once."""

    def __init__(self, robot: RobotModel) -> None:
        m = robot.pin_model
        fr = m.frames[robot.funnel_frame]  # type: ignore[attr-defined]
        if fr.parentJoint != _NJ:
            raise ValueError("the funnel frame must hang on the last joint")
        self._placements = np.stack(
            [m.jointPlacements[i].homogeneous for i in range(1, _NJ + 1)]  # type: ignore[attr-defined]
        )
        axes = []
        for i in range(1, _NJ + 1):
            j = m.joints[i]  # type: ignore[attr-defined]
            name = j.shortname()
            axes.append({"JointModelRX": (1.0, 0, 0), "JointModelRY": (0, 1.0, 0),
                         "JointModelRZ": (0, 0, 1.0)}.get(name) or tuple(j.axis))
        self._axes = np.array(axes, dtype=float)
        self._axis_skew = np.stack([_skew4(a)[:3, :3] for a in self._axes])  # (4, 3, 3)
        self._axis_outer = np.einsum("ja,jb->jab", self._axes, self._axes)  # (4, 3, 3)
        gens = np.stack([_skew4(a) for a in self._axes])  # (4, 4, 4)
        powers = np.empty((_NJ, _NP, 4, 4))
        for i in range(_NJ):
            p = np.eye(4)
            for n in range(_NP):
                powers[i, n] = p
                p = p @ gens[i]
        self._gen_powers = powers  # (joint, power, 4, 4)
        f = fr.placement.homogeneous
        # (4, 4): the funnel origin (a point) and its z, x, y axes (directions), homogeneous
        self._seed = np.stack([f @ [0.0, 0.0, 0.0, 1.0], f @ [0.0, 0.0, 1.0, 0.0],
                               f @ [1.0, 0.0, 0.0, 0.0], f @ [0.0, 1.0, 0.0, 0.0]], axis=1)
        eye = np.eye(_NJ, dtype=int)
        self._tables = {}
        for order in (2, 3, 4):
            levels, pos = _levels(order)
            i1 = np.array([pos[tuple(eye[j])] for j in range(_NJ)])
            i2 = np.array([[pos[tuple(eye[j] + eye[k])] for k in range(_NJ)] for j in range(_NJ)])
            i3 = i4 = None
            if order >= 3:
                i3 = np.array([[[pos[tuple(eye[j] + eye[k] + eye[m])] for m in range(_NJ)]
                                for k in range(_NJ)] for j in range(_NJ)])
            if order == 4:
                i4 = np.array([[[[pos[tuple(eye[j] + eye[k] + eye[m] + eye[p])]
                                  for p in range(_NJ)] for m in range(_NJ)]
                                for k in range(_NJ)] for j in range(_NJ)])
            self._tables[order] = (levels, i1, i2, i3, i4)

    def _rotations(self, q: np.ndarray) -> np.ndarray:
        """Homogeneous joint rotations (Rodrigues), shape (N, 4 joints, 4, 4)."""
        c, s = np.cos(q)[..., None, None], np.sin(q)[..., None, None]
        r = np.zeros((q.shape[0], _NJ, 4, 4))
        r[..., :3, :3] = c * np.eye(3) + s * self._axis_skew + (1.0 - c) * self._axis_outer
        r[..., 3, 3] = 1.0
        return r

    def _derivatives(self, q: np.ndarray, order: int) -> np.ndarray:
        """Mixed partials of (origin, z, x, y axes) up to total ``order``: (N, C, 4, 4).

        Entry [:, c, :, 0] is the derivative of the homogeneous funnel origin ``T(q) o`` for the
        c-th multi-index of :func:`_levels`; [..., 1:] the same for the frame's z, x, y axes.
        """
        n = q.shape[0]
        levels = self._tables[order][0]
        w = self._placements[None] @ self._rotations(q)  # (N, joint, 4, 4): P_i R_i(q_i)
        w = w[:, :, None] @ self._gen_powers[None, :, : order + 1]  # (N, joint, power, 4, 4)
        v = np.broadcast_to(self._seed, (n, 1, 4, 4))  # (N, combos, 4, [origin, z, x, y])
        for level, (kidx, sidx) in enumerate(levels):
            v = w[:, _NJ - 1 - level, kidx] @ v[:, sidx]
        return v

    def motion(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, jacobians: bool = True
    ) -> FunnelMotion:
        """Funnel kinematics at N joint states ``q, qd, qdd``, each of shape (N, 4)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        qd = np.atleast_2d(np.asarray(qd, dtype=float))
        qdd = np.atleast_2d(np.asarray(qdd, dtype=float))
        order = 3 if jacobians else 2
        d = self._derivatives(q, order)
        return self._motion(d, order, qd, qdd, jacobians)

    def _motion(self, d: np.ndarray, order: int, qd: np.ndarray, qdd: np.ndarray,
                jacobians: bool) -> FunnelMotion:
        _, i1, i2, i3, _ = self._tables[order]
        pos = d[:, :, :3, 0].transpose(0, 2, 1)  # (N, 3, combos)
        x = pos[:, :, 0]
        jac = pos[:, :, i1]  # (N, 3, 4)
        hess = pos[:, :, i2]  # (N, 3, 4, 4)
        xd = np.einsum("nij,nj->ni", jac, qd)
        hqd = np.einsum("nijk,nk->nij", hess, qd)  # H(., qd), (N, 3, 4)
        xdd = np.einsum("nij,nj->ni", jac, qdd) + np.einsum("nij,nj->ni", hqd, qd)
        axis = d[:, 0, :3, 1]
        lateral = d[:, 0, :3, 2:].transpose(0, 2, 1)
        if not jacobians:
            return FunnelMotion(x, xd, xdd, axis, lateral)
        assert i3 is not None
        third = pos[:, :, i3]  # (N, 3, 4, 4, 4)
        t_qd_qd = np.einsum("nijkl,nj,nk->nil", third, qd, qd)
        return FunnelMotion(
            x=x, xd=xd, xdd=xdd, axis=axis, lateral=lateral,
            x_q=jac,
            xd_q=hqd,  # H symmetric: H[:, j, l] qd_j
            xd_qd=jac,
            xdd_q=np.einsum("nijl,nj->nil", hess, qdd) + t_qd_qd,
            xdd_qd=2.0 * hqd,
            xdd_qdd=jac,
            axis_q=d[:, i1][:, :, :3, 1].transpose(0, 2, 1),
            lateral_q=d[:, i1][:, :, :3, 2:].transpose(0, 3, 2, 1),
        )

    def curvature(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> FunnelCurvature:
        """Values, Jacobians and second derivatives at N joint states (each (N, 4))."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        qd = np.atleast_2d(np.asarray(qd, dtype=float))
        qdd = np.atleast_2d(np.asarray(qdd, dtype=float))
        d = self._derivatives(q, 4)
        motion = self._motion(d, 4, qd, qdd, True)
        _, _, i2, i3, i4 = self._tables[4]
        pos = d[:, :, :3, 0].transpose(0, 2, 1)  # (N, 3, combos)
        hess = pos[:, :, i2]  # (N, 3, 4, 4)
        third = pos[:, :, i3]  # (N, 3, 4, 4, 4)
        fourth = pos[:, :, i4]  # (N, 3, 4, 4, 4, 4)
        t_qd = np.einsum("nijkl,nj->nikl", third, qd)  # T3(qd, ., .)
        return FunnelCurvature(
            motion=motion,
            x_qq=hess,
            xd_qq=t_qd,
            xdd_qq=np.einsum("nijkl,nj->nikl", third, qdd)
            + np.einsum("nijklm,nj,nk->nilm", fourth, qd, qd),
            xdd_qqd=2.0 * t_qd,  # d/dqd_j of T3(qd, qd, l) = 2 T3(j, qd, l)
            axis_qq=d[:, i2][:, :, :, :3, 1].transpose(0, 3, 1, 2),
            lateral_qq=d[:, i2][:, :, :, :3, 2:].transpose(0, 4, 3, 1, 2),
        )

"""Kinematics and dynamics per call: the project's API against raw Pinocchio calls."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from benchmarks._timing import per_call_us
from juggle.model.chain import ChainKinematics
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.model.robot import load_robot

DESCRIPTION = {
    "fk_jac_raw_us": "raw pinocchio.computeFrameJacobian (FK + frame Jacobian) [us]",
    "fk_jac_api_us": "Kinematics.fk_jacobian: position, rotation, Jacobian [us]",
    "fk_jac_ratio": "API / raw (target <= 3)",
    "rnea_raw_us": "raw pinocchio.rnea [us]",
    "rnea_api_us": "Dynamics.inverse: RNEA + viscous damping [us]",
    "rnea_ratio": "API / raw (target <= 3)",
    "state_jac_us": "Kinematics.state_jacobians: x, xd, xdd Jacobians via Pinocchio [us]",
    "chain_50_us": "ChainKinematics.motion, 50 knots with all Jacobians [us]",
    "chain_per_knot_us": "ChainKinematics.motion per knot (50 knots) [us]",
}


def run() -> dict[str, float]:
    robot = load_robot()
    model, data = robot.pin_model, robot.pin_model.createData()
    kin, dyn, chain = Kinematics(robot), Dynamics(robot), ChainKinematics(robot)
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(-1, 1, 4), rng.normal(size=4), rng.normal(size=4)
    fid, lwa = robot.funnel_frame, pin.LOCAL_WORLD_ALIGNED
    out = {
        "fk_jac_raw_us": per_call_us(lambda: pin.computeFrameJacobian(model, data, q, fid, lwa)),
        "fk_jac_api_us": per_call_us(lambda: kin.fk_jacobian(q)),
        "rnea_raw_us": per_call_us(lambda: pin.rnea(model, data, q, qd, qdd)),
        "rnea_api_us": per_call_us(lambda: dyn.inverse(q, qd, qdd)),
        "state_jac_us": per_call_us(lambda: kin.state_jacobians(q, qd, qdd), calls=500),
    }
    qs, qds, qdds = rng.uniform(-1, 1, (50, 4)), rng.normal(size=(50, 4)), rng.normal(size=(50, 4))
    out["chain_50_us"] = per_call_us(lambda: chain.motion(qs, qds, qdds), calls=50)
    out["chain_per_knot_us"] = out["chain_50_us"] / 50
    out["fk_jac_ratio"] = out["fk_jac_api_us"] / out["fk_jac_raw_us"]
    out["rnea_ratio"] = out["rnea_api_us"] / out["rnea_raw_us"]
    order = list(DESCRIPTION)
    return {k: out[k] for k in order}

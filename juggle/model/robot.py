"""Load the robot model file once for both engines: MuJoCo (simulation) and Pinocchio (analysis).

The MJCF file is the single source of truth for the arm; :class:`RobotModel` holds the
Pinocchio model built from it (``pinocchio.buildModelFromMJCF``) and the path, so that a MuJoCo
model of exactly the same file can be made when needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from juggle.errors import ModelError

DEFAULT_MJCF = Path(__file__).resolve().parent / "assets" / "wam4_funnel.xml"
FUNNEL_FRAME = "funnel"  # site at the funnel frame origin; z axis = cone axis e_h
N_JOINTS = 4


@dataclass(frozen=True)
class RobotModel:
    """The arm as loaded from one MJCF file.

    Attributes:
        path: the MJCF file.
        pin_model: the Pinocchio model (``nq = nv = 4``); treat it as read-only.
        funnel_frame: Pinocchio frame id of the funnel site.
        joint_names: names of J1..J4 in the file.
    """

    path: Path
    pin_model: object
    funnel_frame: int
    joint_names: tuple[str, ...]

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia per joint [kg m^2], shape (4,)."""
        return np.array(self.pin_model.armature)  # type: ignore[attr-defined]

    @property
    def damping(self) -> np.ndarray:
        """Viscous joint damping [N m s/rad], shape (4,)."""
        return np.array(self.pin_model.damping)  # type: ignore[attr-defined]

    @property
    def friction(self) -> np.ndarray:
        """Coulomb friction per joint [N m], shape (4,)."""
        return np.array(self.pin_model.friction)  # type: ignore[attr-defined]

    def link_masses(self) -> dict[str, float]:
        """Mass [kg] carried by each joint's body (fixed bodies merged), by joint name."""
        m = self.pin_model
        return {
            name: float(m.inertias[i + 1].mass)  # type: ignore[attr-defined]
            for i, name in enumerate(self.joint_names)
        }

    def mujoco_model(self):  # -> mujoco.MjModel
        """A fresh MuJoCo model of the same file."""
        return load_mujoco(self.path)


def load_mujoco(path: str | Path | None = None):  # -> mujoco.MjModel
    """Load an MJCF file into MuJoCo; a bad file raises :class:`ModelError`."""
    import mujoco

    file = _resolve(path)
    try:
        return mujoco.MjModel.from_xml_path(str(file))
    except ValueError as exc:
        raise ModelError(f"{file}: MuJoCo cannot load it: {exc}") from None


def load_robot(path: str | Path | None = None) -> RobotModel:
    """Load the arm (default: the packaged 4-DoF WAM with funnel) into Pinocchio.

    Raises :class:`ModelError` if the file is missing or unreadable, if the arm is not a serial
    chain of 4 revolute joints, or if it has no ``funnel`` site.
    """
    import pinocchio as pin

    file = _resolve(path)
    try:
        model = pin.buildModelFromMJCF(str(file))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"{file}: Pinocchio cannot load it: {exc}") from None
    if model.nq != N_JOINTS or model.nv != N_JOINTS:
        raise ModelError(f"{file}: expected {N_JOINTS} joints, found nq={model.nq}")
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1 or model.joints[i].shortname() not in _REVOLUTE:
            raise ModelError(f"{file}: joint {model.names[i]} is not part of a revolute chain")
    if not model.existFrame(FUNNEL_FRAME):
        raise ModelError(f"{file}: no site named '{FUNNEL_FRAME}' (the funnel frame)")
    names = tuple(model.names[i] for i in range(1, model.njoints))
    return RobotModel(file, model, model.getFrameId(FUNNEL_FRAME), names)


_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def _resolve(path: str | Path | None) -> Path:
    file = Path(path) if path else DEFAULT_MJCF
    if not file.is_file():
        raise ModelError(f"{file}: no such model file")
    return file

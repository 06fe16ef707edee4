"""Facts about the 4-DoF Barrett WAM and the juggling funnel: the data the model is built from.

Everything here is data with its source; the MJCF file (``assets/wam4_funnel.xml``) is generated
from it by :func:`juggle.model.mjcf.build_wam_mjcf` (``python tools/make_model.py``), and the
tests check the generated file against the libbarrett DH chain. Where two sources differ, the
choice and the reason are written beside the value.

Frames: the DH frames are libbarrett's (standard DH, ``T_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)``);
frame 0 is at the intersection of the J1 and J2 axes (the shoulder). The world frame is ours:
origin on the floor below the shoulder, x forward, y to the robot's left, z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.model.transforms import rot_y, rot_z

N_JOINTS = 4
JOINT_NAMES = ("j1", "j2", "j3", "j4")
JOINT_LABELS = ("shoulder flexion", "shoulder abduction", "upper-arm twist", "elbow")


@dataclass(frozen=True)
class DHLink:
    """One row of a standard DH table. Lengths [m], angles [rad]."""

    alpha: float
    a: float
    d: float


# libbarrett config/wam4.conf, kinematics.moving (alpha = alpha_pi * pi).
DH_TABLE = (
    DHLink(alpha=-0.5 * np.pi, a=0.0, d=0.0),  # J1 base yaw
    DHLink(alpha=0.5 * np.pi, a=0.0, d=0.0),  # J2 base pitch
    DHLink(alpha=-0.5 * np.pi, a=0.045, d=0.55),  # J3 twist
    DHLink(alpha=0.5 * np.pi, a=-0.045, d=0.0),  # J4 elbow
)
# libbarrett wam4.conf toolplate {alpha 0, theta 0, a 0, d 0.36}. The juggling group's MJCF uses
# 0.35 m + 0.008 m plate = 0.358 m; we keep libbarrett's 0.36 m because it is the kinematics the
# real WAM's own software (and its safety module's end-point speed) uses.
TOOLPLATE_D = 0.36


@dataclass(frozen=True)
class LinkInertia:
    """Mass [kg], centre of mass [m] and inertia about the COM [kg m^2], in the DH link frame."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # xx, xy, xz, yy, yz, zz

    def inertia_matrix(self) -> np.ndarray:
        """Shape (3, 3) symmetric inertia matrix about the COM [kg m^2]."""
        xx, xy, xz, yy, yz, zz = self.inertia
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


# libbarrett wam4.conf dynamics.moving, "inertial specifications Sept 2008" (DH link frames,
# inertia at the centre of mass).
LINK_INERTIA = (
    LinkInertia(10.7677, (-4.43e-3, 121.89e-3, -0.66e-3),
                (0.13488033, -0.00213041, -0.00012485, 0.11328369, 0.00068555, 0.09046330)),
    LinkInertia(3.8749, (-2.37e-3, 31.06e-3, 15.42e-3),
                (0.02140958, 0.00027172, 0.00002461, 0.01377875, -0.00181920, 0.01558906)),
    LinkInertia(1.8023, (-38.26e-3, 207.51e-3, 0.03e-3),
                (0.05911077, -0.00249612, 0.00000738, 0.00324550, -0.00001767, 0.05927043)),
    LinkInertia(1.0651, (10.95e-3, -0.03e-3, 140.54e-3),
                (0.01848577, 0.00000219, -0.00160868, 0.01891658, 0.00000515, 0.00197517)),
)

# Transmission, libbarrett wam4.conf low_level.j2mp: motor angle = J2MP @ joint angle.
J2MP = np.array(
    [
        [-42.0, 0.0, 0.0, 0.0],
        [0.0, 28.25, -16.8155, 0.0],
        [0.0, -28.25, -16.8155, 0.0],
        [0.0, 0.0, 0.0, -18.0],
    ]
)
J2MP.setflags(write=False)
# Rotor inertia of motors 1-4 [kg m^2], Barrett support wiki (motor specifications).
ROTOR_INERTIA = 9.293e-5


def reflected_rotor_inertia() -> np.ndarray:
    """Rotor inertia seen at the joints, ``J2MP^T diag(J_rotor) J2MP`` [kg m^2], shape (4, 4).

    The J2/J3 differential makes the naive ``ratio^2 J_rotor`` wrong for J2 and J3; with the
    4-DoF j2mp the off-diagonal terms cancel exactly, so the matrix is diagonal and maps onto
    MuJoCo's per-joint ``armature``: about (0.164, 0.148, 0.053, 0.030).
    """
    return J2MP.T @ (ROTOR_INERTIA * np.eye(N_JOINTS)) @ J2MP


# Viscous damping [N m s/rad] and Coulomb friction [N m] from the juggling group's system
# identification (kploeger/mujoco_robots, as collected in the shared wam4 reference).
JOINT_DAMPING = (1.65, 2.36, 0.81, 0.60)
JOINT_FRICTION = (1.61, 0.53, 0.37, 0.64)

# Position limits [rad]: WAM user manual, table 6. The juggling group's MJCF uses +/-1.985 for J2
# and 3.1416 for J4; we keep the manufacturer's figures, which the safety module enforces.
Q_MIN = (-2.6, -2.0, -2.8, -0.9)
Q_MAX = (2.6, 2.0, 2.8, 3.1)
# Torque clip [N m]: the juggling group's MJCF/URDF. (libbarrett's joint position controller
# limits itself to 25/20/15/15 N m, far too little for throwing; the CAN packing saturates at about
# 127/171/102/55 N m with IPNM 2700.)
TAU_MAX = (150.0, 125.0, 40.0, 60.0)
# Velocity limits [rad/s]: the common 10 rad/s for J3 and J4 and the empirical WAM-7 figure for J2
# (racket_wam_sim); for J1 that source gives 3.2 rad/s, which makes every catch-and-throw cycle of
# the default setting infeasible (the swing of the whole arm needs about 5.8 rad/s; IPOPT on the
# planner's NLP reports infeasibility at 3.2). J1's motor (42:1) allows far more; we use 6 rad/s,
# above the public juggling code's 4.5 (which it leaves switched off). All are configuration.
QD_MAX = (6.0, 6.3, 10.0, 10.0)
# Acceleration limits [rad/s^2]: joni-388/human-robot-partner-juggling catch server setup,
# ddq_max (30, 60, 60, 70) times its ddq_factor 3.0.
QDD_MAX = (90.0, 180.0, 180.0, 210.0)

# --- Our mounting (the paper: "mounted in an orientation that results in anthropomorphic arm
# kinematics"; the public code holds J2 and optimises J1, J3, J4, i.e. J1 is the shoulder's
# flexion axis). The base is fixed to a pillar on the robot's left (+y) so that the J1 axis is
# horizontal and lateral (z0 = -y): J1 swings the arm forward and back like a shoulder, J2 opens
# it sideways, J3 twists the upper arm, J4 is the elbow. At the rest configuration
# (0, -pi/2, -pi/2, pi/2) the upper arm hangs straight down and the forearm points forward.
SHOULDER_HEIGHT = 1.45  # [m] above the floor: the shoulder of a 1.8 m tall partner
SHOULDER_POSITION = (0.0, 0.0, SHOULDER_HEIGHT)
# Columns: DH frame 0's x, y, z axes in world coordinates.
MOUNT_ROTATION = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
MOUNT_ROTATION.setflags(write=False)
BASE_LENGTH = 0.346  # [m] from the base plate to the J2 axis (juggling group MJCF)

# --- The funnel (paper, section IV): 170 mm diameter, 27 deg half opening angle. It sits on the
# tool plate with its axis e_h perpendicular to the forearm and to the elbow axis, so that an
# elbow flexion pushes the ball along e_h. The funnel frame's origin is where a carried ball's
# centre rests; its z axis is e_h, its x axis points along the forearm (away from the elbow).
FUNNEL_DIAMETER = 0.170
FUNNEL_HALF_ANGLE = np.deg2rad(27.0)
FUNNEL_MASS = 0.315  # [kg] the juggling group's tool
FUNNEL_SEGMENTS = 36  # convex pieces in the ring, as in the group's model
FUNNEL_APEX_DEPTH = 0.075  # [m] apex below the resting ball centre (r / sin(alpha), r = 34 mm)
FUNNEL_OFFSET = 0.110  # [m] from the tool-plate centre to the funnel origin along e_h
FUNNEL_WALL = 0.004  # [m] wall thickness
FUNNEL_INNER_RADIUS = 0.02  # [m] where the wall starts (the ball never gets that deep)
# Funnel frame in the tool-plate frame: rotation whose columns are the funnel x, y, z axes.
FUNNEL_ROTATION = rot_y(0.5 * np.pi) @ rot_z(np.pi)
FUNNEL_ROTATION.setflags(write=False)

# Configurations [rad]. HOME is libbarrett's (the zeroing pose); REST is the safe configuration
# that the public juggling code recovers to after a throw, here: upper arm down, forearm forward.
HOME_Q = (0.0, -1.96, 0.0, 3.15)
REST_Q = (0.0, -0.5 * np.pi, -0.5 * np.pi, 0.5 * np.pi)


def mount_transform() -> np.ndarray:
    """World <- DH frame 0, shape (4, 4) homogeneous."""
    t = np.eye(4)
    t[:3, :3] = MOUNT_ROTATION
    t[:3, 3] = SHOULDER_POSITION
    return t


def tool_transform() -> np.ndarray:
    """DH frame 4 <- funnel frame: the tool plate (libbarrett) and the funnel offset, (4, 4)."""
    plate = np.eye(4)
    plate[2, 3] = TOOLPLATE_D
    funnel = np.eye(4)
    funnel[:3, :3] = FUNNEL_ROTATION
    funnel[:3, 3] = FUNNEL_OFFSET * FUNNEL_ROTATION[:, 2]
    return plate @ funnel


__all__ = [
    "BASE_LENGTH",
    "DH_TABLE",
    "FUNNEL_DIAMETER",
    "FUNNEL_HALF_ANGLE",
    "HOME_Q",
    "J2MP",
    "JOINT_NAMES",
    "LINK_INERTIA",
    "N_JOINTS",
    "REST_Q",
    "DHLink",
    "LinkInertia",
    "mount_transform",
    "reflected_rotor_inertia",
    "tool_transform",
]

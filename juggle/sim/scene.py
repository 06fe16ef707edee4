"""The simulated world: the arm's MJCF file plus floor, lights, markers of the setting and balls.

One MuJoCo model holds the arm (from the robot file, unchanged), a floor, translucent visuals of
the catch workspace, the throw target and the partner's region (no contact), and a pool of
balls on free joints. The pool is larger than the number of balls in play: balls that are out
of play (not yet given to the partner, or picked up from the floor) are parked far away.

Balls are soft and strongly damped (``sim.ball_solref``, default a 20 ms time constant at
critical damping): like Russian juggling balls they settle in the funnel instead of bouncing
out. Contact bits (see :mod:`juggle.model.mjcf`): the arm and the funnel have contype 2,
conaffinity 0; the floor contype 1, conaffinity 1; the balls contype 1 and conaffinity 3 (they
touch the arm, the floor and each other) or 2 when ball-ball collisions are off (arm only, and
the floor through its own conaffinity).

Every ball body has ``gravcomp`` so that held and parked balls can float where the simulation
puts them: :class:`BallPool` switches it per ball (1: kinematic, 0: free flight).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from juggle.config.schema import Config
from juggle.viz.gl import ensure_gl_backend

BALL_PREFIX = "ball"
WALL_THICKNESS = 0.02  # [m] of the funnel walls in the simulation (the robot file: 4 mm)
PARK_X = -20.0  # [m] parked balls sit in a row along y at this x, far below the floor's edge


def setting_spec(config: Config, model_path: Path):  # -> mujoco.MjSpec
    """The robot file with a floor, lights, the catch workspace, the throw target, the partner."""
    ensure_gl_backend()  # before the first import of mujoco, so that rendering works later
    import mujoco

    spec = mujoco.MjSpec.from_file(str(model_path))
    wb = spec.worldbody
    floor = wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3.0, 3.0, 0.1])
    floor.rgba = [0.82, 0.82, 0.80, 1.0]
    for pos in ([1.5, -1.5, 3.5], [-1.0, 1.5, 3.0]):
        light = wb.add_light(pos=pos, dir=-np.array(pos) / np.linalg.norm(pos))
        light.diffuse = [0.6, 0.6, 0.6]
        light.castshadow = pos[0] > 0
    poly = np.array(config.catch.workspace, dtype=float)
    z = config.catch.plane_z
    verts = np.concatenate([np.c_[poly, np.full(len(poly), z - 0.002)],
                            np.c_[poly, np.full(len(poly), z + 0.002)]])
    spec.add_mesh(name="workspace", uservert=verts.ravel().tolist())
    ws = wb.add_geom(name="workspace", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="workspace")
    ws.rgba, ws.contype, ws.conaffinity = [0.2, 0.6, 0.3, 0.35], 0, 0
    target = wb.add_geom(name="throw_target", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                         size=[0.04, 0, 0], pos=list(config.throw.target))
    target.rgba, target.contype, target.conaffinity = [0.9, 0.3, 0.1, 1.0], 0, 0
    lo, hi = np.array(config.partner.region_min), np.array(config.partner.region_max)
    region = wb.add_geom(name="partner_region", type=mujoco.mjtGeom.mjGEOM_BOX,
                         size=list(0.5 * (hi - lo)), pos=list(0.5 * (hi + lo)))
    region.rgba, region.contype, region.conaffinity = [0.3, 0.4, 0.9, 0.12], 0, 0
    return spec


@dataclass(frozen=True)
class SceneModel:
    """The compiled scene and where its parts are.

    Attributes:
        model: the MuJoCo model. n_balls: bodies in the ball pool. ball_body: (B,) body ids.
        ball_geom: (B,) geom ids. ball_qpos, ball_qvel: (B,) first qpos / qvel address of each
        ball's free joint. funnel_site: site id of the funnel frame. collisions: whether balls
        touch each other.
    """

    model: Any  # mujoco.MjModel
    n_balls: int
    ball_body: np.ndarray
    ball_geom: np.ndarray
    ball_qpos: np.ndarray
    ball_qvel: np.ndarray
    funnel_site: int
    collisions: bool


def park_position(i: int) -> np.ndarray:
    """Where out-of-play ball ``i`` waits (3,) [m]."""
    return np.array([PARK_X, 0.2 * i, 0.5])


def _thicken_funnel(spec, config: Config) -> None:  # spec: mujoco.MjSpec
    """Give the funnel's thin walls :data:`WALL_THICKNESS` for contact, growing outward (the
    inner faces stay where the robot file puts them), and the balls' contact softness and
    friction: a fast ball would otherwise push through a 4 mm wall before the soft contact
    stops it."""
    from scipy.spatial.transform import Rotation

    for g in spec.geoms:
        if not g.name.startswith("funnel_wall"):
            continue
        grow = WALL_THICKNESS / 2.0 - float(g.size[1])
        if grow > 0.0:
            w, x, y, z = g.quat
            outward = Rotation.from_quat([x, y, z, w]).as_matrix()[:, 1]
            g.pos = np.asarray(g.pos) + grow * outward
            g.size = [g.size[0], WALL_THICKNESS / 2.0, g.size[2]]
        g.solref = list(config.sim.ball_solref)
        g.friction = [config.sim.ball_friction, 0.005, 0.0001]


def build_scene(config: Config, model_path: Path, n_balls: int,
                collisions: bool | None = None) -> SceneModel:
    """Compile the scene with a pool of ``n_balls`` balls (parked).

    ``collisions`` overrides ``sim.collisions``. The physics step is ``sim.timestep``.
    """
    import mujoco

    spec = setting_spec(config, model_path)
    spec.option.timestep = config.sim.timestep
    on = config.sim.collisions if collisions is None else collisions
    b = config.balls
    for i in range(n_balls):
        body = spec.worldbody.add_body(name=f"{BALL_PREFIX}{i}", pos=list(park_position(i)))
        body.gravcomp = 1.0
        body.add_freejoint(name=f"{BALL_PREFIX}{i}_free")
        geom = body.add_geom(name=f"{BALL_PREFIX}{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                             size=[b.radius, 0, 0], mass=b.mass)
        geom.contype, geom.conaffinity = 1, 3 if on else 2
        geom.condim = 3
        geom.friction = [config.sim.ball_friction, 0.005, 0.0001]
        geom.solref = list(config.sim.ball_solref)
        geom.rgba = [0.85, 0.15 + 0.7 * (i % 3 == 1), 0.1 + 0.8 * (i % 3 == 2), 1.0]
    _thicken_funnel(spec, config)
    model = spec.compile()
    names = [f"{BALL_PREFIX}{i}" for i in range(n_balls)]
    body = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names],
                    dtype=int)
    geom = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names],
                    dtype=int)
    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{n}_free") for n in names]
    qpos = np.array([model.jnt_qposadr[j] for j in joints], dtype=int)
    qvel = np.array([model.jnt_dofadr[j] for j in joints], dtype=int)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "funnel")
    return SceneModel(model, n_balls, body, geom, qpos, qvel, int(site), on)

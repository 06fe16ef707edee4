"""A library of converged plans over the catch workspace: where new catches start from.

A new catch (a ball the arm has no plan for yet) costs a cold solve, 15-20 SQP iterations from
the quintic guess, when started from nothing. The throw target, the flight time and every
other setting are fixed for a session, so what differs between two new catches is mostly the
catch point (and the arm's state when the ball is selected). :class:`PlanLibrary` holds one
converged plan for each point of a square lattice (``planner.library_spacing``, 5 cm) over
the catch workspace polygon, planned from rest with a lead of :data:`LEAD`; the planner starts
a new catch from the nearest one (:meth:`juggle.planning.planner.Planner.plan`): the
trajectory from the catch on as it is, the approach re-fitted from the arm's current state, and
the plan's multipliers as the QP's first active set (about 6 iterations).

The library is built once per robot model and settings, in parallel over the machine's cores,
and cached on disk (``$JUGGLE_CACHE/plans`` or ``~/.cache/juggle/plans``, keyed by everything
its plans depend on: :func:`library_key`); a file that does not load (another key, a torn
write, garbage) is rebuilt, never trusted.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
import zipfile
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, fields
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from juggle.config.schema import Config
from juggle.model import codegen
from juggle.model.knots import model_key
from juggle.model.robot import RobotModel, load_robot
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.tracking.selection import Workspace

if TYPE_CHECKING:
    from juggle.planning.planner import Planner

LEAD = 0.65  # [s]: the library's plans catch this long after they start (mid of 0.5-0.8 s)
LIBRARY_VERSION = 2  # bump when the file layout or what an entry means changes
Progress = Callable[[int, int], None]
# settings that do not change a converged cold plan (how replans and library starts go)
_NOT_IN_KEY = ("max_iterations_warm", "rti_tolerance", "kernels", "library_iterations")


@dataclass(frozen=True)
class PlanLibrary:
    """Converged plans on a lattice over the catch plane.

    Attributes:
        key: what the plans were computed for (:func:`library_key`).
        points: (P, 3) catch points [m]. post: (P, N + 1 - k_catch, 12) the knot states from
        the catch on. multipliers: (P, m) the task rows' multipliers. qp_multipliers: (P, r)
        the last QP's multipliers of every row (the first active set of a new catch). cost:
        (P,) the plans' cost from rest. spacing: the lattice spacing [m].
    """

    key: str
    points: np.ndarray
    post: np.ndarray
    multipliers: np.ndarray
    qp_multipliers: np.ndarray
    cost: np.ndarray
    spacing: float

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def nearest(self, point: np.ndarray) -> int | None:
        """Index of the entry whose catch point is nearest ``point`` (3,) [m] on the plane,
        or None if none lies within two lattice spacings (the point is outside the
        workspace the library covers)."""
        if len(self) == 0:
            return None
        d = np.linalg.norm(self.points[:, :2] - np.asarray(point, dtype=float)[:2], axis=1)
        i = int(np.argmin(d))
        return i if d[i] <= 2.0 * self.spacing else None

    def save(self, path: Path) -> None:
        """Write to ``path`` atomically (a temporary file renamed into place)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, key=np.array(self.key), points=self.points, post=self.post,
                         multipliers=self.multipliers, qp_multipliers=self.qp_multipliers,
                         cost=self.cost,
                         spacing=np.array(self.spacing), version=np.array(LIBRARY_VERSION))
            Path(tmp).replace(path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: Path, key: str) -> PlanLibrary | None:
        """The library in ``path`` if it is one for ``key``, else None (missing, another
        key or version, unreadable or inconsistent)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                if int(z["version"]) != LIBRARY_VERSION or str(z["key"]) != key:
                    return None
                lib = cls(key, np.array(z["points"], dtype=float),
                          np.array(z["post"], dtype=float),
                          np.array(z["multipliers"], dtype=float),
                          np.array(z["qp_multipliers"], dtype=float),
                          np.array(z["cost"], dtype=float), float(z["spacing"]))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None
        p = lib.points.shape[0]
        if (lib.points.shape != (p, 3) or lib.post.shape[0] != p or lib.post.ndim != 3
                or lib.multipliers.shape[0] != p or lib.qp_multipliers.shape[0] != p
                or lib.cost.shape != (p,)
                or not all(np.all(np.isfinite(a)) for a in (lib.points, lib.post,
                                                            lib.multipliers,
                                                            lib.qp_multipliers, lib.cost))):
            return None
        return lib


def lattice(workspace: np.ndarray, plane_z: float, spacing: float) -> np.ndarray:
    """The catch points (P, 3) [m]: a square lattice of ``spacing`` [m] over the workspace
    polygon (V, 2) on the plane at ``plane_z``, the points inside the polygon."""
    ws = Workspace(np.asarray(workspace, dtype=float))
    lo, hi = ws.polygon.min(axis=0), ws.polygon.max(axis=0)
    xs = np.arange(lo[0], hi[0] + 1e-9, spacing)
    ys = np.arange(lo[1], hi[1] + 1e-9, spacing)
    pts = [(x, y, plane_z) for x in xs for y in ys if ws.contains(float(x), float(y))]
    return np.array(pts, dtype=float).reshape(-1, 3)


def library_key(robot: RobotModel, settings: PlannerSettings, points: np.ndarray) -> str:
    """Everything the library's plans depend on, hashed: the robot model's numbers, the
    planner settings (all of them) and the lattice."""
    def plain(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    values = asdict(settings)
    s = {f.name: plain(values[f.name]) for f in fields(settings) if f.name not in _NOT_IN_KEY}
    text = json.dumps({"model": model_key(robot), "settings": s, "lead": LEAD,
                       "points": np.round(points, 9).tolist(), "version": LIBRARY_VERSION},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def library_path(key: str) -> Path:
    """Where the library for ``key`` is cached."""
    return codegen.cache_dir().parent / "plans" / f"library-{key[:16]}.npz"


def entry_problem(settings: PlannerSettings, point: np.ndarray) -> CatchThrowProblem:
    """The problem a library entry solves: from rest at the rest configuration, catch at
    ``point`` after :data:`LEAD`, throw to the settings' target."""
    zero = np.zeros(4)
    return CatchThrowProblem(0.0, np.array(settings.rest_q, dtype=float), zero, zero.copy(),
                             LEAD, np.asarray(point, dtype=float))


_WORKER: Planner | None = None


def _init_worker(model_path: str, settings: PlannerSettings) -> None:
    global _WORKER
    from juggle.planning.planner import Planner

    _WORKER = Planner(load_robot(model_path), settings)


Entry = tuple[np.ndarray, np.ndarray, np.ndarray, float]


def _solve_entry(point: np.ndarray) -> Entry | None:
    assert _WORKER is not None
    return solve_entry(_WORKER, point)


def solve_entry(planner: Planner, point: np.ndarray) -> Entry | None:
    """One entry: (states from the catch on, task multipliers, QP multipliers, cost) of the
    converged cold plan for ``point``, or None if it did not converge (the point is left
    out)."""
    from juggle.planning.sqp import CONVERGED

    plan = planner.plan(entry_problem(planner.settings, point), cold=True)
    qp_lam = plan.qp_multipliers
    if plan.status != CONVERGED or plan.trajectory is None or qp_lam is None:
        return None
    kc = planner.settings.shape.k_catch
    return (plan.trajectory.states[kc:].copy(), plan.multipliers.copy(), qp_lam,
            float(plan.stats.cost))


def build_library(planner: Planner, points: np.ndarray, key: str, spacing: float,
                  workers: int | None = None,
                  progress: Progress | None = None) -> PlanLibrary:
    """Solve every lattice point (in ``workers`` processes; default: the machine's cores,
    serially when 1) and collect the converged ones. ``progress(done, total)`` after each."""
    total = int(points.shape[0])
    workers = max(1, min(os.cpu_count() or 1, total) if workers is None else workers)
    results: list[Entry | None] = []
    if workers == 1:
        for i, p in enumerate(points):
            results.append(solve_entry(planner, p))
            if progress is not None:
                progress(i + 1, total)
    else:
        # fork where there is one (spawn would re-run a calling script's module code);
        # the workers build their own planner (kernels load from the disk cache)
        methods = get_all_start_methods()
        ctx = get_context("fork" if "fork" in methods else "spawn")
        try:
            with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                     initargs=(str(planner.robot.path), planner.settings)) as ex:
                for i, res in enumerate(ex.map(_solve_entry, list(points), chunksize=4)):
                    results.append(res)
                    if progress is not None:
                        progress(i + 1, total)
        except BrokenProcessPool:
            results = []  # a worker died (out of memory, a signal): the rest serially
        for i in range(len(results), total):
            results.append(solve_entry(planner, points[i]))
            if progress is not None:
                progress(i + 1, total)
    keep = [i for i, r in enumerate(results) if r is not None]
    done = [r for r in results if r is not None]
    n_post = planner.settings.shape.n_intervals + 1 - planner.settings.shape.k_catch
    post = np.array([r[0] for r in done]).reshape(-1, n_post, 12)
    lam = np.array([r[1] for r in done]).reshape(len(done), -1)
    qp_lam = np.array([r[2] for r in done]).reshape(len(done), -1)
    cost = np.array([r[3] for r in done])
    return PlanLibrary(key, points[keep].copy(), post, lam, qp_lam, cost, spacing)


def load_or_build(planner: Planner, workspace: np.ndarray, plane_z: float, spacing: float,
                  progress: Progress | None = None, workers: int | None = None,
                  log: Callable[[str], None] | None = None) -> PlanLibrary:
    """The cached library for this planner and lattice, built (and cached) if there is none
    yet. ``log``: one line about what happened (loaded, or built in how long)."""
    points = lattice(workspace, plane_z, spacing)
    key = library_key(planner.robot, planner.settings, points)
    path = library_path(key)
    lib = PlanLibrary.load(path, key)
    if lib is not None:
        if log is not None:
            log(f"plan library: {len(lib)} plans from {path}")
        return lib
    start = time.perf_counter()
    lib = build_library(planner, points, key, spacing, workers, progress)
    try:
        lib.save(path)
        where = f"cached in {path}"
    except OSError as exc:
        where = f"not cached ({exc})"
    if log is not None:
        log(f"plan library: built {len(lib)} of {len(points)} plans in "
            f"{time.perf_counter() - start:.1f} s, {where}")
    return lib


def attach_library(planner: Planner, cfg: Config, progress: Progress | None = None,
                   log: Callable[[str], None] | None = None) -> None:
    """Give ``planner`` the plan library ``cfg`` asks for (``planner.library``), loaded from
    the cache or built now."""
    if not cfg.planner.library:
        planner.library = None
        return
    planner.library = load_or_build(planner, np.array(cfg.catch.workspace, dtype=float),
                                    cfg.catch.plane_z, cfg.planner.library_spacing,
                                    progress=progress, log=log)


def ensure_library(cfg: Config, robot: RobotModel, progress: Progress | None = None,
                   log: Callable[[str], None] | None = None) -> PlanLibrary | None:
    """Make sure the plan library ``cfg`` asks for is cached (built now if not), before
    processes or workers that plan start (they then load it in milliseconds); None if
    ``planner.library`` is off."""
    if not cfg.planner.library:
        return None
    from juggle.planning.planner import Planner

    planner = Planner(robot, PlannerSettings.from_config(cfg))
    attach_library(planner, cfg, progress=progress, log=log)
    return planner.library

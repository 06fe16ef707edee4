"""The plan library: its lattice, its key, its file, and new catches started from it."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.planning import library as lib_
from juggle.planning.instances import random_instances
from juggle.planning.planner import COLD_AFTER_LIBRARY, LIBRARY, Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.sqp import CONVERGED

CFG = load_config()
SPACING = 0.15  # a coarse lattice: a handful of plans, built in seconds


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


@pytest.fixture(scope="module")
def small(planner):
    points = lib_.lattice(np.array(CFG.catch.workspace), CFG.catch.plane_z, SPACING)
    key = lib_.library_key(planner.robot, planner.settings, points)
    return lib_.build_library(planner, points, key, SPACING, workers=1)


def test_the_lattice_covers_the_workspace_polygon():
    ws = np.array(CFG.catch.workspace)
    pts = lib_.lattice(ws, 1.0, 0.05)
    assert pts.shape[1] == 3 and np.all(pts[:, 2] == 1.0)
    assert 180 <= len(pts) <= 260  # the polygon's area (~0.54 m^2) / (5 cm)^2
    from juggle.tracking.selection import Workspace

    w = Workspace(ws)
    assert all(w.contains(float(x), float(y)) for x, y, _ in pts)
    d = np.linalg.norm(pts[:, None, :2] - pts[None, :, :2], axis=2)
    np.fill_diagonal(d, np.inf)
    np.testing.assert_allclose(d.min(axis=1), 0.05, atol=1e-9)


def test_the_key_follows_what_the_plans_depend_on(planner, robot):
    pts = lib_.lattice(np.array(CFG.catch.workspace), CFG.catch.plane_z, SPACING)
    key = lib_.library_key(robot, planner.settings, pts)
    other = PlannerSettings.from_config(load_config(None, ["planner.jerk_weight=0.02"]))
    assert lib_.library_key(robot, other, pts) != key
    same = PlannerSettings.from_config(load_config(None, ["planner.max_iterations_warm=5",
                                                          "planner.library_iterations=4"]))
    assert lib_.library_key(robot, same, pts) == key
    assert lib_.library_key(robot, planner.settings, pts[1:]) != key


def test_every_entry_is_a_converged_plan(small, planner):
    assert len(small) >= 10
    shape = planner.settings.shape
    assert small.post.shape == (len(small), shape.n_intervals + 1 - shape.k_catch, 12)
    assert small.multipliers.shape == (len(small), planner.rows.n_rows)
    assert small.qp_multipliers.shape == (len(small), planner.solver.qp.n_rows)
    kin = planner.kin
    for p, post in zip(small.points, small.post, strict=True):
        # the first state after the approach is the catch: the funnel at the point, at rest
        assert np.linalg.norm(kin.pose(post[0, :4]).position - p) < 1e-6
    assert small.nearest(small.points[3] + np.array([0.01, -0.01, 0.0])) == 3
    assert small.nearest(np.array([3.0, 3.0, 1.0])) is None  # far outside the lattice


def test_the_file_round_trips_and_a_bad_one_is_not_trusted(small, tmp_path):
    path = tmp_path / "lib.npz"
    small.save(path)
    back = lib_.PlanLibrary.load(path, small.key)
    assert back is not None and len(back) == len(small)
    np.testing.assert_array_equal(back.post, small.post)
    np.testing.assert_array_equal(back.qp_multipliers, small.qp_multipliers)
    assert lib_.PlanLibrary.load(path, "another key") is None
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])  # a torn write
    assert lib_.PlanLibrary.load(path, small.key) is None
    path.write_bytes(b"garbage")
    assert lib_.PlanLibrary.load(path, small.key) is None
    assert lib_.PlanLibrary.load(tmp_path / "missing.npz", small.key) is None


def test_load_or_build_caches_and_rebuilds_a_broken_file(planner, tmp_path, monkeypatch):
    monkeypatch.setenv("JUGGLE_CACHE", str(tmp_path))
    lines = []
    ws, z = np.array(CFG.catch.workspace), CFG.catch.plane_z
    first = lib_.load_or_build(planner, ws, z, 0.3, workers=2, log=lines.append)
    assert "built" in lines[-1] and len(first) > 0
    path = lib_.library_path(first.key)
    assert path.exists() and path.is_relative_to(tmp_path)
    again = lib_.load_or_build(planner, ws, z, 0.3, log=lines.append)
    assert "plans from" in lines[-1]
    np.testing.assert_array_equal(again.post, first.post)
    path.write_bytes(b"not a library")
    lib_.load_or_build(planner, ws, z, 0.3, workers=1, log=lines.append)
    assert "built" in lines[-1]


def test_new_catches_start_from_the_library(planner, small):
    """From rest and mid-motion, a new catch started from the nearest plan converges to the
    cold solve's minimum in fewer iterations."""
    planner.library = small
    try:
        probs = random_instances(CFG, 4, seed=8)
        for i, p in enumerate(probs):
            if i % 2:  # mid-motion: from another plan's recovery
                other = planner.plan(probs[i - 1], cold=True).trajectory
                t0 = other.t_release + 0.15
                q, qd, qdd = other.sample(t0)
                p = CatchThrowProblem(t0, q, qd, qdd, t0 + 0.6, p.catch, p.target)
            lib = planner.plan(p)
            cold = planner.plan(p, cold=True)
            assert lib.start == LIBRARY and cold.start == "cold"
            assert lib.ok and lib.status == CONVERGED, lib.stats.message
            assert lib.stats.iterations < cold.stats.iterations
            assert abs(lib.stats.cost - cold.stats.cost) <= 0.02 * cold.stats.cost
    finally:
        planner.library = None


def test_a_library_start_that_is_not_good_enough_falls_back_to_the_cold_guess(robot, small):
    settings = PlannerSettings.from_config(load_config(None, ["planner.library_iterations=1"]))
    planner = Planner(robot, settings)
    planner.library = small
    p = random_instances(CFG, 1, seed=8)[0]
    plan = planner.plan(p)
    assert plan.start == COLD_AFTER_LIBRARY and plan.ok and plan.status == CONVERGED

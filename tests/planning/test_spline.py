"""The B-spline form of a trajectory: the same trajectories as the jerk form, exactly."""

import numpy as np
import pytest
from scipy.interpolate import BSpline

from juggle.planning.condensing import JerkMap
from juggle.planning.grid import GridShape, make_grid
from juggle.planning.spline import SplineMap, clamped_knots


@pytest.fixture(params=["default", "short"])
def grid(request):
    # the planner's grid shape: uneven intervals (the release window's first is 6 ms long);
    # and the shortest the configuration allows, where the clamped ends meet
    shape = GridShape() if request.param == "default" else GridShape(2, 2, 3, 1)
    return make_grid(shape, 0.1, 0.73, 0.4, 0.6, 0.1)


def test_knot_states_and_derivatives_equal_scipys_bspline(grid, rng):
    sm = SplineMap(grid, 0.002)
    c = rng.normal(size=(sm.n_ctrl, 4))
    spline = BSpline(clamped_knots(grid.knots), c, 3)
    states = sm.states(c)
    for order in range(3):
        np.testing.assert_allclose(states[:, 4 * order:4 * order + 4],
                                   spline.derivative(order)(grid.knots) if order else
                                   spline(grid.knots), rtol=1e-10, atol=1e-8)
    mid = 0.5 * (grid.knots[:-1] + grid.knots[1:])
    np.testing.assert_allclose(sm.jerks(c), spline.derivative(3)(mid), rtol=1e-10, atol=1e-6)


def test_spline_and_jerk_forms_give_the_same_trajectory_and_cost(grid, rng):
    sm = SplineMap(grid, 0.002)
    jm = JerkMap(grid, 0.002)
    c = rng.normal(size=(sm.n_ctrl, 4))
    states = sm.states(c)
    np.testing.assert_allclose(jm.states(states[0], sm.jerks(c)), states, rtol=1e-10,
                               atol=1e-6)
    assert sm.cost(c) == pytest.approx(jm.cost(states[0], sm.jerks(c)), rel=1e-10)
    # the gradient of the quadratic cost: central differences are exact for a quadratic
    g = sm.gradient(c)
    e = np.zeros_like(c)
    e[7, 2] = 1e-3
    assert (sm.cost(c + e) - sm.cost(c - e)) / 2e-3 == pytest.approx(g[7, 2], rel=1e-6)


def test_from_states_recovers_the_control_points_and_fixes_the_ends(grid, rng):
    sm = SplineMap(grid, 0.002)
    c = rng.normal(size=(sm.n_ctrl, 4))
    np.testing.assert_allclose(sm.from_states(sm.states(c)), c, atol=1e-9)
    # the first and last three control points are set by the start and end states alone
    s0 = rng.normal(size=12)
    np.testing.assert_allclose(sm.states(np.vstack([sm.start_points(s0),
                                                    np.zeros((sm.n_ctrl - 3, 4))]))[0], s0,
                               atol=1e-9)
    end = rng.normal(size=12)
    tail = np.vstack([np.zeros((sm.n_intervals, 4)), sm.end_points(end)])
    np.testing.assert_allclose(sm.states(tail)[-1], end, atol=1e-9)


def test_each_knot_depends_on_three_control_points(grid, rng):
    """The locality the sparse QP rests on: moving control point i changes the states at
    knots i - 2 .. i only, and the jerks on intervals i - 3 .. i."""
    sm = SplineMap(grid, 0.002)
    c = rng.normal(size=(sm.n_ctrl, 4))
    i = sm.n_ctrl // 2
    moved = c.copy()
    moved[i] += 1.0
    ds = np.abs(sm.states(moved) - sm.states(c)).max(axis=1)
    assert set(np.flatnonzero(ds > 1e-12)) == {i - 2, i - 1, i}
    du = np.abs(sm.jerks(moved) - sm.jerks(c)).max(axis=1)
    assert set(np.flatnonzero(du > 1e-12)) == {i - 3, i - 2, i - 1, i}

"""Condensing: the closed-form state and cost maps equal step-by-step integration."""

import numpy as np
import pytest

from juggle.planning.condensing import JerkMap
from juggle.planning.grid import GridShape, make_grid
from juggle.planning.trajectory import interval_cost, transition


@pytest.fixture
def grid():
    return make_grid(GridShape(), 0.1, 0.73, 0.4, 0.6, 0.06)


def _integrate(grid, s0, u):
    out = [s0]
    for k, h in enumerate(grid.h):
        a, b = transition(float(h))
        out.append(a @ out[-1] + b @ u[k])
    return np.array(out)


def test_states_equal_exact_integration(grid, rng):
    jm = JerkMap(grid, 0.002)
    s0 = rng.normal(size=12)
    u = rng.normal(scale=300.0, size=(grid.h.size, 4))
    np.testing.assert_allclose(jm.states(s0, u), _integrate(grid, s0, u), rtol=1e-12, atol=1e-9)


def test_sensitivity_is_the_jacobian_of_the_states(grid, rng):
    jm = JerkMap(grid, 0.002)
    s0 = rng.normal(size=12)
    u = rng.normal(size=(grid.h.size, 4))
    du = rng.normal(size=u.shape)
    knots = np.array([3, 12, 20, 30])
    ds = (jm.states(s0, u + du) - jm.states(s0, u))[knots].ravel()
    np.testing.assert_allclose(jm.sensitivity(knots) @ du.ravel(), ds, rtol=1e-10, atol=1e-10)


def test_cost_gradient_and_hessian(grid, rng):
    lam = 0.002
    jm = JerkMap(grid, lam)
    s0 = rng.normal(size=12)
    u = rng.normal(scale=100.0, size=(grid.h.size, 4))
    states = _integrate(grid, s0, u)
    exact = 0.0
    for k, h in enumerate(grid.h):
        w = interval_cost(float(h), lam)
        pair = np.stack([states[k, 8:], u[k]])  # (2, 4)
        exact += float(np.einsum("aj,ab,bj->", pair, w, pair))
    assert jm.cost(s0, u) == pytest.approx(exact, rel=1e-12)
    du = rng.normal(size=u.shape)
    quad = jm.cost(s0, u + du) - jm.cost(s0, u)
    model = jm.gradient(s0, u).ravel() @ du.ravel() + 0.5 * du.ravel() @ jm.hessian() @ du.ravel()
    assert quad == pytest.approx(model, rel=1e-9)

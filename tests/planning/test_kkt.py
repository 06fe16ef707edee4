"""The QP optimality measure and the exact solve on an active set (juggle.planning.kkt)."""

from __future__ import annotations

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from juggle.planning.kkt import (
    KKT_TOLERANCE,
    active_set_solve,
    active_sides,
    kkt_error,
    solve_on_active_set,
)

INF = 1e30


def _box_qp():
    """min |x - (1, 1)|^2 / 2  s.t.  x1 + x2 <= 1,  -5 <= x1 <= 5 (x2 free below 5)."""
    p = np.eye(2)
    q = -np.ones(2)
    a = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]))
    lo = np.array([-INF, -5.0, -INF])
    hi = np.array([1.0, 5.0, 5.0])
    return p, q, a, lo, hi


def test_active_set_solve_gives_the_solution_and_osqp_signs():
    p, q, a, lo, hi = _box_qp()
    x, y = active_set_solve(p, q, a, lo, hi, np.array([0]), np.array([True]))
    np.testing.assert_allclose(x, [0.5, 0.5])
    np.testing.assert_allclose(y, [0.5, 0.0, 0.0])  # y > 0: held at the upper bound
    assert kkt_error(sp.csc_matrix(p), q, a, lo, hi, x, y) < 1e-12


def test_a_wrong_active_set_is_not_called_a_solution():
    p, q, a, lo, hi = _box_qp()
    x, y = active_set_solve(p, q, a, lo, hi, np.zeros(0, dtype=int), np.zeros(0, dtype=bool))
    np.testing.assert_allclose(x, [1.0, 1.0])  # the unconstrained minimum violates row 0
    assert kkt_error(sp.csc_matrix(p), q, a, lo, hi, x, y) > KKT_TOLERANCE


def test_active_set_iterations_add_violated_rows_and_drop_wrong_signs():
    p, q, a, lo, hi = _box_qp()
    pf = sp.csc_matrix(p)
    # no row active: the unconstrained point violates row 0, which then joins
    err, x, y = solve_on_active_set(p, q, a, lo, hi, np.zeros(3))
    assert err <= KKT_TOLERANCE
    np.testing.assert_allclose(x, [0.5, 0.5])
    # row 1 held at its lower bound -5 (its multiplier comes out with the wrong sign): it
    # leaves, row 0 joins
    err, x, y = solve_on_active_set(p, q, a, lo, hi, np.array([0.0, -1.0, 0.0]))
    assert err <= KKT_TOLERANCE
    assert kkt_error(pf, q, a, lo, hi, x, y) <= KKT_TOLERANCE
    np.testing.assert_allclose(x, [0.5, 0.5])


def test_no_change_allowed_returns_the_first_guess_point():
    p, q, a, lo, hi = _box_qp()
    err, x, _ = solve_on_active_set(p, q, a, lo, hi, np.zeros(3), changes=0)
    assert err > KKT_TOLERANCE
    np.testing.assert_allclose(x, [1.0, 1.0])


def test_dependent_active_rows_give_none():
    p = np.eye(2)
    q = np.zeros(2)
    a = sp.csc_matrix(np.array([[1.0, 0.0], [2.0, 0.0], [1.0, 0.0]]))
    lo, hi = np.full(3, -INF), np.array([1.0, 2.0, 1.0])
    assert active_set_solve(p, q, a, lo, hi, np.array([0, 1]), np.array([True, True])) is None
    # more active rows than unknowns
    assert active_set_solve(p, q, a, lo, hi, np.arange(3), np.ones(3, dtype=bool)) is None


def test_active_sides_reads_signs_equalities_and_infinite_bounds():
    lo = np.array([0.0, -1.0, -INF, 2.0])
    hi = np.array([1.0, 1.0, 3.0, 2.0])
    up, down = active_sides(np.array([1.0, -1.0, -1.0, 0.0]), lo, hi)
    np.testing.assert_array_equal(up, [True, False, False, True])  # row 3: an equality
    np.testing.assert_array_equal(down, [False, True, False, False])  # row 2: no lower bound


@pytest.mark.parametrize("seed", range(5))
def test_random_qps_from_the_solution_active_set_are_exact(seed):
    """Random strictly convex QPs with box and general rows: the active set of a very
    accurate OSQP solution, handed over as multipliers, gives the exact solution at once."""
    rng = np.random.default_rng(seed)
    n, m = 12, 20
    g = rng.normal(size=(n, n))
    p = g @ g.T + 0.1 * np.eye(n)
    q = rng.normal(size=n) * 5
    a = sp.csc_matrix(rng.normal(size=(m, n)))
    lo, hi = -np.abs(rng.normal(size=m)), np.abs(rng.normal(size=m))
    s = osqp.OSQP()
    s.setup(sp.csc_matrix(np.triu(p)), q, a, lo, hi, verbose=False, eps_abs=1e-11,
            eps_rel=1e-11, max_iter=200000, polishing=True)
    r = s.solve(raise_error=False)
    guess = np.where(np.abs(r.y) > 1e-7, r.y, 0.0)
    err, x, _ = solve_on_active_set(p, q, a, lo, hi, guess, changes=0)
    assert err <= KKT_TOLERANCE
    np.testing.assert_allclose(x, r.x, atol=1e-6)


def _replan_qps():
    """Three scaled spline QPs of live replans (a SIL run, 2026-12-17) on which OSQP's
    warm-started active-set rounds (juggle.planning.qp) did not reach the solution: P, A, the
    bounds and the warm start's multipliers y0."""
    from pathlib import Path

    data = np.load(Path(__file__).parents[1] / "fixtures" / "replan_qps.npz")
    for i in range(3):
        n, m = data[f"{i}_shape"]
        p = sp.csc_matrix((data[f"{i}_p_data"], data[f"{i}_p_indices"], data[f"{i}_p_indptr"]),
                          shape=(n, n))
        a = sp.csc_matrix((data[f"{i}_a_data"], data[f"{i}_a_indices"], data[f"{i}_a_indptr"]),
                          shape=(m, n))
        yield p, a, data[f"{i}_q"], data[f"{i}_l"], data[f"{i}_u"], data[f"{i}_y0"]


def test_live_replan_qps_are_solved_from_the_warm_active_set():
    for p, a, q, lo, hi, y0 in _replan_qps():
        full = (p + p.T - sp.diags(p.diagonal())).toarray()  # OSQP keeps the upper triangle
        err, x, y = solve_on_active_set(full, q, a, lo, hi, y0)
        assert err <= KKT_TOLERANCE
        assert kkt_error(sp.csc_matrix(full), q, a, lo, hi, x, y) <= KKT_TOLERANCE

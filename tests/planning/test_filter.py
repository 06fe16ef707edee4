"""The filter line search's acceptance test (juggle/planning/filter.py)."""

from juggle.planning.filter import ARMIJO, GAMMA_F, GAMMA_THETA, Filter


def _fresh(theta0: float = 1.0) -> Filter:
    flt = Filter()
    flt.reset(theta0)
    return flt


def test_a_violation_decrease_is_accepted_and_remembered():
    flt = _fresh()
    assert flt.accepts(f=1.0, theta=1.0, f_t=1.5, theta_t=0.5, alpha=1.0, gd=0.1)
    assert flt.entries == [((1.0 - GAMMA_THETA) * 1.0, 1.0 - GAMMA_F * 1.0)]
    # a later trial dominated by the remembered iterate is refused, one beside it is not
    assert not flt.accepts(f=1.5, theta=0.5, f_t=1.2, theta_t=1.0, alpha=1.0, gd=0.1)
    assert flt.accepts(f=1.5, theta=0.5, f_t=0.9, theta_t=0.6, alpha=1.0, gd=0.1)


def test_no_progress_in_either_measure_is_refused():
    flt = _fresh()
    assert not flt.accepts(f=1.0, theta=1.0, f_t=1.0, theta_t=1.0, alpha=1.0, gd=0.1)
    assert flt.entries == []


def test_a_violation_above_the_ceiling_is_refused():
    flt = _fresh(theta0=2.0)
    assert flt.theta_max == 2e4
    assert not flt.accepts(f=10.0, theta=1.0, f_t=-100.0, theta_t=2.1e4, alpha=1.0, gd=-1.0)


def test_near_feasibility_a_descent_step_needs_armijo_on_the_cost():
    flt = _fresh()
    theta = 1e-6  # below theta_min = 1e-4: the switching condition holds for this step
    gd = -1.0
    enough = 1.0 + ARMIJO * gd - 1e-9
    assert flt.accepts(f=1.0, theta=theta, f_t=enough, theta_t=theta, alpha=1.0, gd=gd)
    assert flt.entries == []  # an f-step does not grow the filter
    short = 1.0 + 0.5 * ARMIJO * gd
    assert not flt.accepts(f=1.0, theta=theta, f_t=short, theta_t=0.0, alpha=1.0, gd=gd)


def test_reset_empties_the_filter():
    flt = _fresh()
    flt.accepts(f=1.0, theta=1.0, f_t=1.5, theta_t=0.5, alpha=1.0, gd=0.1)
    flt.reset(0.5)
    assert flt.entries == [] and flt.theta_min == 1e-4

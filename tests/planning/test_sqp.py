"""The SQP's pieces: the trust region of new plans (the convexification: test_convexify.py,
the filter: test_filter.py)."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.planning.instances import random_instances
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings

CFG = load_config()


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


def test_new_plans_take_steps_within_the_trust_region(planner):
    """planner.max_step caps how far one SQP iteration of a new plan moves a control point;
    replans (small steps anyway) are not capped."""
    solver = planner.solver
    cap = planner.settings.max_step
    assert cap > 0
    moves = []
    original = solver._step

    def step(*args, **kwargs):
        out = original(*args, **kwargs)
        if out.accepted:
            moves.append(out.alpha * float(np.abs(out.dc).max()))
        return out

    solver._step = step
    try:
        for problem in random_instances(CFG, 3, seed=5):
            plan = planner.plan(problem)
            assert plan.ok
    finally:
        del solver._step
    assert moves and max(moves) <= cap * (1 + 1e-9)
    assert max(moves) > 0.5 * cap  # the cap binds on the first steps from the cold guess

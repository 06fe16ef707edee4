"""The warm-up solves of the live planner (juggle.planning.warmup)."""

import pytest

from juggle.config import load_config
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings
from juggle.planning.warmup import warm_up

CFG = load_config()


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


def test_warm_up_times_new_catches_and_two_replans_of_each(planner):
    times = warm_up(planner, CFG, count=2)
    assert set(times) == {"new catch", "small replan", "large replan"}
    assert all(len(v) == 2 and all(0.0 < t < 60.0 for t in v) for v in times.values())


def test_warm_up_is_deterministic(robot):
    """The replay repeats the warm-up so that its planner starts in the live one's state
    (solver warm starts and workspaces depend on the calls before): the same calls give the
    same plans."""
    planner, other = (Planner(robot, PlannerSettings.from_config(CFG)) for _ in range(2))
    assert warm_up(planner, CFG, count=1).keys() == warm_up(other, CFG, count=1).keys()
    from juggle.planning.instances import random_instances

    problem = random_instances(CFG, 2, 3)[1]
    a, b = planner.plan(problem), other.plan(problem)
    assert a.ok and b.ok
    assert (a.trajectory.states == b.trajectory.states).all()

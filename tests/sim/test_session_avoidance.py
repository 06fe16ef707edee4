"""Collision-aware throwing in the lockstep session: the same partner script (seed) with and
without it (2 balls at 0.5 Hz, the paper's first dip: the robot's ball comes down to the
partner's hand just after the partner threw the next one up from it)."""

import pytest

from juggle.config import load_config
from juggle.sim.session import Session, SessionSettings
from juggle.sim.truth import CAUSE_COLLISION

SETTINGS = SessionSettings(balls=2, throws=8, frequency=0.5, seed=0, collisions=True)


@pytest.fixture(scope="module")
def sessions(robot):
    on = load_config()
    off = load_config(overrides=("planner.avoid_collisions=false",))
    return {name: Session(cfg, robot, SETTINGS).run().summary()
            for name, cfg in (("on", on), ("off", off))}


def test_a_throw_that_collides_without_avoidance_is_cleared_with_it(sessions):
    off, on = sessions["off"], sessions["on"]
    assert off["collisions"] >= 1 and off["failures"][CAUSE_COLLISION] >= 1
    assert off["avoidance"] is None and off["planner"]["avoid"] is False
    assert on["collisions"] == 0 and on["failures"][CAUSE_COLLISION] == 0
    assert on["robot_success_rate"] > off["robot_success_rate"]
    av = on["avoidance"]
    assert av["moved"] >= 1 and av["avoided"] == av["moved"] and av["suffered"] == 0
    assert on["planner"]["avoid_moved"] >= av["moved"]

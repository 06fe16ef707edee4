"""Collision-aware throwing in the lockstep session: the same partner script (seed) with and
without it (2 balls at 0.5 Hz, the paper's first dip: the robot's ball comes down to the
partner's hand just after the partner threw the next one up from it)."""

import pytest

from juggle.config import load_config
from juggle.sim.session import Session, SessionSettings
from juggle.sim.truth import CAUSE_COLLISION

SETTINGS = SessionSettings(balls=2, throws=8, frequency=0.5, seed=0, collisions=True)


def _on_and_off(robot, settings, off):
    """The summaries of one partner script with the defaults (``on``) and with the setting
    ``off`` switched off."""
    configs = (("on", load_config()), ("off", load_config(overrides=(f"{off}=false",))))
    return {name: Session(cfg, robot, settings).run().summary() for name, cfg in configs}


@pytest.fixture(scope="module")
def sessions(robot):
    return _on_and_off(robot, SETTINGS, "planner.avoid_collisions")


def test_a_throw_that_collides_without_avoidance_is_cleared_with_it(sessions):
    off, on = sessions["off"], sessions["on"]
    assert off["collisions"] >= 1 and off["failures"][CAUSE_COLLISION] >= 1
    assert off["avoidance"] is None and off["planner"]["avoid"] is False
    assert on["collisions"] == 0 and on["failures"][CAUSE_COLLISION] == 0
    assert on["robot_success_rate"] > off["robot_success_rate"]
    av = on["avoidance"]
    assert av["moved"] >= 1 and av["avoided"] == av["moved"] and av["suffered"] == 0
    assert on["planner"]["avoid_moved"] >= av["moved"]


@pytest.fixture(scope="module")
def four_ball(robot):
    """The 4-ball rate (1.09 Hz), 12 throws: the partner's next throw leaves its hand about
    when the robot catches, after the catch was planned."""
    st = SessionSettings(balls=4, throws=12, frequency=1.09, seed=0, collisions=True)
    return _on_and_off(robot, st, "planner.avoid_rethrow")


def test_throws_replanned_in_the_carry_meet_fewer_balls(four_ball):
    on, off = four_ball["on"], four_ball["off"]
    assert off["planner"]["rethrown"] == 0 and off["planner"]["rethrow_failed"] == 0
    assert on["planner"]["rethrown"] >= 1
    assert on["collisions"] < off["collisions"]
    assert on["robot_success_rate"] > off["robot_success_rate"]

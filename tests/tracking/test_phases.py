"""The geometric phase rules, one transition at a time."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.tracking.phases import Phase, initial_phase, next_phase
from juggle.tracking.tracker import TrackerSettings

GEO = TrackerSettings.from_config(load_config()).geometry
HAND = np.array([1.3, 0.7, 1.0])  # inside the partner region
FUNNEL = np.array([0.45, 0.0, 1.0])
AIR = np.array([0.9, 0.3, 1.8])
TO_ROBOT = np.array([-1.0, -0.8, -2.0])
TO_PARTNER = -TO_ROBOT


@pytest.mark.parametrize(
    ("phase", "p", "v", "expected"),
    [
        (Phase.HELD_BY_HUMAN, HAND, np.zeros(3), Phase.HELD_BY_HUMAN),
        (Phase.HELD_BY_HUMAN, np.array([1.0, 0.7, 1.0]), TO_ROBOT, Phase.HELD_BY_HUMAN),  # margin
        (Phase.HELD_BY_HUMAN, np.array([0.9, 0.7, 1.0]), TO_ROBOT, Phase.FLIGHT_TO_ROBOT),
        (Phase.FLIGHT_TO_ROBOT, AIR, TO_ROBOT, Phase.FLIGHT_TO_ROBOT),
        (Phase.FLIGHT_TO_ROBOT, FUNNEL + np.array([0, 0, 0.1]), TO_ROBOT, Phase.HELD_BY_ROBOT),
        (Phase.FLIGHT_TO_ROBOT, HAND, TO_ROBOT, Phase.FLIGHT_TO_ROBOT),  # still leaving the hand
        (Phase.FLIGHT_TO_ROBOT, HAND, TO_PARTNER, Phase.HELD_BY_HUMAN),  # came back
        # within the hysteresis band the robot still holds the ball
        (Phase.HELD_BY_ROBOT, FUNNEL + np.array([0, 0, 0.18]), np.zeros(3), Phase.HELD_BY_ROBOT),
        (Phase.HELD_BY_ROBOT, FUNNEL + np.array([0, 0, 0.25]), TO_PARTNER, Phase.FLIGHT_TO_HUMAN),
        (Phase.FLIGHT_TO_HUMAN, AIR, TO_PARTNER, Phase.FLIGHT_TO_HUMAN),
        (Phase.FLIGHT_TO_HUMAN, HAND, TO_PARTNER, Phase.HELD_BY_HUMAN),
        (Phase.FLIGHT_TO_HUMAN, np.array([1.0, 1.5, 0.05]), TO_PARTNER, Phase.FELL_TO_GROUND),
        (Phase.FLIGHT_TO_ROBOT, np.array([0.3, 0.2, 0.05]), TO_ROBOT, Phase.FELL_TO_GROUND),
        (Phase.FELL_TO_GROUND, np.array([0.3, 0.2, 0.03]), np.zeros(3), Phase.FELL_TO_GROUND),
        (Phase.FELL_TO_GROUND, HAND, np.zeros(3), Phase.HELD_BY_HUMAN),  # picked up
    ],
)
def test_transitions(phase, p, v, expected):
    assert next_phase(phase, p, v, FUNNEL, GEO) is expected


def test_a_ball_just_released_does_not_come_back_to_the_partner():
    """The release test may fire in the windup, the hand still carrying the ball toward the
    partner's centre: until min_return_time in flight it is still leaving."""
    early = 0.5 * GEO.min_return_time
    assert next_phase(Phase.FLIGHT_TO_ROBOT, HAND, TO_PARTNER, FUNNEL, GEO, early) is (
        Phase.FLIGHT_TO_ROBOT)
    assert next_phase(Phase.FLIGHT_TO_ROBOT, HAND, TO_PARTNER, FUNNEL, GEO,
                      GEO.min_return_time) is Phase.HELD_BY_HUMAN


def test_without_a_funnel_position_a_held_ball_stays_held():
    assert next_phase(Phase.HELD_BY_ROBOT, AIR, TO_PARTNER, None, GEO) is Phase.HELD_BY_ROBOT
    assert next_phase(Phase.FLIGHT_TO_ROBOT, FUNNEL, TO_ROBOT, None, GEO) is (
        Phase.FLIGHT_TO_ROBOT)


@pytest.mark.parametrize(
    ("p", "v", "expected"),
    [
        (HAND, np.zeros(3), Phase.HELD_BY_HUMAN),
        (FUNNEL, np.zeros(3), Phase.HELD_BY_ROBOT),
        (AIR, TO_ROBOT, Phase.FLIGHT_TO_ROBOT),
        (AIR, TO_PARTNER, Phase.FLIGHT_TO_HUMAN),
        (AIR, np.zeros(3), Phase.FELL_TO_GROUND),  # resting on something: out of play
        (np.array([0.5, 0.5, 0.02]), np.zeros(3), Phase.FELL_TO_GROUND),
    ],
)
def test_initial_phase(p, v, expected):
    assert initial_phase(p, v, FUNNEL, GEO) is expected

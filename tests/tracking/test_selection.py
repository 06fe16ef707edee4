"""The workspace test and the catch rule on their own."""

import numpy as np
import pytest

from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import BallState
from juggle.tracking.phases import Phase
from juggle.tracking.selection import Workspace, point_in_polygon, select_ball

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
CONCAVE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 0.5], [0.0, 2.0]])


@pytest.mark.parametrize(("x", "y", "inside"), [(0.5, 0.5, True), (1.0, 0.5, True),
                                                (1.5, 0.5, False), (0.5, -0.01, False)])
def test_convex_polygon(x, y, inside):
    assert Workspace(SQUARE).contains(x, y) is inside
    assert point_in_polygon(x, y, SQUARE) is inside


def test_concave_polygon_falls_back_to_ray_casting(rng):
    ws = Workspace(CONCAVE)
    assert not ws.contains(1.0, 1.5) and ws.contains(0.2, 1.5) and ws.contains(1.0, 0.2)
    for x, y in rng.uniform(-0.5, 2.5, (500, 2)):
        assert ws.contains(x, y) == point_in_polygon(x, y, CONCAVE)


def _ball(i, phase, since, td_xy, td_t=2.0):
    td = None if td_xy is None else Touchdown(td_t, np.array([*td_xy, 1.0]), np.zeros(3),
                                              np.zeros(2), 0.0)
    return BallState(i, phase, since, True, np.zeros(3), np.zeros(3), np.zeros(3), 0.0, td)


def test_selection_rule():
    balls = [
        _ball(1, Phase.FLIGHT_TO_ROBOT, 0.5, (0.5, 0.5)),
        _ball(2, Phase.FLIGHT_TO_ROBOT, 0.2, (1.5, 0.5)),  # longer, but aimed outside
        _ball(3, Phase.FLIGHT_TO_ROBOT, 0.4, (0.2, 0.2)),  # longer and inside: the one
        _ball(4, Phase.FLIGHT_TO_HUMAN, 0.1, (0.5, 0.5)),
        _ball(5, Phase.FLIGHT_TO_ROBOT, 0.0, None),
        _ball(6, Phase.FLIGHT_TO_ROBOT, 0.0, (0.5, 0.5), td_t=0.9),  # touchdown already past
    ]
    chosen = select_ball(balls, 1.0, SQUARE)
    assert chosen is not None and chosen[0] == 3
    assert select_ball(balls[3:], 1.0, SQUARE) is None

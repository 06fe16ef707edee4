"""The study's ceiling: the population's touchdowns, their share in a polygon, the reach scan."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.study.ceiling import population_touchdowns, reach_scan
from juggle.tracking.selection import share_inside

HUMAN = load_config(overrides=("partner.model=human",))
SQUARE = np.array([[0.0, -0.5], [1.0, -0.5], [1.0, 0.5], [0.0, 0.5]])


def test_population_touchdowns_scatter_as_table_ii_pooled():
    td = population_touchdowns(HUMAN, 3, participants=200, throws=20)
    assert td.shape == (4000, 2)
    h = HUMAN.partner.human
    rms = np.sqrt(((td - td.mean(axis=0)) ** 2).sum(axis=1).mean())
    assert rms == pytest.approx(np.hypot(h.td_rms[2], h.td_between), rel=0.05)
    again = population_touchdowns(HUMAN, 3, participants=200, throws=20)
    np.testing.assert_array_equal(td, again)  # seeded


def test_share_inside_counts_points_in_the_polygon():
    pts = np.array([[0.5, 0.0], [2.0, 0.0], [0.1, 0.45], [0.5, -0.6]])
    assert share_inside(pts, SQUARE) == pytest.approx(0.5)
    assert np.isnan(share_inside(np.zeros((0, 2)), SQUARE))


def test_reach_scan_finds_the_workspace_reachable_and_far_points_not(robot):
    from juggle.planning.planner import Planner
    from juggle.planning.problem import PlannerSettings

    planner = Planner(robot, PlannerSettings.from_config(HUMAN))
    scan = reach_scan(planner, HUMAN, np.array([0.45, 1.2]), np.array([0.0]))
    assert scan.ok.tolist() == [[True], [False]]
    assert "out of reach" in scan.messages[(1.2, 0.0)]
    np.testing.assert_allclose(scan.points, [[0.45, 0.0]])

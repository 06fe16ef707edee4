"""The tracker's view against the ground truth, throw by throw."""

import pytest

from juggle.study.agreement import agreement
from juggle.tracking.metrics import Cycle


def cyc(t, ok, cause=None):
    return Cycle(1, t, t + 2.0, ok, ok, cause)


def test_matching_counts_and_compatible_causes():
    truth = [{"t": 1.0, "outcome": "success"}, {"t": 2.2, "outcome": "ball_collision"},
             {"t": 3.4, "outcome": "outside_workspace"}, {"t": 4.6, "outcome": "success"},
             {"t": 5.8, "outcome": None}]  # undecided: not counted
    cycles = [cyc(1.02, True), cyc(2.25, False, "missed_catch"),  # a collision, seen as a miss
              cyc(3.41, False, "partner_missed"),  # not compatible with outside_workspace
              cyc(4.55, True), cyc(9.0, True)]  # a throw the truth does not have
    a = agreement(truth, cycles)
    assert (a.truth_throws, a.tracked_throws, a.matched) == (4, 5, 4)
    assert a.count_error == pytest.approx(0.25)
    assert a.outcome_agreement == pytest.approx(3 / 4)
    assert a.disagreements == ((3.4, "outside_workspace", "partner_missed"),)
    assert a.truth_success_rate == 0.5 and a.tracked_success_rate == pytest.approx(3 / 5)


def test_a_cycle_outside_the_window_is_not_matched():
    a = agreement([{"t": 1.0, "outcome": "success"}], [cyc(1.3, True)])
    assert a.matched == 0

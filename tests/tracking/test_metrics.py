"""Trial metrics from event streams: cycles, success rates, streaks, Table II."""

import math

import numpy as np
import pytest

from juggle.config import load_config
from juggle.tracking import Tracker
from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import FlightSummary, PhaseEvent
from juggle.tracking.metrics import expected_streak, streaks, trial_metrics
from juggle.tracking.phases import Phase
from juggle.tracking.synthetic import cascade, frames

H, FR, R, FH, F = (Phase.HELD_BY_HUMAN, Phase.FLIGHT_TO_ROBOT, Phase.HELD_BY_ROBOT,
                   Phase.FLIGHT_TO_HUMAN, Phase.FELL_TO_GROUND)


def _summary(x, y, apex):
    td = Touchdown(0.0, np.array([x, y, 1.0]), np.zeros(3), np.zeros(2), 0.0)
    return FlightSummary(0.0, 0.0, np.zeros(3), np.zeros(3), apex, td, 80)


def _good_cycle(track, t, x=0.5, y=0.0, apex=2.0):
    return [PhaseEvent(t, track, H, FR), PhaseEvent(t + 0.9, track, FR, R, None,
                                                     _summary(x, y, apex)),
            PhaseEvent(t + 1.3, track, R, FH), PhaseEvent(t + 2.2, track, FH, H)]


def test_cycles_successes_streaks_and_causes():
    ev = []
    ev += _good_cycle(1, 0.0)
    ev += _good_cycle(1, 3.0)
    ev += [PhaseEvent(6.0, 1, H, FR), PhaseEvent(6.9, 1, FR, F, "missed_catch")]
    ev += [PhaseEvent(7.0, 2, None, H)]  # a new ball (not a cycle)
    ev += _good_cycle(2, 8.0)
    ev += [PhaseEvent(11.0, 2, H, FR), PhaseEvent(11.9, 2, FR, R), PhaseEvent(12.0, 2, R, FH),
           PhaseEvent(12.4, 2, FH, F, "bounced_out")]
    ev += [PhaseEvent(13.0, 2, H, FR)]  # still open at the end: not counted
    m = trial_metrics(ev)
    assert [c.success for c in m.cycles] == [True, True, False, True, False]
    assert m.throws_to_robot == 6 and m.robot_catches == 4
    assert m.cycle_success_rate == pytest.approx(3 / 5)
    assert m.robot_success_rate == pytest.approx(3 / 5)
    assert m.max_streak == 2
    assert m.expected_streak == pytest.approx(0.6 / 0.4)
    assert m.failures == {"bounced_out": 1, "missed_catch": 1}
    d = m.as_dict()
    assert d["cycles"] == 5 and d["failures"]["bounced_out"] == 1


def test_partner_miss_is_a_robot_side_success():
    ev = [PhaseEvent(0.0, 1, H, FR), PhaseEvent(0.9, 1, FR, R), PhaseEvent(1.3, 1, R, FH),
          PhaseEvent(2.4, 1, FH, F, "partner_missed")]
    m = trial_metrics(ev)
    assert m.cycle_success_rate == 0.0 and m.robot_success_rate == 1.0


def test_table_ii_throw_metrics():
    ev = (_good_cycle(1, 0.0, 0.4, 0.0, 1.9) + _good_cycle(2, 1.2, 0.6, 0.0, 2.1)
          + _good_cycle(3, 2.6, 0.5, 0.2, 2.0))
    tm = trial_metrics(ev).throw
    assert tm.throws == 3
    assert tm.period_mean == pytest.approx(1.3)
    assert tm.period_std == pytest.approx(np.std([1.2, 1.4], ddof=1))
    pts = np.array([[0.4, 0.0], [0.6, 0.0], [0.5, 0.2]])
    rms = np.sqrt(((pts - pts.mean(0)) ** 2).sum(1).mean())
    assert tm.td_variability == pytest.approx(rms)
    assert tm.apex_mean == pytest.approx(2.0) and tm.apex_std == pytest.approx(0.1)


def test_streak_helpers():
    assert streaks([True, True, False, True, False, False, True, True, True]) == [2, 1, 3]
    assert expected_streak([True] * 5) == 5.0
    assert math.isnan(expected_streak([]))
    assert expected_streak([False, False]) == 0.0


def test_metrics_of_a_tracked_cascade_match_the_scene():
    cfg = load_config()
    rng = np.random.default_rng(11)
    scene = cascade(cfg, rng, 2, cycles=3, rate_hz=100.0, k=cfg.balls.drag_k)
    tracker = Tracker.from_config(cfg)
    events = []
    for i, (t, z) in enumerate(frames(scene, rng, cfg.mocap.noise_std)):
        events += tracker.step(t, z, scene.funnel[i]).events
    m = trial_metrics(events)
    assert m.throws_to_robot == 6 and m.robot_catches == 6
    assert len(m.cycles) == 6 and m.cycle_success_rate == 1.0 and m.max_streak == 6
    # the partner throws every period / balls seconds, aimed across the workspace
    assert m.throw.period_mean == pytest.approx(2.95 / 2, abs=0.02)
    apexes = [np.max(scene.balls[b, :, 2][(scene.times > f.t0) & (scene.times < f.t_touchdown)])
              for b, f in scene.flights]
    assert m.throw.apex_mean == pytest.approx(np.mean(apexes), abs=0.01)

"""The session log's phase events: JSON lines that come back as the events they were."""

import json

import numpy as np

from juggle.sim.log import event_record, phase_event
from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import FlightSummary, PhaseEvent
from juggle.tracking.phases import Phase


def test_an_event_with_its_flight_round_trips_through_json():
    td = Touchdown(2.5, np.array([0.4, 0.1, 1.0]), np.array([-1.0, -0.5, -4.0]),
                   np.array([0.01, 0.02]), 0.003)
    f = FlightSummary(1.6, 2.49, np.array([1.3, 0.7, 1.0]), np.array([-1.1, -0.6, 4.4]),
                      2.02, td, 105)
    e = PhaseEvent(2.5, 3, Phase.FLIGHT_TO_ROBOT, Phase.HELD_BY_ROBOT, None, f)
    back = phase_event(json.loads(json.dumps(event_record(e))))
    assert (back.t, back.track, back.old, back.new, back.cause) == (2.5, 3, e.old, e.new, None)
    assert back.flight.apex_z == 2.02 and back.flight.samples == 105
    np.testing.assert_allclose(back.flight.touchdown.position, td.position)
    np.testing.assert_allclose(back.flight.velocity, f.velocity)


def test_an_event_without_a_flight():
    e = PhaseEvent(0.1, 1, None, Phase.HELD_BY_HUMAN)
    rec = event_record(e)
    assert "flight" not in rec and phase_event(rec) == e

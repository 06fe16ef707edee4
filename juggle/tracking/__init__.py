"""Ball tracking, touchdown prediction and per-ball coordination phases (paper III-A, III-C)."""

from juggle.tracking.ballistics import BallisticFit, Touchdown, fit_ballistic
from juggle.tracking.events import BallState, FlightSummary, PhaseEvent, TrackerOutput
from juggle.tracking.phases import Phase
from juggle.tracking.tracker import Tracker, TrackerSettings

__all__ = [
    "BallState", "BallisticFit", "FlightSummary", "Phase", "PhaseEvent", "Touchdown",
    "Tracker", "TrackerOutput", "TrackerSettings", "fit_ballistic",
]

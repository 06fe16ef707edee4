"""Values the tracker emits: ball states, phase events and flight summaries."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from juggle.tracking.ballistics import Touchdown
from juggle.tracking.phases import Phase

# Causes attached to events that end a ball's cycle badly.
CAUSE_MISSED_CATCH = "missed_catch"  # fell while flying to the robot, aimed inside the workspace
CAUSE_OUTSIDE = "outside_workspace"  # fell while flying to the robot, aimed outside it
CAUSE_BOUNCED_OUT = "bounced_out"  # left the funnel right after the catch and fell
CAUSE_PARTNER_MISSED = "partner_missed"  # the robot's throw was not caught by the partner
CAUSE_PARTNER_DROPPED = "dropped_by_partner"  # fell out of the partner's hand
CAUSE_NOT_CAUGHT = "returned_uncaught"  # flew toward the robot but came back to the partner
CAUSE_LOST = "lost"  # the track ended in flight (no markers for longer than the coast time)
CAUSES = (CAUSE_MISSED_CATCH, CAUSE_OUTSIDE, CAUSE_BOUNCED_OUT, CAUSE_PARTNER_MISSED,
          CAUSE_PARTNER_DROPPED, CAUSE_NOT_CAUGHT, CAUSE_LOST)


@dataclass(frozen=True)
class FlightSummary:
    """A finished flight, fitted over all its measurements.

    Attributes:
        t_start, t_end: first and last measurement [s]. origin: (3,) fitted position at
        t_start [m] (the throw's origin). velocity: (3,) fitted velocity there [m/s].
        apex_z: height of the highest point [m]. touchdown: descending crossing of the catch
        plane predicted by the whole flight (for a caught ball: the catch point), or None.
        samples: measurements used.
    """

    t_start: float
    t_end: float
    origin: np.ndarray
    velocity: np.ndarray
    apex_z: float
    touchdown: Touchdown | None
    samples: int


@dataclass(frozen=True)
class PhaseEvent:
    """A ball changed phase at time ``t`` [s].

    ``t`` is when the change happened: for a throw (a hold turning into a flight) that is the
    flight's first measurement, found in hindsight a few frames later; the event is reported in
    the frame that detects it. ``old`` is None when the track is born, ``new`` is None when the
    track ends (its ball was not seen for longer than the coast time).

    ``cause`` explains a fall or a lost ball (one of :data:`CAUSES`); ``flight`` summarises the
    flight this transition ends, if it ends one.
    """

    t: float
    track: int
    old: Phase | None
    new: Phase | None
    cause: str | None = None
    flight: FlightSummary | None = None


class BallState(NamedTuple):
    """One tracked ball after a frame (an immutable value; a NamedTuple because the tracker makes
    one per ball per frame).

    Attributes:
        id: track identity (stable while the ball is tracked). phase, phase_since [s].
        flight_model: True while the ballistic model runs. position (3,) [m], velocity (3,)
        [m/s], position_std (3,) [m]: the filter's estimate. last_seen: time of its last
        marker [s]. touchdown: predicted descending crossing of the catch plane, while in
        flight and before it happens; else None.
    """

    id: int
    phase: Phase
    phase_since: float
    flight_model: bool
    position: np.ndarray
    velocity: np.ndarray
    position_std: np.ndarray
    last_seen: float
    touchdown: Touchdown | None


@dataclass(frozen=True)
class TrackerOutput:
    """Everything the tracker knows after one frame.

    Attributes:
        t: frame time [s]. accepted: False if the frame was rejected (time not after the last
        accepted one, or malformed); the balls are then those of the last accepted frame.
        balls: confirmed tracks. events: transitions during this frame. selected: id of the
        ball the robot should catch, or None; selected_touchdown: its prediction.
    """

    t: float
    accepted: bool
    balls: tuple[BallState, ...]
    events: tuple[PhaseEvent, ...]
    selected: int | None
    selected_touchdown: Touchdown | None

"""What the joint controller sends each tick, and what it counts over a session."""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass, field

import numpy as np


class Mode(enum.StrEnum):
    """The control law of one tick.

    - ``track``: ``tau = ID(q_d, qd_d, qdd_d) + Kp (q_d - q) + Kd (qd_d - qd)``;
    - ``hold``: the same law at a constant pose ``(q_h, 0, 0)``, i.e. PD plus gravity ``g(q_h)``;
    - ``damp``: ``tau = g(q) - D qd`` (the safe stop's first stage);
    - ``idle``: zero torque.
    """

    TRACK = "track"
    HOLD = "hold"
    DAMP = "damp"
    IDLE = "idle"


@dataclass(frozen=True)
class Command:
    """One tick's output.

    Attributes:
        t: the tick time [s] (NaN if the caller's time was not a number).
        tau: joint torques (4,) [N m], finite, within ±tau_max, read-only.
        mode: the law that produced them; reason: why, for logs and the dashboard.
    """

    t: float
    tau: np.ndarray
    mode: Mode
    reason: str


def _joint_counts() -> np.ndarray:
    return np.zeros(4, dtype=np.int64)


@dataclass
class ControllerStats:
    """Counters over the controller's life (:meth:`Controller.reset` keeps them).

    Attributes:
        ticks: calls of ``step``; modes: ticks per :class:`Mode`.
        clipped: ticks with at least one torque clipped; clipped_joints: clips per joint (4,).
        rejected: setpoints rejected by their checks; rejected_by: the same per fault.
        bad_states: ticks with a malformed or non-finite measured state (or tick time).
        stale_states: ticks with a stale state or one stamped in the future.
        overspeed: ticks with a measured speed above the margin.
        bad_torques: ticks whose control law gave a non-finite torque (zero torque sent).
        errors: ticks that raised inside the controller (zero torque sent, safe stop).
        safe_stops: stops begun; stop_reasons: the same per reason (the fault's name, or the
            text given to ``safe_stop``); last_stop: the full text of the latest.
    """

    ticks: int = 0
    modes: Counter[str] = field(default_factory=Counter)
    clipped: int = 0
    clipped_joints: np.ndarray = field(default_factory=_joint_counts)
    rejected: int = 0
    rejected_by: Counter[str] = field(default_factory=Counter)
    bad_states: int = 0
    stale_states: int = 0
    overspeed: int = 0
    bad_torques: int = 0
    errors: int = 0
    safe_stops: int = 0
    stop_reasons: Counter[str] = field(default_factory=Counter)
    last_stop: str = ""

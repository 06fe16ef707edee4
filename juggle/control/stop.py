"""The safe-stop sequence as a state machine: run, then damp, hold and idle until reset.

:class:`StopSequence` only decides the stage and keeps its timers; the controller computes the
torque of each stage. Stages and their transitions:

- ``run``: normal operation (tracking or holding); :meth:`StopSequence.start` moves to damp.
- ``damp``: gravity compensation plus joint damping. Ends when every |qd| of a *fresh* measured
  state has stayed below ``still_speed`` for ``still_time``, or after ``stop_timeout`` in any
  case (a stale or missing state never counts as still).
- ``hold``: PD to the pose where the arm stopped, with gravity compensation, for ``hold_time``.
- ``idle``: zero torque, until :meth:`StopSequence.reset`.

A stage's clock starts at the first tick after :meth:`start` (which may be called between
ticks, without a time). Times [s], speeds [rad/s].
"""

from __future__ import annotations

import enum


class Stage(enum.StrEnum):
    """Where the controller is in the stop sequence."""

    RUN = "run"
    DAMP = "damp"
    HOLD = "hold"
    IDLE = "idle"


class StopSequence:
    """Stage and timers of the safe stop (see the module docstring)."""

    def __init__(self, still_speed: float, still_time: float, stop_timeout: float,
                 hold_time: float) -> None:
        self.still_speed = still_speed
        self.still_time = still_time
        self.stop_timeout = stop_timeout
        self.hold_time = hold_time
        self.stage = Stage.RUN
        self.reason = ""  # why the current stop started ("" while running)
        self.timed_out = False  # the damping stage ended by its timeout, not by stillness
        self._t0: float | None = None  # start of the current stage [s]
        self._still_since: float | None = None

    @property
    def stopping(self) -> bool:
        """True from :meth:`start` until :meth:`reset` (damp, hold or idle)."""
        return self.stage is not Stage.RUN

    def start(self, reason: str) -> bool:
        """Begin a safe stop; True if it began, False if a stop is already under way (the
        first reason stands)."""
        if self.stage is not Stage.RUN:
            return False
        self.stage, self.reason = Stage.DAMP, reason
        self._t0 = self._still_since = None
        self.timed_out = False
        return True

    def abort(self, reason: str) -> None:
        """Go straight to idle (the stop's own torque is unusable)."""
        if self.stage is Stage.RUN:
            self.reason = reason
        self.stage = Stage.IDLE

    def reset(self) -> None:
        """Back to normal operation."""
        self.stage, self.reason, self.timed_out = Stage.RUN, "", False
        self._t0 = self._still_since = None

    def update(self, t: float, speed: float | None) -> Stage:
        """Advance the timers to tick time ``t`` (finite) and return this tick's stage.

        ``speed``: the largest measured |qd| [rad/s] if the state is fresh and finite, else
        None (never still)."""
        if self.stage is Stage.RUN or self.stage is Stage.IDLE:
            return self.stage
        if self._t0 is None:
            self._t0 = t
        if self.stage is Stage.DAMP:
            if speed is not None and speed < self.still_speed:
                if self._still_since is None:
                    self._still_since = t
                still = t - self._still_since >= self.still_time
            else:
                self._still_since = None
                still = False
            if still or t - self._t0 >= self.stop_timeout:
                self.stage, self._t0, self.timed_out = Stage.HOLD, t, not still
        if self.stage is Stage.HOLD and t - self._t0 >= self.hold_time:
            self.stage = Stage.IDLE
        return self.stage

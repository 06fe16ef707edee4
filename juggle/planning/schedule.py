"""Which plan is in effect when: the rule the planner and the controller share.

Plans are sent one after another, each starting at its own time (``t_start`` [s]: the time
the planner expects it to reach the arm). A plan is in effect from its start until a later
one starts. A new plan supersedes those still waiting whose start is not before its own: it
was planned from the state the arm has at its start under the plans before it. Plans usually
reach the controller before their start (they start after the estimated solve time), and
replans come faster than that estimate, so several may wait at once; taking the newest at
once would hold its first state, at rest, until it starts and brake the arm in mid-motion.

The list stays sorted by start time: every addition removes the plans starting at or after
it. The live control process (``procs/control.py``) and the replanning policy
(:class:`~juggle.planning.online.OnlinePlanner`, for the state a replan starts from) keep one
each, so the planner's idea of the arm's future is the controller's.
"""

from __future__ import annotations

from typing import Generic, Protocol, TypeVar


class _Timed(Protocol):
    @property
    def t_start(self) -> float: ...


T = TypeVar("T", bound=_Timed)


class PlanSchedule(Generic[T]):
    """Plans by start time (see the module docstring); ``keep``: how many started ones are
    kept besides the one in effect (older ones can no longer be in effect)."""

    def __init__(self, keep: int = 2) -> None:
        self._items: list[T] = []
        self._undo: tuple[T, list[T]] | None = None
        self.keep = keep

    def add(self, plan: T) -> None:
        """Send ``plan``: it supersedes the plans that start at or after it."""
        kept = [p for p in self._items if p.t_start < plan.t_start]
        superseded = [p for p in self._items if p.t_start >= plan.t_start]
        self._items = kept + [plan]
        self._undo = (plan, superseded)

    def drop_newest(self) -> bool:
        """Take back the last :meth:`add` (a plan that was never sent after all): the plans it
        superseded wait again. Once per addition; False if there is nothing to take back."""
        if self._undo is None or not self._items or self._items[-1] is not self._undo[0]:
            return False
        superseded = self._undo[1]
        self._items = self._items[:-1] + superseded
        self._undo = None
        return True

    def at(self, t: float) -> T | None:
        """The plan in effect at ``t`` [s]: the last one started by then (None: none has)."""
        for p in reversed(self._items):
            if p.t_start <= t:
                return p
        return None

    def before_newest_at(self, t: float) -> T | None:
        """The plan that would be in effect at ``t`` without the newest addition."""
        if self._undo is None or not self._items or self._items[-1] is not self._undo[0]:
            return self.at(t)
        rest = self._items[:-1] + self._undo[1]
        for p in reversed(rest):
            if p.t_start <= t:
                return p
        return None

    def prune(self, t: float) -> None:
        """Forget the plans that can no longer be in effect after ``t`` [s]."""
        started = [i for i, p in enumerate(self._items) if p.t_start <= t]
        if started:
            first = max(0, started[-1] - self.keep)
            if first:
                self._items = self._items[first:]

    def __len__(self) -> int:
        return len(self._items)


__all__ = ["PlanSchedule"]

"""How long to carry a caught ball: shorter when the next ball is close behind (adaptive carry).

The paper carries every ball for a fixed time (``planner.carry_time``, 0.4 s) and names the
consequence (section V): "successful operation requires a vacant phase exceeding a minimum
duration tau_min between successive interactions". With a human partner the gaps between
touchdowns scatter (Table II: a 3-ball period of 1.19 +/- 0.35 s pooled), and a ball that lands
while the arm still carries the previous one, or runs its follow-through, is lost however good
the plan: at the human-like partner's 3-ball condition most of the robot's own failures were
such balls (no plan ever reached the arm; BENCHMARKS.md 2026-12-21).

With ``planner.carry_min`` set, a new catch carries only as long as leaves the next ball
``planner.next_approach`` seconds of approach after the follow-through:

    carry = clip(t_next - t_catch - follow_through - next_approach, carry_min, carry_time)

rounded down to ``CARRY_STEP`` (so that replans of one ball do not chase every new prediction of
the next). ``t_next`` is the earliest predicted touchdown, inside the workspace, of another ball
in flight to the robot (:func:`next_touchdown`), from the tracker's states.

A partner juggling fast leaves one period ``T`` between catches for the whole cycle: carry,
follow-through and the approach to the next ball. At the 5-ball rate (T = 0.73 s) the paper's
0.4 s carry and our 0.25 s follow-through leave 0.08 s of approach, and half the balls got no
plan (BENCHMARKS.md, sim). With ``planner.beat_cycle``, where the partner's period
(:mod:`juggle.tracking.rhythm`) is shorter than ``carry_time + follow_through +
next_approach``, :func:`beat_cycle` shrinks the carry and the follow-through in proportion so
that the three fit it. Times [s].
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from juggle.tracking.ballistics import crossing
from juggle.tracking.selection import Workspace

CARRY_STEP = 0.05  # [s] carry times are multiples of this (the longest excepted)
_NO_COV = [0.0, 0.0, 0.0]  # the crossing's uncertainty is not needed here


def next_touchdown(balls: Iterable[tuple[int, np.ndarray, np.ndarray]], selected: int | None,
                   now: float, plane_z: float, workspace: Workspace) -> float | None:
    """The earliest touchdown time [s] of a ball other than ``selected`` among ``balls``
    (id, position (3,) [m], velocity (3,) [m/s]: the balls in flight to the robot), counting
    only those that come down inside ``workspace``; None if there is none. The crossing is the
    drag-free one of :func:`~juggle.tracking.ballistics.crossing` (drag delays it by a few ms
    over the last metre), from the states alone, so that the session and the planning process
    (which has only the ``balls`` record) get the same time."""
    best: float | None = None
    for ball_id, p, v in balls:
        if ball_id == selected:
            continue
        td = crossing(now, [float(x) for x in p], [float(x) for x in v], _NO_COV, _NO_COV,
                      _NO_COV, None, plane_z)
        if td is None or not math.isfinite(td.t) or td.t <= now:
            continue
        if not workspace.contains(float(td.position[0]), float(td.position[1])):
            continue
        if best is None or td.t < best:
            best = td.t
    return best


def choose_carry(t_catch: float, t_next: float | None, carry_time: float,
                 carry_min: float | None, follow_through: float,
                 next_approach: float) -> float:
    """The carry time [s] for a catch at ``t_catch`` [s] with the next ball down at
    ``t_next`` [s] (None: none seen): ``carry_time`` unless adaptive carry is on
    (``carry_min`` not None) and the next ball is close (module documentation)."""
    if carry_min is None or t_next is None or not math.isfinite(t_next):
        return carry_time
    room = t_next - t_catch - follow_through - next_approach
    if room >= carry_time:
        return carry_time
    stepped = math.floor(room / CARRY_STEP + 1e-9) * CARRY_STEP
    return round(max(carry_min, min(carry_time, stepped)), 6)


FOLLOW_THROUGH_ROOM = 0.02  # [s] the shortest follow-through beyond the clean-release window


def beat_cycle(period: float | None, carry_time: float, follow_through: float,
               next_approach: float, carry_floor: float, cone_time: float
               ) -> tuple[float, float]:
    """(carry, follow-through) [s] for a partner throwing every ``period`` [s] (None: not
    known): ``carry_time`` and ``follow_through`` where ``period`` leaves them and
    ``next_approach`` room, else both scaled by ``(period - next_approach) / (carry_time +
    follow_through)``, the carry to no less than ``carry_floor`` and the follow-through to no
    less than ``cone_time`` + :data:`FOLLOW_THROUGH_ROOM`, each rounded to 10 ms (so that a
    period that drifts by a millisecond does not change the plan)."""
    if period is None or not math.isfinite(period):
        return carry_time, follow_through
    room = period - next_approach
    total = carry_time + follow_through
    if room >= total:
        return carry_time, follow_through
    k = max(room, 0.0) / total
    carry = max(min(carry_floor, carry_time), math.floor(carry_time * k * 100 + 1e-9) / 100)
    follow = max(min(follow_through, cone_time + FOLLOW_THROUGH_ROOM),
                 math.floor(follow_through * k * 100 + 1e-9) / 100)
    return round(carry, 6), round(follow, 6)

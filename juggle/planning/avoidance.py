"""Collision-aware throwing (issue 17): which throw keeps the robot's ball clear of the others.

The paper's failure at the simulation's dips (section IV-B) is two balls meeting in the air. A
throw leaves the robot with a few free choices that the catch does not fix: when it is released
within the carry window, and where around ``throw.target`` it comes down (the partner's hand
absorbs ``target_tolerance``). :func:`choose` scores every combination of a small set
(:func:`variants`) by the clearance of the ball's predicted path from every other ball's
(:func:`traffic`: the balls in flight, from the tracker, and the partner's next throws, from its
rhythm), and takes the least change from the nominal throw that keeps the clearance each pair
needs (:func:`~juggle.planning.clearance.required_clearance`); where none does, the one with the
most room (such a throw is still made, and counted).

The ball's path before the plan is solved: from the release point the plan is expected to have
(the current plan's, or the plan library's nearest plan's moved with the catch) to the
variant's target in ``throw.flight_time`` (drag-free: air drag moves a 0.9 s throw by 1-2 cm
toward its end, inside the margin). Times [s], positions [m], velocities [m/s].
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from juggle.config.schema import Config
from juggle.planning.clearance import (
    BallPath,
    Coefficients,
    approaches,
    coefficients,
    required_clearance,
)
from juggle.tracking.ballistics import GRAVITY, G, velocity_to
from juggle.tracking.phases import Phase
from juggle.tracking.rhythm import PartnerRhythm

if TYPE_CHECKING:  # online_values imports this module's neighbours
    from juggle.planning.online_values import Prediction

FLYING = (Phase.FLIGHT_TO_ROBOT, Phase.FLIGHT_TO_HUMAN)
DIRECTIONS = 8  # target offsets on the tolerance circle
TIMING_SHIFTS = (-2.0, -1.0, 0.0, 1.0, 2.0)  # a predicted launch at these sigmas


@dataclass(frozen=True)
class AvoidSettings:
    """What :func:`choose` needs (``planner.avoid_*``, ``balls.radius``).

    Attributes:
        radius: ball radius [m]. margin: extra clearance [m]. sigmas: standard deviations of
        the predictions added. release_std: of the robot's own ball's path [m].
        target_tolerance: how far from the nominal target a throw may come down [m].
        carry_window: (min, max) carry times a throw may take [s]. flight_band: how much
        shorter or longer than the nominal flight time a throw may fly [s].
    """

    radius: float
    margin: float
    sigmas: float
    release_std: float
    target_tolerance: float
    carry_window: tuple[float, float]
    flight_band: float

    @classmethod
    def from_config(cls, cfg: Config) -> AvoidSettings:
        p = cfg.planner
        lo, hi = p.avoid_carry_window
        return cls(cfg.balls.radius, p.avoid_margin, p.avoid_sigmas, p.avoid_release_std,
                   p.avoid_target_tolerance, (float(lo), float(hi)), p.avoid_flight_band)

    def required(self, std_other: np.ndarray) -> np.ndarray:
        """The centre distance [m] the robot's ball must keep from balls whose predictions have
        ``std_other`` [m] (array)."""
        return np.asarray(required_clearance(self.radius, self.release_std, std_other,
                                             self.margin, self.sigmas))


FLIGHT_COST = 10.0  # a changed flight time only where no throw of the nominal one clears


@dataclass(frozen=True)
class ThrowVariant:
    """A throw: carry time [s], target (3,) [m] and flight time [s]; ``cost``: how far from
    the nominal one (carry change / 0.1 s, twice that for a longer carry, + target change /
    tolerance, + :data:`FLIGHT_COST` + flight time change / 0.1 s for another flight time)."""

    carry: float
    target: np.ndarray
    flight_time: float
    cost: float = 0.0


@dataclass(frozen=True)
class Choice:
    """What :func:`choose` took: the variant, its clearance slack (the least of distance
    minus the required clearance over the other balls [m]; inf with nothing in the way) and
    the nominal throw's slack; ``clear``: slack >= 0."""

    variant: ThrowVariant
    slack: float
    nominal_slack: float

    @property
    def clear(self) -> bool:
        return self.slack >= 0.0

    @property
    def moved(self) -> bool:
        """True if the throw differs from the nominal one."""
        return self.variant.cost > 0.0


def descend_time(z0: float, vz0: float, z: float) -> float:
    """Time [s] until a drag-free ball at height ``z0`` rising at ``vz0`` comes down through
    ``z``; 0 if it never does."""
    disc = vz0 * vz0 + 2.0 * G * (z0 - z)
    return 0.0 if disc < 0.0 else max(0.0, (vz0 + math.sqrt(disc)) / G)


Ball = tuple[int, Phase, float, np.ndarray, np.ndarray, float]
"""A tracked ball as the avoidance reads it: id, phase, phase_since [s], position (3,) [m],
velocity (3,) [m/s], position standard deviation [m]."""


def traffic(t: float, balls: Iterable[Ball], exclude: int | None,
            rhythm: PartnerRhythm | None, plane_z: float, horizon: float,
            predicted_std: float = 0.0) -> list[BallPath]:
    """The other balls' predicted paths from ``t`` [s] to ``t + horizon``: every ball in
    flight (``balls``, :data:`Ball`) but ``exclude`` (the one being caught), until it comes
    down through the catch plane ``plane_z`` (or the horizon);
    with a ``rhythm``, the partner's next throws in that time: each at :data:`TIMING_SHIFTS`
    sigmas of its predicted launch, along the path of every throw the rhythm keeps (its
    ``window``), with the position standard deviation ``predicted_std`` [m] for what lies
    between those paths.

    Where the next throw goes is not known; the scripted partner aims uniformly over the
    workspace. Three recent throws' paths (until 2026-12-25) left gaps between them that
    the throws at the 4- and 5-ball rates hit: every collision of a 150-throw session at
    1.09 Hz was with a throw the partner made after the plan, on a "clear" plan
    (BENCHMARKS.md, sim)."""
    out: list[BallPath] = []
    t_until = t + horizon
    for ident, phase, _since, pos, vel, std in balls:
        if phase not in FLYING or ident == exclude:
            continue
        p, v = np.asarray(pos, dtype=float), np.asarray(vel, dtype=float)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            continue
        end = t + descend_time(float(p[2]), float(v[2]), plane_z)
        out.append(BallPath(t, p, v, min(max(end, t), t_until),
                            float(std) if math.isfinite(std) else 0.0))
    if rhythm is None:
        return out
    beat = rhythm.beat()
    if beat is None:
        return out
    sigma = beat[1]
    shapes = rhythm.launches
    for t_launch in rhythm.next_launches(t, t_until):
        for shift in TIMING_SHIFTS:
            t0 = t_launch + shift * sigma
            for s in shapes:
                end = t0 + descend_time(float(s.p0[2]), float(s.v0[2]), plane_z)
                out.append(BallPath(t0, s.p0, s.v0, end, predicted_std, predicted=True))
    return out


def variants(carry: float, target: np.ndarray, flight_time: float,
             s: AvoidSettings) -> list[ThrowVariant]:
    """The throws :func:`choose` picks from: the nominal one first, then carry times 0.05 and
    0.1 s either side (inside the carry window) times the nominal target and
    :data:`DIRECTIONS` targets on the tolerance circle around it, then all of those again
    with the flight time half of ``flight_band`` and all of it shorter and longer."""
    lo, hi = s.carry_window
    carries = [carry] + [c for d in (-0.05, 0.05, -0.1, 0.1)
                         if lo - 1e-9 <= (c := round(carry + d, 6)) <= hi + 1e-9]
    tol = s.target_tolerance
    offsets = [np.zeros(3)]
    if tol > 0:
        for k in range(DIRECTIONS):
            a = 2.0 * math.pi * k / DIRECTIONS
            offsets.append(np.array([tol * math.cos(a), tol * math.sin(a), 0.0]))
    flights = [flight_time]
    if s.flight_band > 0:  # half the band too (BENCHMARKS.md, sim, 2026-12-25)
        b = s.flight_band
        flights += [flight_time - b / 2, flight_time + b / 2, flight_time - b, flight_time + b]
    out = []
    for f in flights:
        extra = 0.0 if f == flight_time else FLIGHT_COST + abs(f - flight_time) / 0.1
        for c in carries:
            for off in offsets:
                dc = c - carry  # a longer carry keeps the arm from the next ball: twice the cost
                cost = extra + (2.0 if dc > 0 else 1.0) * abs(dc) / 0.1 + (
                    float(np.linalg.norm(off)) / tol if tol > 0 else 0.0)
                out.append(ThrowVariant(c, np.asarray(target, dtype=float) + off, f, cost))
    return out


def thrown_path(release: np.ndarray, t_release: float, target: np.ndarray,
                flight_time: float) -> BallPath:
    """The robot's ball from ``release`` (3,) at ``t_release`` to ``target`` (3,) in
    ``flight_time`` (drag-free)."""
    x = np.asarray(release, dtype=float)
    v = velocity_to(x, np.asarray(target, dtype=float), flight_time)
    return BallPath(t_release, x, v, t_release + flight_time)


def slacks(paths: list[BallPath], others: list[BallPath], s: AvoidSettings) -> np.ndarray:
    """(len(paths),) the least clearance slack of each path over ``others`` [m]: distance
    minus the required clearance (inf without others)."""
    if not others or not paths:
        return np.full(len(paths), math.inf)
    return _slacks(coefficients(paths), others, s)


def _slacks(paths: Coefficients, others: list[BallPath],
            s: AvoidSettings) -> np.ndarray:
    d = approaches(*paths, *coefficients(others))
    need = s.required(np.array([o.std for o in others]))
    return np.min(d - need[None, :], axis=1)


def throw_coefficients(release: np.ndarray, t_release: np.ndarray, target: np.ndarray,
                       flight_time: np.ndarray) -> Coefficients:
    """:func:`~juggle.planning.clearance.coefficients` of the throws of :func:`thrown_path`
    from ``release`` (3,) at the times ``t_release`` (n,) to ``target`` (n, 3) in
    ``flight_time`` (n,), all at once."""
    x = np.asarray(release, dtype=float)[None, :]
    tr = t_release[:, None]
    v = velocity_to(x, target, flight_time[:, None])
    c1 = v - GRAVITY * tr
    c0 = x - v * tr + 0.5 * GRAVITY * tr * tr
    return c0, c1, t_release, t_release + flight_time


def choose(t_catch: float, release: np.ndarray, options: list[ThrowVariant],
           others: list[BallPath], s: AvoidSettings) -> Choice:
    """The variant of ``options`` (the nominal one first) with the least cost that keeps its
    ball clear of ``others``, or, with none clear, the one with the most slack. ``release``
    (3,): where the ball is expected to leave the funnel; the variant's release time is
    ``t_catch`` + its carry. The variants of another flight time than the nominal one's are
    scored only when none of the nominal one's clears: they cost more than any of those
    (:data:`FLIGHT_COST`), so the choice is the same as scoring all."""
    if not others:
        return Choice(options[0], math.inf, math.inf)
    paths = throw_coefficients(
        release, t_catch + np.array([v.carry for v in options]),
        np.array([v.target for v in options]), np.array([v.flight_time for v in options]))
    same = np.array([v.flight_time == options[0].flight_time for v in options])
    sl = np.full(len(options), -math.inf)
    for tier in (np.flatnonzero(same), np.flatnonzero(~same)):
        if tier.size:
            part: Coefficients = (paths[0][tier], paths[1][tier], paths[2][tier],
                                  paths[3][tier])
            sl[tier] = _slacks(part, others, s)
        if np.any(sl >= 0.0):
            break
    clear = np.flatnonzero(sl >= 0.0)
    if clear.size:
        costs = np.array([options[i].cost for i in clear])
        best = clear[np.lexsort((-sl[clear], costs))[0]]
    else:
        best = int(np.argmax(sl))
    return Choice(options[int(best)], float(sl[best]), float(sl[0]))


class TrafficModel:
    """The other balls' paths for each plan, over a session: :meth:`observe` every tracker
    output (the partner's rhythm learns from it), :meth:`others` for a prediction; and the
    partner's beat (``planner.beat_cycle``). :meth:`wanted`: whether a configuration needs
    one."""

    def __init__(self, cfg: Config) -> None:
        p = cfg.planner
        self.avoid, self.beat_cycle = p.avoid_collisions, p.beat_cycle
        self.phantoms = p.avoid_collisions and p.avoid_partner
        self.partner_std = p.avoid_partner_std
        self.rhythm = PartnerRhythm() if self.phantoms or p.beat_cycle else None
        self.plane_z = cfg.catch.plane_z
        self.after = float(max(p.avoid_carry_window)) + cfg.throw.flight_time  # catch -> landing

    @staticmethod
    def wanted(cfg: Config) -> bool:
        """Whether the planner reads a traffic model: collision avoidance or the beat cycle
        is on."""
        return cfg.planner.avoid_collisions or cfg.planner.beat_cycle

    @classmethod
    def for_config(cls, cfg: Config) -> TrafficModel | None:
        """The model the planner of ``cfg`` reads, or None where it reads none
        (:meth:`wanted`): the lockstep session, the planning process and the replay."""
        return cls(cfg) if cls.wanted(cfg) else None

    def observe(self, t: float, balls: list[Ball]) -> None:
        if self.rhythm is not None:
            self.rhythm.observe(t, (b[1:5] for b in balls))

    def others(self, t: float, balls: list[Ball], exclude: int | None,
               t_catch: float) -> tuple[BallPath, ...]:
        """Every other ball's path from ``t`` until the throw of the catch at ``t_catch`` has
        landed (:func:`traffic`)."""
        if not self.avoid:
            return ()
        horizon = max(0.0, t_catch - t) + self.after
        return tuple(traffic(t, balls, exclude, self.rhythm if self.phantoms else None,
                             self.plane_z, horizon, self.partner_std))

    def update(self, t: float, balls: list[Ball],
               prediction: Prediction | None) -> Prediction | None:
        """One tracker output at ``t`` as the planner reads it: the rhythm observes its
        ``balls``, and ``prediction`` (if any) gains the other balls' paths and its own
        ball's (collision avoidance on) and the partner's period (the beat cycle on). The
        lockstep session, the planning process and the replay call this for the same
        outputs."""
        self.observe(t, balls)
        if prediction is None:
            return None
        beat = self.rhythm.beat() if self.beat_cycle and self.rhythm is not None else None
        own = None
        if self.avoid:  # the selected ball's path: a throw replanned in the carry avoids it
            mine = traffic(t, (b for b in balls if b[0] == prediction.ball), None, None,
                           self.plane_z, max(0.0, prediction.t - t) + self.after)
            own = mine[0] if mine else None
        return replace(prediction, others=self.others(t, balls, prediction.ball, prediction.t),
                       beat=None if beat is None else beat[0], own=own)

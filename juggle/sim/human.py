"""The human-like partner (``partner.model: human``): a participant of the paper's user study.

The scripted partner (:class:`~juggle.sim.partner.ScriptedPartner`) is what the paper's
simulation used: a fixed rhythm, targets uniform over the workspace, every throw the same
height. People are not like that (Table II). A :class:`Participant` is drawn from the
population of ``partner.human`` by their id (``partner.participant``), once:

- a preferred touchdown point (the population's, ``td_centre``, plus a per-participant offset
  of RMS ``td_between``), a rhythm (``period`` of the condition plus N(0, ``period_between``))
  and a throw height (``apex`` plus N(0, ``apex_between``));

and every throw varies around those: the touchdown by a 2-D Gaussian of RMS ``td_rms`` (so some
throws miss the workspace, as the paper's did), the apex by ``apex_within``, the interval by
``period_within`` (of which ``late_probability`` x ``late_delay`` are hesitations). The partner
reacts to the robot: when a throw is due and its hand is empty (the robot's throw is late, or
a ball fell), it waits for the next ball and throws it ``min_dwell`` after the catch, then
keeps its rhythm from there. It catches at ``throw.target`` (where the robot aims) and throws
from the other hand, ``release_offset`` beside it, carrying each caught ball across at
``hand_speed``: one point for both would have a new throw meet the robot's ball coming down.
It never conjures a fresh ball (the scripted partner does, so that the ablations' schedules
never stall): a dropped ball is the end of an attempt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from juggle.config.partner import HumanPartnerConfig
from juggle.config.schema import Config
from juggle.sim.partner import SPOT_SPACING, PartnerThrow, ScriptedPartner
from juggle.tracking.synthetic import aim, flight_time_for_apex

APEX_MIN_ABOVE_HAND = 0.3  # [m] the lowest throw a participant makes (above the hand)
PERIOD_MIN = 0.5  # [s] the fastest rhythm a participant keeps


def condition_index(balls: int) -> int:
    """Index into the per-condition settings (1, 2, 3 balls; more balls as 3)."""
    return min(max(balls, 1), 3) - 1


@dataclass(frozen=True)
class Participant:
    """One simulated participant's tendencies in one condition.

    Attributes:
        id: the participant. balls: the condition. td_centre: (2,) preferred touchdown [m].
        td_sigma: per-axis std of a throw's touchdown about it [m] (RMS distance / sqrt 2).
        period: mean interval between throws [s]. period_sigma: its throw-to-throw std without
        the hesitations [s]. apex: mean apex height [m]. apex_sigma: its std [m].
    """

    id: int
    balls: int
    td_centre: np.ndarray
    td_sigma: float
    period: float
    period_sigma: float
    apex: float
    apex_sigma: float


def population_centre(cfg: Config) -> np.ndarray:
    """The population's preferred touchdown point (2,) [m]: ``td_centre`` or the area
    centroid of ``partner.targets``."""
    h = cfg.partner.human
    if h.td_centre is not None:
        return np.array(h.td_centre, dtype=float)
    p = np.array(cfg.partner.targets, dtype=float)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def _late_variance(h: HumanPartnerConfig) -> float:
    """Variance [s^2] the hesitations add to an interval."""
    lo, hi = h.late_delay
    p = h.late_probability
    m1 = 0.5 * (lo + hi)
    m2 = (hi**3 - lo**3) / (3.0 * (hi - lo)) if hi > lo else lo * lo
    return p * m2 - (p * m1) ** 2


def draw_participant(cfg: Config, participant: int, balls: int) -> Participant:
    """Participant ``participant``'s tendencies in the ``balls`` condition: the same person
    (touchdown preference, rhythm and height offsets) in every condition."""
    h = cfg.partner.human
    rng = np.random.default_rng([participant, 0x48554D41])  # the person, not the session
    k = condition_index(balls)
    offset = rng.normal(size=2) * h.td_between / math.sqrt(2.0)
    z_period, z_apex = rng.normal(size=2)
    period = max(PERIOD_MIN, h.period[k] + z_period * h.period_between[k])
    hand_z = cfg.throw.target[2]
    apex = max(hand_z + APEX_MIN_ABOVE_HAND, h.apex[k] + z_apex * h.apex_between[k])
    within = h.period_within[k]
    jitter = math.sqrt(max(within**2 - _late_variance(h), (0.25 * within) ** 2))
    return Participant(participant, balls, population_centre(cfg) + offset,
                       h.td_rms[k] / math.sqrt(2.0), period, jitter, apex, h.apex_within[k])


class HumanPartner(ScriptedPartner):
    """A participant as the simulation's partner (the same interface as the scripted one;
    see the module documentation). ``rng``: the session's throw-to-throw draws."""

    def __init__(self, cfg: Config, rng: np.random.Generator, balls: int,
                 participant: int | None = None, t_first: float = 1.0) -> None:
        self.person = draw_participant(cfg, cfg.partner.participant if participant is None
                                       else participant, balls)
        super().__init__(cfg, rng, 1.0 / self.person.period, t_first)
        self.human = cfg.partner.human
        self.catch_point = self.origin  # where the robot aims (throw.target)
        self.origin = self.origin + np.array(self.human.release_offset)  # the throwing hand
        self.hand_speed = self.human.hand_speed
        self.fresh_balls = False
        self._waiting = False  # a throw was due with an empty hand
        self.caught_at: dict[int, float] = {}

    def spot(self, k: int) -> np.ndarray:
        """Where the k-th held ball waits (3,) [m]: k = 0 in the throwing hand, the others in
        a row from it toward the catching hand (inside the partner's region, where the
        tracker expects a held ball)."""
        toward = self.catch_point - self.origin
        n = float(np.linalg.norm(toward))
        if k == 0 or n == 0.0:
            return super().spot(k)
        return self.origin + toward * (SPOT_SPACING * k / n)

    def receive(self, ball: int, t: float | None = None) -> None:
        """A ball arrives in the hand at time ``t`` [s] (None: at the start)."""
        super().receive(ball)
        if t is not None:
            self.caught_at[ball] = t
            if self._waiting:  # the throw that was due goes when this ball can be thrown
                self.next_time = max(self.next_time, t + self.human.min_dwell)
                self._waiting = False

    def due(self, t: float) -> bool:
        if t < self.next_time:
            return False
        if not self.hand:
            self._waiting = True
            return False
        ball = self.hand[0]
        ready = self.caught_at.get(ball, -math.inf) + self.human.min_dwell
        if t < ready:
            self.next_time = ready
            return False
        return True

    def interval(self) -> float:
        """The time to the next throw [s]: the rhythm, its jitter, sometimes a hesitation."""
        p, h = self.person, self.human
        gap = p.period + self.rng.normal() * p.period_sigma
        if self.rng.random() < h.late_probability:
            lo, hi = h.late_delay
            gap += float(self.rng.uniform(lo, hi))
        return max(gap, 0.5 * p.period)

    def throw(self, t: float, fresh: int | None = None) -> PartnerThrow | None:
        """Throw the first ball of the hand at ``t`` [s] toward the participant's aim (never a
        fresh ball: ``fresh`` is ignored); None with an empty hand."""
        if not self.hand:
            self._waiting = True
            return None
        p = self.person
        self.next_time = t + self.interval()
        ball = self.hand.pop(0)
        self.caught_at.pop(ball, None)
        xy = p.td_centre + self.rng.normal(size=2) * p.td_sigma
        target = np.array([xy[0], xy[1], self.plane_z])
        apex = max(self.origin[2] + APEX_MIN_ABOVE_HAND, p.apex + self.rng.normal() * p.apex_sigma)
        flight = flight_time_for_apex(float(self.origin[2]), apex, self.plane_z)
        v0 = aim(self.origin, target, flight, self.drag_k)
        out = PartnerThrow(self.throws, float(t), ball, self.origin.copy(), v0, target,
                           float(t) + flight)
        self.throws += 1
        return out

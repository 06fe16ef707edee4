"""The scripted partner of the simulation (paper IV-B): an open-loop thrower with a schedule.

- **Schedule.** Throws toward the robot come at a mean frequency ``f`` [Hz]; each interval is
  ``1 / f`` plus zero-mean Gaussian noise of standard deviation ``partner.timing_sigma``, clipped
  to three standard deviations by resampling (and never below one physics step).
- **Throws.** Each throw starts at the robot's nominal throw target (``throw.target``: where the
  partner's hand is) with the ball on an exact path, under the simulation's own physics
  (gravity and the balls' quadratic drag), to a touchdown target on the catch plane drawn
  uniformly from the robot's workspace polygon, in ``throw.flight_time``: the flight time that
  the robot's throws use too, so both reach the same apex height.
- **Open loop.** The partner keeps its schedule whatever the robot does. A ball that the robot
  throws into the partner's region is caught (the simulation tells the partner with
  :meth:`ScriptedPartner.receive`) and thrown again later; when the partner's hand is empty, a
  fresh ball enters it, so the schedule never stalls.

The partner holds its balls in a row of spots next to the throw point; the ball to be thrown
next sits at the throw point itself. Spots are assigned in the order the balls arrived.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.config.schema import Config
from juggle.tracking.synthetic import aim, point_in_workspace

HAND_SPEED = 0.6  # [m/s] how fast the partner moves a held ball to its spot
SPOT_SPACING = 0.09  # [m] between held balls (68 mm balls, a little air between them)
SPOTS_PER_ROW = 3


@dataclass(frozen=True)
class PartnerThrow:
    """One throw toward the robot.

    Attributes:
        index: 0, 1, ... in throw order. t: takeoff time [s]. ball: the ball (pool index).
        origin: (3,) takeoff position [m]. velocity: (3,) takeoff velocity [m/s].
        target: (3,) touchdown target on the catch plane [m]. t_target: when it gets there [s].
    """

    index: int
    t: float
    ball: int
    origin: np.ndarray
    velocity: np.ndarray
    target: np.ndarray
    t_target: float


def make_partner(cfg: Config, rng: np.random.Generator, balls: int,
                 frequency: float | None = None) -> ScriptedPartner:
    """The partner of ``partner.model``: scripted at ``frequency`` [Hz] (default
    :func:`default_frequency`), or a human-like participant (``partner.participant``; their
    own rhythm, ``frequency`` is not used)."""
    if cfg.partner.model == "human":
        from juggle.sim.human import HumanPartner

        return HumanPartner(cfg, rng, balls)
    return ScriptedPartner(cfg, rng, default_frequency(cfg, balls) if frequency is None
                           else frequency)


def protocol(cfg: Config) -> tuple[int, int] | None:
    """(balls, attempts) of the trial protocol of ``study.condition``, None without one."""
    c = cfg.study.condition
    return None if c is None else (c, cfg.study.attempts[c - 1])


def default_frequency(cfg: Config, balls: int | None = None) -> float:
    """Throws toward the robot per second: ``partner.frequency`` or balls / cycle time [Hz]."""
    if cfg.partner.frequency is not None:
        return cfg.partner.frequency
    return (cfg.balls.count if balls is None else balls) / cfg.partner.cycle_time


def throw_interval(rng: np.random.Generator, frequency: float, sigma: float,
                   floor: float = 1e-3) -> float:
    """One interval between throws [s]: ``1 / frequency`` plus N(0, sigma^2) noise, redrawn while
    the noise exceeds 3 sigma or the interval would be shorter than ``floor``."""
    mean = 1.0 / frequency
    while True:
        noise = rng.normal(0.0, sigma) if sigma > 0.0 else 0.0
        if abs(noise) <= 3.0 * sigma and mean + noise >= floor:
            return mean + noise


class ScriptedPartner:
    """The partner's schedule and hand; pure logic, the simulation moves the balls."""

    def __init__(self, cfg: Config, rng: np.random.Generator, frequency: float,
                 t_first: float = 1.0) -> None:
        """``t_first`` [s]: the first throw's time (the tracker needs a moment to see the balls
        in the hand)."""
        self.cfg = cfg
        self.rng = rng
        self.frequency = frequency
        self.origin = np.array(cfg.throw.target, dtype=float)
        self.plane_z = cfg.catch.plane_z
        self.flight_time = cfg.throw.flight_time
        self.drag_k = cfg.balls.drag_k
        self.workspace = np.array(cfg.partner.targets, dtype=float)  # where it aims
        self.hand: list[int] = []  # balls held, the next to be thrown first
        self.next_time = t_first
        self.throws = 0

    fresh_balls = True  # an empty hand gets a fresh ball, so that the schedule never stalls
    hand_speed = HAND_SPEED  # [m/s] how fast a held ball glides to its spot

    def receive(self, ball: int, t: float | None = None) -> None:
        """A ball arrives in the partner's hand at ``t`` [s] (caught from the robot, or a
        fresh one; the scripted partner does not need the time)."""
        if ball not in self.hand:
            self.hand.append(ball)

    def due(self, t: float) -> bool:
        """True when the next throw is due at time ``t`` [s]."""
        return t >= self.next_time

    def throw(self, t: float, fresh: int | None = None) -> PartnerThrow | None:
        """Throw the next ball at time ``t`` [s] and schedule the one after.

        With an empty hand the partner throws ``fresh`` (a ball the simulation hands it); with
        neither, it returns None and the schedule moves on (counted by the caller).
        """
        if not self.hand and fresh is not None:
            self.hand.append(fresh)
        self.next_time += throw_interval(self.rng, self.frequency, self.cfg.partner.timing_sigma)
        if not self.hand:
            return None
        ball = self.hand.pop(0)
        xy = point_in_workspace(self.rng, self.workspace)
        target = np.array([xy[0], xy[1], self.plane_z])
        v0 = aim(self.origin, target, self.flight_time, self.drag_k)
        out = PartnerThrow(self.throws, float(t), ball, self.origin.copy(), v0, target,
                           float(t) + self.flight_time)
        self.throws += 1
        return out

    def spot(self, k: int) -> np.ndarray:
        """Where the k-th held ball waits (3,) [m]: k = 0 at the throw point, the others in rows
        beside it (away from the robot)."""
        if k == 0:
            return self.origin.copy()
        row, col = divmod(k - 1, SPOTS_PER_ROW)
        return self.origin + np.array([SPOT_SPACING * row, SPOT_SPACING * (col + 1), 0.0])

    def spots(self) -> dict[int, np.ndarray]:
        """Target spot of every held ball, by ball."""
        return {ball: self.spot(k) for k, ball in enumerate(self.hand)}

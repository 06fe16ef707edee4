"""Per-ball coordination phases and the geometric rules that move a ball between them.

The phases of the paper (III-C): Held by Human, Flight to Robot, Held by Robot, Flight to Human
and Fell to Ground. A ball is held when it is inside the partner's bounding region or close to
the robot's funnel; it leaves a hold only beyond a hysteresis margin. The rules are a pure
function of the filtered position and velocity, so the tracker, the simulation and replays
share them.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np

Vec3: TypeAlias = Sequence[float] | np.ndarray  # three floats, a list or an array


class Phase(enum.Enum):
    """Where a ball is in the juggling cycle."""

    HELD_BY_HUMAN = "held_by_human"
    FLIGHT_TO_ROBOT = "flight_to_robot"
    HELD_BY_ROBOT = "held_by_robot"
    FLIGHT_TO_HUMAN = "flight_to_human"
    FELL_TO_GROUND = "fell_to_ground"

    @property
    def in_flight(self) -> bool:
        """True for the two flight phases (the Kalman filter's ballistic model)."""
        return self in (Phase.FLIGHT_TO_ROBOT, Phase.FLIGHT_TO_HUMAN)


@dataclass(frozen=True)
class PhaseGeometry:
    """The regions and thresholds of the phase rules (lengths [m], speed [m/s]).

    Attributes:
        partner_min, partner_max: (3,) corners of the partner's bounding box.
        partner_margin: a held ball leaves the partner only this far outside the box.
        robot_radius: closer than this to the funnel origin the robot holds the ball.
        robot_hysteresis: it lets go only beyond robot_radius + this.
        floor_z: below this the ball has fallen. min_speed: a new track slower than this and
        outside both holds lies on something: out of play.
        min_return_time: [s] a ball thrown toward the robot is back in the partner's hand
        uncaught only after this long in flight: sooner, the release was seen during the
        throw's windup (the hand still carries the ball on), not a ball that came back.
    """

    partner_min: np.ndarray
    partner_max: np.ndarray
    partner_margin: float
    robot_radius: float
    robot_hysteresis: float
    floor_z: float
    min_speed: float
    min_return_time: float = 0.25

    @property
    def partner_centre(self) -> np.ndarray:
        """Centre (3,) of the partner box [m]."""
        return 0.5 * (self.partner_min + self.partner_max)

    def __post_init__(self) -> None:
        # plain floats: the rules run for every ball in every frame
        object.__setattr__(self, "_lo", [float(v) for v in self.partner_min])
        object.__setattr__(self, "_hi", [float(v) for v in self.partner_max])

    def in_partner(self, p: Vec3, margin: float = 0.0) -> bool:
        """True if ``p`` lies in the partner box grown by ``margin``."""
        x, y, z = float(p[0]), float(p[1]), float(p[2])
        lo, hi = self._lo, self._hi  # type: ignore[attr-defined]
        return (lo[0] - margin <= x <= hi[0] + margin and lo[1] - margin <= y <= hi[1] + margin
                and lo[2] - margin <= z <= hi[2] + margin)

    def near_robot(self, p: Vec3, funnel: Vec3 | None, extra: float = 0.0) -> bool:
        """True if ``p`` is within ``robot_radius + extra`` of the funnel origin (if known)."""
        if funnel is None:
            return False
        dx, dy, dz = (float(p[0] - funnel[0]), float(p[1] - funnel[1]), float(p[2] - funnel[2]))
        return dx * dx + dy * dy + dz * dz < (self.robot_radius + extra) ** 2


def initial_phase(p: np.ndarray, v: np.ndarray, funnel: np.ndarray | None,
                  geo: PhaseGeometry) -> Phase:
    """The phase of a ball seen for the first time at position ``p`` with velocity ``v``."""
    if p[2] < geo.floor_z:
        return Phase.FELL_TO_GROUND
    if geo.in_partner(p):
        return Phase.HELD_BY_HUMAN
    if geo.near_robot(p, funnel):
        return Phase.HELD_BY_ROBOT
    if float(np.linalg.norm(v)) < geo.min_speed:
        return Phase.FELL_TO_GROUND  # resting somewhere outside both hands: out of play
    toward_partner = geo.partner_centre - p
    if float(v[:2] @ toward_partner[:2]) > 0.0:
        return Phase.FLIGHT_TO_HUMAN
    return Phase.FLIGHT_TO_ROBOT


def next_phase(phase: Phase, p: Vec3, v: Vec3, funnel: Vec3 | None,
               geo: PhaseGeometry, in_phase: float = math.inf) -> Phase:
    """The phase after observing the ball at filtered position ``p`` (3,) [m] and velocity
    ``v`` (3,) [m/s], ``in_phase`` [s] after it entered ``phase``."""
    if phase is Phase.FELL_TO_GROUND:
        if p[2] >= geo.floor_z and geo.in_partner(p):
            return Phase.HELD_BY_HUMAN  # picked up again
        return phase
    if p[2] < geo.floor_z:
        return Phase.FELL_TO_GROUND
    if phase is Phase.HELD_BY_HUMAN:
        return phase if geo.in_partner(p, geo.partner_margin) else Phase.FLIGHT_TO_ROBOT
    if phase is Phase.FLIGHT_TO_ROBOT:
        if geo.near_robot(p, funnel):
            return Phase.HELD_BY_ROBOT
        if geo.in_partner(p) and in_phase >= geo.min_return_time:
            c = geo.partner_centre
            if float(v[0]) * (float(c[0]) - float(p[0])) + float(v[1]) * (
                    float(c[1]) - float(p[1])) > 0.0:
                return Phase.HELD_BY_HUMAN  # came back to the partner, not caught by the robot
        return phase
    if phase is Phase.HELD_BY_ROBOT:
        if funnel is None or geo.near_robot(p, funnel, geo.robot_hysteresis):
            return phase  # without a funnel position nothing says the ball left
        return Phase.FLIGHT_TO_HUMAN
    # FLIGHT_TO_HUMAN
    return Phase.HELD_BY_HUMAN if geo.in_partner(p) else phase

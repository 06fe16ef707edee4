"""The partner's and the user study's settings: ``partner`` (scripted or human-like, with the
human-like population in ``partner.human``) and ``study`` (the trial protocol).

Part of the schema (:mod:`juggle.config.schema`, which assembles every section).
"""

from __future__ import annotations

from dataclasses import dataclass

from juggle.config import fields
from juggle.config.fields import ConfigError, join_key, require_below, section, setting


@dataclass(frozen=True)
class HumanPartnerConfig:
    """The human-like partner's population (``partner.model: human``), fitted to the paper's
    Table II ("± std across 8 participants"): per condition (1, 2, 3 balls; more balls use the
    3-ball values) the averaged rows give the participants' mean and, as ±, the spread of
    their means (between participants); the pooled rows' std of all throws gives, through
    pooled^2 = between^2 + within^2, a participant's own throw-to-throw spread."""

    period: tuple[float, ...] = setting(
        (2.4, 1.95, 1.22), "Mean interval between throws toward the robot per condition [s] "
        "(Table II averaged: 2 balls 1.95, 3 balls 1.22; 1 ball: not in the paper, one catch "
        "and return cycle with a short dwell, assumed).", length=3,
    )
    period_between: tuple[float, ...] = setting(
        (0.2, 0.2, 0.10), "Std of the participants' mean intervals [s] (Table II averaged: "
        "0.2, 0.10; 1 ball assumed as 2).", length=3,
    )
    period_within: tuple[float, ...] = setting(
        (0.335, 0.335, 0.335), "A participant's own std of the interval [s], hesitations "
        "included: sqrt(pooled^2 - averaged^2) of Table II (2 balls: 0.39 and 0.2; 3 balls: "
        "0.35 and 0.10; both 0.335; 1 ball assumed the same).", length=3,
    )
    apex: tuple[float, ...] = setting(
        (1.96, 2.02, 2.13), "Mean apex height per condition [m] (Table II averaged).",
        length=3,
    )
    apex_between: tuple[float, ...] = setting(
        (0.15, 0.19, 0.18), "Std of the participants' mean apex heights [m] (Table II "
        "averaged).", length=3,
    )
    apex_within: tuple[float, ...] = setting(
        (0.248, 0.245, 0.240), "A participant's own std of the apex height [m]: "
        "sqrt(pooled^2 - averaged^2) of Table II (0.29/0.15, 0.31/0.19, 0.30/0.18).", length=3,
    )
    td_rms: tuple[float, ...] = setting(
        (0.184, 0.199, 0.240), "A participant's touchdown variability per condition: RMS "
        "distance of the touchdowns from their mean [m] (Table II averaged).", length=3,
    )
    td_between: float = setting(
        0.065, "RMS distance of the participants' preferred touchdown points from the "
        "population's [m]: sqrt(pooled^2 - averaged^2) of Table II (0.070, 0.070, 0.054).",
        ge=0,
    )
    td_centre: tuple[float, ...] | None = setting(
        None, "The population's preferred touchdown point (x, y) [m]; null: the centroid of "
        "partner.targets (the paper gives no figure).", length=2,
    )
    late_probability: float = setting(
        0.03, "Probability that a throw comes late (a hesitation; assumed, the paper reports "
        "none), by late_delay.", ge=0, le=1,
    )
    late_delay: tuple[float, ...] = setting(
        (0.2, 0.5), "A late throw's extra delay, uniform in [lo, hi] [s].", length=2,
    )
    min_dwell: float = setting(
        0.25, "The least time between catching a ball and throwing it [s]: a partner whose "
        "hand is empty when a throw is due waits for the robot's ball (assumed).", gt=0,
    )
    release_offset: tuple[float, ...] = setting(
        (-0.12, 0.22, 0.0), "Where the partner throws from, relative to where it catches "
        "(throw.target, the robot's aim) [m]: the other hand, 0.25 m across the line of "
        "throw. The paper: partners 'reduce collision risk by establishing spatial "
        "conventions for where to throw from and where to throw to'; the distance is "
        "assumed (a juggler's hands). (0, 0, 0): catch and throw at one point, where a new "
        "throw meets the robot's ball coming down.", length=3,
    )
    hand_speed: float = setting(
        1.5, "How fast the partner carries a caught ball to the throwing hand [m/s] "
        "(assumed: 0.25 m in well under min_dwell).", gt=0,
    )


@dataclass(frozen=True)
class PartnerConfig:
    """The human partner of the simulation: scripted (the ablations) or human-like."""

    model: str = setting(
        "scripted", "scripted: the paper's simulated partner (a fixed rhythm, targets uniform "
        "over the workspace, apex of throw.flight_time); human: a participant drawn from "
        "partner.human (per-participant tendencies and throw-to-throw noise, Table II).",
        choices=("scripted", "human"),
    )
    participant: int = setting(
        1, "Which participant of the human-like population (the seed of their tendencies; "
        "`--participant ID`).", ge=1,
    )
    human: HumanPartnerConfig = section(HumanPartnerConfig, "The human-like partner.")
    targets: tuple[tuple[float, ...], ...] = setting(
        ((0.20, -0.40), (0.50, -0.45), (0.68, -0.25), (0.68, 0.25), (0.50, 0.42), (0.20, 0.38)),
        "Where the partners aim on the catch plane: a convex polygon of (x, y) vertices [m], "
        "counter-clockwise. The scripted partner draws its targets uniformly from it (the "
        "paper's simulation: 'sampled uniformly from the robot's reachable workspace'), the "
        "human-like population's preferred point is its centroid. catch.workspace's polygon "
        "until 2026-12-21, kept so that the ablations and the population stay as measured.",
        min_length=3,
    )

    frequency: float | None = setting(
        None, "Throws toward the robot per second [Hz]; null: balls.count / cycle_time.", gt=0
    )
    cycle_time: float = setting(
        3.66, "Time one ball takes for a full cycle (two flights and two dwells) [s]; sets the "
        "default frequency balls / cycle_time. 3.66 s: the paper's human partners threw a "
        "3-ball pattern every 1.22 s (Table II), 0.82 Hz.", gt=0
    )
    timing_sigma: float = setting(
        0.05, "Standard deviation of the interval between throws [s] (clipped at 3 sigma).", ge=0
    )
    region_min: tuple[float, ...] = setting(
        (1.05, 0.45, 0.60), "Partner's bounding region (where the hands are), lower corner "
        "[m].", length=3
    )
    region_max: tuple[float, ...] = setting(
        (1.60, 1.00, 1.50), "Partner's bounding region, upper corner [m].", length=3
    )

    def validate(self, prefix: str) -> None:
        require_below(
            self.region_min, self.region_max, join_key(prefix, "region_min"),
            join_key(prefix, "region_max")
        )
        fields.check_polygon(join_key(prefix, "targets"), self.targets)


@dataclass(frozen=True)
class StudyConfig:
    """The paper's trial protocol (section IV-A): per condition (1, 2, 3 balls) a fixed number
    of attempts, an attempt runs until a drop (with one ball: one catch-and-return cycle), the
    first ones discarded as warm-up."""

    condition: int | None = setting(
        None, "Run the protocol of this condition (1, 2 or 3 balls; sets the number of balls; "
        "`--condition`); null: a plain session of sim.throws throws.", ge=1, le=3,
    )
    attempts: tuple[int, ...] = setting(
        (50, 20, 50), "Attempts per condition, 1, 2 and 3 balls (the paper: 50, 20, 50).",
        length=3,
    )
    discard: int = setting(
        10, "The first attempts of each condition that are not scored (the paper: 10).", ge=0,
    )
    pause: float = setting(
        1.0, "After a drop, once no ball is in play, this long until the partner starts the "
        "next attempt with all balls in hand [s].", ge=0,
    )

    def validate(self, prefix: str) -> None:
        for i, n in enumerate(self.attempts):
            if n < 1:
                raise ConfigError(f"{join_key(prefix, 'attempts')}[{i}] = {n}: must be >= 1")

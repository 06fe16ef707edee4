"""The planner's settings: ``planner`` (the catch-and-throw problem, the solver, the plan library
and the online replanning policy) and ``plan`` (the one instance ``juggle plan`` solves).

Part of the schema (:mod:`juggle.config.schema`, which assembles every section).
"""

from __future__ import annotations

from dataclasses import dataclass

from juggle.config.fields import ConfigError, join_key, setting


@dataclass(frozen=True)
class PlannerConfig:
    """Catch-and-throw trajectory optimisation (sequential QP over a multiple-shooting grid)."""

    rate_hz: float = setting(20.0, "Maximum replanning rate during the vacant phase [Hz] "
                             "(paper: up to about 20 Hz).", gt=0)
    n_approach: int = setting(12, "Intervals from the start to the catch.", ge=2, le=60)
    n_carry: int = setting(8, "Intervals from the catch to the release.", ge=2, le=60)
    n_recovery: int = setting(10, "Intervals from the release to rest.", ge=3, le=60)
    n_cone: int = setting(4, "Of these, intervals in the clean-release window.", ge=1, le=10)
    carry_time: float = setting(0.4, "Catch to release [s] (the public code: 0.4 s).",
                                gt=0.05, le=2.0)
    carry_min: float | None = setting(
        None, "Adaptive carry: a catch carries only as long as leaves the next ball in flight "
        "planner.next_approach of approach after the follow-through, but at least this [s] "
        "(juggle.planning.carry); null: every catch carries carry_time, as in the paper.",
        gt=0.05, le=2.0,
    )
    next_approach: float = setting(
        0.35, "Adaptive carry: the approach time left to the next ball after the "
        "follow-through [s].", gt=0, le=2.0,
    )
    beat_cycle: bool = setting(
        True, "The catch cycle fits the partner's beat: where the partner's period between "
        "throws (juggle.tracking.rhythm) is shorter than carry_time + follow_through + "
        "next_approach, the carry and the follow-through shrink in proportion (the carry to "
        "no less than beat_carry_min, the follow-through to no less than cone_time + 0.02 s); "
        "false: they stay fixed, as in the paper.",
    )
    beat_carry_min: float = setting(
        0.2, "The shortest carry the beat cycle takes [s] (planner.beat_cycle).", gt=0.05,
        le=2.0,
    )
    recovery_time: float = setting(0.6, "Release to rest at robot.rest_q [s].", gt=0.1, le=3.0)
    cone_time: float = setting(
        0.1, "Clean-release window epsilon [s]: the ball must stay in the funnel's cone this "
        "long after release (0.1 s: until it is out of the funnel; after 0.06 s a ball thrown "
        "from the rear of the workspace was still in it, and the funnel overtook it).",
        gt=0, le=0.3,
    )
    follow_through: float = setting(
        0.25, "After a release the plan runs at least this long before a new catch may replace "
        "its recovery [s]: the thrown ball must be out of the funnel first (at least "
        "cone_time).", gt=0, le=1.0,
    )
    cone_half_angle: float = setting(
        24.0, "Half opening angle of the release cone [deg]. The funnel's walls stand at 27 "
        "deg, and a ball centre on that cone touches them: a plan that uses the whole 27 deg "
        "cone (its pyramid's edges lie on it, and the rows hold at the window's knots only) "
        "grazes the wall. At 27 a third of the throws at 1.09 Hz touched it 60-85 ms after "
        "the release and flew 0.24 m/s off the plan; at 24, none of 33.",
        gt=0, lt=90,
    )
    cone_facets: int = setting(
        8, "The release cone is enforced as the pyramid of this many flat faces inscribed in "
        "it (flat faces have no curvature at the apex; 8 faces keep 22.4 of 24 deg).",
        ge=3, le=32,
    )
    catch_alignment: float = setting(
        25.0, "At the catch, the funnel axis must point within this angle of the direction the "
        "ball comes from [deg] (when the prediction gives the ball's velocity): a ball arriving "
        "far off the axis hits the rim. 90 switches it off.", gt=0, le=90,
    )
    release_separation: float = setting(
        5.0, "a_sep: at the knots of the clean-release window the ball rises out of the "
        "funnel, e_h . (ball - x) >= a_sep tau^2 / 2 [m/s^2]: the cone alone lets the funnel "
        "follow the ball within millimetres, and its recovery then swings into the ball that "
        "is still in the funnel (the throw falls short).", ge=0,
    )
    carry_acceleration: float = setting(
        3.0, "a_min: least acceleration along the funnel axis that keeps the ball seated "
        "during the carry [m/s^2] (relative to free fall).", ge=0,
    )
    jerk_weight: float = setting(
        0.002, "lambda: weight of |jerk|^2 against |acceleration|^2 in the cost [s^2].", ge=0
    )
    min_lead: float = setting(
        0.15, "A catch closer than this in time is not planned [s] (too late to reach).", gt=0
    )
    replan_min_move: float = setting(
        0.0, "A replan is skipped while the prediction is within this of the current plan's "
        "catch point [m] (and within planner.replan_min_delay of its catch time) and that "
        "plan met its tolerance (converged or real_time). 0: every prediction at "
        "planner.rate_hz replans, as in the paper.", ge=0, le=0.05,
    )
    replan_min_delay: float = setting(
        0.0, "... and within this of the current plan's catch time [s].", ge=0, le=0.05,
    )
    max_lead: float = setting(
        1.2, "A catch further ahead than this waits for a better prediction [s].", gt=0
    )
    latency: float = setting(
        0.01, "Replanning starts from the state the arm will have this much later [s]: when "
        "the new plan takes effect.", ge=0,
    )
    tolerance: float = setting(
        1e-6, "Converged when every constraint holds to this (m, m/s, m/s^2, rad, N m) ...",
        gt=0,
    )
    optimality_tolerance: float = setting(
        1e-5, "... and the last QP step predicts a cost change below this fraction of the "
        "cost.", gt=0, lt=1,
    )
    max_iterations: int = setting(80, "SQP iteration cap of a cold solve.", ge=1)
    max_iterations_warm: int = setting(
        3, "SQP iteration cap of a warm-started replan: one that needs more (its prediction "
        "moved by several cm) ends there with its last iterate if that passes the dense "
        "check, and the next replan goes on from it. The live planner's late plans were "
        "replans of 4-6 iterations; a lockstep session of 100 throws returned 94 % with a "
        "cap of 8, 3 and 2 alike.", ge=1)
    library: bool = setting(
        True, "Start new catches from a library of converged plans over the catch workspace "
        "(built once per robot model and settings, in parallel, and cached on disk: about "
        "150 plans, 20-40 s the first time): ~6 SQP iterations instead of a cold solve's "
        "15-20. false: every new catch is solved from the cold guess.",
    )
    library_spacing: float = setting(
        0.05, "Spacing of the plan library's lattice of catch points [m].", gt=0.005, le=0.5,
    )
    library_iterations: int = setting(
        10, "SQP iteration cap of a new catch started from the library; a start that gives "
        "no usable plan falls back to the cold guess.", ge=1,
    )
    max_step: float = setting(
        0.3, "Largest move of a B-spline control point in one SQP iteration of a new plan "
        "[rad] (a trust region: the first full steps from the cold guess are otherwise ~1 rad, "
        "and they decide which of the arm's redundant configurations the plan ends in; at 0.3 "
        "the SQP finds IPOPT's minimum or a better one on 98-100 % of the benchmark's "
        "instances, without it on 86-90 %). 0: no limit.", ge=0,
    )
    rti_tolerance: float = setting(
        0.01, "Real-time iterations: a warm-started replan stops after the first full SQP "
        "step that leaves no task constraint violated by more than this fraction of its "
        "typical magnitude (catch position 1 cm, speed 0.1 m/s, acceleration 1 m/s^2, landing "
        "point 1 cm, torque 10 N m: 0.01 is 0.1 mm, 1 mm/s, 0.01 m/s^2, ...) and the joint "
        "limits to planner.tolerance; from the previous plan that is one iteration when the "
        "prediction moved a few mm. 0: replans iterate to convergence like new plans.",
        ge=0, lt=1,
    )
    kernels: str = setting(
        "auto", "How the planner evaluates the funnel kinematics and the torques with their "
        "derivatives: compiled (C generated for the model, built once per machine with the "
        "system's C compiler and cached; about 20x faster), numpy (no compiler needed), or "
        "auto (compiled if it can be built, else numpy). Both give the same plans.",
        choices=("auto", "compiled", "numpy"),
    )

    avoid_collisions: bool = setting(
        True, "Collision-aware throwing (juggle.planning.avoidance): each throw takes the "
        "least change of its release time (planner.avoid_carry_window) and target "
        "(planner.avoid_target_tolerance) that keeps its ball clear of the other balls' "
        "predicted paths (in flight, and with planner.avoid_partner the partner's next "
        "throws); false: every throw is the nominal one, as in the paper.",
    )
    avoid_margin: float = setting(
        0.01, "Collision avoidance: clearance beyond the two balls' radii and their "
        "predictions' uncertainty [m].", ge=0, le=0.5,
    )
    avoid_sigmas: float = setting(
        2.0, "Collision avoidance: standard deviations of the predicted positions added to the "
        "clearance.", ge=0, le=10,
    )
    avoid_release_std: float = setting(
        0.01, "Collision avoidance: standard deviation of the robot's own ball's path [m] "
        "(release point and velocity as tracked, not as planned).", ge=0, le=0.5,
    )
    avoid_target_tolerance: float = setting(
        0.1, "Collision avoidance: how far from throw.target a throw may come down [m] (the "
        "partner's hand absorbs it; 0: the target stays).", ge=0, le=0.5,
    )
    avoid_carry_window: tuple[float, ...] = setting(
        (0.3, 0.5), "Collision avoidance: the carry times a throw may take instead of "
        "carry_time (min, max) [s].", length=2,
    )
    avoid_flight_band: float = setting(
        0.1, "Collision avoidance: where no throw of throw.flight_time keeps clear, one this "
        "much shorter or longer may [s] (0: the flight time stays).", ge=0, le=0.3,
    )
    avoid_partner: bool = setting(
        True, "Collision avoidance: also keep clear of the partner's next throws, predicted "
        "from its rhythm (juggle.tracking.rhythm).",
    )
    avoid_partner_std: float = setting(
        0.02, "Collision avoidance: standard deviation of a predicted partner throw's position "
        "[m]. Each predicted throw follows the paths of the throws the rhythm keeps; this "
        "covers the directions between them.", ge=0, le=0.5,
    )
    avoid_rethrow: bool = setting(
        True, "Collision avoidance: during the carry, a throw whose ball would meet a ball "
        "now tracked in flight (the partner's throw made after the catch was planned) is "
        "replanned from the arm's state, with the least change of release time, target and "
        "flight time that keeps clear (juggle.planning.online); it is taken only if it "
        "converges and holds every task constraint densely. false: the release happens as "
        "planned, as in the paper.",
    )

    def validate(self, prefix: str) -> None:
        lo, hi = self.avoid_carry_window
        if not (0.05 < lo <= self.carry_time <= hi <= 2.0):
            raise ConfigError(f"{join_key(prefix, 'avoid_carry_window')} = [{lo:g}, {hi:g}]: "
                              f"must hold {join_key(prefix, 'carry_time')} = "
                              f"{self.carry_time:g} within (0.05, 2] s")
        if self.n_cone >= self.n_recovery:
            raise ConfigError(f"{join_key(prefix, 'n_cone')} = {self.n_cone}: must be below "
                              f"{join_key(prefix, 'n_recovery')} = {self.n_recovery}")
        if self.cone_time >= self.recovery_time:
            raise ConfigError(f"{join_key(prefix, 'cone_time')} = {self.cone_time:g}: must be "
                              f"below {join_key(prefix, 'recovery_time')} = "
                              f"{self.recovery_time:g}")
        if self.follow_through < self.cone_time:
            raise ConfigError(f"{join_key(prefix, 'follow_through')} = {self.follow_through:g}: "
                              f"must be at least {join_key(prefix, 'cone_time')} = "
                              f"{self.cone_time:g}")
        if self.carry_min is not None and self.carry_min > self.carry_time:
            raise ConfigError(f"{join_key(prefix, 'carry_min')} = {self.carry_min:g}: must not "
                              f"exceed {join_key(prefix, 'carry_time')} = {self.carry_time:g}")
        if self.beat_carry_min > self.carry_time:
            raise ConfigError(f"{join_key(prefix, 'beat_carry_min')} = {self.beat_carry_min:g}: "
                              f"must not exceed {join_key(prefix, 'carry_time')} = "
                              f"{self.carry_time:g}")
        if self.min_lead >= self.max_lead:
            raise ConfigError(f"{join_key(prefix, 'min_lead')} = {self.min_lead:g}: must be below "
                              f"{join_key(prefix, 'max_lead')} = {self.max_lead:g}")


@dataclass(frozen=True)
class PlanConfig:
    """The one instance that ``juggle plan`` solves: a catch from rest."""

    catch: tuple[float, ...] = setting(
        (0.50, 0.05), "Touchdown point on the catch plane (x, y) [m].", length=2
    )
    lead: float = setting(0.65, "Time from the start (arm at rest) to the catch [s].", gt=0)

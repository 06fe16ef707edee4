"""The lockstep simulation: tracker, ball selection, planner and controller step with the physics.

One process, one loop, deterministic for a seed, as fast as the computer allows. Per physics
step (``sim.timestep``, 1 ms by default):

1. the scripted partner throws when its schedule says so and moves the balls it holds;
2. at every mocap frame (``mocap.rate_hz``) the simulated mocap exposes the balls; delivered
   frames go through the plausibility gate (:class:`~juggle.tracking.gate.MarkerGate`, as in
   the mocap process) and :class:`~juggle.tracking.tracker.Tracker` with the funnel position
   (from the arm's encoders, as on the real system), and the selected ball's touchdown
   prediction goes to :class:`~juggle.planning.online.OnlinePlanner`;
3. a new plan takes effect when its start time comes (``planner.latency`` after the
   prediction: the modelled compute time), or, with ``sim.measured_latency``, after the time the
   solve really took if that is longer (then the arm jumps to the new plan; counted as late);
4. at every control tick (``control.rate_hz``) the controller turns the active trajectory and
   the measured joint state into torques;
5. MuJoCo steps; quadratic air drag acts on the free balls; ground truth is updated.

Steps 1 and 5 are the physical world (:class:`~juggle.sim.world.World`), which runs alone in
the live simulation process too; the same library steps run in the live processes, only the
clock differs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from juggle.config.schema import Config
from juggle.control import Controller, ControllerSettings
from juggle.model.robot import RobotModel
from juggle.planning.avoidance import TrafficModel
from juggle.planning.carry import next_touchdown
from juggle.planning.library import attach_library
from juggle.planning.online import OnlinePlanner, Prediction
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings
from juggle.planning.schedule import PlanSchedule
from juggle.planning.trajectory import JointTrajectory
from juggle.runtime.records import MODES
from juggle.sim.log import SessionLog
from juggle.sim.mocap import SimMocap
from juggle.sim.partner import ScriptedPartner, default_frequency, protocol
from juggle.sim.scene import SceneModel
from juggle.sim.truth import CAUSES, SUCCESS, ThrowRecord
from juggle.sim.world import World
from juggle.study.agreement import agreement
from juggle.study.tables import session_from_attempts, truth_throws
from juggle.tracking.attempts import attempt_figures, scored, split_attempts
from juggle.tracking.events import PhaseEvent
from juggle.tracking.gate import MarkerGate
from juggle.tracking.metrics import cycles_of, expected_streak, streaks, trial_metrics
from juggle.tracking.phases import Phase
from juggle.tracking.selection import Workspace
from juggle.tracking.tracker import Tracker


@dataclass
class SessionSettings:
    """What to run: the number of balls, throws, frequency [Hz], seed and collisions; with
    ``attempts`` the trial protocol (that many attempts, ``throws`` not used)."""

    balls: int
    throws: int
    frequency: float
    seed: int
    collisions: bool
    attempts: int | None = None
    discard: int = 0  # the protocol's first attempts that are not scored

    @classmethod
    def from_config(cls, cfg: Config, balls: int | None = None, throws: int | None = None,
                    frequency: float | None = None, seed: int | None = None,
                    collisions: bool | None = None) -> SessionSettings:
        proto = protocol(cfg)
        n = (cfg.balls.count if proto is None else proto[0]) if balls is None else balls
        return cls(n, cfg.sim.throws if throws is None else throws,
                   default_frequency(cfg, n) if frequency is None else frequency,
                   cfg.sim.seed if seed is None else seed,
                   cfg.sim.collisions if collisions is None else collisions,
                   None if proto is None else proto[1],
                   0 if proto is None else cfg.study.discard)


@dataclass
class SessionResult:
    """A finished session: ground truth per throw, the tracker's events, statistics."""

    settings: SessionSettings
    records: list[ThrowRecord]
    events: list[PhaseEvent]
    sim_time: float
    wall_time: float
    planner: dict[str, Any]
    controller: dict[str, Any]
    tracker: dict[str, Any]
    partner_skipped: int = 0

    def summary(self) -> dict[str, Any]:
        """The session summary as a JSON-friendly dict (see ``juggle sim --json``)."""
        done = [r for r in self.records if r.outcome is not None]
        ok = [r.success for r in done]
        n = len(done)
        failures = {c: 0 for c in CAUSES}
        for r in done:
            if r.outcome != SUCCESS:
                failures[str(r.outcome)] = failures.get(str(r.outcome), 0) + 1
        tracked = trial_metrics(self.events).as_dict()
        s = self.settings
        extra = {} if s.attempts is None else {"protocol": self._protocol()}
        return extra | {
            "balls": s.balls, "frequency": round(s.frequency, 4), "seed": s.seed,
            "collisions_simulated": s.collisions,
            "collisions": sum(1 for r in done if r.collided),
            "avoidance": _avoidance(done) if self.planner.get("avoid") else None,
            "throws_to_robot": n,
            "throws_unresolved": len(self.records) - n,
            "robot_catches": sum(1 for r in done if r.caught),
            "robot_success_rate": _num(sum(ok) / n if n else math.nan),
            "cycle_success_rate": _num(sum(ok) / n if n else math.nan),
            "max_streak": max(streaks(ok), default=0),
            "expected_streak": _num(expected_streak(ok)),
            "failures": failures,
            "throw_metrics": tracked.get("throw_metrics"),
            "tracked": {k: v for k, v in tracked.items() if k != "throw_metrics"},
            "tracker_agreement": agreement([r.as_dict() for r in self.records],
                                           cycles_of(self.events)).as_dict(),
            "planner": self.planner,
            "controller": self.controller,
            "tracker": self.tracker,
            "partner_skipped_throws": self.partner_skipped,
            "sim_time": round(self.sim_time, 3),
            "wall_time": round(self.wall_time, 3),
            "speed_factor": round(self.sim_time / self.wall_time, 3) if self.wall_time > 0
            else None,
        }


    def _protocol(self) -> dict[str, Any]:
        """The trial protocol's Table I row, from the ground truth (the world's attempts) and
        from the tracker's view (its cycles split into attempts), over the scored attempts."""
        s = self.settings
        truth = session_from_attempts(0, s.balls, truth_throws(r.as_dict() for r in self.records),
                                      s.discard)
        seen = split_attempts(cycles_of(self.events), s.balls)
        return {"condition": s.balls, "attempts": s.attempts, "discard": s.discard,
                "truth": attempt_figures(truth.attempts),
                "tracked": attempt_figures(scored(seen, s.discard))}


def _avoidance(done: list[ThrowRecord]) -> dict[str, int]:
    """Collision avoidance over the decided throws (ground truth): throws whose plan moved the
    throw to keep clear (``moved``) and of them those that then met no ball (``avoided``);
    throws planned without a clear throw (``unclear``); throws that touched a ball
    (``suffered``, the summary's ``collisions``); throws whose plan took the funnel closer to
    another ball than the clearance (``funnel_close``, predicted)."""
    return {"moved": sum(r.moved for r in done),
            "avoided": sum(r.moved and not r.collided for r in done),
            "unclear": sum(r.slack is not None and r.slack < 0 for r in done),
            "suffered": sum(r.collided for r in done),
            "funnel_close": sum(r.funnel_slack is not None and r.funnel_slack < 0
                                for r in done)}


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else round(float(x), 6)


class Session:
    """One simulated juggling session; :meth:`run` plays it to the end."""

    def __init__(self, cfg: Config, robot: RobotModel, settings: SessionSettings,
                 frame_hook: Callable[[Session], Any] | None = None,
                 log: SessionLog | None = None) -> None:
        """``frame_hook`` is called after every physics step (video recording, viewers);
        ``log`` receives events and decided throws as they happen."""
        self.cfg = cfg
        self.settings = settings
        self.rng = np.random.default_rng(settings.seed)
        self.frame_hook: Callable[[Session], Any] | None = frame_hook
        self.log = log
        self.rec = None if log is None else log.series  # the time series (logging.series)
        rng_partner, rng_mocap = (np.random.default_rng(s) for s in
                                  self.rng.integers(0, 2**63, size=2))
        self.world = World(cfg, robot, settings.balls, settings.collisions, rng_partner,
                           settings.frequency, settings.throws, on_decided=self._decided,
                           attempts=settings.attempts)
        self.mocap = SimMocap(cfg, rng_mocap)
        self.gate = MarkerGate.from_config(cfg)
        self.tracker = Tracker.from_config(cfg)
        self.online = OnlinePlanner(Planner(robot, PlannerSettings.from_config(cfg)), cfg)
        self.traffic = TrafficModel.for_config(cfg)
        attach_library(self.online.planner, cfg)
        self.controller = Controller(robot, ControllerSettings.from_config(cfg))
        self.workspace = Workspace(np.array(cfg.catch.workspace))
        self.dt = cfg.sim.timestep
        self.control_every = max(1, round(1.0 / (cfg.control.rate_hz * self.dt)))
        self.events: list[PhaseEvent] = []
        self.active_traj: JointTrajectory | None = None
        self.plans: PlanSchedule[_Effect] = PlanSchedule()  # the live controller's rule
        self.late_plans = 0
        self.step_count = 0

    # ------------------------------------------------------------------ the world's parts
    # (read-only views for viewers, recorders and tests; the world owns them)
    @property
    def scene(self) -> SceneModel:
        return self.world.scene

    @property
    def model(self) -> Any:  # mujoco.MjModel
        return self.world.model

    @property
    def data(self) -> Any:  # mujoco.MjData
        return self.world.data

    @property
    def partner(self) -> ScriptedPartner:
        return self.world.partner

    @property
    def records(self) -> list[ThrowRecord]:
        return self.world.records

    @property
    def active(self) -> dict[int, ThrowRecord]:
        return self.world.active

    @property
    def where(self) -> np.ndarray:
        return self.world.where

    @property
    def partner_skipped(self) -> int:
        return self.world.partner_skipped

    def _decided(self, rec: ThrowRecord) -> None:
        if self.log is not None:
            self.log.throw(rec)
        if self.rec is not None:
            self.rec.throw(self.world.time, rec)

    # ------------------------------------------------------------------ the loop
    @property
    def done(self) -> bool:
        """All throws made, and every one decided or the settle time over
        (:meth:`World.finished <juggle.sim.world.World.finished>`)."""
        return self.world.finished()

    def run(self, progress: Callable[[int, int], None] | None = None,
            max_time: float | None = None) -> SessionResult:
        """Play until :attr:`done` (or ``max_time`` [s] of simulated time)."""
        start = time.perf_counter()
        shown = -1
        partner = self.world.partner
        while not self.done:
            if max_time is not None and self.world.time >= max_time:
                break
            self.step()
            if progress is None:
                continue
            if self.settings.attempts is not None:  # the protocol: attempts done of all
                done = self.world.attempt - (not self.world.attempt_over)
                if done != shown:
                    shown = done
                    progress(done, self.settings.attempts)
            elif partner.throws != shown:
                shown = partner.throws
                progress(shown, self.settings.throws)
        return self.result(time.perf_counter() - start)

    def step(self) -> None:
        """One physics step with everything that happens in it."""
        w = self.world
        t = w.time
        w.before_physics(t)
        rec = self.rec
        if self.mocap.due(t):
            visible = w.visible_positions()
            self.mocap.expose(t, visible)
            if rec is not None:
                rec.truth(t, visible)
        for frame in self.mocap.delivered(t):
            seq = 0 if rec is None else rec.frame(t, frame.t, frame.markers)
            self._track(t, frame.t, frame.markers, seq)
        self.plans.prune(t + 1e-9)
        effect = self.plans.at(t + 1e-9)
        if effect is not None:
            self.active_traj = effect.trajectory
        tick = self.step_count % self.control_every == 0
        if tick:
            q, qd = w.joint_state()
            cmd = self.controller.step(t, q, qd, t, self.active_traj)
            w.set_torque(cmd.tau)
            if rec is not None:
                rec.control(t, q, qd, cmd.tau, MODES.index(cmd.mode.value),
                            self.controller.stage.value, rec.seq["plans"])
        w.physics_step()
        if tick and rec is not None:
            rec.joints(w.time, *w.joint_state(), w.applied_torque())
        self.step_count += 1
        if self.frame_hook is not None:
            self.frame_hook(self)

    # ------------------------------------------------------------------ tracking, planning
    def _track(self, now: float, t_frame: float, markers: np.ndarray, frame_seq: int) -> None:
        markers = self.gate.filter(t_frame, markers)
        funnel = self.world.funnel_position()
        out = self.tracker.step(t_frame, markers, funnel)
        self.events.extend(out.events)
        if self.log is not None:
            for e in out.events:
                self.log.event(e)
        rec = self.rec
        balls_seq = 0
        if rec is not None:
            balls_seq = rec.tracks(now, out, frame_seq, funnel)
            for e in out.events:
                rec.event(now, e)
        self._label_predictions(out)
        prediction = None
        if out.selected is not None and out.selected_touchdown is not None:
            td = out.selected_touchdown
            next_t = None
            if self.cfg.planner.carry_min is not None:  # adaptive carry needs the next ball
                flying = [(b.id, b.position, b.velocity) for b in out.balls
                          if b.phase is Phase.FLIGHT_TO_ROBOT]
                next_t = next_touchdown(flying, out.selected, float(out.t),
                                        self.cfg.catch.plane_z, self.workspace)
            prediction = Prediction(out.selected, float(td.t), np.asarray(td.position),
                                    np.asarray(td.velocity), next_t)
        if self.traffic is not None:
            balls = [(b.id, b.phase, b.phase_since, b.position, b.velocity,
                      float(np.linalg.norm(b.position_std))) for b in out.balls]
            prediction = self.traffic.update(float(out.t), balls, prediction)
        decision = self.online.update(now, prediction)
        plan_id = 0 if rec is None else rec.seq["plans"]
        if decision.plan is not None and decision.plan.trajectory is not None:
            traj = decision.plan.trajectory
            effect = traj.t_start
            if self.cfg.sim.measured_latency:
                ready = now + decision.plan.stats.total_time
                if ready > effect:
                    self.late_plans += 1
                    effect = ready
            track = self.online.ball if decision.rethrow else out.selected
            if rec is not None:
                plan_id = rec.plan(now, traj, -1 if track is None else track, balls_seq,
                                   float(out.t), decision.plan.stats.total_time)
            self.plans.add(_Effect(effect, traj))
            ball = self._true_ball(out, track)
            active = self.world.active
            if ball is not None and ball in active:
                active[ball].planned = True
                if decision.slack is not None:
                    active[ball].slack = decision.slack
                    active[ball].moved = decision.moved
                    active[ball].funnel_slack = decision.funnel_slack
        if rec is not None:
            rec.decision(now, decision, prediction, balls_seq=balls_seq, t_frame=float(out.t),
                         latency=self.online.latency, plan_seq=plan_id)

    def _label_predictions(self, out) -> None:  # out: TrackerOutput
        for b in out.balls:
            if b.phase is not Phase.FLIGHT_TO_ROBOT or b.touchdown is None:
                continue
            ball = self.world.nearest(b.position)
            active = self.world.active
            if ball is None or ball not in active:
                continue
            x, y = float(b.touchdown.position[0]), float(b.touchdown.position[1])
            active[ball].predicted_outside = not self.workspace.contains(x, y)

    def _true_ball(self, out, track: int | None) -> int | None:  # out: TrackerOutput
        for b in out.balls:
            if b.id == track:
                return self.world.nearest(b.position)
        return None

    # ------------------------------------------------------------------ result
    def result(self, wall: float) -> SessionResult:
        st = self.online.stats
        times = np.array(st.solve_times) * 1e3
        planner = {
            "cold": st.cold, "warm": st.warm, "failed": st.failed,
            "skipped_rate": st.skipped_rate, "skipped_lead": st.skipped_lead,
            "skipped_small": st.skipped_small,
            "late": self.late_plans,
            "avoid": self.cfg.planner.avoid_collisions,
            "avoid_moved": st.avoid_moved, "avoid_unclear": st.avoid_unclear,
            "rethrown": st.rethrown, "rethrow_failed": st.rethrow_failed,
            "rethrow_unclear": st.rethrow_unclear,
            "solve_ms_p50": _num(float(np.percentile(times, 50))) if times.size else None,
            "solve_ms_p95": _num(float(np.percentile(times, 95))) if times.size else None,
        }
        cs = self.controller.stats
        controller = {k: v for k, v in vars(cs).items() if isinstance(v, int | float)}
        ts = self.tracker.stats
        tracker = {k: v for k, v in vars(ts).items() if isinstance(v, int)}
        g = self.gate.counts
        tracker |= {"gate_outside": g.outside, "gate_jump": g.jump,
                    "gate_nonfinite": g.nonfinite}
        w = self.world
        return SessionResult(self.settings, w.records, self.events, w.time, wall, planner,
                             controller, tracker, w.partner_skipped)


@dataclass(frozen=True)
class _Effect:
    """A plan and when it takes effect [s]: its start, or when its measured solve ended."""

    t_start: float
    trajectory: JointTrajectory


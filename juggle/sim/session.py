"""The lockstep simulation: tracker, ball selection, planner and controller step with the physics.

One process, one loop, deterministic for a seed, as fast as the computer allows. Per physics
step (``sim.timestep``, 1 ms by default):

1. the scripted partner throws when its schedule says so and moves the balls it holds;
2. at every mocap frame (``mocap.rate_hz``) the simulated mocap exposes the balls; delivered
   frames go through :class:`~juggle.tracking.tracker.Tracker` with the funnel position (from
   the arm's encoders, as on the real system), and the selected ball's touchdown prediction
   goes to :class:`~juggle.planning.online.OnlinePlanner`;
3. a new plan takes effect when its start time comes (``planner.latency`` after the
   prediction: the modelled compute time), or, with ``sim.measured_latency``, after the time the
   solve really took if that is longer (then the arm jumps to the new plan; counted as late);
4. at every control tick (``control.rate_hz``) the controller turns the active trajectory and
   the measured joint state into torques;
5. MuJoCo steps; quadratic air drag acts on the free balls; ground truth is updated.

The same library steps run in the live processes; only the clock differs.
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
from juggle.planning.online import OnlinePlanner, Prediction
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings
from juggle.planning.trajectory import JointTrajectory
from juggle.sim.log import SessionLog
from juggle.sim.mocap import SimMocap
from juggle.sim.partner import PartnerThrow, ScriptedPartner, default_frequency
from juggle.sim.scene import SceneModel, build_scene, park_position
from juggle.sim.truth import CAUSES, SUCCESS, ThrowRecord
from juggle.tracking.events import PhaseEvent
from juggle.tracking.metrics import expected_streak, streaks, trial_metrics
from juggle.tracking.phases import Phase
from juggle.tracking.selection import Workspace
from juggle.tracking.tracker import Tracker

PARKED, PARTNER, FREE = 0, 1, 2  # where a pool ball is
HAND_SPEED = 0.6  # [m/s] how fast the partner moves a held ball to its spot
FUNNEL_RADIUS = 0.05  # [m] a ball centre this close to the funnel origin sits in the funnel
FLOOR_CONTACT = 0.01  # [m] above its radius: a ball this low lies on the floor
PARK_DELAY = 0.5  # [s] a ball on the floor leaves play after this long
FRESH_LEAD = 0.5  # [s] a fresh ball enters an empty hand this long before the next throw,
# unless a ball the robot threw is on its way back
SPARE_BALLS = 3  # pool bodies beyond the balls in play: fresh balls for the partner
END_TAIL = 0.3  # [s] a session runs this long past its last decided throw
MATCH_RADIUS = 0.15  # [m] a track belongs to the nearest true ball within this distance


@dataclass
class SessionSettings:
    """What to run: the number of balls, throws, frequency [Hz], seed and collisions."""

    balls: int
    throws: int
    frequency: float
    seed: int
    collisions: bool

    @classmethod
    def from_config(cls, cfg: Config, balls: int | None = None, throws: int | None = None,
                    frequency: float | None = None, seed: int | None = None,
                    collisions: bool | None = None) -> SessionSettings:
        n = cfg.balls.count if balls is None else balls
        return cls(n, cfg.sim.throws if throws is None else throws,
                   default_frequency(cfg, n) if frequency is None else frequency,
                   cfg.sim.seed if seed is None else seed,
                   cfg.sim.collisions if collisions is None else collisions)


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
        return {
            "balls": s.balls, "frequency": round(s.frequency, 4), "seed": s.seed,
            "collisions": s.collisions,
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
            "planner": self.planner,
            "controller": self.controller,
            "tracker": self.tracker,
            "partner_skipped_throws": self.partner_skipped,
            "sim_time": round(self.sim_time, 3),
            "wall_time": round(self.wall_time, 3),
            "speed_factor": round(self.sim_time / self.wall_time, 3) if self.wall_time > 0
            else None,
        }


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else round(float(x), 6)


class Session:
    """One simulated juggling session; :meth:`run` plays it to the end."""

    def __init__(self, cfg: Config, robot: RobotModel, settings: SessionSettings,
                 frame_hook: Callable[[Session], Any] | None = None,
                 log: SessionLog | None = None) -> None:
        """``frame_hook`` is called after every physics step (video recording, viewers);
        ``log`` receives events and decided throws as they happen."""
        import mujoco

        self._mj = mujoco
        self.cfg = cfg
        self.settings = settings
        self.rng = np.random.default_rng(settings.seed)
        pool = settings.balls + SPARE_BALLS
        self.scene: SceneModel = build_scene(cfg, robot.path, pool, settings.collisions)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.frame_hook: Callable[[Session], Any] | None = frame_hook
        self.log = log
        rng_partner, rng_mocap = (np.random.default_rng(s) for s in
                                  self.rng.integers(0, 2**63, size=2))
        self.partner = ScriptedPartner(cfg, rng_partner, settings.frequency)
        self.mocap = SimMocap(cfg, rng_mocap)
        self.tracker = Tracker.from_config(cfg)
        self.online = OnlinePlanner(Planner(robot, PlannerSettings.from_config(cfg)), cfg)
        self.controller = Controller(robot, ControllerSettings.from_config(cfg))
        self.workspace = Workspace(np.array(cfg.catch.workspace))
        self.dt = cfg.sim.timestep
        self.control_every = max(1, round(1.0 / (cfg.control.rate_hz * self.dt)))
        self.drag_k = cfg.balls.drag_k
        self.ball_mass = cfg.balls.mass
        self.radius = cfg.balls.radius
        self._region = (tuple(cfg.partner.region_min), tuple(cfg.partner.region_max))
        self._spots: list[list[float]] = []
        self.where = np.full(pool, PARKED)
        self.on_floor_since = np.full(pool, np.nan)
        self.records: list[ThrowRecord] = []
        self.active: dict[int, ThrowRecord] = {}  # ball -> its open throw record
        self.events: list[PhaseEvent] = []
        self.active_traj: JointTrajectory | None = None
        self.pending: list[tuple[float, JointTrajectory]] = []
        self.late_plans = 0
        self.partner_skipped = 0
        self.step_count = 0
        self._setup()

    # ------------------------------------------------------------------ setup
    def _setup(self) -> None:
        d, sc = self.data, self.scene
        d.qpos[:4] = self.cfg.robot.rest_q
        for i in range(sc.n_balls):
            self._place(i, park_position(i), np.zeros(3))
        for i in range(self.settings.balls):
            self.partner.receive(i)
            self.where[i] = PARTNER
            self._place(i, self.partner.spot(len(self.partner.hand) - 1), np.zeros(3))
        self._mj.mj_forward(self.model, d)

    def _place(self, ball: int, pos: np.ndarray, vel: np.ndarray) -> None:
        a, v = self.scene.ball_qpos[ball], self.scene.ball_qvel[ball]
        self.data.qpos[a:a + 3] = pos
        self.data.qpos[a + 3:a + 7] = (1.0, 0.0, 0.0, 0.0)
        self.data.qvel[v:v + 3] = vel
        self.data.qvel[v + 3:v + 6] = 0.0

    def ball_position(self, ball: int) -> np.ndarray:
        a = self.scene.ball_qpos[ball]
        return self.data.qpos[a:a + 3].copy()

    def funnel_position(self) -> np.ndarray:
        return self.data.site_xpos[self.scene.funnel_site].copy()

    # ------------------------------------------------------------------ the loop
    @property
    def done(self) -> bool:
        """All throws made, and every one decided or the settle time over."""
        if self.partner.throws < self.settings.throws:
            return False
        last = self.records[-1].t if self.records else 0.0
        t = float(self.data.time)
        if any(r.outcome is None for r in self.records):
            return t > last + self.cfg.throw.flight_time * 2 + self.cfg.planner.carry_time + \
                self.cfg.sim.settle_time
        decided = max((r.t_end or 0.0 for r in self.records), default=0.0)
        return t >= decided + END_TAIL  # the tracker sees the last ball arrive too

    def run(self, progress: Callable[[int, int], None] | None = None,
            max_time: float | None = None) -> SessionResult:
        """Play until :attr:`done` (or ``max_time`` [s] of simulated time)."""
        start = time.perf_counter()
        shown = -1
        while not self.done:
            if max_time is not None and self.data.time >= max_time:
                break
            self.step()
            if progress is not None and self.partner.throws != shown:
                shown = self.partner.throws
                progress(shown, self.settings.throws)
        return self.result(time.perf_counter() - start)

    def step(self) -> None:
        """One physics step with everything that happens in it."""
        d = self.data
        t = float(d.time)
        if self.partner.throws < self.settings.throws and self.partner.due(t):
            self._partner_throw(t)
        self._move_held()
        if self.mocap.due(t):
            self._expose(t)
        for frame in self.mocap.delivered(t):
            self._track(t, frame.t, frame.markers)
        while self.pending and self.pending[0][0] <= t + 1e-9:
            self.active_traj = self.pending.pop(0)[1]
        if self.step_count % self.control_every == 0:
            cmd = self.controller.step(t, d.qpos[:4], d.qvel[:4], t, self.active_traj)
            d.ctrl[:4] = cmd.tau
        self._drag()
        self._mj.mj_step(self.model, d)
        self.step_count += 1
        self._truth(float(d.time))
        if self.frame_hook is not None:
            self.frame_hook(self)

    # ------------------------------------------------------------------ partner
    def _partner_throw(self, t: float) -> None:
        fresh = self._fresh_ball()
        throw = self.partner.throw(t, fresh)
        if throw is None:
            self.partner_skipped += 1
            return
        self._launch(throw)

    def _fresh_ball(self) -> int | None:
        if self.partner.hand:
            return None
        parked = np.flatnonzero(self.where == PARKED)
        return int(parked[0]) if parked.size else None

    def _launch(self, throw: PartnerThrow) -> None:
        b = throw.ball
        self.where[b] = FREE
        self.model.body_gravcomp[self.scene.ball_body[b]] = 0.0
        self._place(b, throw.origin, throw.velocity)
        rec = ThrowRecord(throw.index, throw.t, b, throw.target, throw.t_target)
        self.records.append(rec)
        self.active[b] = rec

    def _move_held(self) -> None:
        """Balls in the partner's hand glide to their spots; fresh balls fill an empty hand."""
        returning = any(r.t_left is not None for r in self.active.values())
        if (not self.partner.hand and not returning
                and self.partner.next_time - self.data.time <= FRESH_LEAD):
            fresh = self._fresh_ball()
            if fresh is not None:
                self.partner.receive(fresh)
                self.where[fresh] = PARTNER
                self._place(fresh, self.partner.spot(0), np.zeros(3))
        step = HAND_SPEED * self.dt
        qpos = self.data.qpos
        for k, ball in enumerate(self.partner.hand):
            spot = self._spot(k)
            a = int(self.scene.ball_qpos[ball])
            x, y, z = qpos[a:a + 3].tolist()
            gx, gy, gz = spot[0] - x, spot[1] - y, spot[2] - z
            dist = math.sqrt(gx * gx + gy * gy + gz * gz)
            if dist == 0.0:
                continue  # resting at its spot (gravity compensated, zero velocity)
            if dist <= step:
                self._place(ball, np.array(spot), np.zeros(3))
            else:
                f, v = step / dist, HAND_SPEED / dist
                self._place(ball, np.array([x + gx * f, y + gy * f, z + gz * f]),
                            np.array([gx * v, gy * v, gz * v]))

    def _spot(self, k: int) -> list[float]:
        """The partner's k-th hand spot as floats (cached)."""
        while len(self._spots) <= k:
            self._spots.append(self.partner.spot(len(self._spots)).tolist())
        return self._spots[k]

    # ------------------------------------------------------------------ sensing, tracking
    def _expose(self, t: float) -> None:
        visible = np.flatnonzero(self.where != PARKED)
        pos = np.array([self.ball_position(int(b)) for b in visible]).reshape(-1, 3)
        self.mocap.expose(t, pos)

    def _track(self, now: float, t_frame: float, markers: np.ndarray) -> None:
        out = self.tracker.step(t_frame, markers, self.funnel_position())
        self.events.extend(out.events)
        if self.log is not None:
            for e in out.events:
                self.log.event(e)
        self._label_predictions(out)
        prediction = None
        if out.selected is not None and out.selected_touchdown is not None:
            td = out.selected_touchdown
            prediction = Prediction(out.selected, float(td.t), np.asarray(td.position),
                                    np.asarray(td.velocity))
        decision = self.online.update(now, prediction)
        if decision.plan is not None and decision.plan.trajectory is not None:
            traj = decision.plan.trajectory
            effect = traj.t_start
            if self.cfg.sim.measured_latency:
                ready = now + decision.plan.stats.total_time
                if ready > effect:
                    self.late_plans += 1
                    effect = ready
            self.pending = [(effect, traj)]
            ball = self._true_ball(out, out.selected)
            if ball is not None and ball in self.active:
                self.active[ball].planned = True

    def _label_predictions(self, out) -> None:  # out: TrackerOutput
        for b in out.balls:
            if b.phase is not Phase.FLIGHT_TO_ROBOT or b.touchdown is None:
                continue
            ball = self._nearest(b.position)
            if ball is None or ball not in self.active:
                continue
            x, y = float(b.touchdown.position[0]), float(b.touchdown.position[1])
            self.active[ball].predicted_outside = not self.workspace.contains(x, y)

    def _true_ball(self, out, track: int | None) -> int | None:  # out: TrackerOutput
        for b in out.balls:
            if b.id == track:
                return self._nearest(b.position)
        return None

    def _nearest(self, p: np.ndarray) -> int | None:
        free = np.flatnonzero(self.where == FREE)
        if free.size == 0:
            return None
        pos = np.array([self.ball_position(int(b)) for b in free])
        dist = np.linalg.norm(pos - p, axis=1)
        k = int(np.argmin(dist))
        return int(free[k]) if dist[k] < MATCH_RADIUS else None

    # ------------------------------------------------------------------ physics helpers
    def _drag(self) -> None:
        xf = self.data.xfrc_applied
        for b in np.flatnonzero(self.where == FREE):
            v0 = self.scene.ball_qvel[b]
            v = self.data.qvel[v0:v0 + 3]
            xf[self.scene.ball_body[b], :3] = -self.ball_mass * self.drag_k * \
                float(np.linalg.norm(v)) * v

    def _truth(self, t: float) -> None:
        if self.scene.collisions:
            self._collisions()
        fx, fy, fz = self.data.site_xpos[self.scene.funnel_site].tolist()
        (lx, ly, lz), (hx, hy, hz) = self._region
        qpos, qvel = self.data.qpos, self.data.qvel
        r2 = FUNNEL_RADIUS * FUNNEL_RADIUS
        for b in np.flatnonzero(self.where == FREE).tolist():
            a = int(self.scene.ball_qpos[b])
            x, y, z = qpos[a:a + 3].tolist()
            rec = self.active.get(b)
            if rec is not None:
                dx, dy, dz = x - fx, y - fy, z - fz
                rec.in_funnel(t, dx * dx + dy * dy + dz * dz < r2)
            vz = float(qvel[int(self.scene.ball_qvel[b]) + 2])
            if lx <= x <= hx and ly <= y <= hy and lz <= z <= hz and vz < 0.0:
                if rec is not None:
                    rec.reached_partner(t)
                    self._decided(b, rec)
                self._to_partner(b)
                continue
            if z < self.radius + FLOOR_CONTACT or abs(x) > 10.0 or abs(y) > 10.0:
                if rec is not None:
                    rec.fell(t)
                    self._decided(b, rec)
                if math.isnan(self.on_floor_since[b]):
                    self.on_floor_since[b] = t
                elif t - self.on_floor_since[b] > PARK_DELAY:
                    self._park(b)
            else:
                self.on_floor_since[b] = np.nan

    def _decided(self, ball: int, rec: ThrowRecord) -> None:
        del self.active[ball]
        if self.log is not None:
            self.log.throw(rec)

    def _collisions(self) -> None:
        d = self.data
        n = d.ncon
        if n == 0:
            return
        geoms = self.scene.ball_geom
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        both = np.isin(g1, geoms) & np.isin(g2, geoms)
        if not both.any():
            return
        index = {int(g): i for i, g in enumerate(geoms)}
        for a, b in zip(g1[both], g2[both], strict=True):
            for g in (int(a), int(b)):
                rec = self.active.get(index[g])
                if rec is not None:
                    rec.collided = True

    def _to_partner(self, b: int) -> None:
        self.where[b] = PARTNER
        self.model.body_gravcomp[self.scene.ball_body[b]] = 1.0
        self.data.xfrc_applied[self.scene.ball_body[b], :] = 0.0
        self._place(b, self.ball_position(b), np.zeros(3))
        self.partner.receive(b)

    def _park(self, b: int) -> None:
        self.where[b] = PARKED
        self.model.body_gravcomp[self.scene.ball_body[b]] = 1.0
        self.data.xfrc_applied[self.scene.ball_body[b], :] = 0.0
        self._place(b, park_position(b), np.zeros(3))
        self.on_floor_since[b] = np.nan

    # ------------------------------------------------------------------ result
    def result(self, wall: float) -> SessionResult:
        st = self.online.stats
        times = np.array(st.solve_times) * 1e3
        planner = {
            "cold": st.cold, "warm": st.warm, "failed": st.failed,
            "skipped_rate": st.skipped_rate, "skipped_lead": st.skipped_lead,
            "late": self.late_plans,
            "solve_ms_p50": _num(float(np.percentile(times, 50))) if times.size else None,
            "solve_ms_p95": _num(float(np.percentile(times, 95))) if times.size else None,
        }
        cs = self.controller.stats
        controller = {k: v for k, v in vars(cs).items() if isinstance(v, int | float)}
        ts = self.tracker.stats
        tracker = {k: v for k, v in vars(ts).items() if isinstance(v, int)}
        return SessionResult(self.settings, self.records, self.events, float(self.data.time),
                             wall, planner, controller, tracker, self.partner_skipped)

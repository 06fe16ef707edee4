"""The simulated physical world: the arm, the ball pool, the scripted partner, ground truth.

Everything that exists in the MuJoCo scene and nothing of the perception, planning and control
pipeline, so that the same world runs in the lockstep :class:`~juggle.sim.session.Session` and
alone in a live real-time process. Per physics step (``sim.timestep``, 1 ms by default), in
this order:

1. :meth:`World.before_physics` ``(t)``: the partner throws when its schedule says so (until it
   has made :attr:`World.throws_target` throws) and moves the balls it holds;
2. (the caller senses with :meth:`World.visible_positions` (B, 3) [m] and
   :meth:`World.joint_state` (4,) [rad], [rad/s], and commands) :meth:`World.set_torque`
   ``(tau)`` (4,) [N m];
3. :meth:`World.physics_step`: quadratic air drag on the free balls, ``mj_step``, ground truth
   at the new time.

The pool holds the balls in play plus :data:`SPARE_BALLS` fresh ones. A pool ball is
``PARKED`` (out of play, hidden, gravity compensated), held by the ``PARTNER`` (gravity
compensated, moved kinematically) or ``FREE`` (flying, in the funnel or on the floor). Only free
balls take part in contacts: a held ball is in the partner's hand, not a sphere floating at the
throw point that an arriving ball could bounce off or a ball just thrown could hit (before
2026-12-21 held balls collided, and most of the simulated "ball-ball collisions" were such
contacts in the partner's hand). Every
partner throw gets a :class:`~juggle.sim.truth.ThrowRecord`; :attr:`World.on_decided` is called
once with it when its outcome is decided.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from juggle.config.schema import Config
from juggle.model.robot import RobotModel
from juggle.sim.partner import PartnerThrow, make_partner
from juggle.sim.scene import SceneModel, build_scene, park_position
from juggle.sim.truth import ThrowRecord

PARKED, PARTNER, FREE = 0, 1, 2  # where a pool ball is
FUNNEL_RADIUS = 0.05  # [m] a ball centre this close to the funnel origin sits in the funnel
FLOOR_CONTACT = 0.01  # [m] above its radius: a ball this low lies on the floor
PARK_DELAY = 0.5  # [s] a ball on the floor leaves play after this long
FRESH_LEAD = 0.5  # [s] a fresh ball enters an empty hand this long before the next throw,
# unless a ball the robot threw is on its way back
SPARE_BALLS = 3  # pool bodies beyond the balls in play: fresh balls for the partner
END_TAIL = 0.3  # [s] a session runs this long past its last decided throw
ATTEMPT_LEAD = 1.0  # [s] from the start of an attempt to its first throw
STUCK_AFTER = 8.0  # [s] after its throw a ball still in play is stuck (attempts only): the
# operator takes it out (a robot that keeps a ball in its funnel, a ball lodged on the arm)
MATCH_RADIUS = 0.15  # [m] a position belongs to the nearest free ball within this distance


class World:
    """The MuJoCo scene with the arm, the ball pool and the scripted partner."""

    def __init__(self, cfg: Config, robot: RobotModel, balls: int, collisions: bool,
                 rng_partner: np.random.Generator, frequency: float | None = None,
                 throws: int | None = None,
                 on_decided: Callable[[ThrowRecord], None] | None = None,
                 attempts: int | None = None) -> None:
        """``balls`` in play (the partner holds them at the start), ball-ball ``collisions``,
        the partner's random draws from ``rng_partner``, its ``frequency`` [Hz] (default
        :func:`~juggle.sim.partner.default_frequency`) and number of ``throws`` (default
        ``sim.throws``). With ``attempts`` the trial protocol runs instead of a throw count
        (:meth:`before_physics`): that many attempts, each until a drop (one cycle with one
        ball), with ``study.pause`` between them."""
        import mujoco

        self._mj = mujoco
        self.cfg = cfg
        self.balls = balls
        self.throws_target = cfg.sim.throws if throws is None else throws
        pool = balls + SPARE_BALLS
        self.scene: SceneModel = build_scene(cfg, robot.path, pool, collisions)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.partner = make_partner(cfg, rng_partner, balls, frequency)
        self.attempts_target = attempts
        # attempts run with the protocol, and always for a partner without fresh balls (the
        # human-like one: after a drop it gathers the balls and starts again)
        self._attempts_on = attempts is not None or not self.partner.fresh_balls
        self.attempt = 1 if self._attempts_on else 0  # the attempt under way (0: none)
        self.attempt_over = False
        self._settled_since = math.nan
        self.on_decided: Callable[[ThrowRecord], None] | None = on_decided
        self.dt = cfg.sim.timestep
        self.drag_k = cfg.balls.drag_k
        self.ball_mass = cfg.balls.mass
        self.radius = cfg.balls.radius
        self._region = (tuple(cfg.partner.region_min), tuple(cfg.partner.region_max))
        self._spots: list[list[float]] = []
        self.where = np.full(pool, PARKED)
        geoms = np.asarray(self.scene.ball_geom)
        self._contact_bits = (self.model.geom_contype[geoms].copy(),
                              self.model.geom_conaffinity[geoms].copy())
        self.model.geom_contype[geoms] = 0  # parked: no contacts
        self.model.geom_conaffinity[geoms] = 0
        self._free: list[int] = []  # the balls in flight (where == FREE), ascending
        self._ball_of_geom: np.ndarray | None = None  # geom id -> pool ball, -1: not a ball
        self.on_floor_since = np.full(pool, np.nan)  # [s] since when a free ball lies low
        self.records: list[ThrowRecord] = []
        self.active: dict[int, ThrowRecord] = {}  # ball -> its open throw record
        self.partner_skipped = 0
        self._setup()

    def _setup(self) -> None:
        d, sc = self.data, self.scene
        d.qpos[:4] = self.cfg.robot.rest_q
        for i in range(sc.n_balls):
            self._place(i, park_position(i), np.zeros(3))
        for i in range(self.balls):
            self.partner.receive(i)
            self._set_where(i, PARTNER)
            self._place(i, self.partner.spot(len(self.partner.hand) - 1), np.zeros(3))
        self._mj.mj_forward(self.model, d)

    # ------------------------------------------------------------------ the step
    @property
    def time(self) -> float:
        """The simulated time [s]."""
        return float(self.data.time)

    def before_physics(self, t: float) -> None:
        """At time ``t`` [s]: the partner throws if due (and under :attr:`throws_target`, or in
        an attempt that has not ended), held balls move toward their spots. In the protocol an
        attempt ends at its first drop (with one ball: at its cycle's end); when no ball is in
        play any more and ``study.pause`` has passed, the balls are back in the partner's hand
        and the next attempt begins."""
        if self._attempts_on:
            self._protocol(t)
        elif self.partner.throws < self.throws_target and self.partner.due(t):
            self._partner_throw(t)
        self._move_held()

    def _protocol(self, t: float) -> None:
        for b, rec in list(self.active.items()):
            if t - rec.t > STUCK_AFTER:
                rec.stuck(t)
                self._decided(b, rec)
                self._park(b)
        limit = self.attempts_target
        if not self.attempt_over:  # the protocol counts attempts, a plain session throws
            if (limit is not None or self.partner.throws < self.throws_target) and \
                    self.partner.due(t):
                self._partner_throw(t)
            return
        if self._free or (limit is not None and self.attempt >= limit):
            self._settled_since = math.nan
            return
        if math.isnan(self._settled_since):
            self._settled_since = t
        if t - self._settled_since < self.cfg.study.pause:
            return
        in_hand = len(self.partner.hand)
        for b in np.flatnonzero(self.where == PARKED)[:max(0, self.balls - in_hand)]:
            b = int(b)
            self.partner.receive(b, t - self.cfg.partner.human.min_dwell)
            self._set_where(b, PARTNER)
            self._place(b, self.partner.spot(len(self.partner.hand) - 1), np.zeros(3))
        self.attempt += 1
        self.attempt_over = False
        self._settled_since = math.nan
        self.partner.next_time = t + ATTEMPT_LEAD

    def set_torque(self, tau: np.ndarray) -> None:
        """The joint torques (4,) [N m] until the next call."""
        self.data.ctrl[:4] = tau

    def applied_torque(self) -> np.ndarray:
        """The torques (4,) [N m] the motors apply: the last :meth:`set_torque` within the
        actuators' ``ctrlrange`` (MuJoCo's actuator forces after the last step)."""
        return self.data.actuator_force[:4].copy()

    def physics_step(self) -> None:
        """Drag on the free balls, one MuJoCo step, ground truth at the new time."""
        self._drag()
        self._mj.mj_step(self.model, self.data)
        self._truth(float(self.data.time))

    def visible_positions(self) -> np.ndarray:
        """Positions (B, 3) [m] of the balls not parked, in pool order (what the mocap sees)."""
        visible = np.flatnonzero(self.where != PARKED)
        return np.array([self.ball_position(int(b)) for b in visible]).reshape(-1, 3)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm's joint positions [rad] and velocities [rad/s], copies (4,)."""
        return self.data.qpos[:4].copy(), self.data.qvel[:4].copy()

    def finished(self, settle_time: float | None = None, tail: float = END_TAIL) -> bool:
        """All throws made, and every one decided (then ``tail`` [s] more: the tracker sees the
        last ball arrive too) or the settle time [s] (default ``sim.settle_time``) over."""
        if self.attempts_target is not None:
            if self.attempt < self.attempts_target or not self.attempt_over or self._free:
                return False
        elif self.partner.throws < self.throws_target:
            return False
        cfg = self.cfg
        settle = cfg.sim.settle_time if settle_time is None else settle_time
        last = self.records[-1].t if self.records else 0.0
        t = float(self.data.time)
        if any(r.outcome is None for r in self.records):
            return t > last + cfg.throw.flight_time * 2 + cfg.planner.carry_time + settle
        decided = max((r.t_end or 0.0 for r in self.records), default=0.0)
        return t >= decided + tail

    # ------------------------------------------------------------------ queries
    def ball_position(self, ball: int) -> np.ndarray:
        """Centre (3,) [m] of pool ball ``ball``."""
        a = self.scene.ball_qpos[ball]
        return self.data.qpos[a:a + 3].copy()

    def funnel_position(self) -> np.ndarray:
        """The funnel origin (3,) [m]."""
        return self.data.site_xpos[self.scene.funnel_site].copy()

    def nearest(self, p: np.ndarray) -> int | None:
        """The free ball nearest to ``p`` (3,) [m], if within :data:`MATCH_RADIUS`."""
        free = np.array(self._free, dtype=int)
        if free.size == 0:
            return None
        pos = np.array([self.ball_position(int(b)) for b in free])
        dist = np.linalg.norm(pos - p, axis=1)
        k = int(np.argmin(dist))
        return int(free[k]) if dist[k] < MATCH_RADIUS else None

    # ------------------------------------------------------------------ partner
    def _partner_throw(self, t: float) -> None:
        fresh = self._fresh_ball() if self.partner.fresh_balls else None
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
        self._set_where(b, FREE)
        self.model.body_gravcomp[self.scene.ball_body[b]] = 0.0
        self._place(b, throw.origin, throw.velocity)
        rec = ThrowRecord(throw.index, throw.t, b, throw.target, throw.t_target,
                          attempt=self.attempt)
        self.records.append(rec)
        self.active[b] = rec

    def _move_held(self) -> None:
        """Balls in the partner's hand glide to their spots; fresh balls fill an empty hand."""
        returning = any(r.t_left is not None for r in self.active.values())
        if (self.partner.fresh_balls and not self.partner.hand and not returning
                and self.partner.next_time - self.data.time <= FRESH_LEAD):
            fresh = self._fresh_ball()
            if fresh is not None:
                self.partner.receive(fresh)
                self._set_where(fresh, PARTNER)
                self._place(fresh, self.partner.spot(0), np.zeros(3))
        speed = self.partner.hand_speed
        step = speed * self.dt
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
                f, v = step / dist, speed / dist
                self._place(ball, np.array([x + gx * f, y + gy * f, z + gz * f]),
                            np.array([gx * v, gy * v, gz * v]))

    def _spot(self, k: int) -> list[float]:
        """The partner's k-th hand spot as floats (cached)."""
        while len(self._spots) <= k:
            self._spots.append(self.partner.spot(len(self._spots)).tolist())
        return self._spots[k]

    # ------------------------------------------------------------------ physics helpers
    def _set_where(self, ball: int, state: int) -> None:
        """Where ``ball`` is now (FREE, PARTNER, PARKED); keeps the list of free balls."""
        self.where[ball] = state
        self._free = np.flatnonzero(self.where == FREE).tolist()
        g = int(self.scene.ball_geom[ball])
        free = state == FREE  # held and parked balls touch nothing
        self.model.geom_contype[g] = self._contact_bits[0][ball] if free else 0
        self.model.geom_conaffinity[g] = self._contact_bits[1][ball] if free else 0

    def _place(self, ball: int, pos: np.ndarray, vel: np.ndarray) -> None:
        a, v = self.scene.ball_qpos[ball], self.scene.ball_qvel[ball]
        self.data.qpos[a:a + 3] = pos
        self.data.qpos[a + 3:a + 7] = (1.0, 0.0, 0.0, 0.0)
        self.data.qvel[v:v + 3] = vel
        self.data.qvel[v + 3:v + 6] = 0.0

    def _drag(self) -> None:
        """Quadratic air drag on the free balls: ``-m k |v| v`` as an applied force."""
        if not self._free:
            return
        xf, qvel = self.data.xfrc_applied, self.data.qvel
        c = -self.ball_mass * self.drag_k
        sc = self.scene
        for b in self._free:
            v0 = int(sc.ball_qvel[b])
            vx, vy, vz = qvel[v0:v0 + 3].tolist()
            f = c * math.sqrt(vx * vx + vy * vy + vz * vz)
            xf[int(sc.ball_body[b]), :3] = (f * vx, f * vy, f * vz)

    def _truth(self, t: float) -> None:
        if self.scene.collisions:
            self._collisions()
        fx, fy, fz = self.data.site_xpos[self.scene.funnel_site].tolist()
        (lx, ly, lz), (hx, hy, hz) = self._region
        qpos, qvel = self.data.qpos, self.data.qvel
        r2 = FUNNEL_RADIUS * FUNNEL_RADIUS
        for b in list(self._free):  # a ball reaching the partner or parked leaves the list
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
                self._to_partner(b, t)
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
        if self._attempts_on and rec.attempt == self.attempt and (
                not rec.success or self.balls == 1):
            self.attempt_over = True  # a drop ends the attempt; one ball: one cycle
        if self.on_decided is not None:
            self.on_decided(rec)

    def _collisions(self) -> None:
        d = self.data
        n = d.ncon
        if n == 0:
            return
        ball_of = self._ball_of_geom
        if ball_of is None:
            ball_of = np.full(self.model.ngeom, -1, dtype=np.int64)
            ball_of[np.asarray(self.scene.ball_geom)] = np.arange(len(self.scene.ball_geom))
            self._ball_of_geom = ball_of
        b1, b2 = ball_of[d.contact.geom1[:n]], ball_of[d.contact.geom2[:n]]
        both = (b1 >= 0) & (b2 >= 0)
        if not both.any():
            return
        for a, b in zip(b1[both].tolist(), b2[both].tolist(), strict=True):
            for ball in (a, b):
                rec = self.active.get(ball)
                if rec is not None:
                    rec.collided = True

    def _to_partner(self, b: int, t: float) -> None:
        self._set_where(b, PARTNER)
        self.model.body_gravcomp[self.scene.ball_body[b]] = 1.0
        self.data.xfrc_applied[self.scene.ball_body[b], :] = 0.0
        self._place(b, self.ball_position(b), np.zeros(3))
        self.partner.receive(b, t)

    def _park(self, b: int) -> None:
        self._set_where(b, PARKED)
        self.model.body_gravcomp[self.scene.ball_body[b]] = 1.0
        self.data.xfrc_applied[self.scene.ball_body[b], :] = 0.0
        self._place(b, park_position(b), np.zeros(3))
        self.on_floor_since[b] = np.nan

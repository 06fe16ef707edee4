"""The multi-ball tracker: association, switching filters, phases, predictions (paper III-A, C).

Driven frame by frame with :meth:`Tracker.step` (timestamp, unlabeled markers, funnel position),
the same in the simulation, the live tracking process and offline replays. Per frame:

1. reject frames whose time is not after the last one, and markers that are not finite or lie
   outside the tracking volume (all counted in :attr:`Tracker.stats`);
2. predict every ball's filter to the frame time (carried balls ride with the funnel);
3. assign markers to balls by the Hungarian method on squared Mahalanobis distances, gated;
4. update the assigned filters; leftover markers feed tentative tracks, which become balls only
   after ``birth_frames`` consecutive frames (single-frame ghosts never do);
5. end balls unseen for longer than their coast time (a ball lost in flight has fallen);
6. move each ball through its phases and switch its filter's model accordingly;
7. fit every flight and predict its touchdown on the catch plane; select the ball to catch.

No input makes :meth:`Tracker.step` raise: malformed frames are rejected and counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from juggle.config.schema import Config
from juggle.tracking import events as ev
from juggle.tracking.ballistics import BallisticFit, Touchdown, ballistic_run, fit_ballistic
from juggle.tracking.events import BallState, FlightSummary, PhaseEvent, TrackerOutput
from juggle.tracking.filters import CARRY_VAR_V, BallFilter
from juggle.tracking.flightfit import FlightFit
from juggle.tracking.phases import Phase, PhaseGeometry, initial_phase, next_phase
from juggle.tracking.samples import Samples
from juggle.tracking.selection import Workspace, select_ball

_HISTORY = 20  # recent measurements kept per ball, to start a flight from its release
_MAX_SPEED = 15.0  # [m/s] fastest plausible ball, bounds how far a tentative track may jump
_UNMATCHED = 1e9  # assignment cost of a pair outside the gate
_REACQUIRE = 0.25  # [m] a lost ball takes a new persistent marker this close to its prediction
_MIN_FLIGHT_STD_V = 1.0  # [m/s] least velocity uncertainty of a flight started from few samples
_BOUNCE_TIME = 0.15  # [s] a ball that leaves the funnel sooner after the catch bounced out


@dataclass(frozen=True)
class TrackerSettings:
    """Everything the tracker needs, in one value (build it with :meth:`from_config`)."""

    geometry: PhaseGeometry
    meas_std: np.ndarray
    plane_z: float
    workspace: np.ndarray
    drag_k: float
    gate: float
    birth_frames: int
    coast_time: float
    held_coast_time: float
    carry_q: float
    flight_q: float
    fit_window: int
    min_fit_samples: int
    release_speed: float
    release_samples: int
    volume_min: np.ndarray
    volume_max: np.ndarray

    @classmethod
    def from_config(cls, cfg: Config) -> TrackerSettings:
        """The tracker settings of a configuration."""
        tr = cfg.tracking
        geo = PhaseGeometry(
            partner_min=np.array(cfg.partner.region_min),
            partner_max=np.array(cfg.partner.region_max),
            partner_margin=tr.partner_margin, robot_radius=tr.robot_radius,
            robot_hysteresis=tr.robot_hysteresis, floor_z=tr.floor_z, min_speed=tr.min_speed,
            min_return_time=tr.min_return_time,
        )
        return cls(
            geometry=geo, meas_std=np.array(cfg.mocap.noise_std), plane_z=cfg.catch.plane_z,
            workspace=np.array(cfg.catch.workspace), drag_k=cfg.balls.drag_k, gate=tr.gate,
            birth_frames=tr.birth_frames, coast_time=tr.coast_time,
            held_coast_time=tr.held_coast_time, carry_q=tr.carry_noise**2,
            flight_q=tr.flight_noise**2, fit_window=tr.fit_window,
            min_fit_samples=tr.min_fit_samples, release_speed=tr.release_speed,
            release_samples=tr.release_samples, volume_min=np.array(tr.volume_min),
            volume_max=np.array(tr.volume_max),
        )


@dataclass
class TrackerStats:
    """Counters of everything the tracker rejected or created."""

    frames: int = 0
    frames_rejected: int = 0
    markers: int = 0
    markers_nonfinite: int = 0
    markers_outside: int = 0
    ghosts: int = 0
    reacquired: int = 0
    tracks_confirmed: int = 0
    tracks_ended: int = 0


@dataclass
class _Track:
    id: int
    filter: BallFilter
    phase: Phase
    phase_since: float
    last_seen: float
    history: Samples
    flight: FlightFit | None = None
    fit_count: int = -1  # samples added to the flight when its touchdown was last computed
    touchdown: Touchdown | None = None
    last_aim: Touchdown | None = None  # latest touchdown prediction of the current flight
    caught_at: float | None = None
    held_by_robot_for: float = math.inf
    last_marker: list[float] | None = None
    moving: bool = False  # the last frame-to-frame step was fast enough for a throw


@dataclass
class _Tentative:
    samples: list[tuple[float, np.ndarray]] = field(default_factory=list)


class Tracker:
    """Tracks identical balls from unlabeled markers; see the module documentation."""

    def __init__(self, settings: TrackerSettings) -> None:
        self.settings = settings
        self.stats = TrackerStats()
        self._r = [float(v) ** 2 for v in settings.meas_std]  # marker noise variance per axis
        self._r_arr = np.array(self._r)
        self._tracks: list[_Track] = []
        self._tentative: list[_Tentative] = []
        self._next_id = 1
        self._t: float | None = None
        self._funnel: np.ndarray | None = None
        self._last: TrackerOutput = TrackerOutput(0.0, False, (), (), None, None)
        self._workspace_centre = settings.workspace.mean(axis=0).tolist()
        self._fast_step = 0.5 * settings.release_speed  # [m/s] frame steps worth a release check
        self._volume = (settings.volume_min.tolist(), settings.volume_max.tolist())
        self._min_fit = settings.min_fit_samples
        self._workspace = Workspace(settings.workspace)

    @classmethod
    def from_config(cls, cfg: Config) -> Tracker:
        """A tracker with the settings of a configuration."""
        return cls(TrackerSettings.from_config(cfg))

    # ------------------------------------------------------------------ the frame step
    def step(self, t: float, markers: object, funnel: object = None) -> TrackerOutput:
        """Process one frame: time ``t`` [s], markers (M, 3) [m], funnel origin (3,) or None."""
        self.stats.frames += 1
        z = self._accept(t, markers)
        if z is None:
            self.stats.frames_rejected += 1
            last = self._last
            self._last = TrackerOutput(float(t) if _finite(t) else last.t, False, last.balls, (),
                                       last.selected, last.selected_touchdown)
            return self._last
        t = float(t)
        fun = _vector3(funnel)
        dt = 0.0 if self._t is None else t - self._t
        events: list[PhaseEvent] = []
        self._predict(dt, fun)
        free = self._associate(t, z)
        if free or self._tentative:
            self._grow_tentative(t, z[free], dt, fun, events)
        self._end_unseen(t, events)
        funl = None if fun is None else fun.tolist()  # plain floats for the per-ball rules
        geo = self.settings.geometry
        for track in self._tracks:
            f = track.filter
            if f.landing and track.last_seen < t and track.phase is Phase.HELD_BY_HUMAN and \
                    not geo.in_partner(f.p, geo.partner_margin):
                f.settle()  # unseen, it would fly on out of the hand: the hand hides it
            new = next_phase(track.phase, f.p, f.v, funl, geo, t - track.phase_since)
            held = track.phase is Phase.HELD_BY_HUMAN and new is Phase.HELD_BY_HUMAN
            if held and track.moving and track.last_seen == t and self._released(track):
                new = Phase.FLIGHT_TO_ROBOT
            if new is not track.phase:
                self._enter(track, new, t, events)
        balls = tuple([self._ball_state(track, t) for track in self._tracks])
        chosen = select_ball(balls, t, self._workspace)
        self._t, self._funnel = t, fun
        self._last = TrackerOutput(t, True, balls, tuple(events),
                                   None if chosen is None else chosen[0],
                                   None if chosen is None else chosen[1])
        return self._last

    # ------------------------------------------------------------------ input checks
    def _accept(self, t: object, markers: object) -> np.ndarray | None:
        if not _finite(t) or (self._t is not None and float(t) <= self._t):  # type: ignore[arg-type]
            return None
        try:  # a copy: the caller may reuse its buffer for the next frame
            z = np.array(markers, dtype=float)
        except (TypeError, ValueError):
            return None
        if z.size == 0:
            return np.zeros((0, 3))
        if z.ndim != 2 or z.shape[1] != 3:
            return None
        self.stats.markers += len(z)
        (x0, y0, z0), (x1, y1, z1) = self._volume
        keep = []
        for i, (x, y, zz) in enumerate(z.tolist()):
            if x0 <= x <= x1 and y0 <= y <= y1 and z0 <= zz <= z1:  # NaN compares False
                keep.append(i)
            elif math.isfinite(x) and math.isfinite(y) and math.isfinite(zz):
                self.stats.markers_outside += 1
            else:
                self.stats.markers_nonfinite += 1
        return z if len(keep) == len(z) else z[keep]

    # ------------------------------------------------------------------ filter and association
    def _predict(self, dt: float, funnel: np.ndarray | None) -> None:
        s = self.settings
        shift = None
        if funnel is not None and self._funnel is not None:
            shift = (funnel - self._funnel).tolist()
        for track in self._tracks:
            carried = shift if track.phase is Phase.HELD_BY_ROBOT else None
            track.filter.predict(dt, s.carry_q, s.flight_q, carried)

    def _associate(self, t: float, z: np.ndarray) -> list[int]:
        """Assign markers to balls and update them; returns the indices of unassigned markers."""
        if not self._tracks or len(z) == 0:
            return list(range(len(z)))
        taken = [False] * len(z)
        zl = z.tolist()
        gate, r = self.settings.gate, self._r
        # Gate on the Mahalanobis distance, assign on the normalised distance d^2 + ln det S
        # (see BallFilter.score). Pairs outside the gate all cost the same, so an unmatchable
        # ball cannot bend the assignment of the others toward its least-bad marker.
        cost = []
        for track in self._tracks:
            f = track.filter
            if f.landing:  # two hypotheses: score each pair with the likelier one
                row = []
                for zj in zl:
                    d2, c = f.score(zj, r)
                    row.append(c if d2 <= gate else _UNMATCHED)
            else:
                (px, py, pz), (vx, vy, vz) = f.p, f.p00
                sx, sy, sz = vx + r[0], vy + r[1], vz + r[2]
                logdet = math.log(sx * sy * sz)
                row = []
                for zx, zy, zz in zl:
                    dx, dy, dz = zx - px, zy - py, zz - pz
                    d2 = dx * dx / sx + dy * dy / sy + dz * dz / sz
                    row.append(d2 + logdet if d2 <= gate else _UNMATCHED)
            cost.append(row)
        pairs = _row_minima(cost)
        if pairs is None:  # rows compete for a marker: solve the assignment
            rows, cols = linear_sum_assignment(np.array(cost))
            pairs = list(zip(rows.tolist(), cols.tolist(), strict=True))
        for rr, c in pairs:
            if cost[rr][c] >= _UNMATCHED:
                continue
            taken[c] = True
            track = self._tracks[rr]
            zc = zl[c]
            track.filter.update(zc, r)
            prev = track.last_marker
            if prev is not None and t > track.last_seen:
                d0, d1, d2 = zc[0] - prev[0], zc[1] - prev[1], zc[2] - prev[2]
                step = self._fast_step * (t - track.last_seen)
                track.moving = d0 * d0 + d1 * d1 + d2 * d2 > step * step
            track.last_marker = zc
            track.last_seen = t
            track.history.append(t, zc)
            if track.flight is not None:
                track.flight.add(t, zc)
        return [c for c, used in enumerate(taken) if not used]

    def _grow_tentative(self, t: float, z: np.ndarray, dt: float, funnel: np.ndarray | None,
                        events: list[PhaseEvent]) -> None:
        """Extend tentative tracks with leftover markers, confirm the persistent ones."""
        if not self._tentative and len(z) == 0:
            return
        matched = np.zeros(len(z), dtype=bool)
        survivors: list[_Tentative] = []
        if self._tentative and len(z):
            last = np.array([tent.samples[-1][1] for tent in self._tentative])
            dist = np.linalg.norm(last[:, None, :] - z[None, :, :], axis=2)
            reach = _MAX_SPEED * dt + 5.0 * float(self.settings.meas_std.max())
            dist = np.where(dist <= reach, dist, _UNMATCHED)
            rows, cols = linear_sum_assignment(dist)
            for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
                if dist[r, c] < _UNMATCHED:
                    self._tentative[r].samples.append((t, z[c]))
                    matched[c] = True
                    survivors.append(self._tentative[r])
        self.stats.ghosts += len(self._tentative) - len(survivors)
        self._tentative = []
        for tent in survivors:
            if len(tent.samples) >= self.settings.birth_frames:
                self._confirm(tent, funnel, events)
            else:
                self._tentative.append(tent)
        for c in np.flatnonzero(~matched):
            self._tentative.append(_Tentative([(t, z[c])]))

    def _confirm(self, tent: _Tentative, funnel: np.ndarray | None,
                 events: list[PhaseEvent]) -> None:
        s = self.settings
        times = np.array([ts for ts, _ in tent.samples])
        pos = np.array([x for _, x in tent.samples])
        t = float(times[-1])
        if self._reacquire(tent, pos, t):
            return
        fit = fit_ballistic(times, pos, s.meas_std) if len(times) >= 3 else None
        v = fit.velocity(t) if fit is not None else np.zeros(3)
        phase = initial_phase(pos[-1], v, funnel, s.geometry)
        history = Samples(_HISTORY)
        for ts, x in tent.samples:
            history.append(ts, x)
        if phase.in_flight and fit is not None:
            filt = BallFilter(*_fit_state(fit, t), True)
        else:
            filt = BallFilter(pos[-1], (0.0, 0.0, 0.0), self._r, (CARRY_VAR_V,) * 3,
                              (0.0, 0.0, 0.0), flight=False)
        track = _Track(self._next_id, filt, phase, t, t, history)
        self._next_id += 1
        if filt.flight:
            track.flight = self._new_flight()
            for ts, x in tent.samples:
                track.flight.add(ts, x)
        self._tracks.append(track)
        self.stats.tracks_confirmed += 1
        events.append(PhaseEvent(t, track.id, None, phase))

    def _reacquire(self, tent: _Tentative, pos: np.ndarray, t: float) -> bool:
        """Give a persistent new marker to a ball that lost it (its filter went astray, or the
        marker was hidden): the nearest ball unseen since the new marker appeared, within
        ``_REACQUIRE`` of its prediction. Returns True if one took it."""
        first = tent.samples[0][0]
        best, best_d = None, _REACQUIRE
        for track in self._tracks:
            if track.last_seen >= first:
                continue
            d = float(np.linalg.norm(track.filter.position() - pos[-1]))
            if d < best_d:
                best, best_d = track, d
        if best is None:
            return False
        for ts, x in tent.samples:
            best.history.append(ts, x)
            if best.flight is not None:
                best.flight.add(ts, x)
        best.last_seen, best.last_marker = t, pos[-1].tolist()
        fit = best.flight.fit() if best.flight is not None else None
        if fit is not None:
            best.filter.set_flight(*_fit_state(fit, t))
        else:
            best.filter.p = pos[-1].tolist()
            best.filter.p00 = list(self._r)
        self.stats.reacquired += 1
        return True

    def _end_unseen(self, t: float, events: list[PhaseEvent]) -> None:
        s = self.settings
        for track in list(self._tracks):
            limit = s.coast_time if track.phase.in_flight else s.held_coast_time
            if t - track.last_seen <= limit:
                continue
            if track.phase.in_flight:
                self._enter(track, Phase.FELL_TO_GROUND, t, events, cause=ev.CAUSE_LOST)
            events.append(PhaseEvent(t, track.id, track.phase, None, ev.CAUSE_LOST))
            self._remove(track)

    def _remove(self, track: _Track) -> None:
        self._tracks.remove(track)
        self.stats.tracks_ended += 1

    # ------------------------------------------------------------------ phases
    def _enter(self, track: _Track, new: Phase, t: float, events: list[PhaseEvent],
               cause: str | None = None) -> None:
        old = track.phase
        flight = self._summary(track) if old.in_flight else None
        if new is Phase.FELL_TO_GROUND and cause is None:
            cause = self._fall_cause(track, t)
        if old is Phase.FLIGHT_TO_ROBOT and new is Phase.HELD_BY_HUMAN:
            cause = ev.CAUSE_NOT_CAUGHT
        if new is Phase.HELD_BY_ROBOT:
            track.caught_at = t
        if old is Phase.HELD_BY_ROBOT:
            track.held_by_robot_for = t - (track.caught_at if track.caught_at is not None else t)
        if new.in_flight and not old.in_flight:
            t = self._start_flight(track, t)  # the release happened at the flight's first sample
        elif old.in_flight and not new.in_flight:
            if new is Phase.HELD_BY_HUMAN:
                track.filter.set_landing()  # flies on until the hand stops it
            else:
                track.filter.set_carry()
            track.flight, track.fit_count, track.touchdown, track.last_aim = None, -1, None, None
        track.phase, track.phase_since = new, t
        events.append(PhaseEvent(t, track.id, old, new, cause, flight))

    def _fall_cause(self, track: _Track, t: float) -> str:
        if track.phase is Phase.FLIGHT_TO_ROBOT:
            aim = track.last_aim
            if aim is not None and self._workspace.contains(float(aim.position[0]),
                                                            float(aim.position[1])):
                return ev.CAUSE_MISSED_CATCH
            return ev.CAUSE_OUTSIDE
        if track.phase is Phase.HELD_BY_ROBOT:
            return ev.CAUSE_BOUNCED_OUT
        if track.phase is Phase.FLIGHT_TO_HUMAN:
            if track.held_by_robot_for < _BOUNCE_TIME:
                return ev.CAUSE_BOUNCED_OUT
            return ev.CAUSE_PARTNER_MISSED
        return ev.CAUSE_PARTNER_DROPPED

    def _released(self, track: _Track) -> bool:
        """Has the partner let go? True when the newest release_samples measurements form one
        free flight faster than release_speed toward the robot's workspace (a hand moving the
        ball does not, and a ball arriving from the robot moves the other way)."""
        s = self.settings
        n = s.release_samples
        if len(track.history) < n:
            return False
        times, pos = track.history.lists(n)
        run = ballistic_run(times, pos, s.meas_std)
        if run.n < n:
            return False
        vx, vy, vz = run.velocity
        cx, cy = self._workspace_centre
        x, y = pos[-1][0], pos[-1][1]
        fast = vx * vx + vy * vy + vz * vz >= s.release_speed**2
        return fast and vx * (cx - x) + vy * (cy - y) > 0.0

    def _start_flight(self, track: _Track, t: float) -> float:
        """Switch to the ballistic model, starting the flight at the release: the longest run of
        recent measurements that one free flight explains (drag is negligible over so few).
        Returns the time of the flight's first measurement [s]."""
        s = self.settings
        times, pos = track.history.lists()
        track.flight = self._new_flight()
        run = ballistic_run(times, pos, s.meas_std)
        n = run.n
        if n == 0:
            track.filter.set_flight(list(track.filter.p), (0.0, 0.0, 0.0), self._r, (25.0,) * 3,
                                    (0.0, 0.0, 0.0))
            n = min(len(times), 1)
        else:
            # a short run may still hold a sample from just before the release: do not let the
            # filter trust its velocity more than the next frames can correct
            var_v = [max(v, _MIN_FLIGHT_STD_V**2) for v in run.var_v]
            track.filter.set_flight(run.position, run.velocity, run.var_p, var_v, run.cov_pv)
            track.filter.predict(t - times[-1], s.carry_q, s.flight_q)
        for ts, x in zip(times[-n:], pos[-n:], strict=True):
            track.flight.add(ts, x)
        return float(times[-n]) if n else t

    def _new_flight(self) -> FlightFit:
        s = self.settings
        return FlightFit(s.meas_std, s.drag_k, s.plane_z, s.fit_window)

    def _summary(self, track: _Track) -> FlightSummary | None:
        s = self.settings
        fit = None if track.flight is None else track.flight.fit()
        if fit is None:
            return None
        times, _ = track.flight.samples()  # type: ignore[union-attr]
        _, apex = fit.apex()
        return FlightSummary(float(times[0]), float(times[-1]), fit.position(times[0]),
                             fit.velocity(times[0]), float(apex[2]), fit.crossing(s.plane_z),
                             len(times))

    # ------------------------------------------------------------------ output
    def _ball_state(self, track: _Track, t: float) -> BallState:
        flight = track.flight
        if flight is not None and flight.added >= self._min_fit:
            if track.fit_count != flight.added:
                track.fit_count = flight.added
                td = flight.crossing()
                track.touchdown = td if td is not None and td.t >= t else None
                if track.touchdown is not None:
                    track.last_aim = track.touchdown
            elif track.touchdown is not None and track.touchdown.t < t:
                track.touchdown = None
        f = track.filter
        v0, v1, v2 = f.p00
        # one array, three views: position, velocity, position std
        a = np.array([*f.p, *f.v, math.sqrt(v0), math.sqrt(v1), math.sqrt(v2)])
        return BallState(track.id, track.phase, track.phase_since, f.flight, a[0:3], a[3:6],
                         a[6:9], track.last_seen, track.touchdown)


def _row_minima(cost: list[list[float]]) -> list[tuple[int, int]] | None:
    """Each row's cheapest column, if no two rows want the same one (then that assignment is
    optimal: every row pays its minimum); None otherwise."""
    pairs, taken = [], set()
    for i, row in enumerate(cost):
        j = min(range(len(row)), key=row.__getitem__)
        if row[j] >= _UNMATCHED:
            continue
        if j in taken:
            return None
        taken.add(j)
        pairs.append((i, j))
    return pairs


def _fit_state(fit: BallisticFit, t: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Filter state (p, v, var_p, var_v, cov_pv) per axis from a fit, at time ``t``."""
    tau = t - fit.t0
    c = fit.cov
    var_p = c[:, 0, 0] + 2.0 * tau * c[:, 0, 1] + tau * tau * c[:, 1, 1]
    cov_pv = c[:, 0, 1] + tau * c[:, 1, 1]
    return fit.position(t), fit.velocity(t), var_p, c[:, 1, 1].copy(), cov_pv


def _finite(x: object) -> bool:
    try:
        return math.isfinite(float(x))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


def _vector3(x: object) -> np.ndarray | None:
    if x is None:
        return None
    # a copy: the caller may reuse its buffer (a shared-memory slot) for the next frame
    if type(x) is np.ndarray and x.shape == (3,) and x.dtype == np.float64:  # the usual case
        a, b, c = x.tolist()
        return x.copy() if math.isfinite(a + b + c) else None
    try:
        v = np.array(x, dtype=float).reshape(3)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v).all() else None

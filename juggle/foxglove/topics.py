"""Run-log records to Foxglove messages: the topics of ``juggle export`` and the live stream.

:class:`Converter` takes records of the run's channels (:mod:`juggle.runtime.records`) in
time order, one channel's batch at a time, and returns :class:`Message` values (topic, run
clock time, message). It keeps what later records need (the newest ground truth, the plans
handed to the controller), so the export of a log and the live stream of a run are the same
code fed the same records. The topics (:data:`TOPICS`):

| topic | schema | from |
|---|---|---|
| ``/tf`` | foxglove.FrameTransforms | ``control``: the link frames from q |
| ``/scene/arm`` | foxglove.SceneUpdate | the robot file's geometry, once, locked to the links |
| ``/scene/setting`` | foxglove.SceneUpdate | catch workspace, throw target, partner region, once |
| ``/balls/truth`` | foxglove.SceneUpdate | ``truth``: the simulated balls in view |
| ``/balls/tracks`` | foxglove.SceneUpdate | ``tracks``: the tracker's balls, id and phase |
| ``/balls/touchdowns`` | foxglove.SceneUpdate | ``tracks``: predicted touchdowns on the plane |
| ``/mocap/markers`` | foxglove.SceneUpdate | ``frames``: the markers of each frame |
| ``/plan/scene`` | foxglove.SceneUpdate | ``plans``: funnel path, catch, release, thrown ball |
| ``/arm/joints`` | foxglove.JointStates | ``control``: q, qd, commanded torque (effort) |
| ``/arm/control`` | juggle.Control (JSON) | ``control``: q, qd, tau, period error, mode |
| ``/arm/applied`` | juggle.Applied (JSON) | ``joints``: the simulation's state, applied torque |
| ``/arm/tracking_error`` | juggle.TrackingError (JSON) | ``control`` and ``plans``: q_ref - q |
| ``/tracking/balls`` | juggle.Tracks (JSON) | ``tracks``: every ball, the selected touchdown |
| ``/tracking/errors`` | juggle.TrackErrors (JSON) | ``tracks`` and ``truth``: estimate - truth |
| ``/planner/solves`` | juggle.Solve (JSON) | ``decisions``: solve time, status, slack |
| ``/planner/plans`` | juggle.Plan (JSON) | ``plans``: catch and release times, solve time |
| ``/log`` | foxglove.Log | ``notes`` (supervisor), ``events`` (tracker), ``throws`` |
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from foxglove.messages import JointState, JointStates, Log, LogLevel, SceneEntity, SceneUpdate

from juggle.config.schema import Config
from juggle.foxglove import scene
from juggle.foxglove.geometry import WORLD, LinkPoser, arm_shapes
from juggle.model.kinematics import Kinematics
from juggle.model.robot import load_robot
from juggle.planning.schedule import PlanSchedule
from juggle.planning.trajectory import JointTrajectory
from juggle.runtime.codec import decode_plan, frame_markers, phase_of
from juggle.runtime.records import DECISIONS, MAX_TRACKS, MAX_VISIBLE, MODES, untext
from juggle.tracking.phases import Phase

FOXGLOVE = "foxglove"  # schema family of the SDK's message types
# topic -> (schema name, the channels it is made from)
TOPICS: dict[str, tuple[str, tuple[str, ...]]] = {
    "/tf": ("foxglove.FrameTransforms", ("control",)),
    "/scene/arm": ("foxglove.SceneUpdate", ()),
    "/scene/setting": ("foxglove.SceneUpdate", ()),
    "/balls/truth": ("foxglove.SceneUpdate", ("truth",)),
    "/balls/tracks": ("foxglove.SceneUpdate", ("tracks",)),
    "/balls/touchdowns": ("foxglove.SceneUpdate", ("tracks",)),
    "/mocap/markers": ("foxglove.SceneUpdate", ("frames",)),
    "/plan/scene": ("foxglove.SceneUpdate", ("plans",)),
    "/arm/joints": ("foxglove.JointStates", ("control",)),
    "/arm/control": ("juggle.Control", ("control",)),
    "/arm/applied": ("juggle.Applied", ("joints",)),
    "/arm/tracking_error": ("juggle.TrackingError", ("control", "plans")),
    "/tracking/balls": ("juggle.Tracks", ("tracks",)),
    "/tracking/errors": ("juggle.TrackErrors", ("tracks", "truth")),
    "/planner/solves": ("juggle.Solve", ("decisions",)),
    "/planner/plans": ("juggle.Plan", ("plans",)),
    "/log": ("foxglove.Log", ("notes", "events", "throws")),
}
CHANNELS = ("truth", "joints", "frames", "tracks", "events", "plans", "decisions", "control",
            "throws", "notes")  # the log channels the topics are made from
PLAN_POINTS = 60  # funnel path samples of a plan
KEEP_PLANS = 16  # plans kept for the tracking error (the controller's newest ones)
JOINTS = ("j1", "j2", "j3", "j4")
NOTE_LEVEL = {"fault": LogLevel.Error, "stop": LogLevel.Warning, "safe_stop": LogLevel.Warning,
              "warning": LogLevel.Warning}


@dataclass(frozen=True)
class Message:
    """One message: ``topic``, run clock time ``t`` [s], and the ``message`` (a
    ``foxglove.messages`` value, or a dict for a JSON topic)."""

    t: float
    topic: str
    message: Any


def _vec(a: Any) -> list[float | None]:
    return [float(v) if math.isfinite(float(v)) else None for v in np.ravel(a)]


def _num(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


class Converter:
    """Records in, messages out (see the module docstring); ``cfg``: the run's configuration
    (its robot file, catch plane, workspace, throw target, partner region, ball size)."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        path = Path(cfg.robot.model) if cfg.robot.model else None
        self.shapes = arm_shapes(path)
        self.poser = LinkPoser(path)
        self.kin = Kinematics(load_robot(path))
        self.diameter = 2.0 * cfg.balls.radius
        self._plans: dict[int, JointTrajectory] = {}
        self._schedule: PlanSchedule[JointTrajectory] = PlanSchedule()
        self._added = 0  # plans added to the schedule (by seq)
        self._truth: np.ndarray | None = None  # the newest true positions (B, 3)

    # ------------------------------------------------------------------ static
    def static(self, t: float) -> list[Message]:
        """The arm's geometry and the setting, at ``t`` (the run's first time stamp)."""
        c = self.cfg
        setting = scene.setting_update(t, np.array(c.catch.workspace), c.catch.plane_z,
                                       c.throw.target, c.partner.region_min,
                                       c.partner.region_max)
        return [Message(t, "/scene/arm", scene.arm_update(t, self.shapes)),
                Message(t, "/scene/setting", setting)]

    # ------------------------------------------------------------------ records
    def convert(self, channel: str, records: np.ndarray) -> list[Message]:
        """The messages of ``records`` of ``channel`` (a channel no topic is made from: none)."""
        handler = getattr(self, f"_on_{channel}", None)
        if handler is None or channel not in CHANNELS:
            return []
        out: list[Message] = []
        for r in records:
            out.extend(handler(r))
        return out

    def _on_control(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        q, qd, tau = (np.array(r[k], dtype=float) for k in ("q", "qd", "tau"))
        mode = int(r["mode"])
        mode_name = MODES[mode] if 0 <= mode < len(MODES) else "?"
        out = []
        if np.all(np.isfinite(q)):
            pos, quat = self.poser.poses(q)
            out.append(Message(t, "/tf", scene.link_transforms(t, self.poser.frames, pos, quat)))
        out.append(Message(t, "/arm/joints", JointStates(timestamp=scene.stamp(t), joints=[
            JointState(name=n, position=_num(q[i]) or 0.0, velocity=_num(qd[i]) or 0.0,
                       effort=_num(tau[i]) or 0.0) for i, n in enumerate(JOINTS)])))
        out.append(Message(t, "/arm/control", {
            "t_tick": _num(r["t_tick"]), "q": _vec(q), "qd": _vec(qd), "tau": _vec(tau),
            "period_err_us": _num(float(r["period_err"]) * 1e6), "mode": mode_name,
            "stage": untext(r["stage"]), "plan": int(r["plan_seq"])}))
        ref = self._reference(int(r["plan_seq"]), float(r["t_tick"]))
        if ref is not None and mode_name == "track":
            q_ref, qd_ref = ref
            out.append(Message(t, "/arm/tracking_error", {
                "q_error": _vec(q_ref - q), "qd_error": _vec(qd_ref - qd),
                "q_ref": _vec(q_ref), "qd_ref": _vec(qd_ref)}))
        return out

    def _reference(self, plan_seq: int, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The controller's reference at ``t``: the plans up to ``plan_seq`` scheduled as the
        controller schedules them."""
        # only up to the newest plan received: a tick may name a plan whose record comes
        # later (the live stream reads the channels in batches)
        upto = min(plan_seq, max(self._plans, default=0))
        while self._added < upto:
            self._added += 1
            traj = self._plans.get(self._added)
            if traj is not None:
                self._schedule.add(traj)
        self._schedule.prune(t)
        traj = self._schedule.at(t)
        if traj is None:
            return None
        q, qd, _ = traj.sample(t)
        return q, qd

    def _on_joints(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        msg = {"t_state": _num(r["t_state"]), "q": _vec(r["q"]), "qd": _vec(r["qd"])}
        if "tau" in (r.dtype.names or ()):  # a log of before the applied torques: none
            msg["tau_applied"] = _vec(r["tau"])
        return [Message(t, "/arm/applied", msg)]

    def _on_truth(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        n = int(np.clip(r["n"], 0, MAX_VISIBLE))
        pos = np.array(r["pos"][:n], dtype=float)
        pos = pos[np.all(np.isfinite(pos), axis=1)]
        self._truth = pos
        return [Message(t, "/balls/truth", scene.truth_update(t, pos, self.diameter))]

    def _on_frames(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        m = frame_markers(r)
        m = m[np.all(np.isfinite(m), axis=1)]
        ent = SceneEntity(timestamp=scene.stamp(t), frame_id=WORLD, id="markers",
                          spheres=[scene.sphere(p, 0.02, (0.9, 0.9, 0.2, 0.8)) for p in m])
        return [Message(t, "/mocap/markers", SceneUpdate(entities=[ent]))]

    def _on_tracks(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        n = int(np.clip(r["n"], 0, MAX_TRACKS))
        ids = [int(v) for v in r["id"][:n]]
        phases = [phase_of(int(v)) for v in r["phase"][:n]]
        pos, vel = np.array(r["pos"][:n], dtype=float), np.array(r["vel"][:n], dtype=float)
        selected = int(r["selected"])
        sel = None if selected < 0 else selected
        out = [Message(t, "/balls/tracks", scene.tracks_update(t, ids, phases, pos,
                                                                self.diameter, sel))]
        td = np.array(r["td_pos"], dtype=float) if bool(r["has_td"]) else None
        std = np.array(r["td_std_xy"], dtype=float) if td is not None else None
        plane = self.cfg.catch.plane_z
        others = []
        for i, ph, p, v in zip(ids, phases, pos, vel, strict=True):
            if ph is Phase.FLIGHT_TO_ROBOT and i != sel:
                c = scene.plane_crossing(p, v, plane)
                if c is not None:
                    others.append(c)
        out.append(Message(t, "/balls/touchdowns", scene.touchdowns_update(t, td, std, others)))
        out.append(Message(t, "/tracking/balls", {
            "t_frame": _num(r["t_frame"]), "accepted": bool(r["accepted"]), "n": n,
            "selected": sel,
            "balls": [{"id": i, "phase": None if ph is None else ph.value, "pos": _vec(p),
                       "vel": _vec(v), "pos_std": _num(s)}
                      for i, ph, p, v, s in zip(ids, phases, pos, vel, r["pos_std"][:n],
                                                strict=True)],
            "touchdown": None if td is None else {
                "t": _num(r["td_t"]), "pos": _vec(td), "std_xy": _vec(std)}}))
        if self._truth is not None and len(self._truth) and n:
            d = np.linalg.norm(pos[:, None, :] - self._truth[None, :, :], axis=2)
            err = np.nanmin(d, axis=1)
            out.append(Message(t, "/tracking/errors", {
                "ids": ids, "error": _vec(err), "max": _num(np.nanmax(err)),
                "mean": _num(np.nanmean(err))}))
        return out

    def _on_plans(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        try:
            traj = decode_plan(r)
        except ValueError:
            return []  # a malformed plan record: the controller dropped it too
        seq = int(r["seq"])
        self._plans[seq] = traj
        for old in [s for s in self._plans if s <= seq - KEEP_PLANS]:
            del self._plans[old]
        times = np.linspace(traj.knots[0], traj.knots[-1], PLAN_POINTS)
        q, _, _, _ = traj.sample_many(times)
        path = np.array([self.kin.pose(qi).position for qi in q])
        catch = self.kin.pose(traj.sample(traj.t_catch)[0]).position
        rel = self.kin.state(*traj.sample(traj.t_release))
        flight = None
        if traj.t_release > t:  # the ball is still to be thrown: its planned flight
            flight = scene.ballistic(np.asarray(rel.x), np.asarray(rel.xd),
                                     float(self.cfg.throw.target[2]))
        return [Message(t, "/plan/scene", scene.plan_update(t, path, catch, rel.x, flight)),
                Message(t, "/planner/plans", {
                    "plan": seq, "ball": int(r["ball"]), "t_start": float(traj.knots[0]),
                    "t_catch": _num(traj.t_catch), "t_release": _num(traj.t_release),
                    "t_end": float(traj.knots[-1]), "solve_ms": _num(float(r["solve_s"]) * 1e3),
                    "release_speed": _num(np.linalg.norm(rel.xd))})]

    def _on_decisions(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        code = int(r["decision"])
        return [Message(t, "/planner/solves", {
            "t_call": _num(r["t_call"]), "ball": int(r["ball"]),
            "decision": DECISIONS[code] if 0 <= code < len(DECISIONS) else "?",
            "phase": untext(r["phase"]), "reason": untext(r["reason"]),
            "solve_ms": _num(float(r["solve_s"]) * 1e3), "iterations": int(r["iterations"]),
            "latency_ms": _num(float(r["latency"]) * 1e3), "plan": int(r["plan_seq"]),
            "slack": _num(r["slack"]), "moved": bool(r["moved"]),
            "funnel_slack": _num(r["funnel_slack"])})]

    def _on_events(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        old, new = phase_of(int(r["old"])), phase_of(int(r["new"]))
        cause = untext(r["cause"])
        text = (f"track {int(r['track'])}: {old.value if old else 'new'} -> "
                f"{new.value if new else 'ended'}" + (f" ({cause})" if cause else ""))
        return [self._log(t, LogLevel.Info, text, "tracking")]

    def _on_throws(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        outcome = untext(r["outcome"])
        level = LogLevel.Info if outcome == "success" else LogLevel.Warning
        text = (f"throw {int(r['index'])}: {outcome}"
                + (", met a ball" if bool(r["collided"]) else ""))
        return [self._log(t, level, text, "sim")]

    def _on_notes(self, r: np.void) -> list[Message]:
        t = float(r["t"])
        kind = untext(r["kind"])
        text = f"{kind}: {untext(r['message'])}"
        return [self._log(t, NOTE_LEVEL.get(kind, LogLevel.Info), text,
                          untext(r["process"]) or "supervisor")]

    @staticmethod
    def _log(t: float, level: LogLevel, text: str, name: str) -> Message:
        return Message(t, "/log", Log(timestamp=scene.stamp(t), level=level, message=text,
                                      name=name, file="", line=0))

"""Library values to channel records and back: frames, tracker outputs, events, planner
decisions, plans, control ticks, throws.

Pure functions on numpy records (the ``staging`` record of a writer, or a record read back), so
the live processes, the logger, the loader and the replay share one encoding.
"""

from __future__ import annotations

import math

import numpy as np

from juggle.planning.avoidance import Ball, TrafficModel
from juggle.planning.carry import next_touchdown
from juggle.planning.online import Decision, Prediction
from juggle.planning.trajectory import JointTrajectory
from juggle.runtime.records import DECISIONS, MAX_MARKERS, MAX_TRACKS, text, untext
from juggle.sim.truth import ThrowRecord
from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import FlightSummary, PhaseEvent, TrackerOutput
from juggle.tracking.phases import Phase
from juggle.tracking.selection import Workspace

PHASES = tuple(Phase)  # codes: index in this tuple; -1 for None
_NAN3 = np.full(3, np.nan)


def phase_code(p: Phase | None) -> int:
    return -1 if p is None else PHASES.index(p)


def phase_of(code: int) -> Phase | None:
    return None if code < 0 else PHASES[code]


# -- frames ----------------------------------------------------------------------------------

def encode_frame(rec: np.ndarray, t_frame: float, markers: np.ndarray) -> None:
    """Fill a frame record with ``markers`` (M, 3) [m] exposed at ``t_frame`` [s]; beyond
    :data:`MAX_MARKERS` the rest are dropped."""
    m = np.asarray(markers, dtype=float).reshape(-1, 3)[:MAX_MARKERS]
    rec["t_frame"] = t_frame
    rec["n"] = len(m)
    out = rec["markers"][0]
    out[:] = np.nan
    out[:len(m)] = m


def frame_markers(rec: np.void | np.ndarray) -> np.ndarray:
    """The markers (M, 3) of a frame record."""
    n = int(np.clip(rec["n"], 0, MAX_MARKERS))
    return np.array(rec["markers"][:n], dtype=float)


# -- tracker outputs -------------------------------------------------------------------------

def encode_balls(rec: np.ndarray, out: TrackerOutput, frame_seq: int,
                 funnel: np.ndarray | None) -> None:
    """Fill a ``balls`` record from one tracker output (the first :data:`MAX_TRACKS` balls)."""
    rec["t_frame"] = out.t
    rec["frame_seq"] = frame_seq
    rec["accepted"] = out.accepted
    rec["funnel"] = _NAN3 if funnel is None else funnel
    balls = out.balls[:MAX_TRACKS]
    rec["n"] = len(balls)
    ids, phases = rec["id"][0], rec["phase"][0]
    pos, vel, since, std = rec["pos"][0], rec["vel"][0], rec["since"][0], rec["pos_std"][0]
    ids[:], phases[:], pos[:], vel[:], since[:], std[:] = -1, -1, np.nan, np.nan, np.nan, np.nan
    for i, b in enumerate(balls):
        ids[i], phases[i] = b.id, phase_code(b.phase)
        pos[i], vel[i] = b.position, b.velocity
        since[i], std[i] = b.phase_since, float(np.linalg.norm(b.position_std))
    rec["selected"] = -1 if out.selected is None else out.selected
    td = out.selected_touchdown
    rec["has_td"] = td is not None
    if td is None:
        rec["td_t"], rec["td_pos"], rec["td_vel"] = np.nan, _NAN3, _NAN3
        rec["td_std_xy"], rec["td_std_t"] = np.nan, np.nan
    else:
        rec["td_t"], rec["td_pos"], rec["td_vel"] = td.t, td.position, td.velocity
        rec["td_std_xy"], rec["td_std_t"] = td.std_xy, td.std_t


def prediction_of(rec: np.void | np.ndarray, plane_z: float | None = None,
                  workspace: Workspace | None = None) -> Prediction | None:
    """The planner's input in a ``balls`` record: the selected ball's touchdown, or None; with
    the catch plane ``plane_z`` [m] and the ``workspace``, also the next other ball's
    touchdown time (``next_t``, adaptive carry) from the record's balls in flight to the
    robot."""
    if isinstance(rec, np.ndarray) and rec.ndim == 1:  # a (1,) staging record
        rec = rec[0]
    if int(rec["selected"]) < 0 or not bool(rec["has_td"]):
        return None
    next_t = None
    if plane_z is not None and workspace is not None:
        n = min(int(rec["n"]), MAX_TRACKS)
        flying = phase_code(Phase.FLIGHT_TO_ROBOT)
        ids, phases, pos, vel = rec["id"], rec["phase"], rec["pos"], rec["vel"]
        balls = [(int(ids[i]), pos[i], vel[i]) for i in range(n) if int(phases[i]) == flying]
        next_t = next_touchdown(balls, int(rec["selected"]), float(rec["t_frame"]), plane_z,
                                workspace)
    return Prediction(int(rec["selected"]), float(rec["td_t"]),
                      np.array(rec["td_pos"], dtype=float), np.array(rec["td_vel"], dtype=float),
                      next_t)


def with_traffic(model: TrafficModel | None, rec: np.void | np.ndarray,
                 prediction: Prediction | None) -> Prediction | None:
    """The traffic model's view of a ``balls`` record the planner reads
    (:meth:`TrafficModel.update <juggle.planning.avoidance.TrafficModel.update>` with the
    record's balls; ``prediction`` unchanged without a ``model``: collision avoidance and the
    beat cycle off). The planning process and the replay call this for the same records in
    the same order."""
    if model is None:
        return prediction
    if isinstance(rec, np.ndarray) and rec.ndim == 1:
        rec = rec[0]
    return model.update(float(rec["t_frame"]), balls_of(rec), prediction)


def balls_of(rec: np.void | np.ndarray) -> list[Ball]:
    """The tracked balls of a ``balls`` record as collision avoidance reads them
    (:data:`juggle.planning.avoidance.Ball`: id, phase, phase_since, position, velocity,
    position std; a record without ``since`` and ``pos_std``, from an older log: NaN and 0)."""
    if isinstance(rec, np.ndarray) and rec.ndim == 1:
        rec = rec[0]
    n = min(int(rec["n"]), MAX_TRACKS)
    names = rec.dtype.names or ()
    since = rec["since"] if "since" in names else np.full(MAX_TRACKS, np.nan)
    std = rec["pos_std"] if "pos_std" in names else np.zeros(MAX_TRACKS)
    return [(int(rec["id"][i]), PHASES[max(0, int(rec["phase"][i]))], float(since[i]),
             np.array(rec["pos"][i], dtype=float), np.array(rec["vel"][i], dtype=float),
             float(std[i])) for i in range(n)]


# -- events ----------------------------------------------------------------------------------

def encode_event(rec: np.ndarray, e: PhaseEvent) -> None:
    rec["t_event"], rec["track"] = e.t, e.track
    rec["old"], rec["new"] = phase_code(e.old), phase_code(e.new)
    rec["cause"] = text(e.cause or "", 24)
    f = e.flight
    rec["has_flight"] = f is not None
    rec["f_has_td"] = f is not None and f.touchdown is not None
    rec["f_td"], rec["f_td_std_t"] = np.nan, np.nan  # unused: NaN, not the last event's values
    if f is None:
        rec["f_t_start"], rec["f_t_end"], rec["f_apex_z"] = np.nan, np.nan, np.nan
        rec["f_origin"], rec["f_velocity"], rec["f_samples"] = np.nan, np.nan, -1
        return
    rec["f_t_start"], rec["f_t_end"] = f.t_start, f.t_end
    rec["f_origin"], rec["f_velocity"] = f.origin, f.velocity
    rec["f_apex_z"], rec["f_samples"] = f.apex_z, f.samples
    if f.touchdown is not None:
        td = f.touchdown
        rec["f_td"] = np.concatenate([[td.t], td.position, td.velocity, td.std_xy])
        rec["f_td_std_t"] = td.std_t


def decode_event(rec: np.void) -> PhaseEvent:
    flight = None
    if bool(rec["has_flight"]):
        td = None
        if bool(rec["f_has_td"]):
            v = np.array(rec["f_td"], dtype=float)
            td = Touchdown(float(v[0]), v[1:4], v[4:7], v[7:9], float(rec["f_td_std_t"]))
        flight = FlightSummary(float(rec["f_t_start"]), float(rec["f_t_end"]),
                               np.array(rec["f_origin"], dtype=float),
                               np.array(rec["f_velocity"], dtype=float),
                               float(rec["f_apex_z"]), td, int(rec["f_samples"]))
    cause = untext(rec["cause"]) or None
    return PhaseEvent(float(rec["t_event"]), int(rec["track"]), phase_of(int(rec["old"])),
                      phase_of(int(rec["new"])), cause, flight)


# -- planner decisions -----------------------------------------------------------------------

def encode_decision(rec: np.ndarray, decision: Decision, prediction: Prediction | None, *,
                    balls_seq: int, t_frame: float, t_call: float, latency: float) -> None:
    """Fill a ``decisions`` record with one planner call (``plan_seq`` is the caller's: the
    plan slot's sequence after the call). ``t_call``: the call's ``now`` [s]; ``latency``:
    the start offset it planned with [s]."""
    nan = math.nan
    tried = decision.attempted
    rec["balls_seq"], rec["t_frame"] = balls_seq, t_frame
    rec["t_call"], rec["latency"] = t_call, latency
    rec["ball"] = -1 if prediction is None else prediction.ball
    rec["pred_t"] = nan if prediction is None else prediction.t
    rec["pred_point"] = nan if prediction is None else prediction.point
    rec["phase"], rec["reason"] = text(decision.phase, 12), text(decision.reason, 80)
    rec["solve_s"] = nan if tried is None else tried.stats.total_time
    rec["iterations"] = -1 if tried is None else tried.stats.iterations
    rec["decision"] = DECISIONS.index(decision.code)
    rec["slack"] = nan if decision.slack is None else decision.slack
    rec["moved"] = decision.moved
    rec["funnel_slack"] = nan if decision.funnel_slack is None else decision.funnel_slack


# -- control ticks ---------------------------------------------------------------------------

def encode_control(rec: np.ndarray, *, t_tick: float, period_err: float, t_state: float,
                   q: np.ndarray, qd: np.ndarray, tau: np.ndarray, mode: int, stage: str,
                   plan_seq: int) -> None:
    """Fill a ``control`` record with one tick: the state it used (``t_state`` [s], q (4,)
    [rad], qd (4,) [rad/s]), the torques it sent (4,) [N m], the mode's index in
    :data:`~juggle.runtime.records.MODES`, the safe stop's stage and the plan in effect."""
    rec["t_tick"], rec["period_err"], rec["t_state"] = t_tick, period_err, t_state
    rec["q"], rec["qd"], rec["tau"], rec["mode"] = q, qd, tau, mode
    rec["stage"], rec["plan_seq"] = stage.encode(), plan_seq


# -- plans -----------------------------------------------------------------------------------

def encode_plan(rec: np.ndarray, traj: JointTrajectory) -> None:
    """Fill a plan record with ``traj`` (knots beyond the record's size raise ValueError)."""
    k = len(traj.knots)
    size = rec["knots"].shape[-1]
    if k > size:
        raise ValueError(f"a plan of {k} knots does not fit the channel's {size}")
    rec["n"] = k
    rec["t_catch"], rec["t_release"] = traj.t_catch, traj.t_release
    kn, st, jk = rec["knots"][0], rec["states"][0], rec["jerks"][0]
    kn[:], st[:], jk[:] = np.nan, np.nan, np.nan
    kn[:k], st[:k], jk[:k - 1] = traj.knots, traj.states, traj.jerks


def decode_plan(rec: np.void) -> JointTrajectory:
    """The trajectory in a plan record (ValueError if the record is malformed)."""
    k = int(rec["n"])
    if not 2 <= k <= rec["knots"].shape[-1]:
        raise ValueError(f"plan record with {k} knots")
    knots = np.array(rec["knots"][:k], dtype=float)
    if not (np.all(np.isfinite(knots)) and np.all(np.diff(knots) > 0)):
        raise ValueError("plan record with knot times not finite and increasing")
    return JointTrajectory(knots, np.array(rec["states"][:k], dtype=float),
                           np.array(rec["jerks"][:k - 1], dtype=float),
                           float(rec["t_catch"]), float(rec["t_release"]))


# -- throws ----------------------------------------------------------------------------------

def encode_throw(rec: np.ndarray, r: ThrowRecord) -> None:
    rec["index"], rec["t_throw"], rec["ball"] = r.index, r.t, r.ball
    rec["target"], rec["t_target"] = r.target, r.t_target
    rec["caught"], rec["collided"] = r.caught, r.collided
    rec["t_caught"] = math.nan if r.t_caught is None else r.t_caught
    rec["outcome"] = text(r.outcome or "", 24)
    rec["t_end"] = math.nan if r.t_end is None else r.t_end
    rec["attempt"] = r.attempt

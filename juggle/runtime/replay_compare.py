"""How a replayed record differs from the recorded one: the comparisons of ``juggle replay``.

Each function compares one kind of record of a run's log (a ``balls`` record, a frame's phase
events, a planner call's input and its collision avoidance) with what the replay made of the
same input, and says how they differ in one line ('' or [] when they do not, within ``tol``:
absolute, in the records' units). Used by :mod:`juggle.runtime.replay`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from juggle.planning.online import Decision, Prediction
from juggle.runtime.codec import encode_event
from juggle.runtime.records import untext
from juggle.tracking.events import PhaseEvent


def compare_input(rec: np.void, p: Prediction | None, tol: float) -> str:
    """How the replayed prediction differs from the one the live call logged ('' if not)."""
    live_ball = int(rec["ball"])
    if p is None:
        return "" if live_ball < 0 else f"input: recorded ball {live_ball}, replayed none"
    if live_ball < 0:
        return f"input: recorded none, replayed ball {p.ball}"
    if live_ball != p.ball:
        return f"input: recorded ball {live_ball}, replayed ball {p.ball}"
    dt = abs(float(rec["pred_t"]) - p.t)
    dx = deviation(rec["pred_point"], p.point)
    if dt > tol or dx > tol:
        return f"input: ball {p.ball} touchdown moved by {dt:.3g} s, {dx:.3g} m"
    return ""


def compare_slack(rec: np.void, decision: Decision, tol: float) -> str:
    """How a replayed plan's collision avoidance differs from the recorded one ('' if not,
    or if the log has no avoidance fields)."""
    if "slack" not in (rec.dtype.names or ()):
        return ""
    live, new = float(rec["slack"]), decision.slack
    new_f = math.nan if new is None else float(new)
    same = _same(live, new_f, tol) and bool(rec["moved"]) == decision.moved
    if "funnel_slack" in (rec.dtype.names or ()):  # logs since the funnel's clearance
        f_live = float(rec["funnel_slack"])
        f_new = math.nan if decision.funnel_slack is None else float(decision.funnel_slack)
        if not _same(f_live, f_new, tol):
            return (f"avoidance: recorded funnel slack {f_live:.4g} m; replayed "
                    f"{f_new:.4g} m")
    if same:
        return ""
    return (f"avoidance: recorded slack {live:.4g} m, moved {bool(rec['moved'])}; replayed "
            f"{new_f:.4g} m, moved {decision.moved}")


def _same(a: float, b: float, tol: float) -> bool:
    """Two slacks agree: both NaN, equal (inf), or within ``tol``."""
    return (math.isnan(a) and math.isnan(b)) or a == b or (
        math.isfinite(a) and math.isfinite(b) and abs(a - b) <= tol)


def compare_balls(live: np.void, new: np.void, tol: float) -> list[tuple[str, str]]:
    """The differences of a replayed ``balls`` record from the recorded one, by kind."""
    out: list[tuple[str, str]] = []
    if bool(live["accepted"]) != bool(new["accepted"]):
        out.append(("accepted", f"accepted: recorded {bool(live['accepted'])}, replayed "
                                f"{bool(new['accepted'])}"))
    n0, n1 = int(live["n"]), int(new["n"])
    if n0 != n1:
        out.append(("tracks", f"tracks: recorded {n0}, replayed {n1}"))
    n = min(n0, n1)
    ids0, ids1 = live["id"][:n].tolist(), new["id"][:n].tolist()
    if ids0 != ids1:
        out.append(("ids", f"ids: recorded {live['id'][:n0].tolist()}, replayed "
                           f"{new['id'][:n1].tolist()}"))
    elif live["phase"][:n].tolist() != new["phase"][:n].tolist():
        out.append(("phases", f"phases of {ids0}: recorded {live['phase'][:n].tolist()}, "
                              f"replayed {new['phase'][:n].tolist()}"))
    if ids0 == ids1:
        dp = deviation(live["pos"][:n], new["pos"][:n])
        dv = deviation(live["vel"][:n], new["vel"][:n])
        if dp > tol or dv > tol:
            out.append(("state", f"ball states moved by {dp:.3g} m, {dv:.3g} m/s"))
    s0, s1 = int(live["selected"]), int(new["selected"])
    if s0 != s1:
        out.append(("selected", f"selected: recorded {ball_name(s0)}, replayed {ball_name(s1)}"))
    h0, h1 = bool(live["has_td"]), bool(new["has_td"])
    if h0 != h1:
        out.append(("touchdown", f"touchdown: recorded {'one' if h0 else 'none'}, replayed "
                                 f"{'one' if h1 else 'none'}"))
    elif h0:
        dt = abs(float(live["td_t"]) - float(new["td_t"]))
        dx = deviation(live["td_pos"], new["td_pos"])
        dv = deviation(live["td_vel"], new["td_vel"])
        if dt > tol or dx > tol or dv > tol:
            out.append(("touchdown", f"touchdown moved by {dt:.3g} s, {dx:.3g} m, "
                                     f"{dv:.3g} m/s"))
    return out


def events_by_frame(events: np.ndarray, tracks: np.ndarray) -> dict[int, list[np.void]]:
    """The recorded phase events of each frame: the tracking process publishes a frame's
    events with the same time stamp ``t`` as its ``tracks`` record."""
    frame_of = {t: int(s) for t, s in zip(tracks["t"].tolist(), tracks["frame_seq"].tolist(),
                                           strict=True)}
    out: dict[int, list[np.void]] = {}
    for e in events:
        fs = frame_of.get(float(e["t"]))
        if fs is not None:
            out.setdefault(fs, []).append(e)
    return out


def compare_frame_events(live: list[np.void], replayed: tuple[PhaseEvent, ...], tol: float,
                          staging: np.ndarray) -> list[str]:
    """How the replayed events of one frame differ from the recorded ones."""
    out = []
    for a, e in zip(live, replayed, strict=False):
        encode_event(staging, e)
        what = event_difference(a, staging[0], tol)
        if what:
            out.append(what)
    if len(live) != len(replayed):
        out.append(f"events: {len(live)} recorded, {len(replayed)} replayed in this frame")
    return out


def event_difference(a: np.void, b: np.void, tol: float) -> str:
    def show(r: np.void) -> str:
        return f"track {int(r['track'])} {int(r['old'])}->{int(r['new'])} " \
               f"{untext(r['cause']) or ''}".rstrip()
    if (int(a["track"]), int(a["old"]), int(a["new"]), bytes(a["cause"])) != \
            (int(b["track"]), int(b["old"]), int(b["new"]), bytes(b["cause"])) or \
            abs(float(a["t_event"]) - float(b["t_event"])) > tol:
        return f"event: recorded {show(a)} at {float(a['t_event']):.4f} s, replayed {show(b)} " \
               f"at {float(b['t_event']):.4f} s"
    if bool(a["has_flight"]) != bool(b["has_flight"]):
        return f"event {show(a)}: flight summary recorded {bool(a['has_flight'])}, replayed " \
               f"{bool(b['has_flight'])}"
    if bool(a["has_flight"]):  # the flight fields are meaningful only with a flight
        fields = ["f_t_start", "f_t_end", "f_origin", "f_velocity", "f_apex_z"]
        dev = max(deviation(a[k], b[k]) for k in fields)
        same = int(a["f_samples"]) == int(b["f_samples"]) and \
            bool(a["f_has_td"]) == bool(b["f_has_td"])
        if same and bool(a["f_has_td"]):
            dev = max(dev, deviation(a["f_td"], b["f_td"]),
                      deviation(a["f_td_std_t"], b["f_td_std_t"]))
        if not same or dev > tol:
            return f"event {show(a)}: flight summary moved by {dev:.3g}"
    return ""


def deviation(a: Any, b: Any) -> float:
    """Largest absolute difference of two arrays: NaN against NaN (both unused) is equal, NaN
    against a number is infinitely far."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        return math.inf
    if x.size == 0:
        return 0.0
    nx, ny = np.isnan(x), np.isnan(y)
    if (nx != ny).any():
        return math.inf
    both = ~nx
    if not both.any():
        return 0.0
    with np.errstate(invalid="ignore"):
        d = np.abs(x[both] - y[both])
    d = np.where(x[both] == y[both], 0.0, d)  # equal infinities
    return float(d.max())


def ball_name(i: int) -> str:
    return "none" if i < 0 else f"ball {i}"

"""What `juggle run` shows while it runs: a rich Live dashboard, or one status line.

The supervisor takes a :class:`Snapshot` (plain values read from the status slots, the balls
slot and the throws ring) a few times a second; :func:`render` turns it into a rich table and
:func:`status_line` into the one line of ``--headless``. Both are pure functions of the
snapshot, tested with a capture console. They show the processes that run (the supervisor's
status readers); in the lab (``runtime.world: lab``, no sim process) there is no ground truth,
so instead of the decided throws they show the balls the tracker follows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from rich.console import Group
from rich.table import Table
from rich.text import Text

from juggle.hardware.natnet.receiver import REJECT_REASONS
from juggle.runtime.codec import phase_of
from juggle.runtime.records import PROCESSES, STATE_NAMES, STATS, untext
from juggle.sim.truth import SUCCESS

STAGES = ("run", "damp", "hold", "idle")


@dataclass(frozen=True)
class ProcessView:
    """One process: state, pid, heartbeat age [s], named statistics, last message."""

    name: str
    state: str
    pid: int
    beat_age: float
    stats: dict[str, float]
    message: str


@dataclass(frozen=True)
class Snapshot:
    """The run at one moment (times [s])."""

    t: float
    duration: float | None
    processes: tuple[ProcessView, ...]
    balls: tuple[tuple[int, str], ...]  # (track id, phase)
    selected: int | None
    outcomes: tuple[bool, ...]  # decided throws, True: returned
    watchdog: str
    extra: dict[str, Any] = field(default_factory=dict)
    catches: int = 0  # decided throws the robot caught (whatever became of its throw)
    truth: bool = True  # the sim process's ground truth exists (False in the lab)

    def process(self, name: str) -> ProcessView | None:
        for p in self.processes:
            if p.name == name:
                return p
        return None

    def stat(self, name: str, key: str) -> float:
        p = self.process(name)
        return math.nan if p is None else p.stats.get(key, math.nan)


class SnapshotTaker:
    """Reads a supervisor's channels into snapshots (keeps the throw outcomes seen so far)."""

    def __init__(self) -> None:
        self.outcomes: list[bool] = []
        self.catches = 0
        self._beats: dict[str, tuple[int, float]] = {}

    def take(self, sup: Any) -> Snapshot:
        now = sup.clock.now()
        for rec in sup.throws.read():
            self.outcomes.append(untext(rec["outcome"]) == SUCCESS)
            self.catches += bool(rec["caught"])
        procs = []
        for name in (n for n in PROCESSES if n in sup.status):  # the processes that run
            rec = sup.status[name].read()
            if rec is None:
                procs.append(ProcessView(name, "starting", 0, math.nan, {}, ""))
                continue
            seq = int(rec["seq"])
            last = self._beats.get(name)
            if last is None or last[0] != seq:
                self._beats[name] = (seq, now)
            age = now - self._beats[name][1]
            stats = {k: float(rec["stats"][i]) for i, k in enumerate(STATS[name])}
            procs.append(ProcessView(name, STATE_NAMES[int(rec["state"])], int(rec["pid"]),
                                     age, stats, untext(rec["message"])))
        balls: list[tuple[int, str]] = []
        selected = None
        b = sup.balls.read()
        if b is not None:
            for i in range(int(b["n"])):
                ph = phase_of(int(b["phase"][i]))
                balls.append((int(b["id"][i]), "?" if ph is None else ph.value))
            selected = int(b["selected"]) if int(b["selected"]) >= 0 else None
        watchdog = "ok"
        beats = getattr(sup, "beats", None)
        if beats is not None and (closest := beats.closest()) is not None:
            watchdog = f"ok (closest: {closest[0]} at {closest[1]:.0%} of its limit)"
        if sup.notes_written:
            kind, proc, msg = sup.notes_written[-1]
            if kind != "start":
                watchdog = f"{kind}: {proc}: {msg}"
        return Snapshot(now, sup.duration, tuple(procs), tuple(balls), selected,
                        tuple(self.outcomes), watchdog, catches=self.catches,
                        truth="sim" in sup.status)


def streaks(outcomes: tuple[bool, ...]) -> tuple[int, int]:
    """(current, best) runs of returned throws."""
    best = cur = 0
    for ok in outcomes:
        cur = cur + 1 if ok else 0
        best = max(best, cur)
    return cur, best


def _f(x: float, fmt: str = ".1f") -> str:
    return "-" if not math.isfinite(x) else format(x, fmt)


def _rejected(s: Snapshot) -> str:
    """The mocap process's rejected datagrams: the total and the non-zero reasons."""
    total = s.stat("mocap", "bad_packets")
    if not math.isfinite(total):
        return "-"
    parts = [f"{k} {s.stat('mocap', k):.0f}" for k in REJECT_REASONS
             if math.isfinite(s.stat("mocap", k)) and s.stat("mocap", k) > 0]
    return f"{total:.0f}" + (f" ({', '.join(parts)})" if parts else "")


def _trial(s: Snapshot) -> str:
    """The ground truth's throws, caught, returned and streaks; in the lab (no ground truth)
    the tracked balls and the selected one."""
    if not s.truth:
        sel = "-" if s.selected is None else str(s.selected)
        return f"lab: balls tracked {len(s.balls)} selected {sel}"
    n = len(s.outcomes)
    ok = sum(s.outcomes)
    cur, best = streaks(s.outcomes)
    rate = f"{100 * ok / n:.0f}%" if n else "-"
    return f"throws {n} caught {s.catches} returned {ok} ({rate}) streak {cur}/{best}"


def status_line(s: Snapshot) -> str:
    """One line: time, throws, successes, streaks (the lab: tracked balls), planner and
    control figures, faults."""
    stage = s.stat("control", "stage")
    stage_name = STAGES[int(stage)] if math.isfinite(stage) and 0 <= stage < 4 else "-"
    return (f"t={s.t:6.1f}s {_trial(s)} | "
            f"plan p50 {_f(s.stat('planning', 'solve_ms_p50'))} ms "
            f"p99 {_f(s.stat('planning', 'solve_ms_p99'))} ms | "
            f"control p99 err {_f(s.stat('control', 'period_err_us_p99'), '.0f')} us "
            f"overruns {_f(s.stat('control', 'overruns'), '.0f')} {stage_name} | "
            f"watchdog {s.watchdog}")


def render(s: Snapshot) -> Group:
    """The dashboard: balls and trial, planner and control, processes and channels."""
    n, ok = len(s.outcomes), sum(s.outcomes)
    cur, best = streaks(s.outcomes)
    if s.truth:
        trial = (f"   throws {n}   caught {s.catches}   returned {ok}"
                 + (f" ({100 * ok / n:.0f} %)" if n else "")
                 + f"   streak {cur} (best {best})")
    else:
        trial = f"   lab (no ground truth)   balls tracked {len(s.balls)}"
    head = Text(f"juggle run   t = {s.t:.1f} s"
                + (f" / {s.duration:g} s" if s.duration else "")
                + trial, style="bold")
    balls = Table(title="balls", expand=False)
    balls.add_column("track")
    balls.add_column("phase")
    for tid, phase in s.balls:
        mark = " <- selected" if tid == s.selected else ""
        balls.add_row(str(tid), Text(phase + mark))
    perf = Table(title="planner / control", expand=False)
    perf.add_column("figure")
    perf.add_column("value", justify="right")
    rows = [
        ("solve p50 [ms]", _f(s.stat("planning", "solve_ms_p50"))),
        ("solve p99 [ms]", _f(s.stat("planning", "solve_ms_p99"))),
        ("plans / s", _f(s.stat("planning", "replan_hz"))),
        ("mocap to plan p50 [ms]", _f(s.stat("planning", "mocap_to_plan_ms_p50"))),
        ("period error p99 [us]", _f(s.stat("control", "period_err_us_p99"), ".0f")),
        ("overruns", _f(s.stat("control", "overruns"), ".0f")),
        ("frame to tracker p50 [us]", _f(s.stat("tracking", "latency_us_p50"), ".0f")),
        ("frame to tracker p99 [us]", _f(s.stat("tracking", "latency_us_p99"), ".0f")),
        ("plan to control p50 [us]", _f(s.stat("control", "plan_latency_us_p50"), ".0f")),
        ("frames dropped", _f(s.stat("tracking", "dropped"), ".0f")),
        ("mocap datagrams rejected", _rejected(s)),
        ("mocap markers implausible", _f(s.stat("mocap", "implausible_outside")
                                         + s.stat("mocap", "implausible_jump"), ".0f")),
        ("CAN frames unsolicited / malformed",
         f"{_f(s.stat('control', 'can_unsolicited'), '.0f')} / "
         f"{_f(s.stat('control', 'can_malformed'), '.0f')}"),
        ("records dropped (logger)", _f(s.stat("logger", "dropped"), ".0f")),
    ]
    if s.process("foxglove") is not None:  # juggle run --foxglove
        rows.append(("Foxglove messages / dropped / slow viewers",
                     f"{_f(s.stat('foxglove', 'messages'), '.0f')} / "
                     f"{_f(s.stat('foxglove', 'dropped'), '.0f')} / "
                     f"{_f(s.stat('foxglove', 'slow_viewers'), '.0f')}"))
    for k, v in rows:  # Text, not str: rich would take "[ms]" for markup and drop it
        perf.add_row(Text(k), v)
    procs = Table(title=Text(f"processes   watchdog: {s.watchdog}"), expand=False)
    for col in ("process", "state", "pid", "beat age [ms]", "message"):
        procs.add_column(Text(col))
    for p in s.processes:  # messages may hold brackets ("[Errno 22]"): plain text too
        procs.add_row(p.name, p.state, str(p.pid), _f(p.beat_age * 1e3, ".0f"),
                      Text(p.message[:60]))
    return Group(head, balls, perf, procs)

"""The supervisor of `juggle run`: it owns the channels, starts and watches the processes,
and stops the run safely.

Life of a run:

1. create the run directory (``<logging.dir>/<YYYYmmdd-HHMMSS>/``) and every channel;
2. start the processes (multiprocessing, spawn; :func:`process_names`: the sim process only
   with ``runtime.world: sim``, none in the lab) and write ``processes.json`` at once (the
   processes that run, no others);
3. wait until all are ready, then publish the start (the run clock's epoch);
4. watch, at 50 Hz: process sentinels (a dead process), heartbeats (a stalled one:
   :class:`~juggle.runtime.policies.Heartbeats`), faults the processes report, SIGINT/SIGTERM
   and ``--duration``; refresh the dashboard;
5. on any of these: order the safe stop (the control process damps with gravity compensation
   until the arm is still, holds, then idles) and wait for idle; if the control process
   itself is dead, the simulated WAM's own watchdog idles the arm (in the lab the WAM's
   safety module does: a note says so, nothing reports it);
6. shut the processes down in order (a stalled or unresponsive one is killed), let the logger
   drain, write ``summary.json``, unlink the channels (and the shared-memory CAN bus,
   ``runtime.robot: can`` on ``can.interface: juggle_shm``, which it creates with the
   channels: software in the loop, or a test that plays the lab on it).

Exit status: 0 for a requested stop (signal or duration), 1 for a fault, with one line naming
the process and the reason.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import signal
import sys
import time
from typing import Any, TextIO

import yaml

from juggle.config import Config, plain
from juggle.ipc.channels import create_all, new_prefix, open_reader, open_writer, unlink_all
from juggle.ipc.segment import memory_ordering_ok
from juggle.runtime import realtime
from juggle.runtime.clock import RunClock
from juggle.runtime.logfiles import load_run, write_channels
from juggle.runtime.node import RunContext, entry
from juggle.runtime.policies import Heartbeats
from juggle.runtime.processes import (
    SHUTDOWN_ORDER,
    VIEWERS,
    Outcome,
    new_run_dir,
    periods,
    process_names,
    process_table,
    result_tail,
    schedule,
)
from juggle.runtime.records import (
    FAULT,
    FLUSH,
    LOGGED,
    READY,
    RUN,
    SAMPLED,
    SHUTDOWN,
    STATE_NAMES,
    STATS,
    STOP_ARM,
    channel_specs,
    text,
    untext,
)
from juggle.sim.partner import protocol

POLL = 0.02  # [s] the supervisor's watch period
IDLE_STAGE = 3  # index of "idle" in the control process's stage statistic


class Supervisor:
    """Runs one live session; :meth:`run` returns its :class:`Outcome`.

    ``view`` is called with the supervisor at ``runtime.dashboard_hz`` (the dashboard or the
    headless status line); ``out`` receives the warnings and the final line."""

    def __init__(self, cfg: Config, duration: float | None = None, view: Any = None,
                 out: TextIO | None = None) -> None:
        self.cfg = cfg
        self.rt = cfg.runtime
        self.names = process_names(cfg)  # the processes of this run
        self.duration = duration
        self.view = view
        self.out = out or sys.stderr
        self.run_dir = new_run_dir(cfg.logging.dir)
        self.specs = channel_specs(cfg, self.rt.ring_seconds)
        self.prefix = new_prefix()
        self.procs: dict[str, Any] = {}
        self.status: dict[str, Any] = {}
        self.clock = RunClock(time.monotonic())
        self.started = False
        self._signal: str | None = None
        self._killed: set[str] = set()
        self._lost: set[str] = set()  # viewers that died or stalled during the run
        self.notes_written: list[tuple[str, str, str]] = []
        self._table: list[dict[str, Any]] = []
        self.beats: Heartbeats | None = None
        self.realtime: dict[str, Any] = {}  # what the supervisor's own placement gave

    # -- life --------------------------------------------------------------------------------
    def run(self) -> Outcome:
        (self.run_dir / "config.yaml").write_text(yaml.safe_dump(plain(self.cfg),
                                                                 sort_keys=False))
        self._prepare_library()
        write_channels(self.run_dir, self.specs, (*LOGGED, *SAMPLED))
        if not memory_ordering_ok():
            self._warn("this CPU is not x86-64: the channels' memory ordering is unverified")
        segments = create_all(self.specs, self.prefix)
        try:
            bus = self._create_bus()
        except BaseException:
            unlink_all(segments)
            raise
        old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            for s in old:
                signal.signal(s, self._on_signal)
            self._open()
            outcome = self._supervise()
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            self._close()
            unlink_all(segments)
            if bus is not None:
                bus.close()
        return outcome

    def _create_bus(self) -> Any:
        """The shared-memory CAN bus (``runtime.robot: can`` on ``can.interface:
        juggle_shm``): software in the loop, or in ``runtime.world: lab`` a test that plays
        the lab's WAM on it; else None. A bus left by a crashed run is removed."""
        c = self.cfg.can
        if self.rt.robot != "can" or c.interface != "juggle_shm":
            return None
        from juggle.hardware.canbus import create_bus, unlink_stale

        removed = unlink_stale(c.channel)
        if removed:
            self._warn(f"removed the stale CAN bus {c.channel} of a crashed run")
        return create_bus(c.channel, max(c.node, c.emulator_node) + 1)

    def _open(self) -> None:
        spec = {s.name: s for s in self.specs}
        self.sup = open_writer(spec["supervisor"], self.prefix)
        self.notes = open_writer(spec["notes"], self.prefix)
        # only the processes that run: the dashboard shows what is in here
        self.status = {p: open_reader(spec[f"status.{p}"], self.prefix) for p in self.names}
        self.balls = open_reader(spec["balls"], self.prefix)
        self.throws = open_reader(spec["throws"], self.prefix)
        self._ends = [self.sup, self.notes, self.balls, self.throws, *self.status.values()]

    def _close(self) -> None:
        for end in getattr(self, "_ends", []):
            end.close()

    def _supervise(self) -> Outcome:
        sched = schedule(self.cfg, self.names, realtime.grant(99))
        for line in sched.messages:
            print(f"juggle run: {line}", file=self.out, flush=True)
        ctx = RunContext(self.cfg, self.specs, self.prefix, str(self.run_dir),
                         sched.placements, self.rt.lock_memory)
        self._command(0, "")
        spawn = mp.get_context("spawn")
        for name in self.names:
            p = spawn.Process(target=entry, args=(ctx, name), name=f"juggle-{name}")
            p.start()
            self.procs[name] = p
        self._place_self(sched.placements["supervisor"])
        self._write_processes(ctx)
        fault = self._wait_ready()
        if fault is None:
            if "foxglove" in self.names:
                port = int(self.stat("foxglove", "port"))
                print(f"juggle run: Foxglove: ws://{self.cfg.foxglove.host}:{port} (open "
                      "connection in the Foxglove app)", file=self.out, flush=True)
            self.clock = RunClock(time.monotonic())
            self._command(RUN, "")
            self.started = True
            self._note("start", "supervisor", f"run started in {self.run_dir}")
            fault, reason = self._watch()
        else:
            reason = fault[1]
        process = fault[0] if fault else None
        self._stop_arm(reason, process)
        self._shutdown(process)
        realtime.leave_fifo()  # the summary is ordinary work
        summary = self._summarize(reason, process)
        code = 1 if fault else 0
        message = f"fault: {process}: {reason}" if fault else f"stopped: {reason}"
        tail = result_tail(summary, self.rt.world) if self.started else ""
        return Outcome(code, f"{message}{tail}; log: {self.run_dir}", process, self.run_dir)

    # -- start -------------------------------------------------------------------------------
    def _write_processes(self, ctx: RunContext | None) -> None:
        """``processes.json``: at the start what was asked; once all are ready, with what
        each process got (``realtime``: cpu, fifo priority, niceness, locked memory); the
        supervisor's own row last."""
        if ctx is not None:
            pids = {n: p.pid for n, p in self.procs.items()} | {"supervisor": os.getpid()}
            self._table = process_table(pids, ctx.placements, ctx.lock_memory)
            self._table[-1]["realtime"] = self.realtime
        else:
            for row in self._table:
                if row["name"] not in self.status:  # the supervisor itself
                    continue
                rec = self.status[row["name"]].read()
                with contextlib.suppress(ValueError, TypeError):
                    row["realtime"] = json.loads(untext(rec["message"]))
        table = self._table
        (self.run_dir / "processes.json").write_text(json.dumps(table, indent=1))

    def _place_self(self, place: Any) -> None:
        """The supervisor's own tier, taken once its children are started (they would inherit
        it)."""
        got, warnings = realtime.apply(place.cpu, place.fifo, False, place.nice)
        self.realtime = got
        for w in warnings:
            self._warn(f"supervisor: {w}")

    def _wait_ready(self) -> tuple[str, str] | None:
        deadline = time.monotonic() + self.rt.start_timeout
        while time.monotonic() < deadline:
            if self._signal:
                return ("supervisor", f"{self._signal} during the start")
            pending = []
            for name, p in self.procs.items():
                rec = self.status[name].read()
                if p.exitcode is not None:
                    return (name, self._death(name, rec))
                if rec is not None and int(rec["state"]) == FAULT:
                    return (name, untext(rec["message"]))
                if rec is None or int(rec["state"]) != READY:
                    pending.append(name)
            if not pending:
                self._write_processes(None)
                return None
            time.sleep(POLL)
        return ("supervisor", f"not ready within runtime.start_timeout = "
                              f"{self.rt.start_timeout:g} s: {', '.join(pending)}")

    # -- watch -------------------------------------------------------------------------------
    def _watch(self) -> tuple[tuple[str, str] | None, str]:
        rt = self.rt
        beats = self.beats = Heartbeats(periods(self.cfg), rt.watchdog_periods,
                                        rt.watchdog_min)
        view_every = 1.0 / rt.dashboard_hz
        next_view = 0.0
        while True:
            time.sleep(POLL)
            now = self.clock.now()
            if self._signal:
                return None, f"{self._signal} received"
            if self.duration is not None and now >= self.duration:
                return None, f"--duration {self.duration:g} s elapsed"
            if (done := self._protocol_done()) is not None:
                return None, done
            for name, p in self.procs.items():
                if name in self._lost:
                    continue
                rec = self.status[name].read()
                msg = None
                if p.exitcode is not None:
                    msg = self._death(name, rec)
                elif rec is not None and int(rec["state"]) == FAULT:
                    msg = untext(rec["message"])
                elif (stall := beats.observe(name, self.status[name].seq, now)) is not None:
                    self._killed.add(name)
                    msg = (f"stalled: no heartbeat for {stall.silent_for:.2f} s (limit "
                           f"{stall.limit:.2f} s)")
                if msg is None:
                    continue
                if name in VIEWERS:  # off the control path: the run goes on without it
                    self._lost.add(name)
                    if name in self._killed:
                        p.kill()
                    self._note("viewer_lost", name, f"{msg}; the run goes on without it")
                    self._warn(f"{name}: {msg}; the run goes on without it")
                    continue
                return (name, msg), msg
            if self.view is not None and now >= next_view:
                next_view = now + view_every
                self.view(self)

    def _protocol_done(self) -> str | None:
        """With ``study.condition``: the reason to stop once its attempts are done, from the
        sim process's ground truth (a simulated world) or the tracker's count (the lab)."""
        proto = protocol(self.cfg)
        if proto is None:
            return None
        balls, attempts = proto
        if "sim" in self.status:
            rec = self.status["sim"].read()
            done = rec is not None and float(rec["stats"][STATS["sim"].index(
                "protocol_done")]) >= 1.0
        else:
            rec = self.status["tracking"].read() if "tracking" in self.status else None
            done = rec is not None and float(rec["stats"][STATS["tracking"].index(
                "attempts_ended")]) >= attempts
        return f"condition {balls} done: {attempts} attempts" if done else None

    def _death(self, name: str, rec: Any) -> str:
        code = self.procs[name].exitcode
        if code is not None and code < 0:
            try:
                how = f"killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"killed by signal {-code}"
        else:
            how = f"exited with status {code}"
        last = untext(rec["message"]) if rec is not None else ""
        return f"died ({how})" + (f"; its last message: {last}" if last else "")

    # -- stop --------------------------------------------------------------------------------
    def _stop_arm(self, reason: str, process: str | None) -> None:
        kind = "fault" if process else "stop"
        self._note(kind, process or "supervisor", reason)
        self._command(STOP_ARM, reason)
        if not self.started:
            return
        control, sim = self.procs["control"], self.procs.get("sim")
        deadline = time.monotonic() + self.rt.stop_timeout
        if control.exitcode is None and "control" not in self._killed:
            while time.monotonic() < deadline and control.exitcode is None:
                if self.stat("control", "stage") == IDLE_STAGE:
                    self._note("safe_stop", "control", "the arm is idle after the safe stop")
                    return
                time.sleep(POLL)
            self._note("safe_stop_timeout", "control",
                       f"the arm did not reach idle within runtime.stop_timeout = "
                       f"{self.rt.stop_timeout:g} s")
            return
        if sim is None:  # the lab: nobody here can see the arm once control is gone
            self._note("wam_watchdog", "supervisor",
                       "the control process is gone: the WAM's own safety module idles the "
                       "arm (heartbeat fault: no position requests); not observed from here, "
                       "see the pendant")
            return
        while time.monotonic() < deadline and sim.exitcode is None:
            if self.stat("sim", "idle_watchdog") > 0:
                how = ("no position requests: the WAM emulator's safety module idled the arm "
                       "(its heartbeat fault, or a velocity or torque fault before it)"
                       if self.rt.robot == "can" else
                       "no commands: the simulated WAM idled the arm")
                self._note("robot_watchdog", "sim", how)
                return
            time.sleep(POLL)
        self._note("robot_watchdog_timeout", "sim", "the simulated WAM did not report idle")

    def _shutdown(self, culprit: str | None) -> None:
        self._command(SHUTDOWN, "shutdown")
        for name in self._killed:
            self.procs[name].kill()
        for name in SHUTDOWN_ORDER:
            if name in self.procs:
                self._join(self.procs[name])
        self._command(FLUSH, "flush")
        self._join(self.procs.get("logger"))

    def _join(self, p: Any) -> None:
        if p is None:
            return
        p.join(self.rt.join_timeout)
        if p.exitcode is None:
            p.kill()
            p.join(2.0)

    # -- helpers -----------------------------------------------------------------------------
    def stat(self, process: str, key: str) -> float:
        """The newest value of a process's named statistic (NaN if none yet)."""
        rec = self.status[process].read()
        if rec is None:
            return float("nan")
        return float(rec["stats"][STATS[process].index(key)])

    def state(self, process: str) -> str:
        rec = self.status[process].read()
        return "starting" if rec is None else STATE_NAMES[int(rec["state"])]

    def _command(self, command: int, reason: str) -> None:
        s = self.sup.staging
        s["command"], s["t0"], s["reason"] = command, self.clock.t0, text(reason)
        self.sup.publish(self.clock.now())

    def _note(self, kind: str, process: str, message: str) -> None:
        n = self.notes.staging
        n["kind"], n["process"], n["message"] = text(kind, 16), text(process, 16), text(message)
        self.notes.publish(self.clock.now())
        self.notes_written.append((kind, process, message))

    def _prepare_library(self) -> None:
        """The planning process loads the plan library from the cache at its start (within
        runtime.start_timeout): build it here first if it is not there."""
        if "planning" not in self.names or not self.cfg.planner.library:
            return
        from juggle.model.robot import load_robot
        from juggle.planning.library import ensure_library

        ensure_library(self.cfg, load_robot(self.cfg.robot.model or None),
                       log=lambda m: print(f"juggle run: {m}", file=self.out, flush=True))

    def _warn(self, message: str) -> None:
        print(f"juggle run: warning: {message}", file=self.out)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self._signal = signal.Signals(signum).name

    def _summarize(self, reason: str, process: str | None) -> dict[str, Any]:
        from juggle.runtime.summary import summarize

        try:
            summary = summarize(load_run(self.run_dir), self.cfg)
        except Exception as exc:  # the summary must not hide the run's own outcome
            summary = {"error": f"summary failed: {type(exc).__name__}: {exc}"}
        summary["exit"] = {"reason": reason, "process": process, "requested": process is None}
        if self.beats is not None:
            summary["watchdog"] = self.beats.report()
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
        return summary

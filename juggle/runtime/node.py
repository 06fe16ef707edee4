"""What every live process shares: its channels, its heartbeat, and the supervisor's word.

A process is started by the supervisor with a :class:`RunContext` (a picklable value) and its
name. :func:`entry` applies the real-time settings, opens the process's status slot and calls
the process body (``procs/<name>.py: run(node)``) with a :class:`Node`. An exception escaping
the body is reported in the status slot (state ``fault`` with the message) and ends the process
with exit status 1; the supervisor then stops the run safely.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import sys
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from juggle.config.schema import Config
from juggle.ipc.channels import ChannelSpec, open_reader, open_writer
from juggle.ipc.ring import Ring, RingReader
from juggle.ipc.slot import Slot
from juggle.runtime import realtime
from juggle.runtime.clock import RunClock
from juggle.runtime.priority import Placement
from juggle.runtime.processes import LOCKED
from juggle.runtime.records import (
    FAULT,
    READY,
    RUN,
    RUNNING,
    SHUTDOWN,
    STARTING,
    STATS,
    STOP_ARM,
    STOPPED,
    WAIT,
    text,
)


@dataclass(frozen=True)
class RunContext:
    """Everything a process needs to join a run: the configuration, the channel table and
    the segment prefix, the run directory, and where each process runs (its
    :class:`~juggle.runtime.priority.Placement`: CPU, SCHED_FIFO priority, niceness)."""

    cfg: Config
    specs: tuple[ChannelSpec, ...]
    prefix: str
    run_dir: str
    placements: Mapping[str, Placement]
    lock_memory: bool

    def spec(self, name: str) -> ChannelSpec:
        for s in self.specs:
            if s.name == name:
                return s
        raise KeyError(f"no channel {name!r}; channels: {', '.join(s.name for s in self.specs)}")


class Node:
    """One process's handle on the run (see the module docstring)."""

    def __init__(self, ctx: RunContext, name: str) -> None:
        self.ctx = ctx
        self._ppid = os.getppid()
        self.cfg = ctx.cfg
        self.name = name
        self._opened: list[Any] = []
        self.status: Slot = self.writer(f"status.{name}")  # type: ignore[assignment]
        self.supervisor: Slot = self.reader("supervisor")  # type: ignore[assignment]
        self._stat_index = {k: i for i, k in enumerate(STATS[name])}
        self.stats = np.zeros(len(self.status.staging["stats"][0]))
        self.stats[:] = np.nan
        self.clock = RunClock(0.0)
        self.state = STARTING
        self.message = ""
        self.realtime: dict[str, Any] = {}  # what the real-time settings gave (realtime.apply)
        self.beat()

    # -- channels ------------------------------------------------------------------------
    def writer(self, channel: str) -> Slot | Ring:
        end = open_writer(self.ctx.spec(channel), self.ctx.prefix)
        self._opened.append(end)
        return end

    def reader(self, channel: str, from_start: bool = True) -> Slot | RingReader:
        end = open_reader(self.ctx.spec(channel), self.ctx.prefix, from_start=from_start)
        self._opened.append(end)
        return end

    # -- heartbeat and statistics --------------------------------------------------------
    def set(self, **stats: float) -> None:
        """Set named statistics (see :data:`juggle.runtime.records.STATS`)."""
        for k, v in stats.items():
            self.stats[self._stat_index[k]] = v

    def beat(self) -> None:
        """Publish the heartbeat (once per cycle), the state and the statistics."""
        st = self.status.staging
        st["beat"] = self.status.seq + 1
        st["state"] = self.state
        st["pid"] = os.getpid()
        st["message"] = text(self.message)
        st["stats"][0] = self.stats
        self.status.publish(self.clock.now())

    def fault(self, message: str) -> None:
        """Report a fault (the supervisor stops the run); the process may keep beating."""
        if self.state != FAULT:
            self.state, self.message = FAULT, message
        self.beat()

    # -- the supervisor's word -----------------------------------------------------------
    def command(self) -> int:
        rec = self.supervisor.read()
        return WAIT if rec is None else int(rec["command"])

    @property
    def running(self) -> bool:
        """False once the supervisor has ordered the shutdown, or has died."""
        return self.command() < SHUTDOWN and self.parent_alive

    @property
    def parent_alive(self) -> bool:
        """False when the supervisor is gone (this process was handed to init)."""
        return os.getppid() == self._ppid

    @property
    def stop_requested(self) -> bool:
        return self.command() >= STOP_ARM

    def stop_reason(self) -> str:
        rec = self.supervisor.read()
        return "" if rec is None else bytes(rec["reason"]).decode("utf-8", "replace")

    def ready(self, timeout: float, waiting: Callable[[], None] | None = None) -> bool:
        """Report ready and wait for the supervisor's start (the run's epoch); False if it
        ordered a shutdown or did not start within ``timeout`` [s]. ``waiting`` runs every
        5 ms meanwhile (the control process keeps the WAM's heartbeat: position requests)."""
        self.state = READY
        self.message = json.dumps(self.realtime)  # the supervisor puts it in processes.json
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.beat()
            rec = self.supervisor.read()
            if (rec is not None and int(rec["command"]) >= SHUTDOWN) or not self.parent_alive:
                return False
            if rec is not None and int(rec["command"]) in (RUN, STOP_ARM):
                self.clock = RunClock(float(rec["t0"]))
                self.state = RUNNING
                self.message = ""
                self.beat()
                return True
            if waiting is not None:
                waiting()
            time.sleep(0.005)
        self.message = f"no start from the supervisor within {timeout:g} s"
        return False

    def close(self) -> None:
        if self.state != FAULT:
            self.state = STOPPED
        with contextlib.suppress(Exception):  # closing must not raise
            self.beat()
        for end in reversed(self._opened):
            with contextlib.suppress(Exception):
                end.close()
        self._opened.clear()


def entry(ctx: RunContext, name: str) -> None:
    """The target of every process: real-time settings, then ``procs.<name>.run(node)``."""
    place = ctx.placements.get(name, Placement(None, None, None))
    got, warnings = realtime.apply(place.cpu, place.fifo, ctx.lock_memory and name in LOCKED,
                                   place.nice)
    node = Node(ctx, name)
    node.realtime = got
    for w in warnings:
        print(f"juggle run: {name}: warning: {w}", file=sys.stderr)
    code = 0
    try:
        body = importlib.import_module(f"procs.{name}")
        body.run(node)
    except Exception as exc:
        node.fault(f"{type(exc).__name__}: {exc}"[:150])
        traceback.print_exc(file=sys.stderr)
        code = 1
    finally:
        node.close()
    sys.exit(code)

"""Sweep points as Ray tasks: ``juggle sweep --ray [ADDRESS]``, on a local Ray or a cluster.

Each point is one task of :func:`juggle.sim.sweep.run_guarded` (one CPU); the results come
back to this process as they finish (``ray.wait``) and go through the same ``done`` callback
as the process pool's (:func:`juggle.sim.sweep.run_sweep`), so saving, progress and
``--replot`` are the same, and so are the tables for the same seeds. Ray is the ``cluster``
extra (``pip install -e '.[cluster]'``) and is imported only here, when it is used.

The plan library is built (or found cached) on this machine before any task starts
(:func:`juggle.sim.sweep.ensure_libraries`), so the tasks of a local Ray load it instead of
building it at the same time. A node of a cluster has its own cache (``$JUGGLE_CACHE`` or
``~/.cache/juggle``): it needs the same checkout installed and builds the library on first use
unless it was built there beforehand (``juggle plan --library`` with the same settings).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import socket
from collections.abc import Callable, Iterator
from typing import Any

from juggle.config import Config
from juggle.errors import JuggleError
from juggle.sim.sweep import (
    PointFailure,
    PointResult,
    SweepPoint,
    collect,
    ensure_libraries,
    error_text,
    run_guarded,
)

INSTALL = "pip install -e '.[cluster]'"


class RayUnavailableError(JuggleError):
    """``--ray`` without Ray installed, or a Ray cluster that cannot be reached."""


def import_ray() -> Any:
    """The ``ray`` module, or :class:`RayUnavailableError` telling how to install it."""
    try:
        import ray
    except ImportError:
        raise RayUnavailableError(f"--ray: Ray is not installed; install the cluster extra: "
                                  f"{INSTALL}") from None
    return ray


def _run(cfg: Config, point: SweepPoint) -> PointResult | PointFailure:
    """The task: one point, a raised exception returned as its failure."""
    return run_guarded((cfg, point))


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """:class:`RayUnavailableError` unless something listens at ``address`` when it is a
    ``HOST:PORT`` (Ray itself would wait for an unreachable head without end); other forms
    (``auto``, ``ray://...``) are left to Ray."""
    m = re.fullmatch(r"\[?([^/\[\]]+?)\]?:(\d+)", address)
    if m is None:
        return
    try:
        socket.create_connection((m[1], int(m[2])), timeout=timeout).close()
    except OSError as exc:
        raise RayUnavailableError(
            f"--ray {address}: no Ray head answers there ({error_text(exc)}); start one with "
            f"`ray start --head` and give the address it prints") from None


def start_ray(ray: Any, address: str | None, workers: int) -> None:
    """Connect to the cluster at ``address`` (``HOST:PORT``), or start a local Ray of
    ``workers`` CPUs (0: one per CPU) without its dashboard; the workers' output is not
    forwarded (a failed point is reported by the sweep)."""
    quiet: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
    try:
        if address:
            check_reachable(address)
            ray.init(address=address, **quiet)
        else:
            ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, **quiet)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"the Ray cluster at {address}" if address else "a local Ray"
        raise RayUnavailableError(f"--ray {address or ''}: cannot start or reach {where}: "
                                  f"{error_text(exc)}") from None


def run_sweep_ray(cfg: Config, points: list[SweepPoint], address: str | None = None,
                  workers: int = 0, done: Callable[[PointResult], None] | None = None,
                  failed: Callable[[PointFailure], None] | None = None) -> list[PointResult]:
    """Run every point as a Ray task: on the cluster at ``address``, or on a local Ray of
    ``workers`` CPUs (0: one per CPU) when None or empty; in an already started Ray as it is.
    ``done`` and ``failed`` as in :func:`juggle.sim.sweep.run_sweep`: with each point as it
    finishes (a worker that died fails its point); results in the order of ``points``,
    :class:`juggle.sim.sweep.PointsFailedError` with the others' results if a point failed.
    A Ray started here is shut down at the end; unfinished tasks are cancelled."""
    ray = import_ray()
    ensure_libraries(cfg, points)  # here, once, before any task plans
    started = not ray.is_initialized()
    if started:
        start_ray(ray, address, workers)
    pending: dict[Any, SweepPoint] = {}
    try:
        task = ray.remote(num_cpus=1)(_run)
        shared = ray.put(cfg)
        pending = {task.remote(shared, p): p for p in points}

        def outcomes() -> Iterator[PointResult | PointFailure]:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    point = pending.pop(ref)
                    try:
                        yield ray.get(ref)
                    except Exception as exc:  # the worker died, or the task was lost
                        yield PointFailure(point, error_text(exc))

        return collect(points, outcomes(), done, failed)
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):  # finished meanwhile, or Ray already down
                ray.cancel(ref, force=True)
        if started:
            ray.shutdown()

"""What the time series and Foxglove cost: the session's recorder, ``juggle export``, the live
stream's conversion.

A seeded 3-ball session of ``JUGGLE_BENCH_FOXGLOVE_THROWS`` partner throws (default 20) on the
default configuration, without a log and with its log (``logging.series`` on), one after the
other; then the export of that log; then the log's records through
:class:`juggle.foxglove.live.LiveStream` as the ``foxglove`` process hands them over (20 ms
batches, control ticks thinned to ``foxglove.control_hz``), on a loopback server without a
viewer: its CPU time per second of run time is the process's share of a core.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from juggle.config import load_config
from juggle.model.robot import load_robot
from juggle.sim.session import Session, SessionSettings

THROWS = int(os.environ.get("JUGGLE_BENCH_FOXGLOVE_THROWS", "20"))

DESCRIPTION = {
    "speed_factor_no_log": "3-ball session without a log: simulated / wall time",
    "speed_factor_series": "the same session with its log and time series (logging.series)",
    "series_mb_per_sim_s": "the log's size per simulated second [MB/s]",
    "export_s_per_sim_s": "juggle export: wall time per simulated second of the log",
    "mcap_mb_per_sim_s": "the MCAP file's size per simulated second [MB/s]",
    "stream_core_share": "the live stream's CPU time per second of run time (one core = 1), "
                         "foxglove.control_hz 50, no viewer",
    "sim_seconds": "simulated time of the session [s]",
}


def _session(cfg, log=None) -> tuple[float, float]:
    settings = SessionSettings.from_config(cfg, balls=3, throws=THROWS, seed=0)
    session = Session(cfg, load_robot(), settings, log=log)
    start = time.perf_counter()
    result = session.run()
    return result.sim_time, time.perf_counter() - start


def _stream(cfg, run) -> float:
    """CPU seconds of the stream for the log's records in 20 ms batches."""
    from juggle.foxglove.live import LiveStream
    from juggle.foxglove.topics import CHANNELS

    stream = LiveStream(replace(cfg, foxglove=replace(cfg.foxglove, port=0)))
    ch = {c: run.channels[c] for c in CHANNELS if c in run.channels}
    end = max(float(v["t"][-1]) for v in ch.values() if len(v))
    cpu = 0.0
    try:
        for t in np.arange(0.0, end + 0.02, 0.02):
            start = time.process_time()
            stream.static(t)
            for name, recs in ch.items():
                sel = recs[(recs["t"] >= t) & (recs["t"] < t + 0.02)]
                if len(sel):
                    stream.publish(name, sel)
            cpu += time.process_time() - start
    finally:
        stream.close()
    return cpu


def run() -> dict[str, float]:
    from juggle.foxglove.export import export_log
    from juggle.runtime.logfiles import load_run
    from juggle.sim.log import SessionLog

    cfg = load_config()
    sim_a, wall_a = _session(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        with SessionLog(tmp, cfg, 0) as log:
            sim_b, wall_b = _session(cfg, log)
            path = log.path
        size = sum(f.stat().st_size for f in Path(path).iterdir())
        start = time.perf_counter()
        result = export_log(path, Path(tmp) / "run.mcap")
        export_wall = time.perf_counter() - start
        mcap = result.path.stat().st_size
        stream_cpu = _stream(cfg, load_run(path))
    return {
        "speed_factor_no_log": sim_a / wall_a,
        "speed_factor_series": sim_b / wall_b,
        "series_mb_per_sim_s": size / 1e6 / sim_b,
        "export_s_per_sim_s": export_wall / sim_b,
        "mcap_mb_per_sim_s": mcap / 1e6 / sim_b,
        "stream_core_share": stream_cpu / sim_b,
        "sim_seconds": sim_b,
    }

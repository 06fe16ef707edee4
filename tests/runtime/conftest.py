"""Live runs for the runtime tests: `juggle run` as a user starts it, in a temporary log dir.

A live run takes real time (the processes start in about 5-10 s on the 2-core CI machine, then
run for their duration), so one short clean run is shared by every test that only reads its
log (``live_run``); the fault tests start their own.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from juggle.config.loader import REPO_ROOT

# Generous settings for a loaded 2-core machine: these tests assert behaviour, not timing.
RELAXED = (
    # this VM stalls for up to a second at times: a stall is not what these tests are about
    "runtime.watchdog_min=2.0",
    "control.stale_after=0.5",
    "runtime.start_timeout=240",
    "runtime.status_every=1.0",
    "runtime.lock_memory=false",
)


@dataclass
class LiveRun:
    """A finished `juggle run`: exit status, output and its run directory."""

    code: int
    stdout: str
    stderr: str
    run_dir: Path


def run_dir_of(text: str) -> Path:
    for line in text.splitlines():
        if line.startswith("juggle run: log "):
            return Path(line.split("juggle run: log ", 1)[1].strip())
    raise AssertionError(f"no run directory announced in:\n{text}")


def start_live(log_dir: Path, *extra: str, duration: float | None = 8.0,
               config: str = "config/sim.yaml", flags: tuple[str, ...] = ()) -> subprocess.Popen:
    """Start `juggle run --headless` with the settings ``extra`` and the command line
    ``flags`` (stdout/stderr to files in ``log_dir``)."""
    args = [sys.executable, "-m", "juggle.cli.main", "run", str(REPO_ROOT / config),
            "--headless", *flags, "--set", f"logging.dir={log_dir}"]
    for s in (*RELAXED, *extra):
        args += ["--set", s]
    if duration is not None:
        args += ["--duration", str(duration)]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"),
               OPENBLAS_NUM_THREADS="1")
    log_dir.mkdir(parents=True, exist_ok=True)
    out = (log_dir / "stdout.txt").open("w")
    err = (log_dir / "stderr.txt").open("w")
    return subprocess.Popen(args, stdout=out, stderr=err, env=env, cwd=REPO_ROOT)


def wait_live(proc: subprocess.Popen, log_dir: Path, timeout: float = 400.0) -> LiveRun:
    try:
        code = proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        raise
    out = (log_dir / "stdout.txt").read_text()
    err = (log_dir / "stderr.txt").read_text()
    return LiveRun(code, out, err, run_dir_of(out))


def run_live(log_dir: Path, *extra: str, duration: float | None = 8.0,
             config: str = "config/sim.yaml") -> LiveRun:
    """:func:`start_live` then :func:`wait_live`. Run once: the scheduling plan
    (:mod:`juggle.runtime.priority`, SCHED_FIFO for the whole pipeline where permitted, as on
    CI) keeps a busy machine from starving it."""
    return wait_live(start_live(log_dir, *extra, duration=duration, config=config), log_dir)


def wait_running(proc: subprocess.Popen, log_dir: Path, seconds: float = 2.0) -> None:
    """Wait until the run's status lines report ``seconds`` of run time (or it ended early:
    the caller's assertions say why)."""
    out = log_dir / "stdout.txt"

    def running():
        for line in out.read_text().splitlines():
            if line.startswith("t=") and float(line[2:].split("s")[0]) >= seconds:
                return True
        return proc.poll() is not None
    wait_for(running, 300, f"the run to be {seconds:g} s in")


def wait_for(predicate, timeout: float, what: str, poll: float = 0.1):
    """Poll ``predicate`` until it returns a truthy value (returned) or fail naming ``what``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")

"""A simulated user study: N participants of the human-like population x the conditions, each
a lockstep session of the trial protocol with its own log, in worker processes."""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class StudyJob:
    """One session: the configuration file and overrides, who, which condition, where."""

    config: str | None
    overrides: tuple[str, ...]
    participant: int
    condition: int
    log_root: str

    def settings(self) -> tuple[str, ...]:
        """The session's overrides: the participant, the condition, a seed of their own."""
        return (*self.overrides, "partner.model=human", f"partner.participant={self.participant}",
                f"study.condition={self.condition}", f"balls.count={self.condition}",
                f"sim.seed={1000 * self.participant + self.condition}")


def run_job(job: StudyJob) -> str:
    """Run one session (in a worker) and return its log directory."""
    from juggle.config import load_config
    from juggle.model.robot import load_robot
    from juggle.sim.log import SessionLog
    from juggle.sim.session import Session, SessionSettings

    cfg = load_config(job.config, job.settings())
    robot = load_robot(cfg.robot.model or None)
    settings = SessionSettings.from_config(cfg)
    name = f"p{job.participant:02d}-c{job.condition}"
    with SessionLog(job.log_root, cfg, settings.seed, name=name) as log:
        log.session({**settings.__dict__, "participant": job.participant})
        session = Session(cfg, robot, settings, log=log)
        result = session.run()
        log.summary(result.summary())
        return str(log.path)


def run_study(config: str | None, overrides: Sequence[str], participants: Sequence[int],
              conditions: Sequence[int], log_root: Path, workers: int = 0,
              done: Callable[[StudyJob, str], None] | None = None) -> list[str]:
    """Run every participant x condition; ``done(job, log_dir)`` after each. Returns the log
    directories in job order."""
    jobs = [StudyJob(config, tuple(overrides), p, c, str(log_root))
            for p in participants for c in conditions]
    n = min(workers or os.cpu_count() or 1, len(jobs))
    if n > 1:
        from juggle.config import load_config
        from juggle.model.robot import load_robot
        from juggle.planning.library import ensure_library

        cfg = load_config(config, jobs[0].settings())
        if cfg.planner.library:  # built once here, loaded by every worker
            ensure_library(cfg, load_robot(cfg.robot.model or None))
    out: dict[StudyJob, str] = {}
    if n <= 1:
        for job in jobs:
            out[job] = run_job(job)
            if done is not None:
                done(job, out[job])
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(n) as pool:
            for job, path in zip(jobs, pool.imap(run_job, jobs), strict=True):
                out[job] = path
                if done is not None:
                    done(job, path)
    return [out[j] for j in jobs]

"""Short simulated sessions logged with their time series (the recorder and export tests)."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

from juggle.config import load_config
from juggle.model.robot import load_robot
from juggle.sim.log import SessionLog
from juggle.sim.session import Session, SessionSettings


def sim_session_log(root, throws: int = 3, series: bool = True, seed: int = 3):
    """Run a 2-ball session of ``throws`` partner throws logged under ``root``; its dir."""
    cfg = load_config()
    cfg = replace(cfg, logging=replace(cfg.logging, dir=str(root), series=series))
    settings = SessionSettings.from_config(cfg, balls=2, throws=throws, seed=seed)
    with SessionLog(root, cfg, seed) as log:  # as juggle sim writes it
        log.session(dataclasses.asdict(settings))
        result = Session(cfg, load_robot(cfg.robot.model or None), settings, log=log).run()
        log.summary(result.summary())
        return log.path

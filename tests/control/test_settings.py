"""Controller settings from the configuration."""

from dataclasses import replace

import numpy as np
import pytest

from juggle.config import Config
from juggle.config.fields import build
from juggle.config.loader import apply_overrides
from juggle.control.settings import ControlError, ControllerSettings


def test_from_config_takes_control_and_limits():
    cfg = Config()
    s = ControllerSettings.from_config(cfg)
    c = cfg.control
    np.testing.assert_array_equal(s.kp, c.kp)
    np.testing.assert_array_equal(s.kd, c.kd)
    np.testing.assert_array_equal(s.stop_damping, c.stop_damping)
    np.testing.assert_array_equal(s.limits.tau_max, cfg.robot.limits.tau_max)
    assert s.period == pytest.approx(1.0 / c.rate_hz)
    assert (s.stale_after, s.velocity_margin, s.still_speed, s.still_time, s.stop_timeout,
            s.hold_time) == (c.stale_after, c.velocity_margin, c.still_speed, c.still_time,
                             c.stop_timeout, c.hold_time)
    assert s.max_rejected == 3  # 6 ms at 500 Hz
    with pytest.raises(ValueError):
        s.kp[0] = 1.0


def test_rejection_horizon_follows_rate_and_staleness():
    cfg = build(Config, apply_overrides({}, ["control.rate_hz=1000", "control.stale_after=0.01"]))
    assert ControllerSettings.from_config(cfg).max_rejected == 10
    cfg = build(Config, apply_overrides({}, ["control.rate_hz=100", "control.stale_after=0.001"]))
    assert ControllerSettings.from_config(cfg).max_rejected == 1


def test_bad_settings_are_named():
    s = ControllerSettings.from_config(Config())
    with pytest.raises(ControlError, match="kp"):
        replace(s, kp=np.ones(3))
    with pytest.raises(ControlError, match="rate_hz"):
        replace(s, rate_hz=0.0)

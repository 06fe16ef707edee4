"""Joint-limit tables from the configuration."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.model import wam4
from juggle.model.limits import JointLimits


def test_defaults_are_the_wam_facts():
    lim = JointLimits.from_config(load_config().robot.limits)
    np.testing.assert_array_equal(lim.q_min, wam4.Q_MIN)
    np.testing.assert_array_equal(lim.tau_max, wam4.TAU_MAX)
    with pytest.raises(ValueError):
        lim.q_max[0] = 0.0  # read-only


def test_table_and_contains():
    cfg = load_config(None, ["robot.limits.qd_max=[1, 2, 3, 4]"])
    lim = JointLimits.from_config(cfg.robot.limits)
    rows = {name: (lo, hi) for name, _, lo, hi in lim.table()}
    np.testing.assert_array_equal(rows["speed"][0], [-1, -2, -3, -4])
    assert lim.contains(np.array(wam4.REST_Q))
    assert not lim.contains(np.array([0.0, 0.0, 0.0, 3.2]))

"""Shared fixtures. MuJoCo's offscreen backend must be chosen before mujoco is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the juggle command does (juggle/cli/main.py)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from juggle.model.robot import load_robot  # noqa: E402


@pytest.fixture(scope="session")
def robot():
    """The packaged 4-DoF WAM with funnel, loaded once."""
    return load_robot()


@pytest.fixture(scope="session")
def mj_model(robot):
    """MuJoCo model of the same file."""
    return robot.mujoco_model()


@pytest.fixture(scope="session")
def live_run(tmp_path_factory):
    """One clean 12 s 3-ball live run on the default configuration (shared by the runtime
    and the export tests: :mod:`tests.runtime.conftest`)."""
    from tests.runtime.conftest import run_live

    log_dir = tmp_path_factory.mktemp("live")
    return run_live(log_dir, duration=12.0)


@pytest.fixture(scope="session")
def sim_log(tmp_path_factory):
    """The log directory of one short 2-ball session with its time series (shared: tests only
    read it; :mod:`tests.sim.session_logs`)."""
    from tests.sim.session_logs import sim_session_log

    return sim_session_log(tmp_path_factory.mktemp("simlog"))


@pytest.fixture
def rng():
    """A seeded generator: every test draws the same numbers on every run."""
    return np.random.default_rng(20261213)


def random_states(robot, rng, n):
    """n joint states (q, qd, qdd) inside the position limits, with lively speeds."""
    lo = np.array(robot.pin_model.lowerPositionLimit) + 0.05
    hi = np.array(robot.pin_model.upperPositionLimit) - 0.05
    q = rng.uniform(lo, hi, size=(n, 4))
    qd = rng.normal(scale=3.0, size=(n, 4))
    qdd = rng.normal(scale=20.0, size=(n, 4))
    return q, qd, qdd

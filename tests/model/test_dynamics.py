"""Inverse dynamics, gravity and their derivatives."""

import numpy as np
import pytest

from juggle.model.dynamics import Dynamics
from tests.conftest import random_states
from tests.model.test_kinematics import _fd, assert_rel_close


def test_gravity_is_inverse_dynamics_at_rest(robot, rng):
    dyn = Dynamics(robot)
    q, _, _ = random_states(robot, rng, 20)
    for qi in q:
        np.testing.assert_allclose(dyn.gravity(qi), dyn.inverse(qi, np.zeros(4), np.zeros(4)),
                                   atol=1e-12)


def test_hanging_arm_needs_little_torque(robot):
    """At rest (upper arm down) the arm hangs close to equilibrium: a few N m at most."""
    dyn = Dynamics(robot)
    assert np.abs(dyn.gravity(np.array([0.0, -np.pi / 2, -np.pi / 2, np.pi / 2]))).max() < 5.0


@pytest.mark.parametrize("which", [1, 2, 3])
def test_inverse_derivatives_match_finite_differences(robot, rng, which):
    dyn = Dynamics(robot)
    q, qd, qdd = random_states(robot, rng, 15)
    for args in zip(q, qd, qdd, strict=True):
        tau, *jacs = dyn.inverse_derivatives(*args)
        np.testing.assert_allclose(tau, dyn.inverse(*args), atol=1e-10)
        args = list(args)

        def f(x, args=args):
            a = list(args)
            a[which - 1] = x
            return dyn.inverse(*a)

        assert_rel_close(jacs[which - 1], _fd(f, args[which - 1]))


def test_mass_matrix_is_symmetric_positive_definite(robot, rng):
    dyn = Dynamics(robot)
    q, _, _ = random_states(robot, rng, 20)
    for qi in q:
        m = dyn.mass_matrix(qi)
        np.testing.assert_allclose(m, m.T, atol=0)
        assert np.linalg.eigvalsh(m).min() > 0.02  # armature alone guarantees this much


def test_batch_equals_single_calls(robot, rng):
    dyn = Dynamics(robot)
    q, qd, qdd = random_states(robot, rng, 8)
    batch = dyn.inverse_batch(q, qd, qdd)
    for i in range(8):
        np.testing.assert_allclose(batch[i], dyn.inverse(q[i], qd[i], qdd[i]), atol=1e-12)

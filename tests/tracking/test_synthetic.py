"""The synthetic flights: drag integration and the partner's aim."""

from __future__ import annotations

import numpy as np
import pytest

from juggle.tracking.synthetic import AIM_TOLERANCE, aim, integrate_flight


def test_without_drag_the_flight_is_closed_form_ballistics():
    p0, v0 = np.array([1.0, 0.5, 1.0]), np.array([-1.0, -0.5, 4.0])
    pos, vel = integrate_flight(p0, v0, 0.0, np.array([0.0, 0.4]))
    np.testing.assert_allclose(pos[1], p0 + 0.4 * v0 + 0.5 * np.array([0, 0, -9.81]) * 0.16,
                               atol=1e-3)  # g to 3 digits
    np.testing.assert_allclose(vel[0], v0)


@pytest.mark.parametrize("k", [0.0, 0.01, 0.05])
def test_the_aim_hits_the_target_to_its_tolerance_with_the_precise_integrator(k):
    p0, target = np.array([1.3, 0.7, 1.0]), np.array([0.5, 0.0, 1.0])
    v = aim(p0, target, 0.9, k)
    end, _ = integrate_flight(p0, v, k, np.array([0.9]))  # rtol 1e-11
    assert np.abs(end[0] - target).max() < AIM_TOLERANCE


def test_drag_slows_the_ball():
    p0, v0 = np.zeros(3), np.array([5.0, 0.0, 5.0])
    _, fast = integrate_flight(p0, v0, 0.0, np.array([0.5]))
    _, slow = integrate_flight(p0, v0, 0.05, np.array([0.5]))
    assert np.linalg.norm(slow[0]) < np.linalg.norm(fast[0])

"""Joint <-> motor <-> puck conversions against the reference's numbers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from juggle.hardware.wam.transmission import Transmission
from juggle.model import wam4

TR = Transmission.for_wam4()
joints = arrays(float, 4, elements=st.floats(-3.2, 3.2))
torques = arrays(float, 4, elements=st.floats(-50.0, 50.0))
EXAMPLES = settings(max_examples=200, deadline=None)


def test_j2mp_is_libbarretts():
    np.testing.assert_array_equal(TR.j2mp, wam4.J2MP)
    np.testing.assert_allclose(TR.j2mp @ TR.m2jp, np.eye(4), atol=1e-12)
    assert TR.cts.tolist() == [4096] * 4 and TR.ipnm.tolist() == [2700] * 4


@EXAMPLES
@given(joints)
def test_joint_motor_joint_round_trip(q):
    np.testing.assert_allclose(TR.motor_to_joint(TR.joint_to_motor(q)), q, atol=1e-12)


@EXAMPLES
@given(joints)
def test_joint_counts_joint_within_half_a_count(q):
    counts = TR.joint_to_counts(q)
    assert counts.dtype == np.int64
    assert np.all(np.abs(TR.counts_to_joint(counts) - q) <= TR.position_quantum() + 1e-12)


def test_counts_follow_the_reference_formula():
    q = np.array(wam4.HOME_Q)
    counts = TR.joint_to_counts(q)
    # q = inv(j2mp) diag(2 pi / CTS) counts
    np.testing.assert_allclose(np.linalg.inv(wam4.J2MP) @ (2 * np.pi / 4096 * counts), q,
                               atol=TR.position_quantum().max())
    assert counts[0] == 0  # J1 at 0
    assert counts[1] == -counts[2]  # J3 = 0: the differential moves motors 2 and 3 opposite


@EXAMPLES
@given(torques)
def test_torque_counts_round_trip_within_quantisation(tau):
    counts = TR.joint_torque_to_counts(tau)
    if np.any(np.abs(counts) == 8191):
        return  # saturated (tested below)
    assert np.all(np.abs(TR.counts_to_joint_torque(counts) - tau) <= TR.torque_quantum() + 1e-9)


@EXAMPLES
@given(torques)
def test_torque_counts_follow_the_reference_formula(tau):
    # puck torque counts = diag(IPNM) inv(j2mp)^T tau
    expected = np.clip(2700 * np.linalg.inv(wam4.J2MP).T @ tau, -8191, 8191)
    assert np.all(np.abs(TR.joint_torque_to_counts(tau) - expected) <= 0.5 + 1e-9)  # rounded


def test_power_is_conserved():
    tau, qd = np.array([3.0, -7.0, 2.0, 1.5]), np.array([0.3, 1.2, -2.0, 4.0])
    assert np.dot(tau, qd) == pytest.approx(np.dot(TR.joint_torque_to_motor(tau),
                                                   TR.joint_to_motor(qd)))


def test_single_joint_saturation_of_the_reference():
    # wam-can.md: "the +/-8191 clamp is about 127/171/102/55 Nm at a single joint"
    np.testing.assert_allclose(TR.torque_saturation(), [127, 171, 102, 55], atol=0.7)
    for j, limit in enumerate(TR.torque_saturation()):
        tau = np.zeros(4)
        tau[j] = 2 * limit
        applied = TR.counts_to_joint_torque(TR.joint_torque_to_counts(tau))
        assert applied[j] == pytest.approx(limit, abs=0.05)


def test_j2_alone_loads_motors_2_and_3():
    counts = TR.joint_torque_to_counts(np.array([0.0, 10.0, 0.0, 0.0]))
    assert counts[0] == 0 and counts[3] == 0 and counts[1] == -counts[2] != 0


def test_per_puck_cts_and_ipnm():
    tr = Transmission.for_wam4(cts=(4096, 8192, 4096, 2048), ipnm=(2700, 2500, 2600, 3000))
    q = np.array([0.3, -1.0, 0.5, 2.0])
    assert np.all(np.abs(tr.counts_to_joint(tr.joint_to_counts(q)) - q) <= tr.position_quantum())
    with pytest.raises(ValueError):
        Transmission.for_wam4(cts=(0, 4096, 4096, 4096))
    with pytest.raises(ValueError):
        Transmission(np.zeros((4, 4)), np.ones(4), np.ones(4))

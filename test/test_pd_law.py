"""
Unit tests of :mod:`mjopd_ros.core.pd_law`, the PD law of Eq. 13.

``tau = Kp (q_des - q) + Kd (qd_des - qd)`` per joint, unsaturated; the
scalar-loop :func:`~mjopd_ros.core.pd_law.pd_torques` used by the controller
node must agree to the last bit with the in-process rollout's torques.
"""

from mjopd_ros.core import pd_law, rollout
from mjopd_ros.core.gains import preset
import numpy as np
import pytest


def test_pd_torque_scalar_value():
    """Check the scalar law on hand-computed numbers."""
    # 2 (1 - 0.25) + 3 (0.5 - 1.5) = 1.5 - 3 = -1.5
    assert pd_law.pd_torque(2.0, 3.0, 1.0, 0.5, 0.25, 1.5) == -1.5
    assert pd_law.pd_torque(0.0, 0.0, 1.0, 0.5, 0.25, 1.5) == 0.0
    assert pd_law.pd_torque(10.0, 0.0, 0.0, 0.0, 0.1, 7.0) == pytest.approx(-1.0)
    assert pd_law.pd_torque(0.0, 4.0, 9.0, 2.0, -3.0, 0.0) == 8.0


def test_pd_torque_elementwise_and_broadcasting():
    """Check the array form is elementwise and broadcasts gains over samples."""
    kp = np.array([100.0, 10.0])
    kd = np.array([5.0, 1.0])
    q_des = np.array([[1.0, 2.0], [0.0, 0.0], [0.5, -0.5]])
    qd_des = np.array([[0.0, 1.0], [2.0, -2.0], [0.0, 0.0]])
    q = np.array([[0.5, 2.5], [0.0, 0.0], [0.5, -0.5]])
    qd = np.array([[1.0, 0.0], [0.0, 0.0], [0.1, 0.2]])
    expected = np.array([[100 * 0.5 - 5.0, 10 * -0.5 + 1.0],
                         [5.0 * 2.0, -2.0],
                         [-0.5, -0.2]])
    got = pd_law.pd_torque(kp, kd, q_des, qd_des, q, qd)
    assert got.shape == (3, 2)
    np.testing.assert_allclose(got, expected, rtol=1e-15, atol=1e-15)
    # Scalar gains with array states work too.
    np.testing.assert_allclose(pd_law.pd_torque(2.0, 1.0, q_des, qd_des, q, qd),
                               2.0 * (q_des - q) + (qd_des - qd), rtol=1e-15)


def test_pd_torques_list_of_floats():
    """Check pd_torques returns one float per joint equal to the scalar law."""
    kp, kd = (8550.0, 160.0), (415.0, 15.0)
    q_des, qd_des, q, qd = (0.3, -0.1), (1.2, 0.4), (0.29, -0.12), (1.25, 0.35)
    got = pd_law.pd_torques(kp, kd, q_des, qd_des, q, qd)
    assert isinstance(got, list) and len(got) == 2
    assert all(isinstance(value, float) for value in got)
    for j in range(2):
        assert got[j] == pd_law.pd_torque(kp[j], kd[j], q_des[j], qd_des[j], q[j], qd[j])
    assert got[0] == pytest.approx(8550.0 * 0.01 + 415.0 * -0.05)
    assert got[1] == pytest.approx(160.0 * 0.02 + 15.0 * 0.05)


def test_controller_law_matches_rollout_torques_bit_for_bit():
    """Check pd_torques on the recorded states gives exactly the recorded (unsaturated) tau."""
    kp, kd = preset('zn-pd-paper')
    record = rollout.simulate(rollout.Task(), kp, kd)
    assert np.all(np.abs(record.tau) < np.array([150.0, 15.0]))  # Nothing saturated.
    law = np.array([pd_law.pd_torques(kp, kd, record.q_des[k].tolist(),
                                      record.qd_des[k].tolist(), record.q[k].tolist(),
                                      record.qd[k].tolist())
                    for k in range(record.q.shape[0])])
    np.testing.assert_array_equal(law, record.tau)

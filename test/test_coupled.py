"""
core.coupled: the linear loop of all joints together (docs/design.md section 10's check).

Checked against independent constructions: scipy's zero-order hold of the coupled
plant, the one-joint closed loop of core.margins when the mass matrix is diagonal, and
the nonlinear rollout: where the coupled loop is unstable while every joint alone meets
its margins (the UR5e's bandwidth-rule gains on its profile), the rollout oscillates at
the unstable mode's frequency; at half the bandwidth it does not.
"""

from mjopd_ros.core import margins as mg
from mjopd_ros.core.constraint import MarginConstraint
from mjopd_ros.core.coupled import closed_loop, CoupledLoops, plant_matrices
from mjopd_ros.core.hardware_profile import typical
from mjopd_ros.core.margins import Controller
from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest
from scipy.signal import cont2discrete


def test_the_coupled_plant_is_scipys_zero_order_hold():
    mass = np.array([[2.0, 0.7, 0.1], [0.7, 1.0, 0.2], [0.1, 0.2, 0.3]])
    damping = [0.5, 0.0, 0.1]
    n, dt = 3, 2e-3
    inverse = np.linalg.inv(mass)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), -inverse * damping]])
    b = np.vstack([np.zeros((n, n)), inverse])
    ad, bd, *_ = cont2discrete((a, b, np.eye(2 * n), np.zeros((2 * n, n))), dt, 'zoh')
    got_a, got_b = plant_matrices(mass, damping, dt)
    np.testing.assert_allclose(got_a, ad, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(got_b, bd, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize('estimate, delay, ki', [
    ('exact', 0, 0.0), ('difference', 1, 0.0), ('difference', 2, 30.0), ('exact', 3, 5.0)])
def test_a_diagonal_arm_is_its_joints_one_by_one(estimate, delay, ki):
    inertias, damping = [0.8, 0.05], [0.3, 0.01]
    kp, kd = [400.0, 9.0], [30.0, 0.4]
    ctrl = Controller(1e-3, 0.0, 0.0, ki, delay, estimate, 0.4)
    loops = CoupledLoops([np.diag(inertias)], damping, ctrl)
    alone = [np.max(np.abs(np.linalg.eigvals(mg.closed_loop_matrix(
        j, b, Controller(1e-3, p, d, ki, delay, estimate, 0.4)))))
        for j, b, p, d in zip(inertias, damping, kp, kd)]
    assert loops.spectral_radius(kp, kd, [ki, ki]) == pytest.approx(max(alone), rel=1e-10)
    one = plant_matrices(np.array([[inertias[0]]]), [damping[0]], 1e-3)
    np.testing.assert_allclose(
        closed_loop(*one, ctrl, [kp[0]], [kd[0]], [ki]),
        mg.closed_loop_matrix(inertias[0], damping[0],
                              Controller(1e-3, kp[0], kd[0], ki, delay, estimate, 0.4)),
        atol=1e-12)


def _ripple(tau, dt):
    """Return the RMS (N m) and the peak frequency (Hz) of a torque minus its 50 ms mean."""
    smooth = np.convolve(tau, np.ones(25) / 25, mode='same')
    ripple = (tau - smooth)[50:-50]
    spectrum = np.abs(np.fft.rfft(ripple))
    return float(np.sqrt(np.mean(ripple ** 2))), float(
        np.fft.rfftfreq(ripple.size, dt)[np.argmax(spectrum)])


def test_joints_that_meet_their_margins_alone_can_oscillate_together():
    profile = typical(0.002)
    task = for_robot(robot_model('ur5e'), control_period=profile.control_period,
                     sensing=profile.sensing, duration=2.0)
    constraint = MarginConstraint(task)
    kp = np.array([constraint.bandwidth(j).kp for j in task.joints])
    kd = np.array([constraint.bandwidth(j).kd for j in task.joints])
    assert all(constraint.check(j, kp[i], kd[i])[0] for i, j in enumerate(task.joints))
    assert constraint.check_set(kp, kd)[2] > 1.05  # ... but not together
    wrist_1 = task.joints.index('wrist_1_joint')  # the joint of the unstable mode
    unstable, peak = _ripple(simulate(task, kp, kd).tau[:, wrist_1], 0.002)
    assert 30.0 < peak < 80.0
    # Half the bandwidth (Kp s^2, Kd s): stable together, and the ripple is gone.
    stable, _, radius = constraint.check_set(kp * 0.25, kd * 0.5)
    assert stable and radius < 1.0
    quiet, _ = _ripple(simulate(task, kp * 0.25, kd * 0.5).tau[:, wrist_1], 0.002)
    assert unstable > 20 * quiet

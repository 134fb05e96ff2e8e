"""
Stability of all joints together: the coupled linear loop of the whole arm.

Section 10's margins (docs/design.md) analyse each joint alone with ``J = M(q)_jj``, as
if the other joints were rigid. Where the inertia couples joints strongly (a Panda's
joints 1 and 3 when joint 2 is near 0: their axes align), diagonal gains that give
each joint alone its margins can make the arm unstable as a whole: the mode in which
the coupled joints move against each other sees a smaller inertia. This module is the
check of all joints together that section 10's final check asks for, in linear form
(our addition; the rules of section 10 are unchanged): at each configuration and
payload of the task (:func:`~mjopd_ros.core.joint_margins.task_loops`' samples), the
plant ``M(q) qdd = u - B qd`` (B the joints' viscous damping; gravity, Coriolis,
friction, quantization, the rate limit and saturation left out, as in section 10)
discretized exactly with a zero-order hold (``scipy.linalg.expm``), every joint's
controller as section 10 writes it (delay line, velocity estimate, integral). The arm
is stable together when every eigenvalue of the closed loop's state matrix is inside
the unit circle at every configuration.
"""

import numpy as np
from scipy.linalg import expm


def plant_matrices(mass, damping, dt):
    """
    Return ``(A_d, B_d)`` of the coupled zero-order-hold plant at one configuration.

    ``mass`` the (n, n) mass matrix, ``damping`` the n viscous dampings; the state is
    ``(q, qd)`` (2n), the input the n torques.
    """
    mass = np.asarray(mass, dtype=float)
    n = mass.shape[0]
    inverse = np.linalg.inv(mass)
    m = np.zeros((3 * n, 3 * n))
    m[:n, n:2 * n] = np.eye(n)
    m[n:2 * n, n:2 * n] = -inverse * np.asarray(damping, dtype=float)[None, :]
    m[n:2 * n, 2 * n:] = inverse
    e = expm(m * dt)
    return e[:2 * n, :2 * n], e[:2 * n, 2 * n:]


def closed_loop(ad, bd, ctrl, kp, kd, ki):
    """
    Return the closed-loop state matrix of the coupled plant with per-joint controllers.

    ``ctrl`` a :class:`~mjopd_ros.core.margins.Controller` (its period, delay, velocity
    estimate and filter; its gains unused), ``kp, kd, ki`` the n joints' gains. The
    state: q, qd, the d delayed commands, the estimator's previous q and v
    (``difference``), the integral (any ``ki > 0``), each n wide, as
    :func:`~mjopd_ros.core.margins.closed_loop_matrix` for one joint.
    """
    n = len(kp)
    d, diff, integral = ctrl.delay, not ctrl.exact, bool(np.any(np.asarray(ki) > 0))
    blocks = 2 + d + (2 if diff else 0) + (1 if integral else 0)
    size = blocks * n
    eye = np.eye(size)
    q, qd = eye[:n], eye[n:2 * n]
    prev_q = eye[(2 + d) * n:(3 + d) * n] if diff else None
    prev_v = eye[(3 + d) * n:(4 + d) * n] if diff else None
    if diff:
        a = ctrl.filter_coefficient
        v = a / ctrl.dt * (q - prev_q) + (1.0 - a) * prev_v
    else:
        v = qd
    i_new = None
    if integral:
        i_old = eye[(blocks - 1) * n:]
        i_new = i_old + (np.asarray(ki, dtype=float) * ctrl.dt)[:, None] * q
    c = -(np.asarray(kp, dtype=float)[:, None] * q + np.asarray(kd, dtype=float)[:, None] * v
          + (0.0 if i_new is None else i_new))
    applied = c if d == 0 else eye[(2 + d - 1) * n:(2 + d) * n]
    t = np.zeros((size, size))
    t[:2 * n] = ad @ eye[:2 * n] + bd @ applied
    if d:
        t[2 * n:3 * n] = c
        for i in range(1, d):
            t[(2 + i) * n:(3 + i) * n] = eye[(1 + i) * n:(2 + i) * n]
    if diff:
        t[(2 + d) * n:(3 + d) * n] = q
        t[(3 + d) * n:(4 + d) * n] = v
    if integral:
        t[(blocks - 1) * n:] = i_new
    return t


class CoupledLoops:
    """
    The coupled plants of a task: one per configuration and payload.

    Parameters
    ----------
    masses : sequence of numpy.ndarray
        The (n, n) mass matrices.
    damping : sequence of float
        The joints' viscous damping.
    ctrl : Controller
        Period, delay, velocity estimate and filter of the joints' controllers.

    """

    def __init__(self, masses, damping, ctrl):
        self.ctrl = ctrl
        self.plants = [plant_matrices(m, damping, ctrl.dt) for m in masses]

    def spectral_radius(self, kp, kd, ki=None):
        """Return the largest closed-loop eigenvalue modulus over the configurations."""
        ki = np.zeros(len(kp)) if ki is None else ki
        return max(float(np.max(np.abs(np.linalg.eigvals(
            closed_loop(ad, bd, self.ctrl, kp, kd, ki))))) for ad, bd in self.plants)

    def stable(self, kp, kd, ki=None):
        """Return True when every configuration's closed loop is stable."""
        return self.spectral_radius(kp, kd, ki) < 1.0


def mass_matrices(robot, positions, payload=0.0):
    """Return ``M(q)`` of each row of ``positions``, shape (configurations, n, n)."""
    from mjopd_ros.core.chain_rollout import mass_matrix as chain_mass_matrix

    positions = np.asarray(positions, dtype=float)
    loaded = robot.with_payload(payload)
    return np.array([chain_mass_matrix(loaded, q) for q in positions])


def task_coupled_loops(task, payloads=None):
    """Return the :class:`CoupledLoops` of a task: section 10's configurations and payloads."""
    from mjopd_ros.core.joint_margins import configuration_samples, task_payloads
    from mjopd_ros.core.margins import Controller

    robot = task.robot
    payloads = task_payloads(robot) if payloads is None else \
        tuple(p for value in payloads for p in task_payloads(robot, value))
    trajectory = task.trajectory
    positions = trajectory.position[configuration_samples(trajectory.n_samples - 1)]
    masses = [m for load in payloads for m in mass_matrices(robot, positions, load)]
    dt = float(task.control_period)
    sensing = task.sensing
    ctrl = Controller(dt, 0.0, 0.0, 0.0, int(sensing.command_delay), sensing.velocity_estimate,
                      float(sensing.filter_coefficient(dt)))
    return CoupledLoops(masses, [float(b) for b in robot.viscous], ctrl)

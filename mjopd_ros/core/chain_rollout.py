"""
Compiled rollouts of a URDF chain (:class:`~mjopd_ros.core.chain.ChainRobot`).

The same semantics as the paper arm's kernel in :mod:`mjopd_ros.core.rollout`
(docs/design.md sections 3 and 6), for n joints: at each sample the state is checked
for divergence, ``tau_k`` is the PD law of Eq. 13 (:mod:`mjopd_ros.core.control_law`) saturated
with the joint's
effort limit, held over ``[t_k, t_k+1)`` while ``substeps`` classical RK4 steps
integrate ``M(q) qdd + h(q, qd) = tau - damping qd - friction tanh(qd / 0.01)``
with the articulated-body algorithm (:func:`mjopd_ros.core.chain.aba`).

Nothing here allocates inside the loops: the caller passes a scratch buffer
(:func:`scratch`) and the ABA work space (:func:`mjopd_ros.core.chain.make_work`).
"""

import math

from mjopd_ros.core.chain import aba, make_work
from mjopd_ros.core.control_law import pd_law_compiled
from numba import njit
import numpy as np


VELOCITY_LIMIT = 100.0
"""Divergence threshold on |qd| at a sample (rad/s), as :mod:`mjopd_ros.core.rollout`."""

# Rows of the scratch buffer (see scratch()).
_YQ, _W1, _W2, _W3, _A1, _A2, _A3, _A4, _TE, _Q, _V, _TAU = range(12)
SCRATCH_ROWS = 12


def scratch(n_joints):
    """Return the scratch buffer of the kernels for ``n_joints`` joints."""
    return np.zeros((SCRATCH_ROWS, n_joints))


@njit(cache=True)
def chain_accelerations(arrays, damping, friction, friction_velocity, q, v, tau, qdd,
                        tau_eff, work):
    """
    Write ``qdd`` of the chain for one state and held torque (docs/design.md section 6).

    Parameters
    ----------
    arrays : tuple
        The chain's :class:`~mjopd_ros.core.chain.ChainArrays`.
    damping, friction : numpy.ndarray
        Per joint ``<dynamics damping friction>`` (N m s/rad, N m).
    friction_velocity : float
        Smoothing velocity of the friction term (rad/s), 0.01.
    q, v, tau : numpy.ndarray
        Positions, velocities and the applied torque.
    qdd : numpy.ndarray
        Output accelerations.
    tau_eff, work : numpy.ndarray
        Scratch: the torque after damping and friction, the ABA work space.

    """
    for j in range(q.shape[0]):
        tau_eff[j] = tau[j] - damping[j] * v[j] \
            - friction[j] * math.tanh(v[j] / friction_velocity)
    aba(arrays, q, v, tau_eff, qdd, work)


@njit(cache=True)
def chain_hold_interval(arrays, damping, friction, friction_velocity, q, v, tau, period,
                        substeps, buf, work):
    """
    Integrate one hold interval in place (``q``, ``v``) with ``substeps`` RK4 steps.

    The stages are those of the paper arm's :func:`mjopd_ros.core.rollout.hold_interval`:
    ``k1 = (v, a(q, v))``, ``k2 = (w1, a(q + h/2 v, w1))`` with ``w1 = v + h/2 a1``, and
    so on; ``q += h/6 (v + 2 w1 + 2 w2 + w3)``, ``v += h/6 (a1 + 2 a2 + 2 a3 + a4)``.
    """
    n = q.shape[0]
    h = period / substeps
    yq = buf[_YQ]
    w1 = buf[_W1]
    w2 = buf[_W2]
    w3 = buf[_W3]
    a1 = buf[_A1]
    a2 = buf[_A2]
    a3 = buf[_A3]
    a4 = buf[_A4]
    te = buf[_TE]
    for _ in range(substeps):
        chain_accelerations(arrays, damping, friction, friction_velocity, q, v, tau, a1, te,
                            work)
        for j in range(n):
            yq[j] = q[j] + 0.5 * h * v[j]
            w1[j] = v[j] + 0.5 * h * a1[j]
        chain_accelerations(arrays, damping, friction, friction_velocity, yq, w1, tau, a2,
                            te, work)
        for j in range(n):
            yq[j] = q[j] + 0.5 * h * w1[j]
            w2[j] = v[j] + 0.5 * h * a2[j]
        chain_accelerations(arrays, damping, friction, friction_velocity, yq, w2, tau, a3,
                            te, work)
        for j in range(n):
            yq[j] = q[j] + h * w2[j]
            w3[j] = v[j] + h * a3[j]
        chain_accelerations(arrays, damping, friction, friction_velocity, yq, w3, tau, a4,
                            te, work)
        for j in range(n):
            q[j] = q[j] + h / 6.0 * (v[j] + 2.0 * w1[j] + 2.0 * w2[j] + w3[j])
            v[j] = v[j] + h / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j])


@njit(cache=True)
def chain_diverged(q, v):
    """Return True for a non-finite state or any |qd| > VELOCITY_LIMIT."""
    for j in range(q.shape[0]):
        if not (math.isfinite(q[j]) and math.isfinite(v[j])):
            return True
    for j in range(q.shape[0]):
        if abs(v[j]) > VELOCITY_LIMIT:
            return True
    return False


@njit(cache=True)
def chain_rollout_kernel(arrays, damping, friction, friction_velocity, limits, q_des, qd_des,
                         kp, kd, q0, period, substeps, q_out, qd_out, tau_out, buf, work):
    """
    Run one rollout into the output arrays; return the number of valid samples.

    The command is :data:`mjopd_ros.core.control_law.PD`'s (Eq. 13), saturated at ``limits``.
    """
    n_samples = q_des.shape[0]
    n = q0.shape[0]
    q = buf[_Q]
    v = buf[_V]
    tau = buf[_TAU]
    for j in range(n):
        q[j] = q0[j]
        v[j] = 0.0
    for k in range(n_samples):
        if chain_diverged(q, v):
            return k
        for j in range(n):
            q_out[k, j] = q[j]
            qd_out[k, j] = v[j]
            command, _ = pd_law_compiled((kp[j], kd[j]), (), q_des[k, j], q[j], qd_des[k, j],
                                         v[j], period)
            tau[j] = min(max(command, -limits[j]), limits[j])
            tau_out[k, j] = tau[j]
        if k + 1 < n_samples:
            chain_hold_interval(arrays, damping, friction, friction_velocity, q, v, tau,
                                period, substeps, buf, work)
    return n_samples


def mass_matrix(robot, q):
    """
    Return the joint-space mass matrix M(q) of a chain, shape (n, n).

    Column i of ``M^-1`` is ``aba(q, 0, e_i) - aba(q, 0, 0)`` (the bias forces
    cancel at zero velocity); M is its inverse, symmetrized.
    """
    n = robot.n_joints
    q = np.asarray(q, dtype=float).copy()
    zero = np.zeros(n)
    work = make_work(n)
    bias = np.zeros(n)
    aba(robot.arrays, q, zero, zero, bias, work)
    inverse = np.zeros((n, n))
    column = np.zeros(n)
    for i in range(n):
        unit = np.zeros(n)
        unit[i] = 1.0
        aba(robot.arrays, q, zero, unit, column, work)
        inverse[:, i] = column - bias
    m = np.linalg.inv(inverse)
    return 0.5 * (m + m.T)

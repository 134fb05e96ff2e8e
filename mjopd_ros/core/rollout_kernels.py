"""
The paper arm's compiled rollout kernels: RK4 over a hold interval and the PD loop.

The command is :mod:`mjopd_ros.core.control_law`'s (its compiled twin).

Plain float arithmetic, no fast-math, so the compiled and interpreted paths
agree; the plant node calls the very same :func:`hold_interval` for each
control step. :mod:`mjopd_ros.core.rollout` re-exports these names.
"""

import math

from mjopd_ros.core.chain_rollout import VELOCITY_LIMIT
from mjopd_ros.core.control_law import pd_law_compiled
from numba import njit


@njit(cache=True)
def accelerations(p, q1, q2, v1, v2, tau1, tau2):
    """
    Return (qdd1, qdd2) of the arm for one state and torque (scalar floats).

    Parameters
    ----------
    p : numpy.ndarray
        Packed model, see :func:`mjopd_ros.core.robot.pack`.
    q1, q2, v1, v2 : float
        Positions and velocities.
    tau1, tau2 : float
        Applied torques.

    """
    l1 = p[0]
    lc1 = p[1]
    lc2 = p[2]
    m1 = p[3]
    m2 = p[4]
    g = p[7]
    c2 = math.cos(q2)
    m11 = m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2.0 * l1 * lc2 * c2) + p[5] + p[6]
    m12 = m2 * (lc2 ** 2 + l1 * lc2 * c2) + p[6]
    m22 = m2 * lc2 ** 2 + p[6]
    h = m2 * l1 * lc2 * math.sin(q2)
    s12 = math.sin(q1 + q2)
    g2 = m2 * lc2 * g * s12
    g1 = (m1 * lc1 + m2 * l1) * g * math.sin(q1) + g2
    f1 = p[8] * v1
    f2 = p[9] * v2
    if p[10] != 0.0 or p[11] != 0.0:
        f1 += p[10] * math.tanh(v1 / p[12])
        f2 += p[11] * math.tanh(v2 / p[12])
    r1 = tau1 + h * (2.0 * v1 * v2 + v2 ** 2) - g1 - f1
    r2 = tau2 - h * v1 ** 2 - g2 - f2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@njit(cache=True)
def hold_interval(p, q1, q2, v1, v2, tau1, tau2, period, substeps):
    """
    Integrate one hold interval with ``substeps`` classical RK4 steps.

    Parameters
    ----------
    p : numpy.ndarray
        Packed model.
    q1, q2, v1, v2 : float
        State at the start of the interval.
    tau1, tau2 : float
        Torque held constant over the interval (already saturated).
    period : float
        Length of the interval (the control period).
    substeps : int
        Number of equal RK4 steps.

    Returns
    -------
    tuple of float
        (q1, q2, v1, v2) at the end of the interval.

    """
    h = period / substeps
    for _ in range(substeps):
        a1, a2 = accelerations(p, q1, q2, v1, v2, tau1, tau2)
        k1q1, k1q2, k1v1, k1v2 = v1, v2, a1, a2
        y1 = q1 + 0.5 * h * k1q1
        y2 = q2 + 0.5 * h * k1q2
        w1 = v1 + 0.5 * h * k1v1
        w2 = v2 + 0.5 * h * k1v2
        a1, a2 = accelerations(p, y1, y2, w1, w2, tau1, tau2)
        k2q1, k2q2, k2v1, k2v2 = w1, w2, a1, a2
        y1 = q1 + 0.5 * h * k2q1
        y2 = q2 + 0.5 * h * k2q2
        w1 = v1 + 0.5 * h * k2v1
        w2 = v2 + 0.5 * h * k2v2
        a1, a2 = accelerations(p, y1, y2, w1, w2, tau1, tau2)
        k3q1, k3q2, k3v1, k3v2 = w1, w2, a1, a2
        y1 = q1 + h * k3q1
        y2 = q2 + h * k3q2
        w1 = v1 + h * k3v1
        w2 = v2 + h * k3v2
        a1, a2 = accelerations(p, y1, y2, w1, w2, tau1, tau2)
        k4q1, k4q2, k4v1, k4v2 = w1, w2, a1, a2
        q1 = q1 + h / 6.0 * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
        q2 = q2 + h / 6.0 * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2)
        v1 = v1 + h / 6.0 * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1)
        v2 = v2 + h / 6.0 * (k1v2 + 2.0 * k2v2 + 2.0 * k3v2 + k4v2)
    return q1, q2, v1, v2


@njit(cache=True)
def saturate(tau, limit):
    """Clip one torque to [-limit, limit]."""
    return min(max(tau, -limit), limit)


@njit(cache=True)
def is_diverged(q1, q2, v1, v2):
    """Return True for a non-finite state or |qd| > VELOCITY_LIMIT."""
    if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(v1)
            and math.isfinite(v2)):
        return True
    return abs(v1) > VELOCITY_LIMIT or abs(v2) > VELOCITY_LIMIT


@njit(cache=True)
def plant_sample(p, q1, q2, v1, v2, command1, command2, records, k, integrate, period,
                 substeps):
    """
    One lock-step sample of the plant node's paper arm; return the state, torque, divergence.

    Saturates the command at the torque limits ``p[13]``, ``p[14]``, records the state
    and the torque as row ``k`` of ``records`` (q, qd, tau: shape (3, samples, 2)) and,
    with ``integrate``, integrates the hold interval (:func:`hold_interval`);
    returns ``(q1, q2, v1, v2, tau1, tau2, diverged)`` (the state unchanged and
    ``diverged`` False without ``integrate``). The operations of
    :func:`_rollout_kernel`'s sample, so the node graph equals the in-process rollout.
    """
    tau1 = saturate(command1, p[13])
    tau2 = saturate(command2, p[14])
    records[0, k, 0] = q1
    records[0, k, 1] = q2
    records[1, k, 0] = v1
    records[1, k, 1] = v2
    records[2, k, 0] = tau1
    records[2, k, 1] = tau2
    if not integrate:
        return q1, q2, v1, v2, tau1, tau2, False
    q1, q2, v1, v2 = hold_interval(p, q1, q2, v1, v2, tau1, tau2, period, substeps)
    return q1, q2, v1, v2, tau1, tau2, is_diverged(q1, q2, v1, v2)


@njit(cache=True)
def _rollout_kernel(p, q_des, qd_des, kp1, kp2, kd1, kd2, x0, period, substeps,
                    q_out, qd_out, tau_out):
    """
    Run one rollout into the output arrays; return the number of valid samples.

    The command is :data:`mjopd_ros.core.control_law.PD`'s (Eq. 13), saturated by the plant.
    """
    q1, q2, v1, v2 = x0[0], x0[1], x0[2], x0[3]
    n = q_des.shape[0]
    for k in range(n):
        if is_diverged(q1, q2, v1, v2):
            return k
        q_out[k, 0] = q1
        q_out[k, 1] = q2
        qd_out[k, 0] = v1
        qd_out[k, 1] = v2
        command1, _ = pd_law_compiled((kp1, kd1), (), q_des[k, 0], q1, qd_des[k, 0], v1, period)
        command2, _ = pd_law_compiled((kp2, kd2), (), q_des[k, 1], q2, qd_des[k, 1], v2, period)
        tau1 = saturate(command1, p[13])
        tau2 = saturate(command2, p[14])
        tau_out[k, 0] = tau1
        tau_out[k, 1] = tau2
        if k + 1 < n:
            q1, q2, v1, v2 = hold_interval(p, q1, q2, v1, v2, tau1, tau2, period, substeps)
    return n

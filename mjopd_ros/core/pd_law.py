"""
The per-joint PD law of Eq. 13: ``tau = Kp (q_des - q) + Kd (qd_des - qd)``.

The controller node and the in-process rollout evaluate exactly this
expression (same operations in the same order), so their torques agree to the
last bit. Saturation belongs to the plant (:func:`mjopd_ros.core.rollout.saturate`).
"""

import numpy as np


def pd_torque(kp, kd, q_des, qd_des, q, qd):
    """
    Return the commanded torque for one joint or elementwise for arrays.

    Parameters
    ----------
    kp, kd : float or array_like
        Proportional and derivative gains.
    q_des, qd_des : float or array_like
        Desired position and velocity at the sample.
    q, qd : float or array_like
        Actual position and velocity at the sample.

    Returns
    -------
    float or numpy.ndarray
        The unsaturated torque.

    """
    if np.ndim(kp) == 0 and np.ndim(q) == 0:
        return kp * (q_des - q) + kd * (qd_des - qd)
    return np.asarray(kp) * (np.asarray(q_des) - np.asarray(q)) \
        + np.asarray(kd) * (np.asarray(qd_des) - np.asarray(qd))


def pd_torques(kp, kd, q_des, qd_des, q, qd):
    """
    Return the torques of every joint as a list of floats (scalar loop, no numpy).

    Used on the controller's per-step path, where small numpy arrays cost more
    than the arithmetic.
    """
    return [kp[j] * (q_des[j] - q[j]) + kd[j] * (qd_des[j] - qd[j]) for j in range(len(kp))]

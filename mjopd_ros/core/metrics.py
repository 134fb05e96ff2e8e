"""
Performance metrics of Tables II-V, per joint, from a rollout record.

Keys and units (per joint):

=================  ===================  ==========================================
key                unit                 definition
=================  ===================  ==========================================
accel_sq_error     (rad/s^2)^2          mean_k (a_k - a_des,k)^2
jerk_max           rad/s^3              max_k |j_k|
jerk_total         rad/s^2              sum_k |j_k| dt
jerk_sq_error      (rad/s^3)^2          mean_k (j_k - j_des,k)^2
torque_max         N m                  max_k |tau_k|
torque_total       N m s                sum_k |tau_k| dt
pos_err_max        rad                  max_k |q_des,k - q_k|
pos_err_rms        rad                  sqrt(mean_k (q_des,k - q_k)^2)
vel_err_max        rad/s                max_k |qd_des,k - qd_k|
vel_err_rms        rad/s                sqrt(mean_k (qd_des,k - qd_k)^2)
cost_terms         (see objective)      raw E, J, T, dT of Eq. 14
=================  ===================  ==========================================

a and j are measured from the sampled velocity (``numpy.gradient``); the desired
acceleration and jerk are exact from the polynomial.
"""

from mjopd_ros.core.objective import cost_terms, measured_acceleration_and_jerk, TERMS
import numpy as np

UNITS = {
    'accel_sq_error': '(rad/s^2)^2',
    'jerk_max': 'rad/s^3',
    'jerk_total': 'rad/s^2',
    'jerk_sq_error': '(rad/s^3)^2',
    'torque_max': 'N m',
    'torque_total': 'N m s',
    'pos_err_max': 'rad',
    'pos_err_rms': 'rad',
    'vel_err_max': 'rad/s',
    'vel_err_rms': 'rad/s',
}
METRIC_KEYS = tuple(UNITS) + ('cost_terms',)


def metrics(record):
    """
    Return ``{joint_name: {metric: value}}`` for every joint of ``record``.

    Parameters
    ----------
    record : RolloutRecord
        A rollout with at least two samples (a diverged one is measured over
        the samples it has).

    """
    if record.q.shape[0] < 2:
        raise ValueError(f'a rollout needs at least 2 samples for metrics, '
                         f'got {record.q.shape[0]}')
    acc, jerk = measured_acceleration_and_jerk(record.qd, record.dt)
    terms = cost_terms(record)
    e = record.q_des - record.q
    ev = record.qd_des - record.qd
    dt = record.dt
    per_joint = {
        'accel_sq_error': np.mean((acc - record.qdd_des) ** 2, axis=0),
        'jerk_max': np.max(np.abs(jerk), axis=0),
        'jerk_total': np.sum(np.abs(jerk), axis=0) * dt,
        'jerk_sq_error': np.mean((jerk - record.jerk_des) ** 2, axis=0),
        'torque_max': np.max(np.abs(record.tau), axis=0),
        'torque_total': np.sum(np.abs(record.tau), axis=0) * dt,
        'pos_err_max': np.max(np.abs(e), axis=0),
        'pos_err_rms': np.sqrt(np.mean(e ** 2, axis=0)),
        'vel_err_max': np.max(np.abs(ev), axis=0),
        'vel_err_rms': np.sqrt(np.mean(ev ** 2, axis=0)),
    }
    out = {}
    for j, name in enumerate(record.joint_names):
        values = {key: float(per_joint[key][j]) for key in UNITS}
        values['cost_terms'] = {term: float(terms[term][j]) for term in TERMS}
        out[name] = values
    return out

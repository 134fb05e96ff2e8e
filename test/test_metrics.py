"""
Unit tests of :mod:`mjopd_ros.core.metrics`, the per-joint metrics of Tables II-V.

Values are checked on a hand-made five-sample record whose measured
acceleration and jerk (numpy.gradient of the sampled velocity) were worked
out by hand.
"""

import math

from mjopd_ros.core import metrics, rollout
from mjopd_ros.core.gains import preset
from mjopd_ros.robots.models import paper_task
import numpy as np
import pytest

DT = 0.5
ERROR = np.array([[0.1, 0.5], [-0.2, 0.5], [0.3, 0.5], [0.0, 0.5], [-0.4, 0.5]])
VELOCITY = np.array([[0.0, 1.0], [1.0, 1.0], [4.0, 1.0], [9.0, 1.0], [16.0, 1.0]])
VEL_ERROR = np.array([[0.3, 0.0], [0.0, 0.0], [-0.4, 0.0], [0.0, 0.0], [0.0, 0.0]])
TORQUE = np.array([[1.0, 0.0], [-2.0, 0.5], [3.0, 1.0], [3.0, 1.5], [-1.0, 2.0]])
# Measured a = [2, 4, 8, 12, 14] and j = [4, 6, 8, 6, 4] (joint1), a = j = 0 (joint2).
ACC_DES = np.array([[1.0, 1.0], [4.0, 1.0], [9.0, 1.0], [12.0, 1.0], [12.0, 1.0]])
JERK_DES = np.array([[0.0, 2.0]] * 5)

EXPECTED = {
    'joint1': {'accel_sq_error': 1.2, 'jerk_max': 8.0, 'jerk_total': 14.0,
               'jerk_sq_error': 33.6, 'torque_max': 3.0, 'torque_total': 5.0,
               'pos_err_max': 0.4, 'pos_err_rms': math.sqrt(0.06), 'vel_err_max': 0.4,
               'vel_err_rms': math.sqrt(0.05),
               'cost_terms': {'E': 0.5, 'J': 14.0, 'T': 5.0, 'dT': 12.0}},
    'joint2': {'accel_sq_error': 1.0, 'jerk_max': 0.0, 'jerk_total': 0.0,
               'jerk_sq_error': 4.0, 'torque_max': 2.0, 'torque_total': 2.5,
               'pos_err_max': 0.5, 'pos_err_rms': 0.5, 'vel_err_max': 0.0,
               'vel_err_rms': 0.0, 'cost_terms': {'E': 1.25, 'J': 0.0, 'T': 2.5, 'dT': 2.0}},
}


def _record(k=5, status='completed'):
    """Return the hand-made rollout record (its first k samples)."""
    q = np.column_stack([0.1 * np.arange(5), np.ones(5)])
    return rollout.RolloutRecord(
        t=DT * np.arange(k), q=q[:k], qd=VELOCITY[:k], tau=TORQUE[:k],
        q_des=(q + ERROR)[:k], qd_des=(VELOCITY + VEL_ERROR)[:k], qdd_des=ACC_DES[:k],
        jerk_des=JERK_DES[:k], dt=DT, status=status, n_planned=5)


def test_metric_keys():
    """Check one entry per joint with exactly METRIC_KEYS, values plain floats."""
    out = metrics.metrics(_record())
    assert list(out) == ['joint1', 'joint2']
    for values in out.values():
        assert set(values) == set(metrics.METRIC_KEYS)
        assert set(values['cost_terms']) == {'E', 'J', 'T', 'dT'}
        assert all(type(v) is float for k, v in values.items() if k != 'cost_terms')


def test_metric_values_by_hand():
    """Check every metric of both joints on the hand-made record."""
    out = metrics.metrics(_record())
    for joint, expected in EXPECTED.items():
        for key, value in expected.items():
            assert out[joint][key] == pytest.approx(value, rel=1e-13, abs=1e-13), (joint, key)


def test_units_cover_every_metric():
    """Check every scalar metric key has a non-empty unit (cost_terms: see objective)."""
    scalar_keys = set(metrics.METRIC_KEYS) - {'cost_terms'}
    assert set(metrics.UNITS) == scalar_keys
    assert all(isinstance(u, str) and u for u in metrics.UNITS.values())
    assert metrics.UNITS['torque_total'] == 'N m s'
    assert metrics.UNITS['jerk_max'] == 'rad/s^3'
    assert metrics.UNITS['pos_err_rms'] == 'rad'


def test_metrics_need_two_samples():
    """Check a one-sample record is refused with the count in the message."""
    with pytest.raises(ValueError, match=r'a rollout needs at least 2 samples for metrics, '
                                         r'got 1'):
        metrics.metrics(_record(k=1))


def test_metrics_of_diverged_record_use_its_samples():
    """Check a diverged record is measured over the samples it has."""
    out = metrics.metrics(_record(k=3, status='diverged'))
    assert out['joint1']['torque_max'] == 3.0
    assert out['joint1']['torque_total'] == pytest.approx(3.0)
    assert out['joint1']['pos_err_max'] == pytest.approx(0.3)


def test_metrics_of_a_rollout_are_consistent_with_its_cost_terms():
    """Check jerk_total and torque_total equal the J and T terms on a real rollout."""
    record = rollout.simulate(paper_task(), *preset('zn-pd-paper'))
    out = metrics.metrics(record)
    for name in ('joint1', 'joint2'):
        values = out[name]
        assert values['jerk_total'] == pytest.approx(values['cost_terms']['J'], rel=1e-12)
        assert values['torque_total'] == pytest.approx(values['cost_terms']['T'], rel=1e-12)
        assert values['jerk_max'] * 2.0 >= values['jerk_total']  # 2 s horizon.
        assert 0 < values['pos_err_rms'] <= values['pos_err_max']
        assert 0 < values['vel_err_rms'] <= values['vel_err_max']

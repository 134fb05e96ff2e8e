"""
Unit tests of :mod:`mjopd_ros.core.objective`, the cost of Eq. 14.

The terms are checked on a hand-made five-sample record whose values were
worked out by hand (numpy.gradient's central differences inside, one-sided at
the ends): E = sum |e| dt, J = sum |j| dt with j the gradient of the gradient
of the sampled velocity, T = sum |tau| dt and dT = sum |tau_k - tau_k-1|
(no dt).
"""

import math

from mjopd_ros.core import objective, rollout
from mjopd_ros.core.gains import preset
from mjopd_ros.robots.models import paper_task
import numpy as np
import pytest

DT = 0.5
# Hand-made record: joint1 velocity k^2, joint2 constant velocity.
ERROR = np.array([[0.1, 0.5], [-0.2, 0.5], [0.3, 0.5], [0.0, 0.5], [-0.4, 0.5]])
VELOCITY = np.array([[0.0, 1.0], [1.0, 1.0], [4.0, 1.0], [9.0, 1.0], [16.0, 1.0]])
TORQUE = np.array([[1.0, 0.0], [-2.0, 0.5], [3.0, 1.0], [3.0, 1.5], [-1.0, 2.0]])
# numpy.gradient by hand: a = [2, 4, 8, 12, 14], j = [4, 6, 8, 6, 4] for joint1.
ACCELERATION = np.array([[2.0, 0.0], [4.0, 0.0], [8.0, 0.0], [12.0, 0.0], [14.0, 0.0]])
JERK = np.array([[4.0, 0.0], [6.0, 0.0], [8.0, 0.0], [6.0, 0.0], [4.0, 0.0]])
TERMS = {'E': [0.5, 1.25], 'J': [14.0, 0.0], 'T': [5.0, 2.5], 'dT': [12.0, 2.0]}


def _record(status='completed', error=ERROR, velocity=VELOCITY, torque=TORQUE):
    """Return the hand-made rollout record."""
    k = error.shape[0]
    q = np.column_stack([0.1 * np.arange(k), np.ones(k)])
    return rollout.RolloutRecord(
        t=DT * np.arange(k), q=q, qd=velocity, tau=torque, q_des=q + error,
        qd_des=np.zeros((k, 2)), qdd_des=np.zeros((k, 2)), jerk_des=np.zeros((k, 2)),
        dt=DT, status=status, n_planned=k)


def test_measured_acceleration_and_jerk_by_hand():
    """Check a and j are the gradient and gradient-of-gradient worked out by hand."""
    acc, jerk = objective.measured_acceleration_and_jerk(VELOCITY, DT)
    np.testing.assert_allclose(acc, ACCELERATION, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(jerk, JERK, rtol=1e-15, atol=1e-15)


def test_cost_terms_by_hand():
    """Check E, J, T and dT (dT without dt) on the hand-made record."""
    terms = objective.cost_terms(_record())
    assert set(terms) == set(objective.TERMS) == {'E', 'J', 'T', 'dT'}
    for name, values in TERMS.items():
        np.testing.assert_allclose(terms[name], values, rtol=1e-14, atol=1e-14)


def test_cost_terms_nan_for_single_sample():
    """Check a record with one sample has NaN terms (no gradient possible)."""
    record = _record(error=ERROR[:1], velocity=VELOCITY[:1], torque=TORQUE[:1])
    terms = objective.cost_terms(record)
    for name in objective.TERMS:
        assert terms[name].shape == (2,) and np.all(np.isnan(terms[name]))


def test_weights_defaults_and_dict():
    """Check the paper's weights alpha=10, beta=0.01, gamma=0.1, delta=1 keyed by term."""
    assert objective.Weights().as_dict() == {'E': 10.0, 'J': 0.01, 'T': 0.1, 'dT': 1.0}


@pytest.mark.parametrize('name', ['alpha', 'beta', 'gamma', 'delta'])
def test_weights_reject_negative_and_nan(name):
    """Check a negative or NaN weight raises naming it."""
    with pytest.raises(ValueError, match=rf'weight {name} must be finite and >= 0, got -1'):
        objective.Weights(**{name: -1.0})
    with pytest.raises(ValueError, match=rf'weight {name} must be finite and >= 0, got nan'):
        objective.Weights(**{name: float('nan')})


def test_normalization_none_uses_raw_terms():
    """Check 'none' costs alpha E + beta J + gamma T + delta dT of the raw terms."""
    obj = objective.Objective(normalization='none')
    first = obj.evaluate(_record(), 0)
    assert first.cost == pytest.approx(10 * 0.5 + 0.01 * 14 + 0.1 * 5 + 12, abs=1e-12)
    assert first.raw == pytest.approx({'E': 0.5, 'J': 14.0, 'T': 5.0, 'dT': 12.0})
    assert first.normalized == first.raw and first.status == 'completed'
    second = obj.evaluate(_record(), 1)
    assert second.cost == pytest.approx(10 * 1.25 + 0.1 * 2.5 + 2.0, abs=1e-12)
    ones = objective.Objective(objective.Weights(1.0, 1.0, 1.0, 1.0), 'none')
    assert ones.evaluate(_record(), 0).cost == pytest.approx(31.5, abs=1e-12)


def test_normalization_reference_divides_by_reference_terms():
    """Check 'reference' divides each term by the reference term of that joint."""
    reference = {'E': [0.25, 0.5], 'J': [7.0, 2.0], 'T': [2.5, 5.0], 'dT': [4.0, 1.0]}
    obj = objective.Objective(normalization='reference', reference=reference)
    first = obj.evaluate(_record(), 0)
    assert first.normalized == pytest.approx({'E': 2.0, 'J': 2.0, 'T': 2.0, 'dT': 3.0})
    assert first.raw == pytest.approx({'E': 0.5, 'J': 14.0, 'T': 5.0, 'dT': 12.0})
    assert first.cost == pytest.approx(10 * 2 + 0.01 * 2 + 0.1 * 2 + 3, abs=1e-12)
    second = obj.evaluate(_record(), 1)
    assert second.normalized == pytest.approx({'E': 2.5, 'J': 0.0, 'T': 0.5, 'dT': 2.0})
    assert second.cost == pytest.approx(25 + 0.05 + 2, abs=1e-12)


def test_reference_rollout_costs_sum_of_weights():
    """Check the reference rollout itself costs alpha+beta+gamma+delta = 11.11 per joint."""
    record = rollout.simulate(paper_task(), *preset('zn-pd-paper'))
    obj = objective.Objective.from_reference_record(record)
    assert obj.normalization == 'reference'
    for joint in (0, 1):
        evaluation = obj.evaluate(record, joint)
        assert evaluation.normalized == {'E': 1.0, 'J': 1.0, 'T': 1.0, 'dT': 1.0}
        assert abs(evaluation.cost - 11.11) <= 1e-12
    weights = objective.Weights(1.0, 2.0, 3.0, 4.0)
    assert objective.Objective.from_reference_record(record, weights).evaluate(
        record, 1).cost == pytest.approx(10.0, abs=1e-12)


def test_cost_of_a_joint_uses_only_its_terms():
    """Check changing joint2's samples leaves joint1's cost unchanged and vice versa."""
    obj = objective.Objective(normalization='none')
    torque = TORQUE.copy()
    torque[:, 1] *= 3.0
    changed = _record(torque=torque)
    assert obj.evaluate(changed, 0).cost == obj.evaluate(_record(), 0).cost
    assert obj.evaluate(changed, 1).cost != obj.evaluate(_record(), 1).cost


@pytest.mark.parametrize('status', ['diverged', 'failed'])
def test_incomplete_rollout_costs_inf(status):
    """Check a diverged or failed rollout has the worst cost inf under both normalizations."""
    reference = {name: [1.0, 1.0] for name in objective.TERMS}
    for obj in (objective.Objective(normalization='none'),
                objective.Objective(normalization='reference', reference=reference)):
        evaluation = obj.evaluate(_record(status=status), 0)
        assert evaluation.cost == math.inf == objective.WORST_COST
        assert evaluation.status == status
        assert evaluation.raw['E'] == pytest.approx(0.5)  # Terms still reported.


def test_unknown_normalization_lists_choices():
    """Check an unknown normalization raises with the valid choices in the message."""
    with pytest.raises(ValueError, match=r"normalization must be one of \['reference', "
                                         r"'none'\], got 'max'"):
        objective.Objective(normalization='max')


def test_reference_normalization_needs_positive_reference():
    """Check 'reference' without terms, or with a zero or NaN term, raises naming it."""
    with pytest.raises(ValueError, match=r'normalization reference needs the reference terms'):
        objective.Objective(normalization='reference')
    bad = {'E': [1.0, 1.0], 'J': [0.0, 1.0], 'T': [1.0, 1.0], 'dT': [1.0, 1.0]}
    with pytest.raises(ValueError, match=r'reference term J must be positive and finite, '
                                         r'got \[0\.0, 1\.0\]'):
        objective.Objective(normalization='reference', reference=bad)
    bad = dict(bad, J=[1.0, 1.0], dT=[1.0, float('nan')])
    with pytest.raises(ValueError, match=r'reference term dT must be positive and finite'):
        objective.Objective(normalization='reference', reference=bad)


def test_reference_record_must_complete():
    """Check a diverged reference rollout is refused with advice in the message."""
    with pytest.raises(ValueError, match=r'the reference rollout did not complete '
                                         r'\(diverged\); choose stable initial gains or '
                                         r'normalization none'):
        objective.Objective.from_reference_record(_record(status='diverged'))

"""
core.final_check: all joints together on the nominal and sampled plants (section 10).

Saturation and chatter counted on constructed torques; a set that diverges fails and
names every joint; a joint whose margins miss the constraint, or a set that is not
stable together, fails; the costs are Eq. 14's against the reference gains' own.
"""

from mjopd_ros.core.constraint import MarginConstraint
from mjopd_ros.core.final_check import final_check, GainSet, torque_flags
from mjopd_ros.core.hardware_profile import typical
from mjopd_ros.core.objective import Objective
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest


def test_torque_flags_count_saturation_and_chatter_at_the_limits():
    t = np.linspace(0, 1, 101)
    tau = np.column_stack([np.full_like(t, 10.0),                    # saturated throughout
                           10.0 * np.sign(np.sin(12 * np.pi * t)),   # bang-bang: chatter
                           np.where(t < 0.5, 10.0, -10.0),           # at its limit, one flip
                           np.where(t < 0.04, 10.0, 1.0) * np.sign(np.sin(30 * t)),
                           np.zeros_like(t)])
    fraction, chatter = torque_flags(tau, [10.0] * 5)
    assert fraction[0] == 1.0 and fraction[2] == 1.0 and fraction[4] == 0.0
    assert 0.0 < fraction[3] < 0.05  # flips often, but at the limit on 4 samples only
    assert chatter == [False, True, False, False, False]
    assert torque_flags(tau[:1], [10.0] * 5)[1] == [False] * 5


@pytest.fixture(scope='module')
def task():
    profile = typical(0.002)
    return for_robot(robot_model('ur5e'), control_period=0.002, sensing=profile.sensing,
                     duration=0.4)


def _bandwidth(constraint, task, kp_scale=0.25, kd_scale=0.5):
    return GainSet(tuple(constraint.bandwidth(j).kp * kp_scale for j in task.joints),
                   tuple(constraint.bandwidth(j).kd * kd_scale for j in task.joints))


def test_a_safe_set_passes_and_its_costs_are_against_the_reference(task):
    constraint = MarginConstraint(task)
    gains = _bandwidth(constraint, task)
    reference = _bandwidth(constraint, task, 0.1, 0.3)
    checks = {j: constraint.check(j, gains.kp[i], gains.kd[i]) for i, j in
              enumerate(task.joints)}
    result = final_check(task, gains, reference, feasible={j: c[0] for j, c in checks.items()},
                         together=constraint.check_set(gains.kp, gains.kd)[::2], plants=2)
    assert result['status'] == 'passed' and result['reasons'] == []
    objective = Objective.from_reference_record(reference.simulate(task))
    record = gains.simulate(task)
    for j, joint in enumerate(task.joints):
        assert result['cost'][joint] == objective.evaluate(record, j).cost
    assert result['plants']['count'] == 2 and result['together']['stable']


def test_a_set_that_diverges_or_misses_the_constraint_fails_naming_the_joints(task):
    constraint = MarginConstraint(task)
    reference = _bandwidth(constraint, task)
    wild = GainSet(tuple(k * 1e3 for k in reference.kp), reference.kd)
    result = final_check(task, wild, reference, plants=1)
    assert result['status'] == 'failed' and result['diverged']
    assert result['failed_joints'] == list(task.joints)
    assert result['reasons'][0].startswith('the whole task diverged at sample ')
    feasible = {j: j != 'elbow_joint' for j in task.joints}
    result = final_check(task, reference, reference, feasible=feasible, together=(False, 1.2),
                         plants=1)
    assert result['status'] == 'failed' and result['failed_joints'] == list(task.joints)
    assert result['reasons'] == ['all joints together are not stable (spectral radius 1.2000)',
                                 'margins below the constraint: elbow_joint']

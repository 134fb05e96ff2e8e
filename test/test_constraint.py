"""
core.constraint and the margin-constrained GA (docs/design.md section 10).

Infeasible candidates rank below every feasible one, by their shortfall; the search
box contains the bandwidth rule's gains and its upper edges are infeasible; a
constrained tuning returns, per joint, gains that meet the constraint on every loop
and with all joints together, or the joint's initial gains (``kept_reference``), and
names the margin in ``at_bound`` only where it is within its tolerance of the limit.
"""

import math

from mjopd_ros.core.constraint import ACTIVE_PM_DEG, INFEASIBLE_COST, MarginConstraint
from mjopd_ros.core.constraint import penalized
from mjopd_ros.core.coupled import task_coupled_loops
from mjopd_ros.core.hardware_profile import typical
from mjopd_ros.core.joint_margins import joint_margins
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.core.tuning import tune_inprocess, TuningSettings
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest


@pytest.fixture(scope='module')
def task():
    profile = typical(0.002)
    return for_robot(robot_model('ur5e'), control_period=0.002, sensing=profile.sensing,
                     duration=0.4)


@pytest.fixture(scope='module')
def constraint(task):
    return MarginConstraint(task)


def test_infeasible_candidates_rank_below_feasible_ones_by_shortfall():
    costs = [penalized(50.0, True, 0.0), penalized(0.1, False, 2.0),
             penalized(0.1, False, 30.0), penalized(math.inf, False, 1.0)]
    assert costs == sorted(costs) and costs[0] == 50.0
    assert costs[1] == INFEASIBLE_COST * 3.0 and math.isinf(costs[3])


def test_the_search_box_holds_the_bandwidth_gains_and_its_upper_edges_are_infeasible(
        task, constraint):
    for joint in task.joints:
        (kp_lo, kp_hi), (kd_lo, kd_hi) = constraint.search_box(joint)
        bw = constraint.bandwidth(joint)
        assert kp_lo == kd_lo == 0.0 and kp_lo < bw.kp < kp_hi and kd_lo < bw.kd < kd_hi
        assert constraint.check(joint, bw.kp, bw.kd)[0]
        for f in np.linspace(0.0, 1.0, 5):
            assert not constraint.check(joint, kp_hi, f * kd_hi)[0]
            assert not constraint.check(joint, f * kp_hi, kd_hi)[0]


def test_check_is_the_joint_margins_on_every_loop(task, constraint):
    joint = task.joints[1]
    feasible, shortfall, margins = constraint.check(joint, 2000.0, 100.0)
    assert margins == joint_margins(constraint.loops[joint], 2000.0, 100.0)
    expected = max(0.0, 45.0 - margins.pm_deg) + max(0.0, 6.0 - (margins.gm_db or 99)) + (
        0.0 if margins.stable else 1e3)
    assert shortfall == pytest.approx(expected) and feasible == (shortfall == 0.0)
    kp = [c * 1.0 for c in (400.0, 2000.0, 600.0, 10.0, 1.0, 0.2)]
    kd = [40.0, 100.0, 40.0, 1.0, 0.3, 0.01]
    stable, extra, radius = constraint.check_set(kp, kd)
    assert radius == task_coupled_loops(task).spectral_radius(kp, kd)
    assert stable == (radius < 1.0) and (extra == 0.0) == stable
    assert constraint.describe() == 'PM >= 45 deg, GM >= 6 dB, stable'


def test_constrained_tuning_returns_feasible_gains_or_the_reference(task, constraint):
    bounds = constraint.search_bounds(task.joints)
    kp0 = tuple(constraint.bandwidth(j).kp * 0.25 for j in task.joints)
    kd0 = tuple(constraint.bandwidth(j).kd * 0.5 for j in task.joints)
    settings = TuningSettings(population=6, generations=3, joints=task.joints,
                              joint_order=task.joints[::-1], bounds=bounds,
                              initial_kp=kp0, initial_kd=kd0)
    tuning = tune_inprocess(task, settings, constraint=constraint)
    summary = tuning.summary()
    kp, kd = tuning.gains()
    assert constraint.check_set(kp, kd)[0]
    assert summary['constraint'] == {'min_pm_deg': 45.0, 'min_gm_db': 6.0}
    assert set(summary['margins']) == set(task.joints)
    for j, joint in enumerate(task.joints):
        feasible, _, margins = constraint.check(joint, kp[j], kd[j])
        assert summary['margins'][joint] == margins.as_dict()
        if joint in summary['kept_reference']:
            assert (kp[j], kd[j]) == (kp0[j], kd0[j])
        else:
            assert feasible
    hits = [h for h in summary['at_bound'] if h['bound'] == 'margin']
    for hit in hits:
        assert summary['margins'][hit['joint']]['pm_deg'] <= 45.0 + ACTIVE_PM_DEG \
            or hit['margin'] == 'gm'
    unconstrained = tune_inprocess(task, settings).summary()
    assert 'constraint' not in unconstrained and 'kept_reference' not in unconstrained

"""
Unit tests of :mod:`mjopd_ros.core.record`: joint reordering and the rebuilt record.

:func:`~mjopd_ros.core.record.build_record` is docs/design.md section 2's one definition of a
record rebuilt from the wire; fed the samples of an in-process
:func:`~mjopd_ros.core.rollout.simulate` it must give that record back.
"""

import dataclasses
import itertools

from mjopd_ros.core.gains import preset
from mjopd_ros.core.joints import reorder_joints
from mjopd_ros.core.record import build_record
from mjopd_ros.core.rollout import COMPLETED, DIVERGED, FAILED, simulate, Task
from mjopd_ros.robots.models import paper_robot, paper_task
import numpy as np
import pytest

JOINTS = ['joint1', 'joint2', 'joint3']


# -- reorder_joints ---------------------------------------------------------------------
@pytest.mark.parametrize('names', [list(p) for p in itertools.permutations(JOINTS)])
def test_reorder_round_trip(names):
    values = [10.0 * JOINTS.index(name) for name in names]  # Value of joint j is 10 j.
    ordered = reorder_joints(names, values, JOINTS)
    assert ordered == [0.0, 10.0, 20.0]
    assert reorder_joints(JOINTS, ordered, names) == values


@pytest.mark.parametrize('names', [list(p) for p in itertools.permutations(JOINTS)])
def test_reorder_array_columns_round_trip(names):
    rng = np.random.default_rng(4)
    columns = rng.normal(size=(5, 3))  # Columns in the order of ``names``.
    ordered = reorder_joints(names, columns, JOINTS)
    assert isinstance(ordered, np.ndarray)
    for j, joint in enumerate(JOINTS):
        np.testing.assert_array_equal(ordered[:, j], columns[:, names.index(joint)])
    np.testing.assert_array_equal(reorder_joints(JOINTS, ordered, names), columns)


def test_reorder_in_order_returns_the_values_themselves():
    values = (1.5, 2.5)
    assert reorder_joints(('joint1', 'joint2'), values, ['joint1', 'joint2']) is values


def test_reorder_column_indices_give_each_joints_column():
    # How the bag and the worker client find the column of each joint in a message.
    assert reorder_joints(['joint2', 'joint1'], [0, 1], ['joint1', 'joint2']) == [1, 0]
    assert reorder_joints(['joint1', 'joint2'], [0, 1], ['joint1', 'joint2']) == [0, 1]


@pytest.mark.parametrize('names, pattern', [
    (['joint1', 'wrist'], r"^joints \['joint1', 'wrist'\] differ from \['joint1', 'joint2'\]$"),
    (['joint1'], r"^joints \['joint1'\] differ from \['joint1', 'joint2'\]$"),
    (['joint2', 'joint1', 'joint3'],
     r"^joints \['joint2', 'joint1', 'joint3'\] differ from \['joint1', 'joint2'\]$"),
    (['joint1', 'joint1'], r"^joints \['joint1', 'joint1'\] differ from \['joint1', 'joint2'\]$"),
    ([], r"^joints \[\] differ from \['joint1', 'joint2'\]$"),
])
def test_reorder_unknown_joints_raise(names, pattern):
    with pytest.raises(ValueError, match=pattern):
        reorder_joints(names, [1.0] * len(names), ('joint1', 'joint2'))


# -- build_record -----------------------------------------------------------------------
def _assert_same_record(rebuilt, expected):
    for f in dataclasses.fields(expected):
        a = getattr(rebuilt, f.name)
        b = getattr(expected, f.name)
        if isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name


@pytest.mark.parametrize('gains, limits, status', [
    (preset('zn-pd-paper'), paper_robot().torque_limits, COMPLETED),
    (preset('mj-opd-paper'), paper_robot().torque_limits, COMPLETED),  # chatters at the limits
    (((1e4, 1e4), (1e3, 1e3)), (1e9, 1e9), DIVERGED)])
def test_build_record_equals_simulate(gains, limits, status):
    task = Task(duration=0.3, robot=dataclasses.replace(paper_robot(), torque_limits=limits))
    expected = simulate(task, *gains)
    assert expected.status == status
    assert (status == COMPLETED) == (expected.q.shape[0] == task.trajectory.n_samples)
    rebuilt = build_record(task.trajectory, task.robot.torque_limits, expected.q, expected.qd,
                           expected.q_des, expected.qd_des, expected.tau, expected.status,
                           task.joints)
    _assert_same_record(rebuilt, expected)


def test_build_record_saturates_and_fails_other_statuses():
    task = paper_task(duration=0.05)
    traj = task.trajectory
    count = 10
    limits = np.asarray(task.robot.torque_limits, dtype=float)
    command = np.tile([[-10.0 * limits[0], 0.5 * limits[1]]], (count, 1))
    zeros = np.zeros((count, 2))
    record = build_record(traj, limits, zeros, zeros, traj.position[:count],
                          traj.velocity[:count], command, 'aborted')
    np.testing.assert_array_equal(record.tau[:, 0], -limits[0])
    np.testing.assert_array_equal(record.tau[:, 1], 0.5 * limits[1])
    np.testing.assert_array_equal(record.t, traj.t[:count])
    np.testing.assert_array_equal(record.jerk_des, traj.jerk[:count])
    assert (record.status, record.reason, record.n_planned) == (FAILED, 'aborted',
                                                                traj.n_samples)

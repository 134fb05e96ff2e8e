"""
``--task-goal FILE``: the task as a ``control_msgs/action/FollowJointTrajectory`` goal (issue 27).

The JTC's spline (:func:`jtc_sample`) is written here from ros2_controllers, branch
jazzy (4.42.1), ``joint_trajectory_controller/src/trajectory.cpp``:
``Trajectory::sample`` (the header stamp 0: the trajectory starts at the first sample;
from a point's time on, the segment to the next point; past the last point, the last
point itself) and ``Trajectory::interpolate_between_points`` (with positions,
velocities and accelerations at both ends: the quintic of its coefficients). Through
the goal file's two points it is our minimum-jerk plan (docs/design.md section 3)
sample by sample. The file itself: the goal's fields from control_msgs'
``FollowJointTrajectory.action``, the trajectory built into trajectory_msgs' own
message classes; both commands write it, and bad input is one line and exit 2.
"""

import math

from mjopd_ros.core.rollout import for_robot
from mjopd_ros.params.goal import duration_msg, goal_message, goal_yaml, GoalError
from mjopd_ros.params.goal import task_goal_yaml
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest
from test_bad_input import run_cli
import yaml

GOAL_FIELDS = {'trajectory', 'multi_dof_trajectory', 'path_tolerance',
               'component_path_tolerance', 'goal_tolerance', 'component_goal_tolerance',
               'goal_time_tolerance', 'priority'}
"""The goal fields of control_msgs/action/FollowJointTrajectory (branch master)."""


def _quintic(t, big_t, a, b):
    """Return (position, velocity, acceleration) of the JTC's quintic at ``t`` in [0, T]."""
    p0, v0, a0 = a
    p1, v1, a1 = b
    tp = [t ** k for k in range(6)]
    T = [big_t ** k for k in range(6)]
    c = [p0, v0, 0.5 * a0, 0.0, 0.0, 0.0]
    if T[1] != 0.0:
        c[3] = (-20.0 * p0 + 20.0 * p1 - 3.0 * a0 * T[2] + a1 * T[2] - 12.0 * v0 * T[1]
                - 8.0 * v1 * T[1]) / (2.0 * T[3])
        c[4] = (30.0 * p0 - 30.0 * p1 + 3.0 * a0 * T[2] - 2.0 * a1 * T[2] + 16.0 * v0 * T[1]
                + 14.0 * v1 * T[1]) / (2.0 * T[4])
        c[5] = (-12.0 * p0 + 12.0 * p1 - a0 * T[2] + a1 * T[2] - 6.0 * v0 * T[1]
                - 6.0 * v1 * T[1]) / (2.0 * T[5])
    position = sum(tp[k] * c[k] for k in range(6))
    velocity = tp[0] * c[1] + tp[1] * 2.0 * c[2] + tp[2] * 3.0 * c[3] + tp[3] * 4.0 * c[4] \
        + tp[4] * 5.0 * c[5]
    acceleration = tp[0] * 2.0 * c[2] + tp[1] * 6.0 * c[3] + tp[2] * 12.0 * c[4] \
        + tp[3] * 20.0 * c[5]
    return position, velocity, acceleration


def _seconds(duration):
    return duration['sec'] + duration['nanosec'] * 1e-9


def jtc_sample(trajectory, t):
    """
    Return the JTC's desired (positions, velocities, accelerations) ``t`` s into a goal.

    ``Trajectory::sample`` with the stamp 0 (start = the first sample): the segment
    whose start time ``t`` has reached, else (past the last point) the last point.
    """
    points = trajectory['points']
    for a, b in zip(points, points[1:]):
        t0, t1 = _seconds(a['time_from_start']), _seconds(b['time_from_start'])
        if t0 <= t < t1:
            out = [_quintic(t - t0, t1 - t0, ends[0], ends[1]) for ends in zip(
                zip(a['positions'], a['velocities'], a['accelerations']),
                zip(b['positions'], b['velocities'], b['accelerations']))]
            return tuple(np.array(column) for column in zip(*out))
    last = points[-1]
    return tuple(np.array(last[k]) for k in ('positions', 'velocities', 'accelerations'))


@pytest.mark.parametrize('robot', ['paper_2dof', 'ur5e', 'panda'])
def test_the_jtcs_spline_through_the_goal_is_our_plan(robot):
    task = for_robot(robot_model(robot))
    trajectory = yaml.safe_load(task_goal_yaml(task))['trajectory']
    plan = task.trajectory
    worst = 0.0
    for k, t in enumerate(plan.t):
        q, qd, qdd = jtc_sample(trajectory, float(t))
        for ours, theirs, scale in ((plan.position[k], q, 1.0),
                                    (plan.velocity[k], qd, 1.0 / task.duration),
                                    (plan.acceleration[k], qdd, 1.0 / task.duration ** 2)):
            span = np.abs(np.subtract(task.goal, task.start)) * scale + 1e-300
            worst = max(worst, float(np.max(np.abs(ours - theirs) / span)))
    # The same polynomial, two ways of computing it (the JTC's closed form, our
    # linear solve of Eq. 9): equal to rounding, 1e-12 of the move.
    assert worst < 1e-12
    # At and after the goal's time the JTC holds the goal point, as our plan does.
    q, qd, qdd = jtc_sample(trajectory, task.duration)
    assert q.tolist() == [float(v) for v in task.goal] and not qd.any() and not qdd.any()


def test_the_goal_is_a_follow_joint_trajectory_goal():
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    task = for_robot(robot_model('panda'))
    text = task_goal_yaml(task, 'arm_controller')
    goal = yaml.safe_load(text)
    assert set(goal) <= GOAL_FIELDS and list(goal) == ['trajectory']
    data = goal['trajectory']
    assert set(data) == {'joint_names', 'points'}
    # Built into trajectory_msgs' classes, whose setters check every field's type.
    msg = JointTrajectory(joint_names=data['joint_names'], points=[JointTrajectoryPoint(
        **{k: v for k, v in p.items() if k != 'time_from_start'},
        time_from_start=Duration(**p['time_from_start'])) for p in data['points']])
    assert list(msg.joint_names) == list(task.joints)
    start, end = msg.points
    assert list(start.positions) == [float(v) for v in task.start]
    assert list(end.positions) == [float(v) for v in task.goal]
    assert not any(start.velocities) and not any(start.accelerations)
    assert not any(end.velocities) and not any(end.accelerations)
    assert (start.time_from_start.sec, start.time_from_start.nanosec) == (0, 0)
    assert (end.time_from_start.sec, end.time_from_start.nanosec) == (2, 0)
    assert text.startswith('# control_msgs/action/FollowJointTrajectory goal written by mjopd')
    assert '#   ros2 action send_goal /arm_controller/follow_joint_trajectory ' \
        'control_msgs/action/FollowJointTrajectory "$(cat FILE)"\n' in text


def test_durations_and_bad_tasks():
    assert duration_msg(2.0) == {'sec': 2, 'nanosec': 0}
    assert duration_msg(1.25) == {'sec': 1, 'nanosec': 250_000_000}
    assert duration_msg(0.0015) == {'sec': 0, 'nanosec': 1_500_000}
    assert duration_msg(3) == {'sec': 3, 'nanosec': 0}
    for bad in (-1.0, math.inf, math.nan, True, '2', 2.0 ** 31):
        with pytest.raises(GoalError, match=r'^a time from start must be from 0 to 2147483647 '
                           r's, got '):
            duration_msg(bad)
    with pytest.raises(GoalError, match=r'^the duration must be above 0 s, got 0.0$'):
        goal_message(['a'], [0.0], [1.0], 0.0)
    with pytest.raises(GoalError, match=r'^goal must be 2 finite positions \(one per joint\), '
                       r'got \[1.0, nan\]$'):
        goal_message(['a', 'b'], [0.0, 0.0], [1.0, math.nan], 1.0)
    with pytest.raises(GoalError, match=r'^start must be 2 finite positions'):
        goal_message(['a', 'b'], [0.0], [1.0, 2.0], 1.0)
    with pytest.raises(GoalError, match=r'^a goal needs at least one joint$'):
        goal_message([], [], [], 1.0)
    # Floats written exactly: the file's positions are the task's.
    text = goal_yaml(['a'], [0.1], [math.pi / 7], 1.5)
    assert yaml.safe_load(text)['trajectory']['points'][1]['positions'] == [math.pi / 7]


@pytest.mark.parametrize('command', [
    ['tune', '--population', '4', '--generations', '1', '--quiet'],
    ['rollout'],
])
def test_both_commands_write_the_goal(command, tmp_path, capsys):
    path = tmp_path / 'goal.yaml'
    status, _, err = run_cli([*command, '--task-goal', str(path)], capsys)
    assert status == 0, err
    assert path.read_text() == task_goal_yaml(for_robot(robot_model('paper_2dof')),
                                              'joint_trajectory_controller', path)
    assert f'control_msgs/action/FollowJointTrajectory "$(cat {path})"\n' in path.read_text()


@pytest.mark.parametrize('argv, message', [
    (['rollout', '--task-goal', '{tmp}/no/goal.yaml'],
     'argument --task-goal: no directory {tmp}/no; expected a file in an existing, writable '
     'directory'),
    (['tune', '--task-goal', '{tmp}'],
     'argument --task-goal: {tmp} is a directory; expected a file'),
])
def test_bad_goal_paths_are_one_line_and_exit_2(argv, message, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in argv]
    status, out, err = run_cli(argv, capsys)
    assert status == 2 and out == '' and err.count('\n') == 1
    assert err.startswith(f'mjopd {argv[0]}: error: {message.format(tmp=tmp_path)}'), err

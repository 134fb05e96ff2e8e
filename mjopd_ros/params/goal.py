"""
Write a task as a ``control_msgs/action/FollowJointTrajectory`` goal in YAML.

The goal of ``mjopd tune --task-goal FILE`` and ``mjopd rollout --task-goal FILE``::

    trajectory:
      joint_names: [joint1, joint2]
      points:
      - positions: [0.0, 0.0]
        velocities: [0.0, 0.0]
        accelerations: [0.0, 0.0]
        time_from_start: {sec: 0, nanosec: 0}
      - positions: [0.7853981633974483, 0.39269908169872414]
        velocities: [0.0, 0.0]
        accelerations: [0.0, 0.0]
        time_from_start: {sec: 2, nanosec: 0}

so that the same move runs on the robot with ``ros2 action send_goal
/<controller>/follow_joint_trajectory control_msgs/action/FollowJointTrajectory
"$(cat FILE)"``. With positions, velocities and accelerations at both points,
joint_trajectory_controller (jazzy, ``trajectory.cpp``,
``Trajectory::interpolate_between_points``) interpolates a quintic spline between
them with zero velocity and acceleration at both ends: our minimum-jerk plan of
docs/design.md section 3, sample by sample (test_task_goal.py). The header's
stamp is left at 0: the controller starts the trajectory when it receives it. The
first point is the task's start at time 0: the arm must be there before the goal
is sent (docs/deploy.md). No rclpy: plain YAML, written exactly (``repr`` floats).
"""

import math

import yaml

NANOSECONDS = 1_000_000_000
"""Nanoseconds in a second (``builtin_interfaces/Duration``)."""
MAX_SEC = 2 ** 31 - 1
"""The largest ``sec`` of a ``builtin_interfaces/Duration`` (int32)."""


class GoalError(ValueError):
    """A task that cannot be written as a goal; the message says why."""


def duration_msg(seconds):
    """
    Return ``{'sec', 'nanosec'}`` of a ``builtin_interfaces/Duration`` of ``seconds`` >= 0.

    Rounded to the nearest nanosecond (``nanosec`` below 10^9).

    Raises
    ------
    GoalError
        Not a finite number from 0 to 2^31 - 1 s.

    """
    bad = isinstance(seconds, bool) or not isinstance(seconds, (int, float))
    if bad or not math.isfinite(seconds) or not 0 <= seconds < MAX_SEC:
        raise GoalError(f'a time from start must be from 0 to {MAX_SEC} s, got {seconds!r}')
    total = round(float(seconds) * NANOSECONDS)
    return {'sec': total // NANOSECONDS, 'nanosec': total % NANOSECONDS}


def _point(positions, seconds):
    n = len(positions)
    return {'positions': positions, 'velocities': [0.0] * n, 'accelerations': [0.0] * n,
            'time_from_start': duration_msg(seconds)}


def _positions(values, what, n):
    values = list(values)
    if len(values) != n or any(isinstance(v, bool) or not isinstance(v, (int, float))
                               or not math.isfinite(v) for v in values):
        raise GoalError(f'{what} must be {n} finite positions (one per joint), got {values!r}')
    return [float(v) for v in values]


def goal_message(joints, start, goal, duration):
    """
    Return the FollowJointTrajectory goal of a task as a dict (the YAML's content).

    Parameters
    ----------
    joints : sequence of str
        The joint names, in the order of ``start`` and ``goal``.
    start, goal : sequence of float
        The task's boundary positions (rad).
    duration : float
        The move's length (s, > 0): the goal point's ``time_from_start``.

    Raises
    ------
    GoalError
        No joints, a count or value that does not fit, or a duration not above 0.

    """
    joints = [str(j) for j in joints]
    if not joints:
        raise GoalError('a goal needs at least one joint')
    start = _positions(start, 'start', len(joints))
    goal = _positions(goal, 'goal', len(joints))
    if not duration_msg(duration)['sec'] and not duration_msg(duration)['nanosec']:
        raise GoalError(f'the duration must be above 0 s, got {duration!r}')
    return {'trajectory': {'joint_names': joints,
                           'points': [_point(start, 0.0), _point(goal, duration)]}}


def goal_yaml(joints, start, goal, duration, controller=None, path=None):
    """
    Return the YAML text of :func:`goal_message`, a comment saying how to send it.

    The comment names the ``controller`` (else ``<controller>``) and the file's ``path``
    (else ``FILE``).
    """
    name = controller or '<controller>'
    shown = path or 'FILE'
    comment = ('# control_msgs/action/FollowJointTrajectory goal written by mjopd: the task '
               'from start to goal\n'
               f'# in {float(duration):g} s. Move the arm to the start first, then:\n'
               f'#   ros2 action send_goal /{name}/follow_joint_trajectory '
               f'control_msgs/action/FollowJointTrajectory "$(cat {shown})"\n')
    body = yaml.safe_dump(goal_message(joints, start, goal, duration), sort_keys=False,
                          default_flow_style=None, width=1000)
    return comment + body


def task_goal_yaml(task, controller=None, path=None):
    """Return :func:`goal_yaml` of a core ``Task`` (its joints, start, goal and duration)."""
    return goal_yaml(task.joints, task.start, task.goal, task.duration, controller, path)


def write_task_goal(path, task, controller=None):
    """Write :func:`task_goal_yaml` to ``path`` (GoalError, OSError); return the text."""
    text = task_goal_yaml(task, controller, path)
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)
    return text

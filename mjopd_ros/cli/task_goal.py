"""
``--task-goal FILE`` of ``mjopd tune`` and ``mjopd rollout``: the task as a robot's goal.

The file is a ``control_msgs/action/FollowJointTrajectory`` goal
(:mod:`mjopd_ros.params.goal`): ``ros2 action send_goal
/<controller>/follow_joint_trajectory control_msgs/action/FollowJointTrajectory
"$(cat FILE)"`` runs the same move on a joint_trajectory_controller.
"""

from mjopd_ros.cli.args import UsageError, writable_file
from mjopd_ros.params.goal import GoalError, write_task_goal
from mjopd_ros.params.ros2_control import DEFAULT_CONTROLLER


def add_task_goal_argument(parser):
    """Add ``--task-goal FILE``."""
    parser.add_argument('--task-goal', metavar='FILE', type=writable_file, default=None,
                        help='write the task as a control_msgs/action/FollowJointTrajectory '
                             'goal in YAML (start at time 0, goal at the duration, zero '
                             'velocity and acceleration): ros2 action send_goal '
                             '/<controller>/follow_joint_trajectory '
                             'control_msgs/action/FollowJointTrajectory "$(cat FILE)"')


def write_task_goal_file(args, task, controller=None):
    """
    Write ``--task-goal`` of ``task`` when given; the comment names ``controller``.

    Raises
    ------
    UsageError
        The task cannot be written as a goal, or the file cannot be written.

    """
    path = getattr(args, 'task_goal', None)
    if not path:
        return
    try:
        write_task_goal(path, task, controller or DEFAULT_CONTROLLER)
    except GoalError as exc:
        raise UsageError(f'argument --task-goal: {exc}; expected a task a '
                         'joint_trajectory_controller can run') from None
    except OSError as exc:
        raise UsageError(f'argument --task-goal: cannot write {path} ({exc.strerror}); '
                         'expected a writable file') from None

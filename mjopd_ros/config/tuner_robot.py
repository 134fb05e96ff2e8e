"""
The tuner's robot: the ``robot`` (a shipped name) and ``urdf`` (a file) parameters (no rclpy).

The paper arm by default; another robot's task positions default to its own task
(:func:`mjopd_ros.core.rollout.for_robot`) when the parameters hold the paper arm's.
"""

import math
import pathlib

from mjopd_ros.config.values import ParameterError, to_float_list, to_string

_PAPER_POSITIONS = {'task.start_positions': [0.0, 0.0],
                    'task.goal_positions': [math.pi / 4, math.pi / 8]}
_CACHE = {}


def tuner_robot(robot, urdf, friction=None, described=None):
    """
    Return the robot model of the tuner's ``robot`` / ``urdf`` parameters.

    ``friction`` is a friction mode (:func:`mjopd_ros.robots.models.robot_model`) or None;
    ``described`` the ``(robot, robot_description)`` of a worker's plant, used when both
    parameters are empty (None: the paper arm then).
    """
    from mjopd_ros.robots.catalog import SHIPPED
    from mjopd_ros.robots.models import robot_model

    robot = to_string(robot, 'robot')
    urdf = to_string(urdf, 'urdf')
    if robot and urdf:
        raise ParameterError('urdf: give robot or urdf, not both')
    if robot and robot not in SHIPPED:
        raise ParameterError(f"robot must be one of {', '.join(SHIPPED)} (or '' for "
                             f'paper_2dof), got {robot!r}')
    key = (robot, urdf, friction, described)
    if key in _CACHE:
        return _CACHE[key]
    text = None
    if not robot and not urdf and described is not None:
        try:
            name, text = described
            model = robot_model(None if text else name or None, text or None, friction,
                                urdf_name=name or None)
        except ValueError as error:
            raise ParameterError(f'robot_description of the first worker: {error}') from None
        _CACHE[key] = model
        return model
    if urdf:
        try:
            text = pathlib.Path(urdf).read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ParameterError(f'urdf: cannot read {urdf} '
                                 f'({getattr(error, "strerror", None) or error})') from None
    try:
        model = robot_model(robot or None, text, friction,
                            urdf_name=pathlib.Path(urdf).stem if urdf else None)
    except ValueError as error:
        raise ParameterError(f'{"urdf" if urdf else "robot"}: {error}') from None
    _CACHE[key] = model
    return model


def robot_task_positions(values, robot, name):
    """Return the task positions ``values[name]`` (the robot's own when they are the paper's)."""
    value = values[name]
    if list(value) == _PAPER_POSITIONS[name] if isinstance(value, (list, tuple)) else False:
        default = robot.default_start if name == 'task.start_positions' else robot.default_goal
        return tuple(float(v) for v in default)
    return tuple(to_float_list(value, name, robot.n_joints))

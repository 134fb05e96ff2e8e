"""
The trajectory publisher's parameters: the task schema, and planning from them (no rclpy).

The evaluator declares the same parameters (it plans the same trajectory),
and the worker client reads them back from a publisher to know its task.
"""

from mjopd_ros.config.schema import TRAJECTORY
from mjopd_ros.config.values import ParameterError
from mjopd_ros.config.values import to_bool
from mjopd_ros.config.values import to_float
from mjopd_ros.config.values import to_float_list
from mjopd_ros.config.values import to_joints
from mjopd_ros.core.trajectory import plan
from mjopd_ros.core.trajectory import sample_count
from mjopd_ros.interface.names import BURST_DEPTH
from mjopd_ros.interface.names import DEFAULT_JOINTS

PARAMETERS = {p.name: list(p.default) if isinstance(p.default, list) else p.default
              for p in TRAJECTORY}
"""Run-time parameters and their defaults (``joints`` and ``lockstep`` are read-only)."""

VECTORS = [name for name, default in PARAMETERS.items() if isinstance(default, list)]
"""The parameters that hold one value per joint."""


def plan_from_values(values, n_joints, max_samples=None):
    """
    Plan the trajectory described by {parameter name: value}.

    Parameters
    ----------
    values : dict
        A value for every name of :data:`PARAMETERS`.
    n_joints : int
        The number of joints.
    max_samples : int, optional
        The most samples the plan may have, checked before any is made.

    Returns
    -------
    SampledTrajectory
        From :func:`mjopd_ros.core.trajectory.plan`.

    Raises
    ------
    ValueError
        (ParameterError for a badly typed parameter) with the reason.

    """
    vectors = {name: to_float_list(values[name], name, n_joints) for name in VECTORS}
    t0 = to_float(values['t0'], 't0')
    duration = to_float(values['duration'], 'duration', positive=True)
    period = to_float(values['control_period'], 'control_period', positive=True)
    if max_samples is not None:
        samples = sample_count(duration, period) + 1
        if samples > max_samples:
            raise ParameterError(
                f'duration/control_period gives {samples} samples, more than the '
                f'{max_samples} a rollout may have')
    return plan(vectors['start_positions'], vectors['goal_positions'], t0=t0,
                duration=duration, dt=period,
                start_velocities=vectors['start_velocities'],
                goal_velocities=vectors['goal_velocities'],
                start_accelerations=vectors['start_accelerations'],
                goal_accelerations=vectors['goal_accelerations'])


def robot_defaults(model, joints):
    """
    Return :data:`PARAMETERS` for the robot ``model`` with its ``joints`` (their order).

    The paper arm's are the defaults; a URDF robot's task is its default task
    (:func:`mjopd_ros.core.rollout.for_robot`).
    """
    if not hasattr(model, 'default_start'):
        return dict(PARAMETERS)
    order = [list(model.joints).index(j) for j in joints]
    n = len(joints)
    zeros = [0.0] * n
    return dict(PARAMETERS, start_positions=[float(model.default_start[i]) for i in order],
                goal_positions=[float(model.default_goal[i]) for i in order],
                start_velocities=zeros, goal_velocities=list(zeros),
                start_accelerations=list(zeros), goal_accelerations=list(zeros),
                duration=float(model.default_duration))


def check_change(name, value, n_joints):
    """Check the type of one changed parameter (whether the plan is valid is checked later)."""
    if name in VECTORS:
        to_float_list(value, name, n_joints)
    elif name in PARAMETERS:
        to_float(value, name)


def defaults():
    """Return every parameter the trajectory publisher declares and its default."""
    return dict(PARAMETERS, joints=list(DEFAULT_JOINTS), lockstep=True, robot='',
                robot_description='')


def validate(values):
    """Check {parameter: value} (every name of :func:`defaults`) as the publisher does."""
    joints = to_joints(values['joints'])
    to_bool(values['lockstep'], 'lockstep')
    plan_from_values(values, len(joints), max_samples=BURST_DEPTH)

"""
The tuner's controller, robust-objective and export parameters (no rclpy).

``controller`` (pd | pid), ``initial_ki``, ``i_clamp`` (per joint, N m; the integral
clamps are ``[-i_clamp, i_clamp]``, default the joint's torque limit), ``robust_samples``,
``robust_aggregate``, ``robust_seed``, ``seed_initial`` (docs/design.md sections 8 and 9) and
the ros2_control export (``ros2_control_out``, ``ros2_control_name``).
"""

import re
from types import SimpleNamespace

from mjopd_ros.config.schema import by_name, check, CONTROLLER
from mjopd_ros.config.values import ParameterError, to_float_list, to_string
from mjopd_ros.core.ziegler_nichols import zn_pid_gains

DEFAULT_CONTROLLER = 'joint_trajectory_controller'
"""The default entry of the exported file (as :mod:`mjopd_ros.params.ros2_control`)."""
_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]{0,254}')

_SCHEMA = by_name(CONTROLLER)
CONTROLLER_PARAMETERS = {
    'controller': _SCHEMA['controller'].default,
    'initial_ki': [],
    'i_clamp': [],
    'robust_samples': _SCHEMA['robust_samples'].default,
    'robust_aggregate': _SCHEMA['robust_aggregate'].default,
    'robust_seed': _SCHEMA['robust_seed'].default,
    'seed_initial': _SCHEMA['seed_initial'].default,
    'ros2_control_out': '',
    'ros2_control_name': DEFAULT_CONTROLLER,
}
"""The parameters of this module and their defaults."""

EXPORT_PARAMETERS = ('ros2_control_out', 'ros2_control_name')
"""Parameters that do not change the result (a resumed run may change them)."""


def _optional_list(value, name, n):
    if isinstance(value, str) or not hasattr(value, '__len__'):
        raise ParameterError(f'{name} must be a list of {n} numbers >= 0 (or empty), got '
                             f'{value!r}')
    if len(value) == 0:
        return None
    return tuple(to_float_list(value, name, n, nonnegative=True))


def controller_settings(values, robot, n):
    """
    Return ``(TuningSettings keywords, canonical values)`` of the parameters of this module.

    Parameters
    ----------
    values : dict
        The tuner's parameter values.
    robot : object
        The robot model (its ``torque_limits`` are the default clamps).
    n : int
        The robot's joints.

    Raises
    ------
    ParameterError
        Naming the bad parameter.

    """
    schema = _SCHEMA
    controller = check(schema['controller'], values['controller'])
    initial_ki = _optional_list(values['initial_ki'], 'initial_ki', n)
    clamp = _optional_list(values['i_clamp'], 'i_clamp', n)
    samples = check(schema['robust_samples'], values['robust_samples'])
    aggregate = check(schema['robust_aggregate'], values['robust_aggregate'])
    seed = check(schema['robust_seed'], values['robust_seed'])
    seed_initial = check(schema['seed_initial'], values['seed_initial'])
    out = to_string(values['ros2_control_out'], 'ros2_control_out')
    name = to_string(values['ros2_control_name'], 'ros2_control_name')
    if not _NAME.fullmatch(name):
        raise ParameterError(f'ros2_control_name must be a ROS node name (letters, digits and '
                             f'underscores, not starting with a digit, 1 to 255 characters), '
                             f'got {name[:80]!r}')
    if controller != 'pid' and initial_ki is not None:
        raise ParameterError('initial_ki: the integral gains need controller: pid')
    extras = {'controller': controller, 'robust_samples': samples,
              'robust_aggregate': aggregate, 'robust_seed': seed, 'seed_initial': seed_initial}
    if controller == 'pid':
        limits = tuple(float(v) for v in robot.torque_limits)
        extras.update(initial_ki=initial_ki, i_clamp=clamp if clamp is not None else limits)
    canonical = {'controller': controller,
                 'initial_ki': list(initial_ki) if initial_ki is not None else [],
                 'i_clamp': list(clamp) if clamp is not None else [],
                 'robust_samples': samples, 'robust_aggregate': aggregate,
                 'robust_seed': seed, 'seed_initial': seed_initial,
                 'ros2_control_out': out, 'ros2_control_name': name}
    return extras, canonical


def zn_table(zn, joints, pid):
    """
    Return ``(kp, ki, kd)`` of ZN results (``zn_json`` form) in chain order.

    PD: the ZN-PD gains (``ki`` None); PID: the classical ZN-PID rule
    (:func:`~mjopd_ros.core.ziegler_nichols.zn_pid_gains`) of each joint's Ku and Tu.
    """
    if not pid:
        return (tuple(float(zn[j]['kp']) for j in joints), None,
                tuple(float(zn[j]['kd']) for j in joints))
    table = [zn_pid_gains(SimpleNamespace(ku=float(zn[j]['ku']), tu=float(zn[j]['tu'])))
             for j in joints]
    return tuple(tuple(float(g[k]) for g in table) for k in range(3))

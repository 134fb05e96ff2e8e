"""
Flags of the integral term (docs/design.md section 9) and of the robust objective (section 8).

``--ki``, ``--i-clamp-max`` and ``--i-clamp-min`` take one value per joint (N m for the
clamps); ``--controller pid`` tunes [Kp, Ki, Kd]; ``--robust-samples`` S > 0 scores each
candidate on S sampled plants.
"""

from mjopd_ros.cli.args import number_list, UsageError
from mjopd_ros.config.controller import check_integral_clamp
from mjopd_ros.config.schema import add_arguments, CONTROLLER
import numpy as np


def joint_values(values, robot, flag):
    """Return ``values`` as a tuple if there is one per joint of ``robot`` (else UsageError)."""
    values = tuple(float(v) for v in values)
    joints = tuple(robot.joints)
    if len(values) != len(joints):
        raise UsageError(f'argument {flag}: {len(values)} values given; expected '
                         f'{len(joints)}, one per joint of {robot.name} ({", ".join(joints)})')
    return values


def add_integral_arguments(parser):
    """Add ``--ki``, ``--i-clamp-max`` and ``--i-clamp-min`` (one value per joint)."""
    group = parser.add_argument_group('integral term (PID, as control_toolbox)')
    group.add_argument('--ki', type=number_list(None), default=None, metavar='A,B,...',
                       help='Ki of every joint in chain order (N m/(rad s), >= 0); default '
                            'none (PD)')
    group.add_argument('--i-clamp-max', type=number_list(None), default=None,
                       metavar='A,B,...', help='upper clamp of the integral state per joint '
                                               '(N m), default the torque limit')
    group.add_argument('--i-clamp-min', type=number_list(None), default=None,
                       metavar='A,B,...', help='lower clamp of the integral state per joint '
                                               '(N m), default minus the torque limit')


def integral_from_args(args, task):
    """
    Return ``(ki, i_clamp_min, i_clamp_max)`` arrays of the flags, or None without ``--ki``.

    Raises
    ------
    UsageError
        A count that is not one per joint, a negative Ki, or a min clamp above its max.

    """
    ki = getattr(args, 'ki', None)
    clamp_max = getattr(args, 'i_clamp_max', None)
    clamp_min = getattr(args, 'i_clamp_min', None)
    if ki is None:
        if clamp_max is not None or clamp_min is not None:
            raise UsageError('argument --i-clamp-max: the clamps bound the integral term; '
                             'expected --ki too')
        return None
    robot = task.robot
    ki = np.array(joint_values(ki, robot, '--ki'))
    if np.any(ki < 0):
        raise UsageError(f'argument --ki: {ki.tolist()} has a negative gain; expected '
                         'numbers >= 0')
    limits = np.asarray(robot.torque_limits, dtype=float)
    high = limits if clamp_max is None else np.array(joint_values(clamp_max, robot,
                                                                  '--i-clamp-max'))
    low = -limits if clamp_min is None else np.array(joint_values(clamp_min, robot,
                                                                  '--i-clamp-min'))
    if np.any(low > high):
        raise UsageError(f'argument --i-clamp-min: {low.tolist()} is above --i-clamp-max '
                         f'{high.tolist()}; expected min <= max per joint')
    for flag, kind, values in (('--i-clamp-min', 'i_clamp_min', low),
                               ('--i-clamp-max', 'i_clamp_max', high)):
        for joint, value in zip(robot.joints, values.tolist()):
            try:
                check_integral_clamp(kind, value, f'the clamp of {joint}')
            except ValueError as error:
                raise UsageError(f'argument {flag}: {error}') from None
    return ki, low, high


def add_tuning_arguments(parser):
    """Add ``--controller``, ``--seed-initial`` and the robust objective's flags."""
    group = parser.add_argument_group('controller and robust objective')
    add_arguments(group, CONTROLLER)


def tuning_extras(args, task):
    """Return the TuningSettings keywords of the controller and robust flags."""
    extras = {'controller': getattr(args, 'controller', 'pd'),
              'robust_samples': getattr(args, 'robust_samples', 0),
              'robust_aggregate': getattr(args, 'robust_aggregate', 'cvar'),
              'robust_seed': getattr(args, 'robust_seed', 0),
              'seed_initial': bool(getattr(args, 'seed_initial', False))}
    if extras['controller'] == 'pid':
        extras['i_clamp'] = tuple(float(v) for v in task.robot.torque_limits)
    return extras

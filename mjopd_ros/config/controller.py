"""
The pd_controller's parameters (no rclpy).

``joints`` and the gains ``gains.<joint>.p`` / ``.d`` (Kp, Kd), which may be
set at run time (integers accepted).
"""

from mjopd_ros.config.values import ParameterError
from mjopd_ros.config.values import to_joints
from mjopd_ros.core import gains as core_gains
from mjopd_ros.interface.names import DEFAULT_JOINTS

DEFAULT_PRESET = 'zn-pd-paper'
"""The gain preset the controller starts with."""

PARAMETER_INTEGER = 2
PARAMETER_DOUBLE = 3
"""rcl_interfaces/ParameterType values of the parameter types a gain may have."""

_NUMBER_TYPES = (PARAMETER_INTEGER, PARAMETER_DOUBLE)


def gain_parameter_names(joints):
    """Return {'gains.<joint>.p' or '.d': (joint index, 'p' or 'd')} for the joints."""
    names = {}
    for index, joint in enumerate(joints):
        names[f'gains.{joint}.p'] = (index, 'p')
        names[f'gains.{joint}.d'] = (index, 'd')
    return names


def value_type(value):
    """Return the ParameterType number of a gain-like value: INTEGER, DOUBLE, or 0 (other)."""
    if isinstance(value, bool):
        return 0
    if isinstance(value, int):
        return PARAMETER_INTEGER
    if isinstance(value, float):
        return PARAMETER_DOUBLE
    return 0


def check_gain_value(parameter_type, value, name):
    """
    Return the gain as a float or raise ParameterError.

    Only INTEGER and DOUBLE parameters are gains; BOOL, strings and arrays
    are rejected before :func:`mjopd_ros.core.gains.check_gain` sees them.
    """
    if parameter_type not in _NUMBER_TYPES:
        raise ParameterError(f'{name} must be an integer or double, got {value!r}')
    try:
        return core_gains.check_gain(value, name)
    except ValueError as error:
        raise ParameterError(str(error)) from None


def gain_updates(changes, gain_names):
    """
    Return {name: float gain} of the gain changes; raise ParameterError at the first bad one.

    Parameters
    ----------
    changes : iterable of tuple
        ``(name, parameter type, value)`` of the parameters about to be set;
        names not in ``gain_names`` are skipped.
    gain_names : dict
        From :func:`gain_parameter_names`.

    """
    accepted = {}
    for name, parameter_type, value in changes:
        if name in gain_names:
            accepted[name] = check_gain_value(parameter_type, value, name)
    return accepted


def default_gains(joints=DEFAULT_JOINTS):
    """Return {gain parameter name: default gain} (the :data:`DEFAULT_PRESET`, 0 past it)."""
    kp, kd = core_gains.preset(DEFAULT_PRESET)
    gains = {}
    for index, joint in enumerate(joints):
        gains[f'gains.{joint}.p'] = float(kp[index]) if index < len(kp) else 0.0
        gains[f'gains.{joint}.d'] = float(kd[index]) if index < len(kd) else 0.0
    return gains


def defaults():
    """Return the controller's parameters and their defaults."""
    return dict({'joints': list(DEFAULT_JOINTS)}, **default_gains())


def known_parameters(values):
    """Return the parameter names the controller declares for ``values['joints']``."""
    return {'joints'} | set(gain_parameter_names(to_joints(values['joints'])))


def validate(values):
    """Check {parameter: value} as the controller does at start (every gain given)."""
    for name in sorted(known_parameters(values) - {'joints'}):
        if name in values:
            check_gain_value(value_type(values[name]), values[name], name)

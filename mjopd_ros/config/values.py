"""
Validators of parameter values (pure functions, no rclpy).

Each returns the converted value or raises :class:`ParameterError` whose
message starts with the parameter's name.
"""

import math

from mjopd_ros.interface.names import DEFAULT_JOINTS

ROS_BUILTIN_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""Parameters rclpy declares on every node."""

QOS_OVERRIDES_PREFIX = 'qos_overrides.'
"""rclpy's QoS override parameters, declared only by entities that opt in."""


class ParameterError(ValueError):
    """A node parameter has a bad value; the message starts with its name."""


def is_number(value):
    """Return True for an int or float that is not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def to_float(value, name, *, positive=False, nonnegative=False):
    """
    Return ``value`` as a finite float (integers accepted).

    Raises
    ------
    ParameterError
        If it is not a number, not finite, or violates the sign constraint.

    """
    if not is_number(value):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'{name} must be finite, got {value}')
    if positive and not value > 0:
        raise ParameterError(f'{name} must be positive, got {value}')
    if nonnegative and value < 0:
        raise ParameterError(f'{name} must be >= 0, got {value}')
    return value


def to_float_list(value, name, size, *, nonnegative=False):
    """Return ``value`` as a list of ``size`` finite floats (integers accepted)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise ParameterError(f'{name} must be a list of {size} numbers, got {value!r}')
    values = list(value)
    if len(values) != size:
        raise ParameterError(f'{name} needs {size} values, got {len(values)}')
    return [to_float(v, name, nonnegative=nonnegative) for v in values]


def to_int(value, name, *, minimum=None):
    """Return ``value`` as an int, at least ``minimum`` when given."""
    if not isinstance(value, int) or isinstance(value, bool):
        raise ParameterError(f'{name} must be an integer, got {value!r}')
    if minimum is not None and value < minimum:
        raise ParameterError(f'{name} must be >= {minimum}, got {value}')
    return value


def to_choice(value, name, choices):
    """Return ``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f'{name} must be one of {list(choices)}, got {value!r}')
    return value


def to_string(value, name):
    """Return ``value`` if it is a string."""
    if not isinstance(value, str):
        raise ParameterError(f'{name} must be a string, got {value!r}')
    return value


def to_bool(value, name):
    """Return ``value`` if it is a bool."""
    if not isinstance(value, bool):
        raise ParameterError(f'{name} must be true or false, got {value!r}')
    return value


def to_joints(value, name='joints', size=len(DEFAULT_JOINTS)):
    """Return the joint names: ``size`` distinct non-empty strings."""
    if isinstance(value, str) or not hasattr(value, '__len__'):
        raise ParameterError(f'{name} must be a list of {size} joint names, got {value!r}')
    names = list(value)
    if len(names) != size:
        raise ParameterError(f'{name} needs {size} joint names (the arm has {size} joints), '
                             f'got {len(names)}: {names}')
    for joint in names:
        if not isinstance(joint, str) or not joint:
            raise ParameterError(f'{name} must hold non-empty strings, got {joint!r}')
    if len(set(names)) != size:
        raise ParameterError(f'{name} must be distinct, got {names}')
    return names

"""
The pd_controller's parameters (no rclpy).

``joints`` and the gains ``gains.<joint>.p`` / ``.d`` (Kp, Kd), and the PID terms
``gains.<joint>.i`` (Ki, default 0: PD) / ``.i_clamp_max`` / ``.i_clamp_min`` (N m, the
integral state's clamps as control_toolbox has them; default plus and minus the joint's
torque limit), which may be set at run time (integers accepted). A joint_trajectory_controller
file is taken as it is: the read-only ``command_interfaces`` (only ``[effort]``) and
``state_interfaces`` (``position`` and ``velocity``), ``gains.<joint>.ff_velocity_scale``
(only 0.0: no velocity feed-forward), the read-only ``type`` (only
:data:`JTC_TYPE`), the deprecated ``gains.<joint>.i_clamp`` (>= 0; as in
joint_trajectory_controller 4.33.1 and later, ``i_clamp_max``/``i_clamp_min`` take
precedence, and a side the file does not give is ``+-i_clamp``) and the output clamps
``gains.<joint>.u_clamp_max``/``u_clamp_min`` (default +-inf as in the JTC; never inside the
joint's torque limit, where the plant saturates).
"""

import math

from mjopd_ros.config import robot as robot_config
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


PID_KINDS = ('i', 'i_clamp_max', 'i_clamp_min')
"""The PID parameters of a joint beside p and d (docs/design.md section 9)."""


def pid_parameter_names(joints):
    """Return {'gains.<joint>.i' / '.i_clamp_max' / '.i_clamp_min': (joint index, kind)}."""
    return {f'gains.{joint}.{kind}': (index, kind) for index, joint in enumerate(joints)
            for kind in PID_KINDS}


LEGACY_CLAMP = 'i_clamp'
"""The deprecated symmetric integral clamp of a joint_trajectory_controller file."""
OUTPUT_KINDS = ('u_clamp_max', 'u_clamp_min')
"""The output clamps of a joint_trajectory_controller file (N m)."""


def legacy_clamp_names(joints):
    """Return {'gains.<joint>.i_clamp': (joint index, 'i_clamp')}."""
    return {f'gains.{joint}.{LEGACY_CLAMP}': (index, LEGACY_CLAMP)
            for index, joint in enumerate(joints)}


def output_clamp_names(joints):
    """Return {'gains.<joint>.u_clamp_max' / '.u_clamp_min': (joint index, kind)}."""
    return {f'gains.{joint}.{kind}': (index, kind) for index, joint in enumerate(joints)
            for kind in OUTPUT_KINDS}


def check_output_clamp(parameter_type, value, name, limit=None):
    """
    Return an output clamp (``u_clamp_max``/``u_clamp_min``, N m, may be infinite) or raise.

    control_toolbox clamps the PID's output to ``[u_clamp_min, u_clamp_max]``; the plant
    saturates the torque at the joint's limit (docs/design.md section 3), so the clamps
    must not be inside it: ``u_clamp_max >= limit`` and ``u_clamp_min <= -limit`` (the
    exported file's ``+-limit`` and the controller's default ``+-inf`` give the same law).
    ``limit`` None checks only the value.
    """
    if parameter_type not in _NUMBER_TYPES:
        raise ParameterError(f'{name} must be an integer or double, got {value!r}')
    value = float(value)
    if math.isnan(value):
        raise ParameterError(f'{name} must be a number (inf allowed), got nan')
    if limit is not None:
        high = name.endswith('u_clamp_max')
        bound = float(limit) if high else -float(limit)
        if (value < bound) if high else (value > bound):
            raise ParameterError(
                f'{name} must be {">=" if high else "<="} {bound:g} (the joint\'s torque limit '
                f'in N m: the plant saturates there, a narrower output clamp is not '
                f'modelled), got {value!r}')
    return value


JTC_TYPE = 'joint_trajectory_controller/JointTrajectoryController'
"""The ``type`` of a joint_trajectory_controller file (the controller manager's plugin)."""


def check_type(value):
    """Return the read-only ``type`` (only :data:`JTC_TYPE`) or raise ParameterError."""
    if value != JTC_TYPE:
        raise ParameterError(f"type must be {JTC_TYPE}: pd_controller runs that controller's "
                             f'effort law, got {value!r}')
    return value


INTERFACES = {'command_interfaces': ['effort'], 'state_interfaces': ['position', 'velocity']}
"""The read-only interface parameters of a joint_trajectory_controller file and their defaults."""


def check_interfaces(name, value):
    """Return an interface list (``command_interfaces``/``state_interfaces``) or raise."""
    if isinstance(value, str) or not isinstance(value, (list, tuple)) \
            or not all(isinstance(v, str) for v in value):
        raise ParameterError(f'{name} must be a list of interface names, got {value!r}')
    value = list(value)
    if name == 'command_interfaces' and value != ['effort']:
        raise ParameterError(f'command_interfaces must be [effort]: pd_controller commands '
                             f'effort only, got {value}')
    if name == 'state_interfaces' and not {'position', 'velocity'} <= set(value):
        raise ParameterError(f'state_interfaces must include position and velocity '
                             f'(pd_controller reads both), got {value}')
    return value


def ff_parameter_names(joints):
    """Return {'gains.<joint>.ff_velocity_scale': (joint index, 'ff_velocity_scale')}."""
    return {f'gains.{joint}.ff_velocity_scale': (index, 'ff_velocity_scale')
            for index, joint in enumerate(joints)}


def check_ff_value(parameter_type, value, name):
    """Return a ``ff_velocity_scale`` (only 0.0 is supported) or raise ParameterError."""
    if parameter_type not in _NUMBER_TYPES:
        raise ParameterError(f'{name} must be an integer or double, got {value!r}')
    if float(value) != 0.0:
        raise ParameterError(f'{name} must be 0.0: pd_controller applies no velocity '
                             f'feed-forward (only 0.0 is supported), got {value}')
    return 0.0


def default_pid(joints, torque_limits):
    """Return {PID parameter name: default}: i = 0, clamps +- the torque limits."""
    values = {}
    for joint, limit in zip(joints, torque_limits):
        values[f'gains.{joint}.i'] = 0.0
        values[f'gains.{joint}.i_clamp_max'] = float(limit)
        values[f'gains.{joint}.i_clamp_min'] = -float(limit)
    return values


def check_clamp_value(parameter_type, value, name):
    """Return an integral clamp as a finite float on control_toolbox's side of 0, or raise."""
    if parameter_type not in _NUMBER_TYPES:
        raise ParameterError(f'{name} must be an integer or double, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'{name} must be finite, got {value}')
    return check_integral_clamp(name.rsplit('.', 1)[-1], value, name)


CLAMP_RULE = 'control_toolbox requires i_clamp_min <= 0 <= i_clamp_max'
"""Why a clamp on the wrong side of 0 is refused, as the messages say it."""


def check_integral_clamp(kind, value, name):
    """
    Return the clamp ``value`` if it is on control_toolbox's side of 0, else raise.

    The one place of the rule (every flag, parameter, gains file and export
    calls it): control_toolbox (jazzy, ``AntiWindupStrategy::validate``) throws
    for ``i_min > 0`` or ``i_max < 0``, the controller at its first update.
    ``kind`` is ``'i_clamp_min'`` (<= 0) or ``'i_clamp_max'`` (>= 0); ``name``
    what the message calls the value. Raises ParameterError ``'<name> must be <= 0
    (control_toolbox requires i_clamp_min <= 0 <= i_clamp_max), got <value>'``.
    """
    low = kind == 'i_clamp_min'
    if (value > 0.0) if low else (value < 0.0):
        raise ParameterError(f'{name} must be {"<= 0" if low else ">= 0"} ({CLAMP_RULE}), '
                             f'got {value!r}')
    return value


def check_clamps(low, high, joints):
    """Raise ParameterError if a joint's i_clamp_min is above its i_clamp_max."""
    for joint, a, b in zip(joints, low, high):
        if a > b:
            raise ParameterError(f'gains.{joint}.i_clamp_min must be <= '
                                 f'gains.{joint}.i_clamp_max, got {a} > {b}')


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


def gain_updates(changes, gain_names, torque_limits=None):
    """
    Return {name: float gain} of the gain changes; raise ParameterError at the first bad one.

    Parameters
    ----------
    changes : iterable of tuple
        ``(name, parameter type, value)`` of the parameters about to be set;
        names not in ``gain_names`` are skipped.
    gain_names : dict
        From :func:`gain_parameter_names` (and the other ``*_names`` functions).
    torque_limits : sequence of float, optional
        The joints' torque limits, by index: the bounds of the output clamps
        (:func:`check_output_clamp`).

    """
    accepted = {}
    for name, parameter_type, value in changes:
        if name in gain_names:
            index, kind = gain_names[name]
            if kind in OUTPUT_KINDS:
                limit = None if torque_limits is None else torque_limits[index]
                accepted[name] = check_output_clamp(parameter_type, value, name, limit)
                continue
            check = check_clamp_value if kind.startswith('i_clamp') else check_gain_value
            accepted[name] = check(parameter_type, value, name)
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
    joints = values['joints']
    joints = to_joints(joints, size=len(joints) if isinstance(joints, (list, tuple)) else 2)
    return {'joints', 'robot', 'robot_description', 'type'} \
        | set(gain_parameter_names(joints)) | set(pid_parameter_names(joints)) \
        | set(legacy_clamp_names(joints)) | set(output_clamp_names(joints)) \
        | set(ff_parameter_names(joints)) | set(INTERFACES)


def joint_torque_limits(model, joints):
    """Return the torque limits (N m) of ``joints`` of a robot model."""
    return robot_config.joint_values(model, joints, model.torque_limits)


def _file_torque_limits(values, joints):
    """Return the torque limits of the ``robot``/``robot_description`` values, or None."""
    try:
        model = robot_config.node_robot(values.get('robot', ''),
                                        values.get('robot_description', ''))
        return joint_torque_limits(model, joints)
    except (ValueError, KeyError, TypeError):  # Reported by the robot's own checks.
        return None


def validate(values):
    """Check {parameter: value} as the controller does at start (every gain given)."""
    joints = values['joints']
    ff = ff_parameter_names(joints)
    output = output_clamp_names(joints)
    limits = _file_torque_limits(values, joints) if any(n in values for n in output) else None
    for name in sorted(known_parameters(values) - {'joints', 'robot', 'robot_description'}):
        if name not in values:
            continue
        if name == 'type':
            check_type(values[name])
        elif name in INTERFACES:
            check_interfaces(name, values[name])
        elif name in ff:
            check_ff_value(value_type(values[name]), values[name], name)
        elif name in output:
            check_output_clamp(value_type(values[name]), values[name], name,
                               None if limits is None else limits[output[name][0]])
        else:
            check = check_clamp_value if 'i_clamp' in name.rsplit('.', 1)[-1] \
                else check_gain_value
            check(value_type(values[name]), values[name], name)

"""
Write tuned gains as a ros2_control joint_trajectory_controller parameter file.

The file of docs/design.md section 9, for every joint of the robot::

    joint_trajectory_controller:
      ros__parameters:
        joints: [joint1, joint2]
        command_interfaces: [effort]
        state_interfaces: [position, velocity]
        gains:
          joint1: {p: 5611.43, i: 0.0, d: 969.85, i_clamp_max: 150.0,
                   i_clamp_min: -150.0, ff_velocity_scale: 0.0}
          ...

The gains are ros2_controllers' (branch jazzy,
``joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml``,
``gains.__map_joints``): with ``command_interfaces: [effort]`` the controller
commands ``ff_velocity_scale * v_des + PID(e, e_dot)`` per joint, the PID being
control_toolbox's ``Pid`` whose integral state is clamped to
``[i_clamp_min, i_clamp_max]`` (N m). The clamps are always written: Jazzy
releases 4.27 to 4.33.0 default them to 0, which would switch the integral off.
PD gains get ``i = 0`` and the clamps ``+-`` the joint's torque limit (a comment
in the file says so). No rclpy: the file is plain YAML that rcl reads.
"""

import math
import re

import yaml

DEFAULT_CONTROLLER = 'joint_trajectory_controller'
"""The controller name of ``mjopd tune --ros2-control`` (``--controller-name``)."""
MAX_NAME = 255
"""The longest node name rmw takes (``RMW_NODE_NAME_MAX_NAME_LENGTH``)."""
NAME_RULE = (f'a ROS node name: letters, digits and underscores, not starting with a '
             f'digit, 1 to {MAX_NAME} characters')
"""What a controller name may be, as the messages say it."""
_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')
KEYS = ('p', 'i', 'd', 'i_clamp_max', 'i_clamp_min', 'ff_velocity_scale')
"""Per-joint keys of the file, in the order written."""


class ExportError(ValueError):
    """Gains that cannot be exported; the message says why."""


def check_controller_name(name):
    """
    Return ``name`` if it is a valid ROS node name.

    Raises
    ------
    ExportError
        Not a node name (rmw's rules: ``[A-Za-z_][A-Za-z0-9_]*``, at most 255
        characters).

    """
    if not isinstance(name, str) or not name:
        raise ExportError('an empty name is not a ROS node name')
    if len(name) > MAX_NAME:
        raise ExportError(f'a name of {len(name)} characters is too long')
    if not _NAME.fullmatch(name):
        raise ExportError(f'{name[:80]!r} is not a ROS node name')
    return name


def _finite(value, what):
    bad = isinstance(value, bool) or not isinstance(value, (int, float))
    if bad or not math.isfinite(value):
        raise ExportError(f'{what} must be a finite number, got {value!r}')
    return float(value)


def jtc_gains(gains, joints, torque_limits):
    """
    Return ``{joint: {p, i, d, i_clamp_max, i_clamp_min, ff_velocity_scale}}`` of ``joints``.

    Parameters
    ----------
    gains : dict
        ``{joint: {'p', 'd'[, 'i', 'i_clamp_max', 'i_clamp_min']}}`` (the
        ``gains`` of ``mjopd tune --json``).
    joints : sequence of str
        Every joint of the robot, in chain order.
    torque_limits : sequence of float
        The joints' torque limits (N m): the clamps of PD gains and of missing
        PID clamps.

    Raises
    ------
    ExportError
        A joint without gains, a value that is not finite, or a min clamp above
        its max.

    """
    out = {}
    for joint, limit in zip(joints, torque_limits):
        if joint not in gains:
            raise ExportError(f'no gains for {joint} (expected every joint: '
                              f'{", ".join(joints)})')
        g = gains[joint]
        limit = _finite(limit, f'the torque limit of {joint}')
        entry = {'p': _finite(g['p'], f'{joint} p'),
                 'i': _finite(g.get('i', 0.0), f'{joint} i'),
                 'd': _finite(g['d'], f'{joint} d'),
                 'i_clamp_max': _finite(g.get('i_clamp_max', limit), f'{joint} i_clamp_max'),
                 'i_clamp_min': _finite(g.get('i_clamp_min', -limit), f'{joint} i_clamp_min'),
                 'ff_velocity_scale': 0.0}
        if entry['i_clamp_min'] > entry['i_clamp_max']:
            raise ExportError(f'{joint}: i_clamp_min {entry["i_clamp_min"]!r} is above '
                              f'i_clamp_max {entry["i_clamp_max"]!r}')
        out[joint] = entry
    return out


def header(gains, joints, torque_limits, robot=None):
    """Return the comment lines that open the file (what it is, where PD's clamps come from)."""
    pd = [j for j in joints if 'i' not in gains.get(j, {})]
    lines = ['# ros2_control joint_trajectory_controller gains written by mjopd tune '
             '--ros2-control' + (f' for {robot}' if robot else '') + '.',
             '# Effort law per joint (ff_velocity_scale 0): p e + I + d e_dot, '
             'I = clamp(I + i e dt, i_clamp_min, i_clamp_max) in N m.',
             '# Load: ros2 param load /<controller> FILE, or merge this entry into the '
             "controller manager's YAML."]
    if pd:
        lines.append('# PD gains (' + ', '.join(pd) + '): i = 0 and the clamps are the '
                     "joint's torque limit, +-" + ', +-'.join(
                         f'{float(limit):g}' for j, limit in zip(joints, torque_limits)
                         if j in pd) + ' N m (written explicitly: some Jazzy releases '
                     'default them to 0).')
    return '\n'.join(lines) + '\n'


def jtc_yaml(gains, joints, torque_limits, controller=DEFAULT_CONTROLLER, robot=None):
    """
    Return the joint_trajectory_controller parameter file text of ``gains``.

    ``gains``, ``joints`` and ``torque_limits`` as :func:`jtc_gains` takes them;
    ``controller`` the node name the entry is for (checked by
    :func:`check_controller_name`); ``robot`` the robot's name for the comment.
    """
    check_controller_name(controller)
    joints = list(joints)
    entries = jtc_gains(gains, joints, torque_limits)
    params = {'joints': joints, 'command_interfaces': ['effort'],
              'state_interfaces': ['position', 'velocity'], 'gains': entries}
    body = yaml.safe_dump({controller: {'ros__parameters': params}}, sort_keys=False,
                          default_flow_style=None, width=1000)
    return header(gains, joints, torque_limits, robot) + body


def write_jtc(path, gains, joints, torque_limits, controller=DEFAULT_CONTROLLER, robot=None):
    """Write :func:`jtc_yaml` to ``path`` (OSError if it cannot be written)."""
    text = jtc_yaml(gains, joints, torque_limits, controller, robot)
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)
    return text

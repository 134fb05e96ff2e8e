"""
Write tuned gains as a ros2_control joint_trajectory_controller parameter file.

The file of docs/design.md section 9, for every joint of the robot::

    # (comments: the law, the versions it needs, how to load it, the hardware
    #  profile, the task and the margins the gains were tuned for)
    joint_trajectory_controller:
      ros__parameters:
        type: joint_trajectory_controller/JointTrajectoryController
        joints: [joint1, joint2]
        command_interfaces: [effort]
        state_interfaces: [position, velocity]
        gains:
          joint1: {p: 5611.43, i: 0.0, d: 969.85, i_clamp_max: 150.0, i_clamp_min: -150.0,
                   i_clamp: 150.0, u_clamp_max: 150.0, u_clamp_min: -150.0,
                   ff_velocity_scale: 0.0}
          ...

``type`` is for the controller manager: ``ros2 run controller_manager spawner
<name> --param-file FILE`` takes it (and ``fallback_controllers``) from the
controller's ``ros__parameters`` and sets ``<name>.type`` on the controller
manager, which refuses to load a controller without it (ros2_control, branch
jazzy, ``controller_manager_services.py``, ``set_controller_parameters_from_param_files``;
``controller_manager.cpp``, ``load_controller``). The gains are ros2_controllers'
(branch jazzy, ``joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml``,
``gains.__map_joints``): with ``command_interfaces: [effort]`` the controller
commands ``ff_velocity_scale * v_des + PID(e, e_dot)`` per joint, the PID being
control_toolbox's ``Pid``, its integral state clamped to ``[i_clamp_min, i_clamp_max]``
(N m) and its output to ``[u_clamp_min, u_clamp_max]`` (here the joint's torque limit).
Which clamp keys a release reads: 4.33.1 and later ``i_clamp_max/min`` (the
deprecated ``i_clamp`` only where they are not finite), 4.27.0 to 4.33.0 only
``i_clamp`` (symmetric; default 0, which would switch the integral off), 4.26.0 and
older ``Pid(p, i, d, i_clamp, -i_clamp)``: so both are written, ``i_clamp`` the larger
of ``|i_clamp_max|`` and ``|i_clamp_min|``. control_toolbox requires
``i_clamp_min <= 0 <= i_clamp_max``
(:func:`mjopd_ros.config.controller.check_integral_clamp`, the rule's one place) and
clamps the integral state itself only from 4.9.0 on.
PD gains get ``i = 0`` and the clamps ``+-`` the joint's torque limit (a comment in
the file says so). No rclpy: the file is plain YAML that rcl reads. docs/deploy.md
says how to load it.
"""

import math
import re
import textwrap

from mjopd_ros.config.controller import check_integral_clamp, JTC_TYPE
from mjopd_ros.core.joint_margins import CONFIGURATIONS, task_margins as core_margins
import yaml

DEFAULT_CONTROLLER = 'joint_trajectory_controller'
"""The controller name of ``mjopd tune --ros2-control`` (``--controller-name``)."""
MAX_NAME = 255
"""The longest node name rmw takes (``RMW_NODE_NAME_MAX_NAME_LENGTH``)."""
NAME_RULE = (f'a ROS node name: letters, digits and underscores, not starting with a '
             f'digit, 1 to {MAX_NAME} characters')
"""What a controller name may be, as the messages say it."""
_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')
KEYS = ('p', 'i', 'd', 'i_clamp_max', 'i_clamp_min', 'i_clamp', 'u_clamp_max', 'u_clamp_min',
        'ff_velocity_scale')
"""Per-joint keys of the file, in the order written."""
VERSIONS = {'ros2_controllers': '4.33.1', 'control_toolbox': '4.9.0'}
"""The oldest releases that run the exported PID as written (i_clamp_max/min; a clamped state)."""
WIDTH = 99
"""The longest comment line of the file."""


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


def _joint_entry(joint, g, limit):
    """Return the file's entry of one joint (:data:`KEYS`), or raise ExportError."""
    limit = _finite(limit, f'the torque limit of {joint}')
    if limit <= 0.0:
        raise ExportError(f'the torque limit of {joint} must be above 0 (u_clamp_min < '
                          f'u_clamp_max), got {limit!r}')
    high = _finite(g.get('i_clamp_max', limit), f'{joint} i_clamp_max')
    low = _finite(g.get('i_clamp_min', -limit), f'{joint} i_clamp_min')
    if low > high:
        raise ExportError(f'{joint}: i_clamp_min {low!r} is above i_clamp_max {high!r}')
    for kind, value in (('i_clamp_min', low), ('i_clamp_max', high)):
        try:
            check_integral_clamp(kind, value, f'{joint} {kind}')
        except ValueError as error:
            raise ExportError(str(error)) from None
    return {'p': _finite(g['p'], f'{joint} p'), 'i': _finite(g.get('i', 0.0), f'{joint} i'),
            'd': _finite(g['d'], f'{joint} d'), 'i_clamp_max': high, 'i_clamp_min': low,
            'i_clamp': max(abs(high), abs(low)), 'u_clamp_max': limit, 'u_clamp_min': -limit,
            'ff_velocity_scale': 0.0}


def jtc_gains(gains, joints, torque_limits):
    """
    Return ``{joint: {key: value}}`` of ``joints``, the keys :data:`KEYS`.

    Parameters
    ----------
    gains : dict
        ``{joint: {'p', 'd'[, 'i', 'i_clamp_max', 'i_clamp_min']}}`` (the
        ``gains`` of ``mjopd tune --json``).
    joints : sequence of str
        Every joint of the robot, in chain order.
    torque_limits : sequence of float
        The joints' torque limits (N m): the output clamps, and the integral
        clamps of PD gains and of missing PID clamps.

    Raises
    ------
    ExportError
        A joint without gains, a value that is not finite, a torque limit not
        above 0, a min clamp above its max, or a clamp on the wrong side of 0.

    """
    out = {}
    for joint, limit in zip(joints, torque_limits):
        if joint not in gains:
            raise ExportError(f'no gains for {joint} (expected every joint: '
                              f'{", ".join(joints)})')
        out[joint] = _joint_entry(joint, gains[joint], limit)
    return out


UNITS = {'control_period': 's', 'duration': 's', 'start': 'rad', 'goal': 'rad',
         'position_noise': 'rad', 'velocity_filter_hz': 'Hz', 'command_delay': 'periods',
         'torque_rate_limit': 'N m/s', 'min_phase_margin': 'deg', 'phase_margin': 'deg',
         'min_gain_margin': 'dB', 'gain_margin': 'dB', 'crossover_frequency': 'rad/s',
         'pm_deg': 'deg', 'gm_db': 'dB', 'crossover_hz': 'Hz', 'worst_payload_kg': 'kg'}
"""The units the comment gives a value of these names."""
_KEEP = '\x00'
"""Stands for a space the comment does not break at (between a value and its unit)."""


def _value(value):
    """Return a value as one line of the comment (bools as YAML writes them, lists in [])."""
    if hasattr(value, 'tolist'):
        value = value.tolist()
    if isinstance(value, bool) or value is None:
        return {True: 'true', False: 'false', None: 'none'}[value]
    if isinstance(value, float):
        return f'{value:.10g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_value(v) for v in value) + ']'
    if isinstance(value, dict):
        return '(' + _items(value) + ')'
    return ' '.join(str(value).split())


def _items(mapping):
    """Return ``key value unit, ...`` of a mapping (the unit of :data:`UNITS` when known)."""
    def unit(key, value):
        known = key in UNITS and value is not None
        return _KEEP + UNITS[key].replace(' ', _KEEP) if known else ''

    return ', '.join(f'{" ".join(str(key).split())} {_value(value)}{unit(key, value)}'
                     for key, value in mapping.items())


def _section(title, mapping):
    """Return the comment paragraphs of one mapping: its own items, then one per sub-table."""
    flat = {k: v for k, v in mapping.items()
            if not (isinstance(v, dict) and v and all(isinstance(x, dict) for x in v.values()))}
    out = [f'{title}: {_items(flat)}.' if flat else f'{title}:']
    for key, table in mapping.items():
        if key not in flat:
            out.extend(f'{title} of {name}: {_items(row)}.' for name, row in table.items())
    return out


def _comment(paragraphs):
    """Return the paragraphs as ``#`` lines of at most :data:`WIDTH` characters."""
    lines = []
    for text in paragraphs:
        lines.extend(textwrap.wrap(text, width=WIDTH, initial_indent='# ',
                                   subsequent_indent='#   ', break_long_words=False,
                                   break_on_hyphens=False))
    return '\n'.join(lines).replace(_KEEP, ' ') + '\n'


def header(gains, joints, torque_limits, robot=None, *, profile=None, task=None,
           margins=None):
    """
    Return the comment lines that open the file.

    What the file is, the law, the versions it needs, how to load it, then (when
    given) the ``profile``, ``task`` and ``margins`` the gains were tuned for, as
    :func:`jtc_yaml` takes them, and where PD gains' clamps come from.
    """
    text = [f'ros2_control joint_trajectory_controller gains written by mjopd tune '
            f'--ros2-control{f" for {robot}" if robot else ""}.',
            'Effort law per joint (ff_velocity_scale 0): p e + I + d e_dot, I = clamp(I + i e '
            'dt, i_clamp_min, i_clamp_max) in N m, the sum clamped to [u_clamp_min, '
            "u_clamp_max] (the joint's torque limit).",
            f'Needs ros2_controllers >= {VERSIONS["ros2_controllers"]} (4.27.0 to 4.33.0 '
            'read only i_clamp, a symmetric clamp; 4.26.0 and older Pid(p, i, d, i_clamp, '
            f'-i_clamp)) and control_toolbox >= {VERSIONS["control_toolbox"]} (older '
            'releases clamp only the output of the integral term: the state winds up).',
            'Load: ros2 run controller_manager spawner NAME --param-file FILE (it takes type '
            "from here), ros2 param load /NAME FILE, or this entry in the controller manager's"
            ' YAML (mjopd_ros docs/deploy.md).']
    for title, mapping in (('Hardware profile', profile), ('Task', task),
                           ('Margins', margins)):
        if mapping:
            text.extend(_section(title, mapping))
    pd = [j for j in joints if 'i' not in gains.get(j, {})]
    if pd:
        limits = ', +-'.join(f'{float(limit):g}' for j, limit in zip(joints, torque_limits)
                             if j in pd)
        text.append(f'PD gains ({", ".join(pd)}): i = 0; the integral clamps are the '
                    f"joint's torque limit, +-{limits}{_KEEP}N{_KEEP}m (no effect while i = 0).")
    return _comment(text)


def task_margins(task, entries):
    """
    Return the ``margins`` of :func:`jtc_yaml`: each joint's margins of the exported gains.

    docs/design.md section 10 (:func:`mjopd_ros.core.joint_margins.task_margins`: the
    lowest phase and gain margins over the task's 21 configurations and payloads, the
    worst loop's crossover, its sample and payload); ``entries`` as :func:`jtc_gains`
    returns them.
    """
    joints = list(task.joints)
    margins = core_margins(task, [entries[j]['p'] for j in joints],
                           [entries[j]['d'] for j in joints], [entries[j]['i'] for j in joints])
    return {'configurations': CONFIGURATIONS + 1,
            'joints': {joint: {'pm_deg': m.pm_deg, 'gm_db': m.gm_db,
                               'crossover_hz': m.crossover_hz, 'stable': m.stable,
                               'worst_sample': m.worst_sample,
                               'worst_payload_kg': m.worst_payload_kg}
                       for joint, m in margins.items()}}


def task_context(task):
    """
    Return the ``profile``, ``task`` and ``margins`` keywords of :func:`jtc_yaml` for a Task.

    The profile: the control period and the sensing settings (docs/design.md
    sections 7 and 10); the task: start, goal (rad) and duration (s); the margins a
    function of the exported gains (:func:`task_margins`).
    """
    return {'profile': {'control_period': float(task.control_period),
                        'sensing': dict(task.sensing.as_dict())},
            'task': {'start': [float(v) for v in task.start],
                     'goal': [float(v) for v in task.goal],
                     'duration': float(task.duration)},
            'margins': lambda entries: task_margins(task, entries)}


def jtc_yaml(gains, joints, torque_limits, controller=DEFAULT_CONTROLLER, robot=None, *,
             profile=None, task=None, margins=None):
    """
    Return the joint_trajectory_controller parameter file text of ``gains``.

    Parameters
    ----------
    gains, joints, torque_limits
        As :func:`jtc_gains` takes them.
    controller : str
        The node name the entry is for (checked by :func:`check_controller_name`).
    robot : str, optional
        The robot's name for the comment.
    profile, task, margins : dict, optional
        What the gains were tuned for, written as comments: the hardware profile
        (``{'control_period': s, 'sensing': {...}, ...}``), the task (``{'start',
        'goal', 'duration'}``, :func:`task_context` gives both) and the margins
        (``{'joints': {joint: {'pm_deg', 'gm_db', ...}}}``, or a function of the
        entries of :func:`jtc_gains` that returns them). Any other keys are written as
        ``key value``; a table of tables one line per row.

    """
    check_controller_name(controller)
    joints = list(joints)
    entries = jtc_gains(gains, joints, torque_limits)
    if callable(margins):
        margins = margins(entries)
    params = {'type': JTC_TYPE, 'joints': joints, 'command_interfaces': ['effort'],
              'state_interfaces': ['position', 'velocity'], 'gains': entries}
    body = yaml.safe_dump({controller: {'ros__parameters': params}}, sort_keys=False,
                          default_flow_style=None, width=1000)
    return header(gains, joints, torque_limits, robot, profile=profile, task=task,
                  margins=margins) + body


def write_jtc(path, gains, joints, torque_limits, controller=DEFAULT_CONTROLLER, robot=None,
              **context):
    """Write :func:`jtc_yaml` to ``path`` (``context``: its profile, task, margins; OSError)."""
    text = jtc_yaml(gains, joints, torque_limits, controller, robot, **context)
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)
    return text

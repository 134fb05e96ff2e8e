"""The settings of a bag (``/mjopd/settings``): the run's settings and its core task as JSON."""

import dataclasses

from mjopd_ros import __version__
from mjopd_ros.bag.codec import json_ready
from mjopd_ros.bag.layout import LAYOUT, NS_PER_S
from mjopd_ros.core.paper import LEGACY_ROBOT_ENTRY
from mjopd_ros.core.rollout import Task
from mjopd_ros.core.sensing import Sensing


def robot_settings(robot):
    """
    Return the JSON-ready settings of a robot model.

    Its name, URDF text and the per-joint values a plant may change (limits, friction),
    so that a bag needs no file to be evaluated or replayed.
    """
    return {'name': robot.name, 'urdf': robot.urdf, 'joints': list(robot.joints),
            'torque_limits': list(robot.torque_limits), 'viscous': list(robot.viscous),
            'coulomb': list(robot.coulomb), 'coulomb_velocity': robot.coulomb_velocity,
            'links': list(robot.links), 'tool_link': robot.tool_link}


def robot_from_settings(entry):
    """
    Return the robot model of :func:`robot_settings` (ValueError for a bad entry).

    An older bag of the paper's arm holds its closed-form parameters instead
    (:data:`~mjopd_ros.core.paper.LEGACY_ROBOT_ENTRY`): they give the robot ``paper_2dof``
    with the entry's friction and limits, if its links are the URDF's.
    """
    entry = entry or {}
    if 'urdf' not in entry:
        entry = _legacy_paper_entry(entry)
    if 'urdf' in entry:
        from mjopd_ros.robots.urdf import load_urdf

        robot = load_urdf(entry['urdf'], name=str(entry.get('name') or 'urdf'))
        changes = {key: tuple(float(v) for v in entry[key])
                   for key in ('torque_limits', 'viscous', 'coulomb') if key in entry}
        if 'coulomb_velocity' in entry:
            changes['coulomb_velocity'] = float(entry['coulomb_velocity'])
        return dataclasses.replace(robot, **changes)
    raise ValueError('robot settings without a URDF')


def _legacy_paper_entry(entry):
    """Return the settings of the paper arm that an older bag's closed-form entry means."""
    from mjopd_ros.robots.models import paper_robot

    unknown = sorted(set(entry) - set(LEGACY_ROBOT_ENTRY))
    if unknown:
        raise ValueError(f'unknown robot parameter {unknown[0]!r}')
    values = {**LEGACY_ROBOT_ENTRY, **entry}
    for key, value in values.items():
        default = LEGACY_ROBOT_ENTRY[key]
        if isinstance(default, float) and value != default:
            raise ValueError(f'robot parameter {key} = {value!r} differs from the paper '
                             f"arm's URDF ({default!r}); only its friction and limits may")
    return dict(robot_settings(paper_robot()), **{key: values[key] for key in (
        'torque_limits', 'viscous', 'coulomb', 'coulomb_velocity')})


def task_settings(task, joints=None):
    """
    Return the JSON-ready ``task`` settings of a core :class:`Task`.

    With sensing on (docs/design.md section 7) they add ``sensing`` (every stage's value) and
    ``seed`` (the position noise seed); the ideal plant's settings are as before.
    """
    robot = robot_settings(task.robot)
    if joints is None:
        joints = task.joints
    out = {'start': list(task.start), 'goal': list(task.goal), 't0': task.t0,
           'duration': task.duration, 'control_period': task.control_period,
           'substeps': task.substeps,
           'initial_positions': None if task.initial_positions is None
           else list(task.initial_positions),
           'joints': list(joints), 'robot': robot}
    if not task.sensing.ideal:
        out['sensing'] = task.sensing.as_dict()
        out['seed'] = int(task.seed)
    return out


def task_from_settings(settings):
    """
    Return the core :class:`Task` of a bag's settings dict.

    Raises
    ------
    ValueError
        For a missing or bad task setting.

    """
    entry = settings.get('task')
    if not isinstance(entry, dict):
        raise ValueError('no task settings')
    robot = robot_from_settings(entry.get('robot'))
    kwargs = {}
    for key in ('t0', 'duration', 'control_period'):
        if key in entry:
            kwargs[key] = float(entry[key])
    for key in ('start', 'goal'):
        if key in entry:
            kwargs[key] = tuple(float(v) for v in entry[key])
    if 'substeps' in entry:
        kwargs['substeps'] = entry['substeps']
    if entry.get('initial_positions') is not None:
        kwargs['initial_positions'] = tuple(float(v) for v in entry['initial_positions'])
    if entry.get('sensing') is not None:
        if not isinstance(entry['sensing'], dict):
            raise ValueError('sensing must be an object of the sensing settings')
        unknown = sorted(set(entry['sensing']) - {f.name for f in dataclasses.fields(Sensing)})
        if unknown:
            raise ValueError(f'unknown sensing setting {unknown[0]!r}')
        kwargs['sensing'] = Sensing(**entry['sensing'])
    if 'seed' in entry:
        kwargs['seed'] = entry['seed']
    return Task(robot=robot, **kwargs)


def run_settings(settings):
    """Return the settings JSON object a bag stores: Task/dataclasses converted, layout set."""
    out = {}
    for key, value in dict(settings).items():
        out[key] = task_settings(value) if isinstance(value, Task) else json_ready(value)
    out['layout'] = LAYOUT
    out.setdefault('version', __version__)
    return out


def dt_ns_of(task):
    """Return the control period of ``task`` in integer nanoseconds."""
    return int(round(task.control_period * NS_PER_S))

"""
The plant's parameters (no rclpy).

:data:`PARAMETERS` are the run-time ones and their defaults (the paper arm's);
:func:`robot_defaults` those of the node's robot; :func:`plant_config` validates
them into a :class:`PlantConfig`. The robot comes from the read-only ``robot``
and ``robot_description`` parameters (:mod:`mjopd_ros.config.robot`): ``friction.*``,
``torque_limits`` and ``initial_positions`` hold one value per joint. ``payload_kg`` is a
point mass at the robot's tool point (the robust objective's sampled plants,
docs/design.md section 8).
"""

from dataclasses import dataclass, replace

from mjopd_ros.config.robot import check_joints, node_robot, ROBOT_PARAMETERS
from mjopd_ros.config.schema import check, PLANT, SENSING, SENSING_DEFAULTS
from mjopd_ros.config.values import ParameterError
from mjopd_ros.config.values import to_bool
from mjopd_ros.config.values import to_joints
from mjopd_ros.core.paper import traits
from mjopd_ros.core.sensing import Sensing
from mjopd_ros.interface.names import DEFAULT_JOINTS
from mjopd_ros.interface.names import NS_PER_S

SENSING_PARAMETERS = SENSING_DEFAULTS
"""Sensing and actuation (docs/design.md sections 7 and 10; all off: the ideal plant), the noise
seed: the schema's :data:`~mjopd_ros.config.schema.SENSING`."""

PARAMETERS = {**{p.name: list(p.default) if isinstance(p.default, list) else p.default
                 for p in PLANT}, **SENSING_PARAMETERS}
"""Run-time parameters and their defaults (``joints``, ``lockstep``, ``robot`` and
``robot_description`` are read-only)."""


@dataclass(frozen=True)
class PlantConfig:
    """Validated plant settings."""

    joints: tuple
    initial_positions: tuple
    control_period: float
    dt_ns: int
    substeps: int
    clock_period_ns: int
    robot: object
    sensing: Sensing = Sensing()
    seed: int = 0


def robot_defaults(model):
    """Return the defaults of :data:`PARAMETERS` that depend on the robot ``model``."""
    return dict(PARAMETERS, initial_positions=[float(v) for v in model.default_start],
                **{'friction.viscous': [float(v) for v in model.viscous],
                   'friction.coulomb': [float(v) for v in model.coulomb],
                   'friction.coulomb_velocity': float(model.coulomb_velocity),
                   'torque_limits': [float(v) for v in model.torque_limits],
                   'substeps': int(model.default_substeps)})


def sensing_of(values):
    """Return the :class:`Sensing` and noise seed of the ``sensing.*`` parameters."""
    checked = {p.name.split('.', 1)[1]: check(p, values[p.name]) for p in SENSING}
    seed = checked.pop('seed')
    try:
        sensing = Sensing(**checked)
    except ValueError as error:
        raise ParameterError(f'sensing.{error}') from None
    return sensing, seed


def plant_config(values):
    """
    Return a PlantConfig from {parameter name: value}; raise ParameterError naming a bad one.

    Parameters
    ----------
    values : dict
        Every name of :data:`PARAMETERS` plus ``joints`` (``robot`` and
        ``robot_description`` default to the paper arm; ``sensing.*`` to off).

    """
    model = node_robot(values.get('robot', ''), values.get('robot_description', ''))
    n = model.n_joints
    joints = tuple(check_joints(to_joints(values['joints'], size=n), model, 'the plant'))
    if not traits(model).renamable_joints:
        joints = tuple(model.joints)  # Chain order (the integrator's), whatever was listed.
    values = {**SENSING_PARAMETERS, 'payload_kg': 0.0, **values}
    floats = {p.name: check(p, values[p.name], size=n) for p in PLANT}
    initial = tuple(floats['initial_positions'])
    substeps = floats['substeps']
    viscous = tuple(floats['friction.viscous'])
    coulomb = tuple(floats['friction.coulomb'])
    limits = tuple(floats['torque_limits'])
    sensing, seed = sensing_of(values)
    dt_ns = int(round(floats['control_period'] * NS_PER_S))
    if dt_ns < 1:
        raise ParameterError(
            f'control_period must be at least 1 ns, got {floats["control_period"]}')
    clock_ns = max(1, int(round(floats['clock_period'] * NS_PER_S)))
    robot = replace(model, viscous=viscous, coulomb=coulomb, torque_limits=limits,
                    coulomb_velocity=floats['friction.coulomb_velocity'])
    try:
        robot = robot.with_payload(floats['payload_kg'])
    except ValueError as error:
        raise ParameterError(f'payload_kg: {error}') from None
    return PlantConfig(joints=joints, initial_positions=initial,
                       control_period=floats['control_period'], dt_ns=dt_ns,
                       substeps=substeps, clock_period_ns=clock_ns, robot=robot,
                       sensing=sensing, seed=seed)


def robot_signature(config):
    """Return what identifies a plant's robot (compared between workers)."""
    robot = config.robot
    return (robot.name, tuple(robot.joints), robot.urdf, tuple(robot.torque_limits),
            tuple(robot.viscous), tuple(robot.coulomb), float(robot.coulomb_velocity))


def defaults():
    """Return every parameter the plant declares and its default."""
    return dict(PARAMETERS, joints=list(DEFAULT_JOINTS), lockstep=True, **ROBOT_PARAMETERS)


def validate(values):
    """Check {parameter: value} (every name of :func:`defaults`) as the plant does at start."""
    to_bool(values['lockstep'], 'lockstep')
    plant_config(values)

"""
The plant's parameters (no rclpy).

:data:`PARAMETERS` are the run-time ones and their defaults;
:func:`plant_config` validates them into a :class:`PlantConfig`.
"""

from dataclasses import dataclass

from mjopd_ros.config.values import ParameterError
from mjopd_ros.config.values import to_bool
from mjopd_ros.config.values import to_float
from mjopd_ros.config.values import to_float_list
from mjopd_ros.config.values import to_int
from mjopd_ros.config.values import to_joints
from mjopd_ros.core import robot as robot_model
from mjopd_ros.interface.names import DEFAULT_JOINTS
from mjopd_ros.interface.names import NS_PER_S
import numpy as np

_ROBOT = robot_model.RobotModel()
PARAMETERS = {
    'initial_positions': [0.0, 0.0],
    'control_period': 0.001,
    'substeps': 4,
    'link.l1': _ROBOT.l1,
    'link.lc1': _ROBOT.lc1,
    'link.lc2': _ROBOT.lc2,
    'link.m1': _ROBOT.m1,
    'link.m2': _ROBOT.m2,
    'link.i1': _ROBOT.i1,
    'link.i2': _ROBOT.i2,
    'gravity': _ROBOT.gravity,
    'friction.viscous': list(_ROBOT.viscous),
    'friction.coulomb': list(_ROBOT.coulomb),
    'friction.coulomb_velocity': _ROBOT.coulomb_velocity,
    'torque_limits': list(_ROBOT.torque_limits),
    'clock_period': 0.01,
}
"""Run-time parameters and their defaults (``joints`` and ``lockstep`` are read-only)."""

_POSITIVE = ('link.l1', 'link.m1', 'link.m2', 'link.i1', 'link.i2',
             'friction.coulomb_velocity', 'control_period', 'clock_period')


@dataclass(frozen=True)
class PlantConfig:
    """Validated plant settings."""

    joints: tuple
    initial_positions: tuple
    control_period: float
    dt_ns: int
    substeps: int
    clock_period_ns: int
    robot: robot_model.RobotModel
    packed: np.ndarray


def plant_config(values):
    """
    Return a PlantConfig from {parameter name: value}; raise ParameterError naming a bad one.

    Parameters
    ----------
    values : dict
        Every name of :data:`PARAMETERS` plus ``joints``.

    """
    joints = tuple(to_joints(values['joints']))
    floats = {}
    for name, default in PARAMETERS.items():
        if isinstance(default, float):
            floats[name] = to_float(values[name], name, positive=name in _POSITIVE,
                                    nonnegative=name not in ('gravity',))
    initial = tuple(to_float_list(values['initial_positions'], 'initial_positions',
                                  len(joints)))
    substeps = to_int(values['substeps'], 'substeps', minimum=1)
    viscous = tuple(to_float_list(values['friction.viscous'], 'friction.viscous', 2,
                                  nonnegative=True))
    coulomb = tuple(to_float_list(values['friction.coulomb'], 'friction.coulomb', 2,
                                  nonnegative=True))
    limits = tuple(to_float_list(values['torque_limits'], 'torque_limits', 2,
                                 nonnegative=True))
    dt_ns = int(round(floats['control_period'] * NS_PER_S))
    if dt_ns < 1:
        raise ParameterError(
            f'control_period must be at least 1 ns, got {floats["control_period"]}')
    clock_ns = max(1, int(round(floats['clock_period'] * NS_PER_S)))
    try:
        robot = robot_model.RobotModel(
            l1=floats['link.l1'], lc1=floats['link.lc1'], lc2=floats['link.lc2'],
            m1=floats['link.m1'], m2=floats['link.m2'], i1=floats['link.i1'],
            i2=floats['link.i2'], gravity=floats['gravity'], viscous=viscous, coulomb=coulomb,
            coulomb_velocity=floats['friction.coulomb_velocity'], torque_limits=limits)
    except ValueError as error:
        raise ParameterError(f'robot model: {error}') from None
    return PlantConfig(joints=joints, initial_positions=initial,
                       control_period=floats['control_period'], dt_ns=dt_ns,
                       substeps=substeps, clock_period_ns=clock_ns, robot=robot,
                       packed=robot_model.pack(robot))


def defaults():
    """Return every parameter the plant declares and its default."""
    return dict(PARAMETERS, joints=list(DEFAULT_JOINTS), lockstep=True)


def validate(values):
    """Check {parameter: value} (every name of :func:`defaults`) as the plant does at start."""
    to_bool(values['lockstep'], 'lockstep')
    plant_config(values)

"""
Worker graphs for the tuner: find them, check and configure them for a job.

Functions of the :class:`~mjopd_ros.tuner.runner.JobRunner` (its node, its
configuration, its ``wait``): :func:`setup_workers` finds the worker graphs and checks
their plants at the start of a run; :func:`configure`, :func:`set_plant` and
:func:`pid_of` prepare a worker for a job.
"""

import time

from mjopd_ros.client.futures import Yield
from mjopd_ros.client.worker import RolloutError
from mjopd_ros.config import plant as plant_config_mod
from mjopd_ros.config.robot import robot_name
from mjopd_ros.config.tuner import SERVICE_TIMEOUT, tuner_config, WORKER_GRACE
from mjopd_ros.config.values import ParameterError
from mjopd_ros.tuner import pool
from mjopd_ros.tuner.errors import TunerError
import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.parameter import Parameter


def _signature(robot):
    """Return what identifies a plant's robot model (a URDF chain has no equality)."""
    return plant_config_mod.robot_signature(plant_config_mod.PlantConfig(
        (), (), 0.0, 0, 1, 1, robot))


def _describe(robot):
    """Return a robot model in a few words for a message."""
    return (f'{robot.name} joints {list(robot.joints)} limits {list(robot.torque_limits)} '
            f'damping {list(robot.viscous)} friction {list(robot.coulomb)}')


def graph_workers(node):
    """Return the namespaces of the worker graphs in the domain (``workers: [auto]``)."""
    return pool.graph_workers(node.get_service_names_and_types())


async def _parameters(runner, worker, names):
    """Return ``{name: value}`` of the worker's plant parameters ``names`` (None: no answer)."""
    response = await runner.wait(worker.client.plant_parameters.get_parameters(names),
                                 SERVICE_TIMEOUT, f'{worker.name}/plant parameters')
    if response is None or len(response.values) != len(names):
        return None
    return {name: Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value
            for name, value in zip(names, response.values)}


# -- the start of a run ---------------------------------------------------------------
async def find_workers(runner):
    """Wait up to ready_timeout for ``min_workers`` worker graphs; return their namespaces."""
    config = runner.config
    begin = time.monotonic()
    while True:
        runner.check_stop()
        found = graph_workers(runner.node)
        if len(found) >= config.min_workers:
            break
        if time.monotonic() - begin > config.ready_timeout:
            raise TunerError(
                f'workers [auto]: found {len(found)} worker graph'
                f'{"" if len(found) == 1 else "s"} ({", ".join(n or "/" for n in found)}'
                f'{"" if found else "none"}) within {config.ready_timeout:g} s, '
                f'min_workers is {config.min_workers} (start them with mjopd sim '
                f'--prefix NAME, in the same ROS_DOMAIN_ID, with discovery that reaches '
                f'this host)')
        await runner.sleep(0.1)
    runner.log.info(f'workers [auto]: found {len(found)}: {", ".join(n or "/" for n in found)}')
    runner.last_scan = time.monotonic()
    return found


async def _ready_workers(runner, names):
    """Wait for every worker's services (:data:`WORKER_GRACE` s after the first); the ready."""
    timeout = runner.config.ready_timeout
    begin = time.monotonic()
    first_ready = None
    while True:
        runner.check_stop()
        ready = [w for w in runner.workers if w.client.services_ready()]
        now = time.monotonic()
        if len(ready) == len(runner.workers):
            return ready
        if ready and first_ready is None:
            first_ready = now
        if first_ready is not None and now - first_ready > WORKER_GRACE:
            return ready
        if now - begin > timeout:
            if not ready:
                raise TunerError(f'no worker graph answers under {names} within '
                                 f'{timeout:g} s (start them with mjopd sim '
                                 f'--workers N, or set the parameter workers)')
            return ready
        await Yield()


async def setup_workers(runner, raw_values):
    """
    Find the worker graphs and check their plants; return the first plant's (robot, substeps).

    Without ``robot`` and ``urdf`` the robot is the one the first worker describes:
    ``runner.config`` is rebuilt for it from the node's ``raw_values``.
    """
    config = runner.config
    namespaces = await find_workers(runner) if config.auto else config.workers
    runner.add_workers(namespaces)
    names = ', '.join(w.name for w in runner.workers)
    ready = await _ready_workers(runner, names)
    if ready and not config.values['robot'] and not config.values['urdf'] \
            and not runner.inprocess:
        await _described_robot(runner, ready[0], raw_values)
    robot = substeps = None
    for worker in ready:
        try:
            robot, substeps = await check_plant(runner, worker)
            break
        except RolloutError as error:
            runner.log.warning(f'{worker.name}: {error}; on probation')
            worker.state = 'probation'
    if robot is None:
        raise TunerError(f'no worker plant answers its parameter services ({names})')
    runner.robot, runner.substeps = robot, substeps
    _admit(runner, ready)
    runner.log.info(f'workers: {", ".join(w.name for w in runner.workers if w.state == "free")}'
                    f' ready, plant substeps {substeps}, friction viscous '
                    f'{list(robot.viscous)} coulomb {list(robot.coulomb)}')
    return robot, substeps


def _admit(runner, ready):
    """Free the ready workers; put the others on probation (probed until they answer)."""
    for worker in runner.workers:
        if worker.state == 'new' and worker in ready:
            worker.state = 'free'
        elif worker.state != 'free':
            if worker not in ready:
                runner.log.warning(f'{worker.name}: no graph answers yet; on probation (it '
                                   f'joins when it answers)')
            worker.state = 'probation'
            runner.node.executor.create_task(runner.probe, worker)


async def _described_robot(runner, worker, raw_values):
    """Without ``robot`` and ``urdf``: tune the robot the first worker's plant describes."""
    values = await _parameters(runner, worker, ['robot', 'robot_description'])
    if values is None:
        raise TunerError(f'{worker.name}/plant parameters got no answer')
    described = tuple(v if isinstance(v, str) else '' for v in values.values())
    if not any(described) or described[0] == 'paper_2dof' and not described[1]:
        described = None  # The paper arm: the parameters' default.
    try:
        runner.config = tuner_config(raw_values, described)
    except ParameterError as error:
        raise TunerError(f'{worker.name}: {error}') from None
    if described is None:
        return
    runner.log.info(f'robot: {robot_name(runner.config.robot)} (joints '
                    f'{list(runner.config.joints)}), as {worker.name}/plant describes it '
                    f'(robot_description); workers that describe another robot are refused')


# -- a worker's plant -----------------------------------------------------------------
def _plant_updates(runner):
    """Return the plant parameters every worker gets: substeps, sensing, friction."""
    config = runner.config
    updates = [Parameter('substeps', Parameter.Type.INTEGER, int(config.substeps))]
    # The task's sensing and noise seed (docs/design.md section 7), the same for every
    # rollout.
    updates += [Parameter(name, value=config.values[name])
                for name in plant_config_mod.SENSING_PARAMETERS]
    robot = runner.robot
    if config.friction and robot is None:
        robot = config.robot
    if config.settings.robust_samples:
        updates.append(Parameter('payload_kg', Parameter.Type.DOUBLE, 0.0))
    if robot is not None and (config.friction or config.settings.robust_samples):
        # The nominal friction (a plant may still hold a sampled plant's).
        updates += [Parameter('friction.viscous', Parameter.Type.DOUBLE_ARRAY,
                              [float(v) for v in robot.viscous]),
                    Parameter('friction.coulomb', Parameter.Type.DOUBLE_ARRAY,
                              [float(v) for v in robot.coulomb])]
    return updates


async def check_plant(runner, worker):
    """Set substeps (and friction) on the plant; return its (robot, substeps)."""
    client = worker.client
    config = runner.config
    await runner.wait(
        client.set_parameters_async(client.plant_parameters, _plant_updates(runner), 'plant'),
        SERVICE_TIMEOUT, f'{worker.name}/plant parameters')
    names = ['joints', 'robot', 'robot_description'] + list(plant_config_mod.PARAMETERS)
    values = await _parameters(runner, worker, names)
    if values is None:
        raise RolloutError(f'{worker.name}/plant parameters got no answer')
    for name in ('robot', 'robot_description'):  # A plant older than the robot parameters.
        values[name] = values[name] if isinstance(values[name], str) else ''
    try:
        plant = plant_config_mod.plant_config(values)
    except ParameterError as error:
        raise RolloutError(f'{worker.name}/plant: {error}') from None
    if _signature(plant.robot)[:3] != _signature(config.robot)[:3]:
        worker.state = 'down'
        raise TunerError(f'{worker.name}/plant simulates the robot '
                         f'{robot_name(plant.robot)} (joints {list(plant.joints)}), the '
                         f'tuner tunes {robot_name(config.robot)} (joints '
                         f'{list(config.joints)}): start the workers with the same robot')
    if list(plant.joints) != list(config.joints):
        raise TunerError(f'{worker.name}/plant joints {list(plant.joints)} differ from '
                         f'{list(config.joints)}')
    worker.checked = True
    worker.plant = None
    return plant.robot, plant.substeps


def plant_values(runner, plant):
    """Return the plant parameters of the nominal plant (None) or of a sampled one."""
    task = runner.task if plant is None else runner.plant_tasks[plant]
    robot = task.robot
    values = {'friction.viscous': [float(v) for v in robot.viscous],
              'friction.coulomb': [float(v) for v in robot.coulomb],
              'sensing.seed': int(task.seed)}
    values['payload_kg'] = 0.0 if plant is None else float(runner.plants[plant].payload_kg)
    return values


async def set_plant(runner, worker, plant):
    """Set a sampled plant (or the nominal one) on the worker's plant before its reset."""
    if worker.plant == plant:
        return
    worker.plant = 'unknown'
    await runner.wait(worker.client.set_plant_parameters_async(plant_values(runner, plant)),
                      SERVICE_TIMEOUT, f'{worker.name}/plant parameters', interruptible=False)
    worker.plant = plant


# -- a job's task and gains -----------------------------------------------------------
def pid_of(settings, worker, job):
    """Return the integral terms to set with the gains of ``job`` (None: none to set)."""
    if job.ki is not None:
        worker.integral = True
        clamp = settings.i_clamp
        return {'ki': job.ki, 'i_clamp_min': [-c for c in clamp], 'i_clamp_max': clamp}
    if worker.integral:  # A PD rollout after a PID one: no integral term.
        worker.integral = False
        return {'ki': (0.0,) * len(job.kp)}
    return None


async def configure(runner, worker, task):
    """Set ``task`` on the worker's publisher and plant; check the plan equals the core's."""
    client = worker.client
    if not worker.checked:
        robot, substeps = await check_plant(runner, worker)
        if _signature(robot) != _signature(runner.robot) or substeps != runner.substeps:
            worker.state = 'down'
            raise TunerError(f'{worker.name}: its plant differs from the first worker '
                             f'(robot {_describe(robot)}, substeps {substeps}); not used')
    worker.task = None
    initial = task.start if task.initial_positions is None else task.initial_positions
    await runner.wait(client.set_task_parameters_async(
        start=task.start, goal=task.goal, initial_positions=initial, t0=task.t0,
        duration=task.duration, control_period=task.control_period),
        SERVICE_TIMEOUT, f'{worker.name} task parameters', interruptible=False)
    joints, _, trajectory = await runner.wait(
        client.task_async(), SERVICE_TIMEOUT, f'{worker.name}/trajectory_publisher',
        interruptible=False)
    reference = task.trajectory
    if list(joints) != list(runner.config.joints) \
            or trajectory.n_samples != reference.n_samples \
            or not np.array_equal(trajectory.position, reference.position) \
            or not np.array_equal(trajectory.velocity, reference.velocity):
        worker.state = 'down'
        raise TunerError(f'{worker.name}: its planned trajectory differs from the task '
                         f'(check its boundary velocities and accelerations); not used')
    worker.task = task

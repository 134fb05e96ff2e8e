"""
Worker graphs for the tuner: wait for them, check and configure them, probe those on probation.

A mixin of :class:`mjopd_ros.tuner.node.Tuner` (it uses the node's ``_await``,
``_sleep``, ``_dispatch``, logger and executor).
"""

import time

from mjopd_ros.client.futures import Yield
from mjopd_ros.client.worker import RolloutError, WorkerClient
from mjopd_ros.config import plant as plant_config_mod
from mjopd_ros.config.robot import robot_name
from mjopd_ros.config.tuner import INPROCESS_NAMESPACE, PROBE_PERIOD, RESCAN_PERIOD
from mjopd_ros.config.tuner import SERVICE_TIMEOUT, tuner_config, WORKER_GRACE
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core.robot import RobotModel
from mjopd_ros.core.rollout import simulate
from mjopd_ros.interface.names import NS_PER_S
from mjopd_ros.tuner import pool
from mjopd_ros.tuner.errors import TunerError
from mjopd_ros.tuner.streams import synthesized_streams
import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.parameter import Parameter


def _signature(robot):
    """Return what identifies a plant's robot model (a URDF chain has no equality)."""
    return plant_config_mod.robot_signature(plant_config_mod.PlantConfig(
        (), (), 0.0, 0, 1, 1, robot, None))


def _describe(robot):
    """Return a robot model in a few words for a message."""
    if isinstance(robot, RobotModel):
        return str(robot)
    return (f'{robot.name} joints {list(robot.joints)} limits {list(robot.torque_limits)} '
            f'damping {list(robot.viscous)} friction {list(robot.coulomb)}')


class WorkerGraphs:
    """The worker side of the tuner node (a mixin of :class:`~mjopd_ros.tuner.node.Tuner`)."""

    def _graph_workers(self):
        """Return the namespaces of the worker graphs in the domain (``workers: [auto]``)."""
        return pool.graph_workers(self.get_service_names_and_types())

    async def _find_workers(self):
        """Wait up to ready_timeout for ``min_workers`` worker graphs; return their namespaces."""
        config = self.config
        begin = time.monotonic()
        found = []
        while True:
            self._check_stop()
            found = self._graph_workers()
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
            await self._sleep(0.1)
        self._info(f'workers [auto]: found {len(found)}: {", ".join(n or "/" for n in found)}')
        self._last_scan = time.monotonic()
        return found

    def _rescan_workers(self):
        """With ``workers: [auto]``, add worker graphs that appeared; probe those that left."""
        now = time.monotonic()
        if not self.config.auto or self.inprocess or not self.workers \
                or now - getattr(self, '_last_scan', 0.0) < RESCAN_PERIOD:
            return
        self._last_scan = now
        new, vanished = pool.scan_changes(self.workers, self._graph_workers())
        for namespace in new:
            worker = pool.Worker(namespace, WorkerClient(self, namespace), state='probation')
            self.workers.append(worker)
            self._info(f'{worker.name}: a new worker graph; it joins when it answers')
            self.executor.create_task(self._probe, worker)
        for worker in vanished:
            self._warn(f'{worker.name}: gone from the graph; on probation (it rejoins when '
                       f'it answers)')
            worker.state = 'probation'
            self.executor.create_task(self._probe, worker)

    async def _setup_workers(self):
        config = self.config
        namespaces = await self._find_workers() if config.auto else config.workers
        self.workers = [pool.Worker(ns, WorkerClient(self, ns)) for ns in namespaces]
        names = ', '.join(w.name for w in self.workers)
        begin = time.monotonic()
        first_ready = None
        while True:
            self._check_stop()
            ready = [w for w in self.workers if w.client.services_ready()]
            now = time.monotonic()
            if len(ready) == len(self.workers):
                break
            if ready and first_ready is None:
                first_ready = now
            if first_ready is not None and now - first_ready > WORKER_GRACE:
                break
            if now - begin > config.ready_timeout:
                if not ready:
                    raise TunerError(f'no worker graph answers under {names} within '
                                     f'{config.ready_timeout:g} s (start them with mjopd sim '
                                     f'--workers N, or set the parameter workers)')
                break
            await Yield()
        robot = substeps = None
        if ready and not self.config.values['robot'] and not self.config.values['urdf'] \
                and not self.inprocess:
            await self._described_robot(ready[0])
        for worker in ready:
            try:
                robot, substeps = await self._check_plant(worker)
                break
            except RolloutError as error:
                self._warn(f'{worker.name}: {error}; on probation')
                worker.state = 'probation'
        if robot is None:
            raise TunerError(f'no worker plant answers its parameter services ({names})')
        self._robot = robot
        self._substeps = substeps
        for worker in self.workers:
            if worker.state == 'new' and worker in ready:
                worker.state = 'free'
            elif worker.state != 'free':
                if worker not in ready:
                    self._warn(f'{worker.name}: no graph answers yet; on probation (it joins '
                               f'when it answers)')
                worker.state = 'probation'
                self.executor.create_task(self._probe, worker)
        self._info(f'workers: {", ".join(w.name for w in self.workers if w.state == "free")}'
                   f' ready, plant substeps {substeps}, friction viscous '
                   f'{list(robot.viscous)} coulomb {list(robot.coulomb)}')
        return robot, substeps

    async def _check_plant(self, worker):
        """Set substeps (and friction) on the plant; return its (robot, substeps)."""
        client = worker.client
        config = self.config
        updates = [Parameter('substeps', Parameter.Type.INTEGER, int(config.substeps))]
        # The task's sensing and noise seed (docs/design.md section 7), the same for every rollout.
        updates += [Parameter(name, value=config.values[name])
                    for name in plant_config_mod.SENSING_PARAMETERS]
        robot = getattr(self, '_robot', None)
        if config.friction and robot is None:
            robot = RobotModel().with_friction(config.friction) if config.paper \
                else config.robot
        if config.settings.robust_samples and not config.paper:
            updates.append(Parameter('payload_kg', Parameter.Type.DOUBLE, 0.0))
        if robot is not None and (config.friction or config.settings.robust_samples):
            # The nominal friction (a plant may still hold a sampled plant's).
            updates += [Parameter('friction.viscous', Parameter.Type.DOUBLE_ARRAY,
                                  [float(v) for v in robot.viscous]),
                        Parameter('friction.coulomb', Parameter.Type.DOUBLE_ARRAY,
                                  [float(v) for v in robot.coulomb])]
        await self._await(
            WorkerClient.set_parameters_async(client.plant_parameters, updates, 'plant'),
            SERVICE_TIMEOUT, f'{worker.name}/plant parameters')
        names = ['joints', 'robot', 'robot_description'] + list(plant_config_mod.PARAMETERS)
        response = await self._await(client.plant_parameters.get_parameters(names),
                                     SERVICE_TIMEOUT, f'{worker.name}/plant parameters')
        if response is None or len(response.values) != len(names):
            raise RolloutError(f'{worker.name}/plant parameters got no answer')
        values = {name: Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value
                  for name, value in zip(names, response.values)}
        for name in ('robot', 'robot_description'):  # A plant older than the robot parameters.
            values[name] = values[name] if isinstance(values[name], str) else ''
        try:
            plant = plant_config_mod.plant_config(values)
        except ParameterError as error:
            raise RolloutError(f'{worker.name}/plant: {error}') from None
        if plant.paper != config.paper or (not config.paper and _signature(
                plant.robot)[:3] != _signature(config.robot)[:3]):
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

    async def _described_robot(self, worker):
        """Without ``robot`` and ``urdf``: tune the robot the first worker's plant describes."""
        client = worker.client
        names = ['robot', 'robot_description']
        response = await self._await(client.plant_parameters.get_parameters(names),
                                     SERVICE_TIMEOUT, f'{worker.name}/plant parameters')
        if response is None or len(response.values) != len(names):
            raise TunerError(f'{worker.name}/plant parameters got no answer')
        values = [Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                  for n, v in zip(names, response.values)]
        described = tuple(v if isinstance(v, str) else '' for v in values)
        if not any(described) or described[0] == 'paper_2dof' and not described[1]:
            described = None  # The paper arm: the parameters' default.
        try:
            self.config = tuner_config(getattr(self, '_raw_values', self.config.values),
                                       described)
        except ParameterError as error:
            raise TunerError(f'{worker.name}: {error}') from None
        if described is None:
            return
        self._info(f'robot: {robot_name(self.config.robot)} (joints '
                   f'{list(self.config.joints)}), as {worker.name}/plant describes it '
                   f'(robot_description); workers that describe another robot are refused')

    def _plant_values(self, plant):
        """Return the plant parameters of the nominal plant (None) or of a sampled one."""
        task = self.task if plant is None else self._plant_tasks[plant]
        robot = task.robot
        values = {'friction.viscous': [float(v) for v in robot.viscous],
                  'friction.coulomb': [float(v) for v in robot.coulomb],
                  'sensing.seed': int(task.seed)}
        if not self.config.paper:
            values['payload_kg'] = 0.0 if plant is None else float(
                self._plants[plant].payload_kg)
        return values

    async def _set_plant(self, worker, plant):
        """Set a sampled plant (or the nominal one) on the worker's plant before its reset."""
        if worker.plant == plant:
            return
        worker.plant = 'unknown'
        await self._await(worker.client.set_plant_parameters_async(self._plant_values(plant)),
                          SERVICE_TIMEOUT, f'{worker.name}/plant parameters',
                          interruptible=False)
        worker.plant = plant

    def _pid_of(self, worker, job):
        """Return the integral terms to set with the gains of ``job`` (None: none to set)."""
        if job.ki is not None:
            worker.integral = True
            clamp = self.config.settings.i_clamp
            return {'ki': job.ki, 'i_clamp_min': [-c for c in clamp], 'i_clamp_max': clamp}
        if worker.integral:  # A PD rollout after a PID one: no integral term.
            worker.integral = False
            return {'ki': (0.0,) * len(job.kp)}
        return None

    async def _configure(self, worker, task):
        """Set ``task`` on the worker's publisher and plant; check the plan equals the core's."""
        client = worker.client
        if not worker.checked:
            robot, substeps = await self._check_plant(worker)
            if _signature(robot) != _signature(self._robot) or substeps != self._substeps:
                worker.state = 'down'
                raise TunerError(f'{worker.name}: its plant differs from the first worker '
                                 f'(robot {_describe(robot)}, substeps {substeps}); not used')
        worker.task = None
        initial = task.start if task.initial_positions is None else task.initial_positions
        await self._await(client.set_task_parameters_async(
            start=task.start, goal=task.goal, initial_positions=initial, t0=task.t0,
            duration=task.duration, control_period=task.control_period),
            SERVICE_TIMEOUT, f'{worker.name} task parameters', interruptible=False)
        joints, _, trajectory = await self._await(
            client.task_async(), SERVICE_TIMEOUT, f'{worker.name}/trajectory_publisher',
            interruptible=False)
        reference = task.trajectory
        if list(joints) != list(self.config.joints) \
                or trajectory.n_samples != reference.n_samples \
                or not np.array_equal(trajectory.position, reference.position) \
                or not np.array_equal(trajectory.velocity, reference.velocity):
            worker.state = 'down'
            raise TunerError(f'{worker.name}: its planned trajectory differs from the task '
                             f'(check its boundary velocities and accelerations); not used')
        worker.task = task

    async def _probe(self, worker):
        """Put a worker back to work once its three nodes answer again."""
        client = worker.client
        while worker.state == 'probation':
            await self._sleep(PROBE_PERIOD, interruptible=False)
            if self.stop.reason is not None or self.exit_status is not None:
                return
            if not client.services_ready():
                continue
            futures = [parameters.get_parameters(['use_sim_time']) for parameters in
                       (client.plant_parameters, client.controller_parameters,
                        client.publisher_parameters)]
            deadline = time.monotonic() + 2.0
            while not all(f.done() for f in futures) and time.monotonic() < deadline:
                await Yield()
            if all(f.done() and f.result() is not None for f in futures):
                pool.reinstate(worker)
                self._info(f'{worker.name}: answers again; back to work')
                self._dispatch()
                return

    # -- the in-process backend ----------------------------------------------------------
    def _run_inprocess(self, job):
        """Run a job in this process (its sampled plant, its integral terms), as a worker."""
        task = job.task if job.plant is None else self._plant_tasks[job.plant]
        if job.ki is None:
            record = simulate(task, job.kp, job.kd)
        else:
            clamp = np.asarray(self.config.settings.i_clamp, dtype=float)
            record = simulate(task, job.kp, job.kd, job.ki, -clamp, clamp)
        self.stats['rollouts'] += 1
        job.worker = INPROCESS_NAMESPACE
        if job.label is not None:
            start_ns = (max(self._inprocess_clock_ns, self._stamp_ns) // NS_PER_S + 1) \
                * NS_PER_S
            trajectory = job.task.trajectory
            self._inprocess_clock_ns = start_ns + (trajectory.n_samples - 1) * self._dt_ns
            self._seen(self._inprocess_clock_ns)
            self._store(job, INPROCESS_NAMESPACE, record,
                        synthesized_streams(INPROCESS_NAMESPACE, start_ns, record, trajectory,
                                            self.task.joints),
                        start_ns)
        job.future.set_result(record)

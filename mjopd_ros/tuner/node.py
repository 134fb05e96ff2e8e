"""
The tuner node: setup, resume and the worker pool around the phases (:mod:`.phases`).

The decisions live in rclpy-free modules: :mod:`mjopd_ros.config.tuner` (parameters),
:mod:`.pool` (which worker runs which job, retry, probation), :mod:`.resume` and
:mod:`.progress`; this class sends and awaits what they decide.
"""

from collections import deque
from dataclasses import replace
from pathlib import Path
import time

from diagnostic_msgs.msg import DiagnosticStatus
from mjopd_ros import bag
from mjopd_ros.client.futures import Yield
from mjopd_ros.client.worker import RolloutError
from mjopd_ros.config.tuner import (INPROCESS_NAMESPACE, MATCH_SETTLE, MATCH_TIMEOUT,
                                    PARAMETERS, RECORD_ATTEMPTS, ROBOT_VALUES,
                                    STREAM_WAIT, TICK,
                                    tuner_config, zn_search_bounds)
from mjopd_ros.config.tuner_controller import zn_table
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core.robot import RobotModel
from mjopd_ros.core.robust import sample_plants, sampled_task
from mjopd_ros.core.rollout import FAILED, Task
from mjopd_ros.core.tuning import SequentialTuning
from mjopd_ros.interface.qos import reliable
from mjopd_ros.ros.parameters import check_overrides, declare
from mjopd_ros.tuner import pool
from mjopd_ros.tuner import progress
from mjopd_ros.tuner import resume
from mjopd_ros.tuner.errors import Interrupted, TunerError
from mjopd_ros.tuner.phases import TunerPhases
from mjopd_ros.tuner.stop import RunStop
from mjopd_ros.tuner.streams import StreamCapture
from mjopd_ros.tuner.workers import WorkerGraphs
from rclpy.node import Node
from rclpy.task import Future


class Tuner(TunerPhases, WorkerGraphs, Node):
    """
    The tuner node (see :mod:`mjopd_ros.tuner`).

    Parameters
    ----------
    stop : RunStop, optional
        Polled for a stop request (the caller installs it as the signal handler).
    **kwargs
        Passed to :class:`rclpy.node.Node` (context, parameter_overrides, ...).

    """

    NODE_NAME = 'tuner'

    def __init__(self, *, stop=None, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        values = {name: declare(self, name, default)
                  for name, default in PARAMETERS.items()}
        check_overrides(self)
        self._raw_values = values
        try:
            self.config = tuner_config(values)
        except ParameterError:
            if values['robot'] or values['urdf'] or values['backend'] != 'graph':
                raise
            # The robot is the first worker's (its robot_description): checked with it then.
            self.config = tuner_config(dict(values, **{n: PARAMETERS[n] for n in ROBOT_VALUES}))
        self.stop = stop if stop is not None else RunStop()
        self.exit_status = None
        self.summary = None
        self.stats = {'rollouts': 0, 'retries': 0, 'failed': 0, 'recorded': 0,
                      'mismatches': 0, 'stream_retries': 0}
        self.zn = None
        self.task = None
        self.tuning = None
        self.recorder = None
        self.bag_path = None
        self.workers = []
        self._queue = deque()
        self._stamp_ns = 0
        self._inprocess_clock_ns = 0
        self._best_window = {}
        self._phases = progress.PhaseTimer('setup', time.monotonic())
        self._resumed_from = None
        self._resume_part = 0
        self._t_start = time.monotonic()
        self._t_rollouts = None
        self._no_worker_since = None
        self._last_checkpoint = None
        self._progress_pub = self.create_publisher(
            DiagnosticStatus, '~/progress', reliable(10, transient_local=True))
        self.create_timer(TICK, self._tick)

    # -- small tools -------------------------------------------------------------------
    @property
    def timings(self):
        """Return ``{phase: wall seconds}`` of the phases done."""
        return self._phases.timings

    def _tick(self):
        """Wake the executor so that the job notices stop requests and timeouts."""

    def _enter(self, phase):
        """Start a phase; add the wall time of the previous one to ``timings``."""
        self._phases.enter(phase, time.monotonic())

    def _check_stop(self):
        if self.stop.reason is not None:
            raise Interrupted(f'stopped by {self.stop.reason}')
        gone = pool.gone_message(self.workers, self._no_worker_since, time.monotonic(),
                                 self.config.ready_timeout)
        if gone is not None:
            raise TunerError(gone)

    async def _await(self, future, timeout=None, what='', interruptible=True):
        """Return the result of ``future`` once done; Interrupted on a stop request."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if interruptible:
                self._check_stop()
            if future.done():
                return future.result()
            if deadline is not None and time.monotonic() > deadline:
                raise RolloutError(f'{what}: no answer within {timeout} s')
            await Yield()

    async def _sleep(self, seconds, interruptible=True):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if interruptible:
                self._check_stop()
            await Yield()

    def _next_stamp(self):
        self._stamp_ns += 1
        return self._stamp_ns

    def _seen(self, end_ns):
        self._stamp_ns = max(self._stamp_ns, int(end_ns))

    def _info(self, text):
        self.get_logger().info(text)

    def _warn(self, text):
        self.get_logger().warning(text)

    @property
    def inprocess(self):
        """Return True for the in-process backend."""
        return self.config.backend == 'inprocess'

    # -- the job -----------------------------------------------------------------------
    async def run(self):
        """Run the whole job; return the exit status (also in ``exit_status``)."""
        config = self.config
        state = 'failed'
        reason = ''
        try:
            await self._setup()
            config = self.config  # Rebuilt for the robot the first worker describes.
            if (config.mode in ('zn', 'zn+ga') or config.zn_first) and self.zn is None:
                await self._zn_phase()
            if config.mode in ('ga', 'zn+ga'):
                await self._ga_phase()
            self.summary = self._summary()
            if config.compare:
                await self._compare_phase()
            await self._restore_tasks()
            self._write_output()
            if config.apply:
                await self._apply()
            self._enter('done')
            state, reason = 'completed', 'done'
            self.exit_status = 0
        except Interrupted as stop:
            state, reason = 'interrupted', str(stop)
            self._warn(f'{reason}: closing the run ({self._where()})')
            self.exit_status = 0
        except (TunerError, RolloutError, bag.BagError, OSError) as error:
            state, reason = 'failed', str(error).splitlines()[0] if str(error) else repr(error)
            reason = f'{reason}; stopped at {self._where()}'
            self.get_logger().error(reason)
            self.exit_status = 1
        except Exception as error:  # noqa: B902 - a bug: record it, then let it surface
            state, reason = 'failed', f'{type(error).__name__}: {error}'.splitlines()[0]
            self.exit_status = 1
            self._close(state, reason)
            raise
        finally:
            if self.summary is None and self.tuning is not None:
                self.summary = self._summary()
            self._close(state, reason)
            self._publish_final(state, reason)
        return self.exit_status

    def _where(self):
        """Return how far the run got, for messages."""
        return progress.where(self._phases.phase, self.tuning, self.config.settings)

    # -- setup -------------------------------------------------------------------------
    async def _setup(self):
        config = self.config
        if self.inprocess:
            robot = config.robot
            if isinstance(robot, RobotModel):
                robot = RobotModel().with_friction(config.friction) if config.friction \
                    else RobotModel()
            substeps = config.substeps
        else:
            robot, substeps = await self._setup_workers()
            config = self.config  # Rebuilt for the robot the first worker describes.
        self.task = Task(start=config.start, goal=config.goal, duration=config.duration,
                         control_period=config.control_period, substeps=substeps,
                         robot=robot, sensing=config.sensing, seed=config.seed)
        self._dt_ns = bag.dt_ns_of(self.task)
        # The robust objective's plants (docs/design.md section 8): drawn once, set per rollout.
        self._plants = sample_plants(self.task.robot, config.settings.robust_samples,
                                     config.settings.robust_seed)
        self._plant_tasks = [sampled_task(self.task, p) for p in self._plants]
        self.tuning = SequentialTuning(config.settings)
        source = self._resume_source() if config.resume else None
        if source is not None:
            self._resumed_from = source.path
            self._resume_part = int(source.settings.get('resume_count', 0) or 0)
        if config.bag:
            path = resume.resumed_path(config.bag) if source is not None else Path(config.bag)
            if source is None and path.exists():
                raise TunerError(f'bag {path} exists: choose another path, or set resume: '
                                 f'true to continue it')
            path.parent.mkdir(parents=True, exist_ok=True)
            self.recorder = bag.BagRecorder(path, self._settings())
            self.bag_path = path
            self._info(f'recording to {path} (record: {config.record})')
        if source is not None:
            self._resume_from(source)
        self._enter('ready')

    def _tuning_settings(self):
        """Return the GA settings, with the intervals of our ZN when they come from it."""
        config = self.config
        settings = config.settings
        if self.zn is not None:  # PID: the ZN-PID rule of our ZN (as mjopd tune).
            kp, ki, kd = zn_table(self.zn, config.joints, settings.pid)
            if config.initial_from_zn:
                settings = replace(settings, initial_kp=kp, initial_kd=kd)
            if settings.pid and not config.values['initial_ki']:
                settings = replace(settings, initial_ki=ki)
        if config.bounds == 'zn' and config.zn_source == 'ours' and self.zn is not None:
            try:
                bounds = zn_search_bounds(config, self.zn)
            except ValueError as error:
                raise TunerError(f'bounds: zn from our ZN: {error}') from None
            return replace(settings, bounds=bounds)
        return settings

    def _bounds_setting(self):
        """Return the search intervals for the bag's settings (ours: known after ZN)."""
        config = self.config
        if config.bounds == 'zn' and config.zn_source == 'ours':
            return {'kind': 'zn', 'zn_source': 'ours', 'kp_factors': list(config.kp_factors),
                    'kd_factors': list(config.kd_factors),
                    'intervals': 'our ZN gains (/mjopd/zn) times the factors'}
        return dict(config.settings.search_bounds().as_dict(), zn_source=config.zn_source)

    def _settings(self):
        return {'task': self.task, 'tuner': self.config.values,
                'tuning': self.config.settings, 'bounds': self._bounds_setting(),
                'backend': self.config.backend,
                'workers': [w.namespace for w in self.workers] if not self.inprocess
                else [INPROCESS_NAMESPACE],
                'record': self.config.record,
                'resumed_from': None if self._resumed_from is None
                else str(self._resumed_from),
                'resume_count': 0 if self._resumed_from is None else self._resume_part + 1}

    # -- resume ------------------------------------------------------------------------
    def _resume_source(self):
        path = Path(self.config.bag)
        if not path.exists():
            self._warn(f'resume: no bag at {path}: starting a new run there')
            return None
        run = resume.read_resume_run(path, lambda done: self._info(
            f'resume: rebuilt {path} ({done["action"]}, {done["messages"]} messages)'))
        resume.check_resumable(run, path, self.config.values, bag.task_settings(self.task))
        return run

    def _resume_from(self, run):
        """Restore the last checkpoint of ``run`` and copy its records into the new bag."""
        settings = self.config.settings
        state = resume.last_checkpoint(run)
        if state is not None:
            self.zn = state.get('zn')
            self.tuning = SequentialTuning(self._tuning_settings())
            self.tuning.restore(state)
        reference_done, done = resume.resume_point(state, settings)
        where = ', '.join(f'{joint} {n}/{settings.generations}' for joint, n in done.items())
        self._info(f'resume: from {run.path} ({(run.status or {}).get("state", "no status")}),'
                   f' last checkpoint: generations done {where}'
                   f'{", ZN done" if self.zn else ""}')
        if self.recorder is not None:
            copied, last_ns = resume.copy_records(run.path, self.recorder, self._resume_part,
                                                  reference_done, done)
            if last_ns is not None:
                self._seen(last_ns)
            self._info(f'resume: copied {copied} messages of {run.path} into {self.bag_path}')
        self._best_window.update(resume.best_windows(run.rollouts, self._resume_part, done))

    # -- the worker pool ---------------------------------------------------------------
    def _submit(self, job, front=False):
        """Queue a job (``front``: before the others); return it."""
        job.future = Future()
        if self.inprocess:
            self._run_inprocess(job)
            return job
        self._rescan_workers()
        if front:
            self._queue.appendleft(job)
        else:
            self._queue.append(job)
        self._dispatch()
        return job

    def _dispatch(self):
        if self._t_rollouts is None:
            self._t_rollouts = time.monotonic()
        self._no_worker_since = pool.idle_since(self.workers, bool(self._queue),
                                                self._no_worker_since, time.monotonic())
        for job, worker in pool.plan_dispatch(self._queue, self.workers):
            self._queue.remove(job)
            worker.state = 'busy'
            self.executor.create_task(self._run_job, worker, job)

    async def _run_job(self, worker, job):
        suspect = False
        failure = None
        record = None
        try:
            record = await self._attempt(worker, job)
            if record.status == FAILED:
                failure = f'rollout failed: {record.reason}'
        except RolloutError as error:
            failure = str(error)
            suspect = True
            worker.integral = True  # Unknown: set it again.
        except TunerError as error:
            failure = str(error)
        except Exception as error:  # noqa: B902 - keep the pool alive, report the bug
            failure = f'{type(error).__name__}: {error}'
            suspect = True
        if failure is None:
            pool.record_success(job, worker)
            self.stats['rollouts'] += 1
            job.future.set_result(record)
        else:
            decision = pool.record_failure(job, worker, suspect)
            if decision.probe:
                self.executor.create_task(self._probe, worker)
            if decision.retry:
                self.stats['retries'] += 1
                self._warn(f'{worker.name}: {job.what}: {failure}; retrying on another worker')
                self._queue.appendleft(job)
            else:
                self.stats['failed'] += 1
                self._warn(f'{worker.name}: {job.what}: {failure}; failed twice, counted as '
                           f'failed with the worst cost')
                job.worker = worker.namespace
                job.future.set_result(pool.failed_record(job.task, failure))
        self._dispatch()

    async def _attempt(self, worker, job):
        """Run one job on one worker (recording its streams when it has a label)."""
        client = worker.client
        if worker.task != job.task:
            await self._configure(worker, job.task)
        await self._set_plant(worker, job.plant)  # Before the reset, which applies it.
        pid = self._pid_of(worker, job)
        timeout = self.config.rollout_timeout
        capture = None
        if job.label is not None:
            capture = await self._capture(worker)
        try:
            for attempt in range(RECORD_ATTEMPTS if capture is not None else 1):
                if capture is not None:
                    capture.clear()
                began = time.monotonic()
                future = client.rollout_async(job.kp, job.kd, timeout=timeout, pid=pid)
                if pid is not None and job.ki is None:
                    pid = None  # The integral is off from the first run on.
                record = await self._await(future, timeout + 5.0, f'{worker.name} rollout',
                                           interruptible=False)
                start_ns = client.last_start_ns
                samples = record.q.shape[0]
                progress.add_timing(self.stats, time.monotonic() - began, samples,
                                    client.rollout_info.get(start_ns, {}).get('wall_ns'))
                last_ns = start_ns + (record.n_planned - 1) * self._dt_ns
                self._seen(start_ns + max(samples - 1, 0) * self._dt_ns)
                if capture is None or record.status == FAILED:
                    return record
                deadline = time.monotonic() + STREAM_WAIT
                received = capture.received
                while not capture.complete(start_ns, samples, self._dt_ns) \
                        and time.monotonic() < deadline:
                    await Yield()
                    if capture.received != received:  # Still coming: it lags, wait on.
                        received = capture.received
                        deadline = time.monotonic() + STREAM_WAIT
                missing = capture.missing(start_ns, samples, self._dt_ns)
                if not missing:
                    self._store(job, worker.namespace, record, capture.window(start_ns, last_ns),
                                start_ns)
                    return record
                self.stats['stream_retries'] += 1
                lost = ', '.join(f'{name} {count}' for name, count in missing.items())
                self._warn(f'{worker.name}: {job.what}: streams incomplete (attempt '
                           f'{attempt + 1} of {RECORD_ATTEMPTS}; missing: {lost}), '
                           f'running it again')
            self.get_logger().error(f'{worker.name}: {job.what}: could not record its streams '
                                    f'in {RECORD_ATTEMPTS} runs; not indexed')
            self._check_expected(job, record)
            return record
        finally:
            if capture is not None and self.config.record != 'all':
                capture.destroy()
                worker.capture = None

    async def _capture(self, worker):
        if worker.capture is not None:
            return worker.capture
        capture = StreamCapture(self, worker.namespace)
        worker.capture = capture
        deadline = time.monotonic() + MATCH_TIMEOUT
        while not capture.matched() and time.monotonic() < deadline:
            await Yield()
        if not capture.matched():
            self._warn(f'{worker.name}: recording subscriptions did not match within '
                       f'{MATCH_TIMEOUT:g} s')
        await self._sleep(MATCH_SETTLE, interruptible=False)
        return capture

    def _check_expected(self, job, record):
        if job.expected is not None and not pool.records_equal(job.expected, record):
            self.stats['mismatches'] += 1
            # A worker that computes another record for the same gains is suspect (e.g. a
            # node restarted mid-rollout): run it again elsewhere, record nothing of this one.
            raise RolloutError(f'the re-run differs from the original record '
                               f'({record.status}, {record.q.shape[0]} samples vs '
                               f'{job.expected.status}, {job.expected.q.shape[0]})')

    def _store(self, job, namespace, record, messages, start_ns):
        """Write a recorded rollout's streams and its index entry."""
        self._check_expected(job, record)
        samples = record.q.shape[0]
        end_ns = start_ns + max(samples - 1, 0) * self._dt_ns
        task = job.task if job.plant is None else self._plant_tasks[job.plant]
        seed = task.seed if task.sensing.position_noise > 0 else None  # As the record's.
        window = pool.Window(namespace, start_ns, end_ns, samples, record.status, ki=job.ki,
                             plant=job.plant, seed=seed)
        job.window = window
        if self.recorder is None:
            return
        for topic, msgtype, data, stamp in messages:
            self.recorder.write_raw(topic, msgtype, data, stamp)
        self.recorder.rollout(job.label, namespace, start_ns, end_ns, samples, record.status,
                              job.kp, job.kd, ki=window.ki, plant=window.plant,
                              seed=window.seed)
        self._write_tf(record, start_ns)
        self.stats['recorded'] += 1

    def _write_tf(self, record, start_ns):
        """Write the robot (once) and one /tf per sample of a recorded rollout."""
        from mjopd_ros.bag import tf
        from mjopd_ros.config.robot import description_of
        from mjopd_ros.robots.kinematics import Kinematics

        if getattr(self, '_kinematics', None) is None:
            urdf = description_of(self.task.robot)
            self._kinematics = Kinematics(urdf, self.task.joints)
            tf.write_robot(self.recorder, self._kinematics, urdf, self._next_stamp())
        tf.write_tf(self.recorder, self._kinematics, record.q, start_ns, self._dt_ns)

    def destroy_node(self):
        """Destroy the worker clients and recording subscriptions, then the node."""
        for worker in self.workers:
            if worker.capture is not None:
                worker.capture.destroy()
                worker.capture = None
            worker.client.destroy()
        self.workers = []
        return super().destroy_node()

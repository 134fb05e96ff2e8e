"""
The tuner's job runner: the queue of rollouts, the worker pool, retries and probation.

:class:`JobRunner` runs each :class:`~mjopd_ros.tuner.pool.Job` on a free worker graph
(or in this process with the in-process backend) and resolves its Future with the
record; :mod:`.pool` decides which worker takes which job and what a failure means,
:mod:`.workers` configures a worker graph for a job. The phases (:mod:`.zn`, :mod:`.ga`,
:mod:`.outputs`) submit jobs and await them through the runner.
"""

from collections import deque
import time

from mjopd_ros.client.futures import Yield
from mjopd_ros.client.worker import RolloutError, WorkerClient
from mjopd_ros.config.tuner import (INPROCESS_NAMESPACE, MATCH_SETTLE, MATCH_TIMEOUT,
                                    PROBE_PERIOD, RECORD_ATTEMPTS, RESCAN_PERIOD,
                                    STREAM_WAIT)
from mjopd_ros.core.rollout import FAILED, simulate
from mjopd_ros.interface.names import NS_PER_S
from mjopd_ros.tuner import pool
from mjopd_ros.tuner import progress
from mjopd_ros.tuner import workers as graphs
from mjopd_ros.tuner.errors import Interrupted, TunerError
from mjopd_ros.tuner.streams import StreamCapture, synthesized_streams
import numpy as np
from rclpy.task import Future


class JobRunner:
    """
    The queue of jobs and the workers that run them, for one tuner node.

    Parameters
    ----------
    node : rclpy.node.Node
        The tuner node: its executor runs the jobs, its clients talk to the workers.
    config : mjopd_ros.config.tuner.TunerConfig
        The run's configuration (replaced when the first worker describes the robot).
    stop : RunStop
        Polled for a stop request.
    recording : mjopd_ros.tuner.recording.RunRecording
        Where recorded rollouts go.

    """

    def __init__(self, node, config, stop, recording):
        self.node = node
        self.config = config
        self.stop = stop
        self.recording = recording
        self.log = node.get_logger()
        self.stats = {'rollouts': 0, 'retries': 0, 'failed': 0, 'recorded': 0,
                      'mismatches': 0, 'stream_retries': 0}
        self.workers = []
        self.queue = deque()
        self.task = None
        self.plants = []
        self.plant_tasks = []
        self.dt_ns = None
        self.robot = None  # The first worker's plant (robot, substeps): the others must equal it.
        self.substeps = None
        self.ended = False
        self.last_scan = 0.0
        self._no_worker_since = None
        self._inprocess_clock_ns = 0

    @property
    def inprocess(self):
        """Return True for the in-process backend."""
        return self.config.backend == 'inprocess'

    def use_task(self, task, dt_ns, plants, plant_tasks):
        """Set the run's task, its control period (ns) and its sampled plants (and tasks)."""
        self.task, self.dt_ns = task, dt_ns
        self.plants, self.plant_tasks = plants, plant_tasks

    def task_of(self, job):
        """Return the task a job runs: its sampled plant's, else its own."""
        return job.task if job.plant is None else self.plant_tasks[job.plant]

    # -- waiting -----------------------------------------------------------------------
    def check_stop(self):
        """Raise Interrupted on a stop request, TunerError when every worker is gone."""
        if self.stop.reason is not None:
            raise Interrupted(f'stopped by {self.stop.reason}')
        gone = pool.gone_message(self.workers, self._no_worker_since, time.monotonic(),
                                 self.config.ready_timeout)
        if gone is not None:
            raise TunerError(gone)

    async def wait(self, future, timeout=None, what='', interruptible=True):
        """Return the result of ``future`` once done; Interrupted on a stop request."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if interruptible:
                self.check_stop()
            if future.done():
                return future.result()
            if deadline is not None and time.monotonic() > deadline:
                raise RolloutError(f'{what}: no answer within {timeout} s')
            await Yield()

    async def sleep(self, seconds, interruptible=True):
        """Wait ``seconds`` (wall); Interrupted on a stop request."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if interruptible:
                self.check_stop()
            await Yield()

    # -- the queue ---------------------------------------------------------------------
    def submit(self, job, front=False):
        """Queue a job (``front``: before the others); return it (its ``future`` set)."""
        job.future = Future()
        if self.inprocess:
            self._run_inprocess(job)
            return job
        self.rescan()
        if front:
            self.queue.appendleft(job)
        else:
            self.queue.append(job)
        self.dispatch()
        return job

    def dispatch(self):
        """Start the queued jobs that a free worker can take now."""
        self._no_worker_since = pool.idle_since(self.workers, bool(self.queue),
                                                self._no_worker_since, time.monotonic())
        for job, worker in pool.plan_dispatch(self.queue, self.workers):
            self.queue.remove(job)
            worker.state = 'busy'
            self.node.executor.create_task(self._run_job, worker, job)

    async def _run_job(self, worker, job):
        record, failure, suspect = await self._try(worker, job)
        if failure is None:
            pool.record_success(job, worker)
            self.stats['rollouts'] += 1
            job.future.set_result(record)
        else:
            self._failed(worker, job, failure, suspect)
        self.dispatch()

    async def _try(self, worker, job):
        """Return ``(record, failure or None, suspect)`` of one attempt of ``job``."""
        try:
            record = await self._attempt(worker, job)
        except RolloutError as error:
            worker.integral = True  # Unknown: set it again.
            return None, str(error), True
        except TunerError as error:
            return None, str(error), False
        except Exception as error:  # noqa: B902 - keep the pool alive, report the bug
            return None, f'{type(error).__name__}: {error}', True
        if record.status == FAILED:
            return record, f'rollout failed: {record.reason}', False
        return record, None, False

    def _failed(self, worker, job, failure, suspect):
        """Retry a failed job on another worker, or give it the worst cost."""
        decision = pool.record_failure(job, worker, suspect)
        if decision.probe:
            self.node.executor.create_task(self.probe, worker)
        if decision.retry:
            self.stats['retries'] += 1
            self.log.warning(f'{worker.name}: {job.what}: {failure}; retrying on another '
                             f'worker')
            self.queue.appendleft(job)
            return
        self.stats['failed'] += 1
        self.log.warning(f'{worker.name}: {job.what}: {failure}; failed twice, counted as '
                         f'failed with the worst cost')
        job.worker = worker.namespace
        job.future.set_result(pool.failed_record(job.task, failure))

    # -- one attempt -------------------------------------------------------------------
    async def _attempt(self, worker, job):
        """Run one job on one worker (recording its streams when it has a label)."""
        if worker.task != job.task:
            await graphs.configure(self, worker, job.task)
        await graphs.set_plant(self, worker, job.plant)  # Before the reset, which applies it.
        pid = graphs.pid_of(self.config.settings, worker, job)
        if job.label is None:
            record, _ = await self._rollout(worker, job, pid)
            return record
        capture = await self._capture(worker)
        try:
            return await self._recorded(worker, job, pid, capture)
        finally:
            if self.config.record != 'all':
                capture.destroy()
                worker.capture = None

    async def _rollout(self, worker, job, pid):
        """Run the job's rollout once on ``worker``; return ``(record, its start stamp)``."""
        client = worker.client
        timeout = self.config.rollout_timeout
        began = time.monotonic()
        future = client.rollout_async(job.kp, job.kd, timeout=timeout, pid=pid)
        record = await self.wait(future, timeout + 5.0, f'{worker.name} rollout',
                                 interruptible=False)
        start_ns = client.last_start_ns
        samples = record.q.shape[0]
        progress.add_timing(self.stats, time.monotonic() - began, samples,
                            client.rollout_info.get(start_ns, {}).get('wall_ns'))
        self.recording.seen(start_ns + max(samples - 1, 0) * self.dt_ns)
        return record, start_ns

    async def _recorded(self, worker, job, pid, capture):
        """Run the job until its streams come complete (:data:`RECORD_ATTEMPTS` runs)."""
        for attempt in range(RECORD_ATTEMPTS):
            capture.clear()
            record, start_ns = await self._rollout(worker, job, pid)
            if job.ki is None:
                pid = None  # The integral is off from the first run on.
            if record.status == FAILED:
                return record
            samples = record.q.shape[0]
            await self._streams_in(capture, start_ns, samples)
            missing = capture.missing(start_ns, samples, self.dt_ns)
            if not missing:
                last_ns = start_ns + (record.n_planned - 1) * self.dt_ns
                self._store(job, worker.namespace, record, capture.window(start_ns, last_ns),
                            start_ns)
                return record
            self.stats['stream_retries'] += 1
            lost = ', '.join(f'{name} {count}' for name, count in missing.items())
            self.log.warning(f'{worker.name}: {job.what}: streams incomplete (attempt '
                             f'{attempt + 1} of {RECORD_ATTEMPTS}; missing: {lost}), '
                             f'running it again')
        self.log.error(f'{worker.name}: {job.what}: could not record its streams in '
                       f'{RECORD_ATTEMPTS} runs; not indexed')
        self.check_expected(job, record)
        return record

    async def _streams_in(self, capture, start_ns, samples):
        """Wait for a rollout's streams while they still come (:data:`STREAM_WAIT` s)."""
        deadline = time.monotonic() + STREAM_WAIT
        received = capture.received
        while not capture.complete(start_ns, samples, self.dt_ns) \
                and time.monotonic() < deadline:
            await Yield()
            if capture.received != received:  # Still coming: it lags, wait on.
                received = capture.received
                deadline = time.monotonic() + STREAM_WAIT

    async def _capture(self, worker):
        """Return the worker's stream capture, made and matched first if needed."""
        if worker.capture is not None:
            return worker.capture
        capture = StreamCapture(self.node, worker.namespace)
        worker.capture = capture
        deadline = time.monotonic() + MATCH_TIMEOUT
        while not capture.matched() and time.monotonic() < deadline:
            await Yield()
        if not capture.matched():
            self.log.warning(f'{worker.name}: recording subscriptions did not match within '
                             f'{MATCH_TIMEOUT:g} s')
        await self.sleep(MATCH_SETTLE, interruptible=False)
        return capture

    def check_expected(self, job, record):
        """Raise RolloutError if a re-run's record differs from the original's."""
        if job.expected is not None and not pool.records_equal(job.expected, record):
            self.stats['mismatches'] += 1
            # A worker that computes another record for the same gains is suspect (e.g. a
            # node restarted mid-rollout): run it again elsewhere, record nothing of this one.
            raise RolloutError(f'the re-run differs from the original record '
                               f'({record.status}, {record.q.shape[0]} samples vs '
                               f'{job.expected.status}, {job.expected.q.shape[0]})')

    def _store(self, job, namespace, record, messages, start_ns):
        """Write a recorded rollout (its streams, its index entry) to the bag."""
        self.check_expected(job, record)
        task = self.task_of(job)
        seed = task.seed if task.sensing.position_noise > 0 else None  # As the record's.
        if self.recording.store(job, namespace, record, messages, start_ns, seed=seed,
                                task=self.task, dt_ns=self.dt_ns):
            self.stats['recorded'] += 1

    def _run_inprocess(self, job):
        """Run a job in this process (its sampled plant, its integral terms), as a worker."""
        task = self.task_of(job)
        if job.ki is None:
            record = simulate(task, job.kp, job.kd)
        else:
            clamp = np.asarray(self.config.settings.i_clamp, dtype=float)
            record = simulate(task, job.kp, job.kd, job.ki, -clamp, clamp)
        self.stats['rollouts'] += 1
        job.worker = INPROCESS_NAMESPACE
        if job.label is not None:
            start_ns = (max(self._inprocess_clock_ns, self.recording.stamp_ns) // NS_PER_S
                        + 1) * NS_PER_S
            trajectory = job.task.trajectory
            self._inprocess_clock_ns = start_ns + (trajectory.n_samples - 1) * self.dt_ns
            self.recording.seen(self._inprocess_clock_ns)
            self._store(job, INPROCESS_NAMESPACE, record,
                        synthesized_streams(INPROCESS_NAMESPACE, start_ns, record, trajectory,
                                            self.task.joints),
                        start_ns)
        job.future.set_result(record)

    # -- the pool ----------------------------------------------------------------------
    def add_workers(self, namespaces, state='new'):
        """Add a worker (and its client) per namespace; return them."""
        added = [pool.Worker(ns, WorkerClient(self.node, ns), state=state) for ns in namespaces]
        self.workers += added
        return added

    def rescan(self):
        """With ``workers: [auto]``, add worker graphs that appeared; probe those that left."""
        now = time.monotonic()
        if not self.config.auto or self.inprocess or not self.workers \
                or now - self.last_scan < RESCAN_PERIOD:
            return
        self.last_scan = now
        new, vanished = pool.scan_changes(self.workers, graphs.graph_workers(self.node))
        for worker in self.add_workers(new, state='probation'):
            self.log.info(f'{worker.name}: a new worker graph; it joins when it answers')
            self.node.executor.create_task(self.probe, worker)
        for worker in vanished:
            self.log.warning(f'{worker.name}: gone from the graph; on probation (it rejoins '
                             f'when it answers)')
            worker.state = 'probation'
            self.node.executor.create_task(self.probe, worker)

    async def probe(self, worker):
        """Put a worker back to work once its three nodes answer again."""
        client = worker.client
        while worker.state == 'probation':
            await self.sleep(PROBE_PERIOD, interruptible=False)
            if self.stop.reason is not None or self.ended:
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
                self.log.info(f'{worker.name}: answers again; back to work')
                self.dispatch()
                return

    def destroy(self):
        """Destroy the worker clients and recording subscriptions."""
        for worker in self.workers:
            if worker.capture is not None:
                worker.capture.destroy()
                worker.capture = None
            worker.client.destroy()
        self.workers = []

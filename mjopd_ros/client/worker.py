"""
Drive one worker graph (plant, pd_controller, trajectory_publisher) from an rclpy node.

:class:`WorkerClient` sets gains through the controller's parameter services,
calls ``plant/reset`` and ``trajectory_publisher/start``, waits for the
rollout's ``executed_trajectory`` and terminal ``rollout_status``, and
rebuilds a core :class:`~mjopd_ros.core.rollout.RolloutRecord` from them.
Every ``*_async`` method runs a coroutine as a task of the node's executor
(:func:`mjopd_ros.client.futures.spawn`) and returns an :class:`rclpy.task.Future`
of its outcome without blocking, so one node (one executor) can drive several
workers at once; a rollout is the steps of :class:`_Rollout`, each awaiting rclpy
futures. The blocking wrappers (:meth:`WorkerClient.rollout`, ...) spin the
client's executor until the future is done.
"""

from functools import partial
import time

from diagnostic_msgs.msg import DiagnosticStatus
from mjopd_ros.client.futures import first_of
from mjopd_ros.client.futures import spawn
from mjopd_ros.client.futures import TimerFutures
from mjopd_ros.client.parameters import NodeParameters
from mjopd_ros.client.records import record_from_message, RolloutError  # noqa: F401, I101
from mjopd_ros.config import trajectory as task_config
from mjopd_ros.core import rollout as core_rollout
from mjopd_ros.interface import cdr
from mjopd_ros.interface import names
from mjopd_ros.interface import qos
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

START_RETRY_PERIOD = 0.02
"""Seconds between retries of a start the publisher refused as busy or not ready."""

_RETRYABLE = ('still running', 'is running', 'no pd_controller', names.NO_PLANT_TIME)

REQUEST_RETRY_PERIOD = 2.0
"""Seconds after which a rollout re-sends a service request that got no answer.

A node that was restarted (``mjopd sim`` respawns a killed one) is discovered
again only after a while; until then a request may go to the dead server's
endpoints and be lost. Every request of a rollout is idempotent or answered
"busy" when repeated, so it is sent again until one answer arrives; except a
repeated ``plant/reset``, which would abort the rollout the first one let start:
it waits :data:`RESET_RETRY_PERIOD` instead."""

RESET_RETRY_PERIOD = 5.0
"""Seconds before ``plant/reset`` is sent again (see :data:`REQUEST_RETRY_PERIOD`)."""

_TASK_PARAMETERS = list(task_config.PARAMETERS)


class WorkerClient:
    """
    Client of one worker graph under ``namespace`` ('' for the root namespace).

    Parameters
    ----------
    node : rclpy.node.Node
        The caller's node; the client adds its clients and subscriptions to it.
    namespace : str
        The worker's namespace, e.g. '/w0'.
    executor : rclpy.executors.Executor, optional
        Used by the blocking wrappers; one is made for the node when omitted
        (only if the node is not spun elsewhere).

    """

    def __init__(self, node, namespace='', *, executor=None):
        self.node = node
        self.namespace = names.namespace_name(namespace)
        self._executor = executor
        ns = self.namespace
        before = list(node.clients)
        self.controller_parameters = NodeParameters(
            node, names.stream_topic(ns, names.PD_CONTROLLER))
        self.publisher_parameters = NodeParameters(
            node, names.stream_topic(ns, names.TRAJECTORY_PUBLISHER))
        self.plant_parameters = NodeParameters(node, names.stream_topic(ns, names.PLANT))
        self._reset = node.create_client(
            Trigger, names.service_name(ns, names.PLANT, names.RESET))
        self._start = node.create_client(
            Trigger, names.service_name(ns, names.TRAJECTORY_PUBLISHER, names.START))
        # Every client made here (the parameter clients' too): destroy() removes them.
        self._clients = [c for c in node.clients if not any(c is b for b in before)]
        self._executed_sub = node.create_subscription(
            JointTrajectory, names.stream_topic(ns, names.EXECUTED_TRAJECTORY),
            self._executed_callback, qos.latched(), raw=True)
        self._status_sub = node.create_subscription(
            DiagnosticStatus, names.stream_topic(ns, names.ROLLOUT_STATUS),
            self._status_callback, qos.status())
        self._executed = {}
        self._terminal = {}
        self._waiting = {}
        self._task = None  # (joints, {task parameter: value}, SampledTrajectory)
        self.last_status = None
        self.last_start_ns = None  # sim time (ns) of the latest rollout this client started
        self.rollout_info = {}  # start_ns -> the plant's terminal status values (str)

    # -- bookkeeping -------------------------------------------------------------------

    def destroy(self):
        """Destroy the clients and subscriptions this client added to the node."""
        for client in self._clients:
            self.node.destroy_client(client)
        self._clients = []
        for sub in (self._executed_sub, self._status_sub):
            self.node.destroy_subscription(sub)

    def _executed_callback(self, data):
        # Kept serialized: record_from_message decodes it with numpy (interface.cdr).
        start_ns = cdr.header_stamp(data)
        self._executed[start_ns] = data
        self._prune(self._executed)
        self._check_waiting(start_ns)

    def _status_callback(self, msg):
        values = {kv.key: kv.value for kv in msg.values}
        self.last_status = msg.message
        if msg.message not in names.TERMINAL:
            return
        try:
            start_ns = int(values.get('start_ns', '-1'))
        except ValueError:
            return
        self._terminal[start_ns] = (msg.message, values.get('reason', ''))
        self.rollout_info[start_ns] = values
        self._prune(self.rollout_info)
        self._prune(self._terminal)
        self._check_waiting(start_ns)

    @staticmethod
    def _prune(store, keep=8):
        while len(store) > keep:
            del store[min(store)]

    def _check_waiting(self, start_ns):
        waiter = self._waiting.get(start_ns)
        if waiter is not None and start_ns in self._executed and start_ns in self._terminal:
            del self._waiting[start_ns]
            if not waiter.done():
                waiter.set_result((self._executed[start_ns], *self._terminal[start_ns]))

    def _finished(self, start_ns):
        """Return a Future of ``(executed_trajectory, status, reason)`` of a rollout."""
        waiter = Future()
        self._waiting[start_ns] = waiter
        self._check_waiting(start_ns)
        return waiter

    def _spawn(self, coroutine):
        """Run ``coroutine`` on the node's executor (else the blocking wrappers'); a Future."""
        return spawn(self.node.executor or self.executor, coroutine)

    # -- services ----------------------------------------------------------------------

    def services_ready(self):
        """Return True when the reset, start and parameter services all answer."""
        return (self._reset.service_is_ready() and self._start.service_is_ready()
                and self.controller_parameters.services_are_ready()
                and self.publisher_parameters.services_are_ready()
                and self.plant_parameters.services_are_ready())

    @staticmethod
    async def _trigger(client, what):
        """Return the Trigger response of ``client``; RolloutError if none comes."""
        response = await client.call_async(Trigger.Request())
        if response is None:
            raise RolloutError(f'{what} did not answer')
        return response

    def reset_async(self):
        """Call ``plant/reset``; a Future of the Trigger response."""
        return self._spawn(self._trigger(self._reset, names.service_name(
            self.namespace, names.PLANT, names.RESET)))

    def start_async(self):
        """Call ``trajectory_publisher/start``; a Future of the Trigger response."""
        return self._spawn(self._trigger(self._start, names.service_name(
            self.namespace, names.TRAJECTORY_PUBLISHER, names.START)))

    def set_parameters_async(self, parameter_client, parameters, what):
        """
        Set parameters through ``parameter_client``; a Future of None.

        It fails with RolloutError naming ``what`` (the node) and the first
        rejected parameter with its reason.
        """
        return self._spawn(_set_parameters([(parameter_client, parameters, what)]))

    def set_gains_async(self, kp, kd, joints=None, *, ki=None, i_clamp_min=None,
                        i_clamp_max=None):
        """
        Set ``gains.<joint>.p/d`` (and ``.i``, ``.i_clamp_min/max``) as DOUBLE parameters.

        Returns a Future of None (an exception naming the rejected gain). The PID
        terms are set only when given (one value per joint).
        """
        joints = list(joints or (self._task[0] if self._task else names.DEFAULT_JOINTS))
        parameters = []
        # The clamps first: a set of parameters is checked as a whole (min <= max).
        for kind, values in (('i_clamp_min', i_clamp_min), ('i_clamp_max', i_clamp_max),
                             ('p', kp), ('i', ki), ('d', kd)):
            if values is None:
                continue
            for index, joint in enumerate(joints):
                parameters.append(Parameter(f'gains.{joint}.{kind}', Parameter.Type.DOUBLE,
                                            float(values[index])))
        return self.set_parameters_async(self.controller_parameters, parameters, 'pd_controller')

    def set_plant_parameters_async(self, values):
        """Set ``{name: value}`` on the plant (sensing, seed, ...); a Future of None."""
        parameters = [Parameter(name, value=value) for name, value in values.items()]
        return self.set_parameters_async(self.plant_parameters, parameters, 'plant')

    def set_task_parameters_async(self, *, start=None, goal=None, initial_positions=None,
                                  t0=None, duration=None, control_period=None):
        """
        Set the task on the trajectory publisher (and plant); a Future of None.

        As in :class:`mjopd_ros.core.rollout.Task`, the plant starts at
        ``start`` unless ``initial_positions`` is given. ``control_period`` is
        set on both nodes.
        """
        publisher, plant = [], []
        for name, value in (('start_positions', start), ('goal_positions', goal)):
            if value is not None:
                publisher.append(Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                           [float(v) for v in value]))
        for name, value in (('t0', t0), ('duration', duration),
                            ('control_period', control_period)):
            if value is not None:
                publisher.append(Parameter(name, Parameter.Type.DOUBLE, float(value)))
        initial = initial_positions if initial_positions is not None else start
        if initial is not None:
            plant.append(Parameter('initial_positions', Parameter.Type.DOUBLE_ARRAY,
                                   [float(v) for v in initial]))
        if control_period is not None:
            plant.append(Parameter('control_period', Parameter.Type.DOUBLE,
                                   float(control_period)))
        self._task = None
        requests = [(self.publisher_parameters, publisher, 'trajectory_publisher'),
                    (self.plant_parameters, plant, 'plant')]
        return self._spawn(_set_parameters([r for r in requests if r[1]]))

    def task_async(self):
        """
        Return a Future of the task: (joints, {parameter: value}, SampledTrajectory).

        Read from the trajectory publisher's parameters once, then cached
        until :meth:`set_task_parameters_async` changes them.
        """
        return self._spawn(self._read_task())

    async def _read_task(self):
        if self._task is not None:
            return self._task
        wanted = ['joints'] + _TASK_PARAMETERS
        response = await self.publisher_parameters.get_parameters(wanted)
        if response is None or len(response.values) != len(wanted):
            raise RolloutError('trajectory_publisher parameters got no answer')
        values = {name: Parameter.from_parameter_msg(ParameterMsg(
            name=name, value=value)).value for name, value in zip(wanted, response.values)}
        joints = list(values.pop('joints'))
        trajectory = task_config.plan_from_values(values, len(joints))
        self._task = (joints, values, trajectory)
        return self._task

    # -- rollouts ----------------------------------------------------------------------

    def rollout_async(self, kp=None, kd=None, *, timeout=60.0, reset=True, pid=None):
        """
        Run one rollout: (set gains), reset, start, wait for its data.

        Parameters
        ----------
        kp, kd : sequence of float, optional
            Gains to set first (both or neither).
        timeout : float
            Wall seconds for the whole rollout.
        reset : bool
            Call ``plant/reset`` first (the plant returns to its initial positions).
        pid : dict, optional
            ``ki``, ``i_clamp_min``, ``i_clamp_max`` set with the gains (as
            :meth:`set_gains_async` takes them).

        Returns
        -------
        rclpy.task.Future
            Resolves to a RolloutRecord ('completed', 'diverged', or 'failed'
            with the plant's reason) or fails with RolloutError.

        """
        rollout = _Rollout(self, timeout)
        return self._spawn(rollout.run(kp, kd, reset, pid))

    # -- blocking wrappers -------------------------------------------------------------

    @property
    def executor(self):
        """Return the executor the blocking wrappers spin (made on first use)."""
        if self._executor is None:
            self._executor = SingleThreadedExecutor(context=self.node.context)
            self._executor.add_node(self.node)
        return self._executor

    def wait(self, future, timeout=None):
        """Spin until ``future`` is done; return its result (raise its exception)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not future.done():
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                raise RolloutError(f'no answer within {timeout} s')
            self.executor.spin_once(timeout_sec=0.1 if remaining is None
                                    else min(0.1, remaining))
        return future.result()

    def wait_for_services(self, timeout=30.0):
        """Block until every service of the worker answers; False on timeout."""
        deadline = time.monotonic() + timeout
        while not self.services_ready():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def rollout(self, kp=None, kd=None, *, timeout=60.0, reset=True):
        """Blocking :meth:`rollout_async`; return the RolloutRecord."""
        return self.wait(self.rollout_async(kp, kd, timeout=timeout, reset=reset),
                         timeout + 5.0)

    def set_gains(self, kp, kd, timeout=10.0, **pid):
        """Blocking :meth:`set_gains_async` (``ki``, ``i_clamp_min``, ``i_clamp_max``)."""
        return self.wait(self.set_gains_async(kp, kd, **pid), timeout)

    def set_plant_parameters(self, values, timeout=10.0):
        """Blocking :meth:`set_plant_parameters_async`."""
        return self.wait(self.set_plant_parameters_async(values), timeout)

    def set_task_parameters(self, timeout=10.0, **task):
        """Blocking :meth:`set_task_parameters_async` (same keyword arguments)."""
        return self.wait(self.set_task_parameters_async(**task), timeout)

    def reset(self, timeout=10.0):
        """Blocking :meth:`reset_async`; return the Trigger response."""
        return self.wait(self.reset_async(), timeout)

    def start(self, timeout=10.0):
        """Blocking :meth:`start_async`; return the Trigger response."""
        return self.wait(self.start_async(), timeout)


async def _set_parameters(requests):
    """Send every ``(parameter client, parameters, what)`` at once; check every answer."""
    sent = [(client.set_parameters(parameters), parameters, what)
            for client, parameters, what in requests]
    for future, parameters, what in sent:
        response = await future
        if response is None:
            raise RolloutError(f'setting {what} parameters got no answer')
        for parameter, outcome in zip(parameters, response.results):
            if not outcome.successful:
                raise RolloutError(f'{what} rejected {parameter.name}: {outcome.reason}')


def _fetched(future):
    """Mark the exception of an abandoned step as seen (rclpy prints unseen ones)."""
    future.exception()


class _Rollout:
    """
    One rollout of a :class:`WorkerClient`, step by step (:meth:`WorkerClient.rollout_async`).

    Every step awaits rclpy futures through :meth:`until`, which fails with
    RolloutError once the rollout's ``timeout`` (wall seconds, counted from its
    creation) is over; the timers it made are destroyed when it ends.
    """

    def __init__(self, client, timeout):
        self.client = client
        self.timeout = timeout
        self.deadline = time.monotonic() + timeout
        self.timers = TimerFutures(client.node)
        self.expired = self.timers.after(timeout)

    async def run(self, kp, kd, reset, pid):
        """Run the rollout: (set gains), reset, start, wait for its data; its record."""
        client = self.client
        try:
            # A request sent before its service is discovered is lost: wait for them.
            while not client.services_ready():
                await self.until(self.timers.after(START_RETRY_PERIOD))
            joints, _, trajectory = await self.answer(client.task_async)
            await self.gains_and_reset(kp, kd, joints, pid, reset)
            start_ns = await self.start(trajectory)
            data, status, reason = await self.until(client._finished(start_ns))
        finally:
            self.timers.destroy()
        if status == names.ABORTED:
            status, reason = core_rollout.FAILED, f'aborted: {reason}'
        return record_from_message(data, trajectory, joints, status, reason)

    async def until(self, future):
        """Return the result of ``future``; RolloutError if the rollout's time runs out first."""
        await first_of(future, self.expired)
        if not future.done():
            raise RolloutError(f'{self.client.namespace or "/"}: rollout timed out after '
                               f'{self.timeout} s')
        return future.result()

    async def answer(self, make, period=REQUEST_RETRY_PERIOD):
        """
        Return the first answer to ``make()`` (a Future), sent again every ``period`` s.

        See :data:`REQUEST_RETRY_PERIOD`; later answers are ignored.
        """
        sent = []
        while True:
            sent.append(make())
            again = self.timers.after(period)
            await self.until(first_of(*sent, again))
            self.timers.cancel(again)
            answered = next((future for future in sent if future.done()), None)
            if answered is not None:
                return answered.result()

    async def gains_and_reset(self, kp, kd, joints, pid, reset):
        """Set the gains (controller) and reset the plant: both at once, both answered."""
        client = self.client
        steps = []
        if kp is not None:
            steps.append(client._spawn(self.answer(partial(
                client.set_gains_async, kp, kd, joints, **(pid or {})))))
        if reset:
            steps.append(client._spawn(self.answer(client.reset_async, RESET_RETRY_PERIOD)))
        try:
            answers = [await self.until(step) for step in steps]
        finally:
            for step in steps:
                step.add_done_callback(_fetched)
        if reset and not answers[-1].success:
            raise RolloutError(f'plant/reset refused: {answers[-1].message}')

    async def start(self, trajectory):
        """Start the rollout (again while the publisher is busy); return its start stamp."""
        client = self.client
        while True:
            # Nothing kept so far belongs to the rollout this start begins: a worker that was
            # restarted counts its sim time from 0 again, so an old record can carry the
            # stamp the new rollout gets.
            client._executed.clear()
            client._terminal.clear()
            response = await self.answer(client.start_async)
            if response.success:
                break
            if not any(text in response.message for text in _RETRYABLE) \
                    or time.monotonic() >= self.deadline:
                raise RolloutError(f'trajectory_publisher/start refused: {response.message}')
            await self.until(self.timers.after(START_RETRY_PERIOD))
        parsed = names.parse_start_message(response.message)
        if parsed is None:
            raise RolloutError(f'cannot parse the start answer {response.message!r}')
        start_ns, samples = parsed
        client.last_start_ns = start_ns
        if samples != trajectory.n_samples:
            raise RolloutError(f'the publisher planned {samples} samples, its parameters '
                               f'give {trajectory.n_samples} (changed behind the client?)')
        return start_ns

"""
Process bring-up of worker graphs (``mjopd sim``) without ``ros2 launch``.

:class:`GraphBringup` starts every node of every worker as its own process
(``python -m mjopd_ros.nodes.<node> --ros-args ...``), or with ``compose`` each
worker's three nodes in one process (``python -m mjopd_ros.nodes.worker``, the
default of ``mjopd sim``, ``tune`` and ``demo``): one worker lives in the
root namespace with ``/clock``; N > 1 workers live under ``/w0`` .. ``/w{N-1}``,
each with its own clock (``-r /clock:=/wI/clock``); with a ``prefix`` (``mjopd sim
--prefix hostA``) under ``/hostA`` or ``/hostA/w0`` .., clock ``<namespace>/clock``.
It waits until every node answers its services and the worker topics are
connected, reports children that die, restarts them when asked to (``respawn``,
as ``mjopd sim`` does), and stops them all (SIGINT, then SIGTERM, then SIGKILL).
Every child gets ``MJOPD_PARENT_PID`` so that it dies with its starter
(:mod:`mjopd_ros.ros.lifetime`). The command line is :mod:`mjopd_ros.cli.sim`.
"""

import os
import signal
import subprocess
import sys
import threading
import time

from mjopd_ros.graph.processes import child_environment
from mjopd_ros.graph.processes import default_params_file
from mjopd_ros.graph.processes import describe_status
from mjopd_ros.graph.processes import node_command
from mjopd_ros.graph.processes import node_processes  # noqa: F401 - used by the tests
from mjopd_ros.graph.processes import PACKAGE_ROOT  # noqa: F401
from mjopd_ros.graph.processes import robot_params_text
from mjopd_ros.graph.processes import worker_namespaces
from mjopd_ros.interface import names
from mjopd_ros.ros.lifetime import PARENT_PID_VARIABLE

NODES = names.WORKER_NODES
"""The node modules of one worker graph (mjopd_ros.nodes.<name>)."""

_TOPICS = {  # topic: (publishers, subscribers) at least, per worker
    names.JOINT_STATES: (1, 1), names.JOINT_COMMANDS: (1, 1),
    names.DESIRED_JOINT_STATES: (1, 1), names.PLANNED_TRAJECTORY: (1, 1),
    names.ROLLOUT_STATUS: (1, 2),  # the trajectory publisher and wait_ready's own client
}


class BringupError(RuntimeError):
    """The graph did not come up (a child died or it was not ready in time)."""


class GraphBringup:
    """
    Start, watch and stop the node processes of ``workers`` worker graphs.

    Parameters
    ----------
    workers : int
        Number of worker graphs.
    params_file : str, optional
        Parameters file for every node (default: :func:`default_params_file`;
        pass '' for none).
    free_running : bool
        Start the graphs free-running instead of lock-step.
    env : dict, optional
        Environment of the children (default os.environ; ROS_DOMAIN_ID and
        the rest are inherited, and the package root is put on PYTHONPATH).
    stdout, stderr : optional
        Where the children's output goes (``subprocess.Popen`` arguments;
        inherited by default).
    respawn : bool
        Let :meth:`supervise` restart a child that exits, ``respawn_delay``
        seconds later (like ``respawn=True`` of a launch file's Node). A
        restarted child that exits within :data:`CRASH_LOOP_SECONDS` of its
        restart :data:`CRASH_LOOP_LIMIT` times in a row is not restarted again.
    respawn_delay : float
        Seconds between a child's exit and its restart.
    report : callable, optional
        Called with one line for every exit and restart :meth:`supervise`
        sees (default: print to stderr).
    prefix : str
        Namespace of the workers (:func:`worker_namespaces`; default none).
    compose : bool
        One process per worker (:mod:`mjopd_ros.nodes.worker`, child name
        ``<namespace>/worker``) instead of one per node: the same nodes, topics
        and services, several times faster per control step.
    node_parameters : dict, optional
        Parameters set on every node of every worker (``robot``, ``robot_description``,
        ``sensing.*``), through a parameters file written for the run. With a robot
        other than the paper arm, ``params_file`` defaults to none (config/sim.yaml is
        the paper arm's).

    """

    CRASH_LOOP_SECONDS = 10.0
    """A restarted child that exits this soon after its restart counts towards a crash loop."""

    CRASH_LOOP_LIMIT = 3
    """Exits in a row, each soon after the start, after which a child stays down."""

    def __init__(self, workers=1, params_file=None, free_running=False, env=None, *,
                 stdout=None, stderr=None, respawn=False, respawn_delay=1.0, report=None,
                 prefix='', compose=False, node_parameters=None):
        self.namespaces = worker_namespaces(int(workers), prefix)
        self.workers = len(self.namespaces)
        node_parameters = dict(node_parameters or {})
        other_robot = node_parameters.get('robot', '') not in ('', 'paper_2dof') \
            or bool(node_parameters.get('robot_description'))
        if params_file is None:
            params_file = '' if other_robot else default_params_file()
        self.params_file = params_file
        self._extra_files = []
        if node_parameters:
            import tempfile

            handle, path = tempfile.mkstemp(prefix='mjopd-nodes-', suffix='.yaml')
            with os.fdopen(handle, 'w') as f:
                f.write(robot_params_text(node_parameters))
            self._extra_files.append(path)
        self.free_running = bool(free_running)
        self.compose = bool(compose)
        self.env = child_environment(env)
        self._stdout = stdout
        self._stderr = stderr
        self.children = {}  # fully qualified node (or <namespace>/worker) name -> Popen
        self._reported = set()
        self.respawn = bool(respawn)
        self.respawn_delay = float(respawn_delay)
        self.restarts = {}  # fully qualified node name -> times restarted
        self._report = report or (lambda line: print(line, file=sys.stderr, flush=True))
        self._started_at = {}  # name -> monotonic time of the latest start
        self._quick_exits = {}  # name -> exits in a row soon after the start
        self._due = {}  # name -> monotonic time of the scheduled restart
        self._lock = threading.RLock()
        self._stopping = False
        self._supervisor = None

    def __enter__(self):
        """Start the graph (see :meth:`start`)."""
        return self.start() or self

    def __exit__(self, *exc):
        """Stop the graph (see :meth:`stop`)."""
        self.stop()

    @property
    def node_names(self):
        """Return the fully qualified names of every node of the graph."""
        return [f'{ns}/{node}' for ns in self.namespaces for node in NODES]

    def start(self):
        """Start every node process (returns at once; see :meth:`wait_ready`)."""
        if self.children:
            raise BringupError('the graph is already started')
        for ns in self.namespaces:
            for node in (names.WORKER,) if self.compose else NODES:
                self._spawn(ns, node)

    def _spawn(self, ns, node):
        argv = node_command(node, ns, params_file=self.params_file,
                            free_running=self.free_running,
                            extra_params_files=self._extra_files)
        env = dict(self.env)
        env[PARENT_PID_VARIABLE] = str(os.getpid())
        name = f'{ns}/{node}'
        self.children[name] = subprocess.Popen(
            argv, env=env, stdin=subprocess.DEVNULL, stdout=self._stdout, stderr=self._stderr)
        self._started_at[name] = time.monotonic()
        self._reported.discard(name)
        return self.children[name]

    def poll(self):
        """Return [(name, status)] of children that exited since the last call."""
        exited = []
        with self._lock:
            for name, process in self.children.items():
                code = process.poll()
                if code is not None and name not in self._reported:
                    self._reported.add(name)
                    exited.append((name, code))
        return exited

    def restart(self, name):
        """
        Start the node ``name`` (e.g. '/w0/plant') again after it exited.

        Returns
        -------
        subprocess.Popen
            The new process.

        Raises
        ------
        BringupError
            If ``name`` is not a node of the graph, or it is still running.

        """
        with self._lock:
            process = self.children.get(name)
            if process is None:
                raise BringupError(f'{name} is not a node of this graph '
                                   f'(nodes: {", ".join(self.children)})')
            if process.poll() is None:
                raise BringupError(f'{name} is still running (pid {process.pid})')
            ns, node = name.rsplit('/', 1)
            self.restarts[name] = self.restarts.get(name, 0) + 1
            return self._spawn(ns, node)

    def supervise(self):
        """
        Report children that exited and, with ``respawn``, restart them when due.

        Call it periodically (``mjopd sim`` does, every 0.2 s), or let
        :meth:`start_supervisor` do it in a thread.

        Returns
        -------
        list of str
            The lines reported by this call.

        """
        lines = []
        with self._lock:
            if self._stopping:
                return lines
            now = time.monotonic()
            for name, code in self.poll():
                line = f'{name} exited with status {describe_status(code)}'
                quick = name in self.restarts and \
                    now - self._started_at.get(name, now) < self.CRASH_LOOP_SECONDS
                self._quick_exits[name] = self._quick_exits.get(name, 0) + 1 if quick else 0
                if not self.respawn:
                    pass
                elif self._quick_exits[name] >= self.CRASH_LOOP_LIMIT:
                    line += (f'; not restarting it: it exited {self._quick_exits[name]} times '
                             f'in a row within {self.CRASH_LOOP_SECONDS:g} s of its restart')
                else:
                    self._due[name] = now + self.respawn_delay
                    line += f'; restarting it in {self.respawn_delay:g} s'
                lines.append(line)
            for name, due in sorted(self._due.items()):
                if due <= now:
                    del self._due[name]
                    process = self.restart(name)
                    lines.append(f'{name} restarted (pid {process.pid}, restart '
                                 f'{self.restarts[name]})')
        for line in lines:
            self._report(line)
        return lines

    def start_supervisor(self, interval=0.2):
        """Call :meth:`supervise` every ``interval`` seconds in a thread until :meth:`stop`."""
        if self._supervisor is not None:
            return

        def loop():
            while not self._stopping:
                self.supervise()
                time.sleep(interval)

        self._supervisor = threading.Thread(target=loop, name='mjopd-supervisor', daemon=True)
        self._supervisor.start()

    def _check_alive(self):
        for name, process in self.children.items():
            code = process.poll()
            if code is not None:
                self._reported.add(name)
                raise BringupError(f'{name} exited with status {code}')

    def wait_ready(self, timeout=60.0, cancel=None):
        """
        Block until every node answers and the worker topics are connected.

        It looks in the children's domain (``ROS_DOMAIN_ID`` of ``env``).

        Parameters
        ----------
        timeout : float
            Seconds to wait.
        cancel : callable, optional
            Polled while waiting; a true result aborts the wait (returns False).

        Returns
        -------
        bool
            True when ready, False when cancelled.

        Raises
        ------
        BringupError
            A child exited, or the graph was not ready within ``timeout``.

        """
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        from mjopd_ros.client.worker import WorkerClient
        from mjopd_ros.ros.runner import rclpy_init

        context = rclpy.Context()
        domain = self.env.get('ROS_DOMAIN_ID', '').strip()
        with rclpy_init(context=context, domain_id=int(domain) if domain.isdigit() else None,
                        signal_handler_options=SignalHandlerOptions.NO):
            node = Node('mjopd_bringup', context=context,
                        enable_rosout=False, start_parameter_services=False)
            clients = [WorkerClient(node, ns) for ns in self.namespaces]
            deadline = time.monotonic() + timeout
            try:
                return self._poll_ready(node, clients, deadline, timeout, cancel)
            finally:
                for client in clients:
                    client.destroy()
                clients[0].executor.shutdown()
                node.destroy_node()

    def _poll_ready(self, node, clients, deadline, timeout, cancel):
        """Spin until every worker answers and its topics connect; as :meth:`wait_ready`."""
        executor = clients[0].executor
        missing = 'services'
        pending = list(zip(self.namespaces, clients))
        while pending:
            self._check_alive()
            if cancel is not None and cancel():
                return False
            if time.monotonic() > deadline:
                raise BringupError(f'graph not ready after {timeout} s: waiting for '
                                   f'{missing}')
            executor.spin_once(timeout_sec=0.05)
            ns, client = pending[0]
            if not client.services_ready():
                missing = f'{ns or "/"} services'
                continue
            if not self._answers(client, executor, deadline):
                missing = f'{ns or "/"} parameter services'
                continue
            unconnected = self._unconnected_topics(node, ns)
            if unconnected:
                missing = f'topics {unconnected}'
                continue
            pending.pop(0)
        return True

    ANSWER_TIMEOUT = 2.0
    """Seconds one round of parameter requests may take before it is sent again (a request
    to a node of the same name that just died, still discovered, is never answered)."""

    @classmethod
    def _answers(cls, client, executor, deadline):
        futures = [parameters.get_parameters(['use_sim_time']) for parameters in
                   (client.plant_parameters, client.controller_parameters,
                    client.publisher_parameters)]
        give_up = min(deadline, time.monotonic() + cls.ANSWER_TIMEOUT)
        while not all(f.done() for f in futures) and time.monotonic() < give_up:
            executor.spin_once(timeout_sec=0.05)
        return all(f.done() and f.result() is not None for f in futures)

    def _unconnected_topics(self, node, ns):
        missing = []
        for topic, (publishers, subscribers) in _TOPICS.items():
            name = f'{ns}/{topic}'
            if node.count_publishers(name) < publishers \
                    or node.count_subscribers(name) < subscribers:
                missing.append(name)
        return missing

    def ready_line(self):
        """Return the one-line ready report."""
        names = ', '.join(ns or '/' for ns in self.namespaces)
        mode = ', free-running' if self.free_running else ''
        plural = 's' if self.workers != 1 else ''
        count = len(self.children)
        processes = f' in {count} process{"es" if count != 1 else ""}' if self.compose else ''
        return (f'ready: {self.workers} worker{plural} ({names}), '
                f'{len(self.node_names)} nodes{processes}{mode}')

    def stop(self, timeout=5.0):
        """
        Stop every child: SIGINT, then SIGTERM, then SIGKILL, each after ``timeout``.

        Returns
        -------
        dict
            {name: exit status} of every child.

        """
        with self._lock:
            self._stopping = True
            self._due.clear()
        if self._supervisor is not None and self._supervisor is not threading.current_thread():
            self._supervisor.join()
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [p for p in self.children.values() if p.poll() is None]
            if not running:
                break
            for process in running:
                try:
                    process.send_signal(sig)
                except OSError:
                    pass
            deadline = time.monotonic() + timeout
            for process in running:
                try:
                    process.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        codes = {}
        for name, process in self.children.items():
            codes[name] = process.wait()
        for path in self._extra_files:
            try:
                os.unlink(path)
            except OSError:
                pass
        self._extra_files = []
        return codes

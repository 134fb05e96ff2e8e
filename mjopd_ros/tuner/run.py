"""
Running the tuner node in this process: :func:`run_tuner`, :func:`run_with_graphs`.

``mjopd tune`` and ``mjopd demo`` call these; ``ros2 run mjopd_ros tuner`` is
:func:`mjopd_ros.nodes.tuner.main`.
"""

from mjopd_ros.config.tuner import override_values
from mjopd_ros.ros.runner import CALLER
from mjopd_ros.ros.runner import run_node
from mjopd_ros.tuner.errors import TunerError
from mjopd_ros.tuner.node import Tuner
from mjopd_ros.tuner.stop import RunStop
from rclpy.parameter import Parameter


def parameter_overrides(values):
    """Return rclpy Parameters for ``{name: value}`` (empty lists are left to the defaults)."""
    return [Parameter(name, value=value) for name, value in override_values(values)]


def worker_parameters(overrides):
    """
    Return the parameters every worker node gets for the tuner's ``robot`` / ``urdf``.

    A shipped robot by name (``robot``); a URDF file as its text (``robot_description``,
    with ``robot`` its file's stem, the name the tuner gives it); nothing for the paper
    arm.

    Raises
    ------
    TunerError
        If the URDF file cannot be read.

    """
    import pathlib

    overrides = overrides or {}
    robot = overrides.get('robot') or ''
    urdf = overrides.get('urdf') or ''
    if urdf:
        try:
            text = pathlib.Path(urdf).read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise TunerError(f'urdf: cannot read {urdf} ({error})') from None
        return {'robot': pathlib.Path(urdf).stem, 'robot_description': text}
    if robot and robot != 'paper_2dof':
        return {'robot': robot}
    return {}


def run_tuner(overrides=None, *, args=None, stop=None, log_level=None):
    """
    Run the tuner node to the end in this process; return ``(exit status, node or None)``.

    The node runs under the one node runner, :func:`mjopd_ros.ros.runner.run_node`
    (its parameter errors, teardown and exit statuses), with the caller's signal
    handling (``stop``) and an unbounded teardown: ``mjopd tune`` and ``mjopd demo``
    go on in this process after it.

    Parameters
    ----------
    overrides : dict, optional
        ``{parameter: value}`` (on top of ``--ros-args`` in ``args``).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``--ros-args ...``).
    stop : RunStop, optional
        Polled for a stop request; the caller installs it as the signal handler.
    log_level : rclpy.logging.LoggingSeverity, optional
        Level of the node's logger.

    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    built = []

    def build():
        node = Tuner(stop=stop, context=context,
                     parameter_overrides=parameter_overrides(overrides or {}),
                     use_global_arguments=args is not None)
        built.append(node)
        if log_level is not None:
            node.get_logger().set_level(log_level)
        return node

    def work(node, _stop, _executor):
        executor = SingleThreadedExecutor(context=context)
        try:
            executor.add_node(node)
            job = executor.create_task(node.run)
            try:
                executor.spin_until_future_complete(job)
            except (KeyboardInterrupt, ExternalShutdownException):
                node.close_bag('interrupted', 'interrupted (forced)')
                node.exit_status = 0
            if job.done():
                job.result()  # A bug in the job surfaces here.
            return 0 if node.exit_status is None else node.exit_status
        finally:
            executor.shutdown(timeout_sec=1.0)

    status = run_node(Tuner, [] if args is None else args, build=build, work=work,
                      signals=CALLER, context=context, teardown_timeout=None)
    return status, (built[0] if built else None)


def run_with_graphs(overrides=None, *, workers=2, params_file=None, stop=None, log=None,
                    log_level=None, ready_timeout=120.0, compose=True):
    """
    Bring up ``workers`` worker graphs, run the tuner on them, stop them; as :func:`run_tuner`.

    A node that dies during the run is reported on stderr and restarted (as
    ``mjopd sim`` does); the tuner retries its rollout on another worker.

    Parameters
    ----------
    overrides : dict, optional
        Tuner parameters (``workers`` and ``backend`` are set here).
    workers : int
        Worker graphs to start (:class:`mjopd_ros.graph.bringup.GraphBringup`, as ``mjopd sim``).
    params_file : str, optional
        Parameters file of the worker nodes (default config/sim.yaml).
    stop : RunStop, optional
        Polled during the bring-up and the run (the caller installs it).
    log : file, optional
        Where the node processes' output goes (default: inherited).
    log_level : rclpy.logging.LoggingSeverity, optional
        Level of the tuner's logger.
    ready_timeout : float
        Seconds for the graphs to come up.
    compose : bool
        One process per worker (default) instead of one per node.

    Raises
    ------
    TunerError
        If the graphs do not come up.

    """
    from mjopd_ros.graph.bringup import BringupError, GraphBringup

    stop = RunStop() if stop is None else stop
    bringup = GraphBringup(workers, params_file, stdout=log, stderr=log, respawn=True,
                           compose=compose, node_parameters=worker_parameters(overrides))
    try:
        bringup.start()
        try:
            if not bringup.wait_ready(ready_timeout, cancel=lambda: stop.reason is not None):
                return 0, None
        except BringupError as error:
            raise TunerError(f'worker graphs: {error}') from None
        bringup.start_supervisor()  # Restarts a node that dies, as mjopd sim does.
        overrides = dict(overrides or {}, workers=list(bringup.namespaces), backend='graph')
        return run_tuner(overrides, stop=stop, log_level=log_level)
    finally:
        bringup.stop()

"""
The one ``main`` of every node process: init rclpy, build the node, run it, tear down.

:func:`run_node` gives each node a 3-line ``main`` and turns a bad parameters
file or parameter into one line on stderr and exit status 1. Inside, it is the
``main`` of ros2/demos (``try: with rclpy.init(args=args): ... except
(KeyboardInterrupt, ExternalShutdownException)``): :func:`rclpy_init` is
``rclpy.init`` as a context manager, which rclpy returns from Kilted on
(``rclpy.InitContextManager``) and Jazzy's does not (its ``init`` returns None);
:func:`init_rclpy` checks the ``--params-file`` arguments before it.
"""

import sys

from mjopd_ros.ros import shutdown
from mjopd_ros.ros.parameters import bad_parameter_errors
from mjopd_ros.ros.parameters import describe_bad_parameter

STOP = 'stop'
"""Signals: :class:`~mjopd_ros.ros.shutdown.StopRequest` (rclpy gets no handlers)."""

RCLPY = 'rclpy'
"""Signals: rclpy's own handlers (a SIGINT raises KeyboardInterrupt: exit status 0)."""

CALLER = 'caller'
"""Signals: the caller's own handlers (rclpy gets none)."""


def params_file_problem(args):
    """
    Return one line on the first ``--params-file`` in ``args`` that ROS cannot read, or None.

    ``args`` are the node's command-line arguments (``sys.argv`` if None).
    The files are checked with :func:`mjopd_ros.params.files.check_params_file`
    for the layout and values rcl can read (a mapping of node names to
    ``ros__parameters``, no mixed lists, no missing values), so a bad file
    gives one line naming the key instead of rcl's parse error.
    """
    from mjopd_ros.params import files as params_file

    for path in params_file.ros_args_params_files(sys.argv if args is None else args):
        try:
            params_file.check_params_file(path, nodes=())
        except params_file.ParamsFileError as error:
            return str(error)
    return None


class CannotStart(Exception):
    """A parameters file or the ROS arguments are bad: the message is one line."""


class _InitContext:
    """What :func:`rclpy_init` returns on Jazzy: shut the context down at the exit."""

    def __init__(self, context):
        self.context = context

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        import rclpy
        rclpy.try_shutdown(context=self.context)
        return False


def rclpy_init(*, args=None, context=None, domain_id=None, signal_handler_options=None):
    """
    Call ``rclpy.init`` and return a context manager that shuts the context down at its exit.

    ``with rclpy_init(args=args):`` is ros2/demos' ``with rclpy.init(args=args):``:
    rclpy from Kilted on returns such a manager (``rclpy.InitContextManager``,
    returned here as is); Jazzy's ``rclpy.init`` returns None, so the exit runs
    ``rclpy.try_shutdown(context=context)``, what rclpy's manager does. The
    arguments are ``rclpy.init``'s (a ``context`` of None: rclpy's global one).
    Once Jazzy is no longer supported, callers may write ``rclpy.init`` instead.
    """
    import rclpy

    manager = rclpy.init(args=args, context=context, domain_id=domain_id,
                         signal_handler_options=signal_handler_options)
    return manager if hasattr(manager, '__exit__') else _InitContext(context)


def init_rclpy(prog, args, **kwargs):
    """
    Check the ``--params-file`` arguments, then return ``rclpy_init(args=args, **kwargs)``.

    Raises
    ------
    CannotStart
        With one line ``prog: cannot start: ...`` if a parameters file or the
        ROS arguments are bad (rclpy is then not initialized).

    """
    problem = params_file_problem(args)
    if problem is not None:
        raise CannotStart(f'{prog}: cannot start: {problem}')
    try:
        return rclpy_init(args=args, **kwargs)
    except Exception as error:  # noqa: B902 - bad --ros-args: one line, no traceback
        raise CannotStart(f'{prog}: cannot start: {error}'.splitlines()[0]) from None


def _spin(node, stop, executor):
    shutdown.spin(node, stop, executor)


def _signal_options(signals, stop):
    """
    Return the ``signal_handler_options`` for ``rclpy.init`` ({} or one entry).

    :data:`STOP` installs ``stop`` as the SIGINT/SIGTERM handler (from the main
    thread only: elsewhere Python cannot take the signals, rclpy's handlers
    then); :data:`STOP` and :data:`CALLER` give rclpy none.
    """
    from rclpy.signals import SignalHandlerOptions

    if signals == CALLER or (signals == STOP and stop.install()):
        return {'signal_handler_options': SignalHandlerOptions.NO}
    return {}


class _Teardown:
    """
    Bound the teardown (nodes destroyed, then rclpy shut down) by an :class:`ExitDeadline`.

    :meth:`start` arms it with the exit status once the work is over; leaving
    the ``with`` block, after the rclpy context's own exit, cancels it.
    """

    def __init__(self, prog, timeout):
        self.prog = prog
        self.timeout = timeout
        self.deadline = None

    def start(self, status):
        # Bounded: the middleware can hang in the teardown (see shutdown.ExitDeadline).
        if self.timeout is not None:
            self.deadline = shutdown.ExitDeadline(
                self.timeout, status,
                f'{self.prog}: teardown still blocked after {self.timeout:g} s (in the '
                f'middleware), exiting with status {status}')

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.deadline is not None:
            self.deadline.cancel()
        return False


def _run(prog, build, work, stop, executor, errors, teardown):
    """Build the node(s), do the work, destroy them; return the exit status."""
    from rclpy.executors import ExternalShutdownException

    node = None
    status = 1  # Until the node is built and has run.
    try:
        node = build()
        status = work(node, stop, executor)
        status = 0 if status is None else status
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except bad_parameter_errors() as error:
        print(f'{prog}: bad parameter {describe_bad_parameter(error)}', file=sys.stderr)
        status = 1
    except tuple(errors) as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        status = next(code for kind, code in errors.items() if isinstance(error, kind))
    except Exception:  # noqa: B902 - whatever a forced stop cut short
        if not stop.forced:
            raise
        status = 0  # A second signal interrupted a callback: its error is part of the stop.
    finally:
        teardown.start(status)
        for each in reversed(node if isinstance(node, list) else [node]):
            if each is not None:
                each.destroy_node()
    return status


def run_node(node_class, args=None, *, executor=None, prog=None, build=None, work=None,
             errors=None, signals=STOP, context=None,
             teardown_timeout=shutdown.TEARDOWN_TIMEOUT):
    """
    Init rclpy, build and run one node, shut down; return the exit status.

    By default the node spins until SIGINT or SIGTERM: status 0. The signals
    are handled in Python by :mod:`mjopd_ros.ros.shutdown` (rclpy gets
    ``SignalHandlerOptions.NO``: its native handler thread races the
    teardown), and the handlers stay installed until the process exits; a
    teardown stuck in the middleware ends the process with the same status
    after ``teardown_timeout`` seconds. A bad parameters file
    (:func:`init_rclpy`) or a bad parameter while building the node
    (:func:`~mjopd_ros.ros.parameters.bad_parameter_errors`) prints one line
    ``PROG: bad parameter NAME: ...`` on stderr: status 1.

    Parameters
    ----------
    node_class : type or None
        The node's class; its ``NODE_NAME`` names the process in messages
        (None: give ``prog`` and ``build``).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``sys.argv`` if None).
    executor : rclpy.executors.Executor, optional
        Passed to ``work``; the default work spins the node with it (default:
        one of its own).
    prog : str, optional
        The name in messages (default ``node_class.NODE_NAME``).
    build : callable, optional
        ``build()`` returns the node (default ``node_class()``), e.g. with
        parameter overrides or a context; or a list of nodes of one process
        (built in order, destroyed in reverse, spun together).
    work : callable, optional
        ``work(node, stop, executor)`` does what the process is for and
        returns its exit status (None: 0); ``stop`` is the
        :class:`~mjopd_ros.ros.shutdown.StopRequest` (true once a signal
        came, with ``signals`` :data:`STOP`). Default: spin the node until
        ``stop`` or the context's shutdown.
    errors : dict, optional
        ``{exception type: exit status}``: such an exception of ``build`` or
        ``work`` prints one line ``PROG: error: ...`` on stderr.
    signals : str
        :data:`STOP` (default), :data:`RCLPY` (rclpy's own handlers: for
        work that does not spin, a SIGINT ends it with KeyboardInterrupt,
        status 0) or :data:`CALLER` (the caller installed its own; rclpy
        gets none).
    context : rclpy.Context, optional
        The context to init and shut down (default: rclpy's global one).
    teardown_timeout : float or None
        Bound (s) of the teardown; None: unbounded.

    """
    from mjopd_ros.ros.lifetime import die_with_parent

    prog = node_class.NODE_NAME if prog is None else prog
    build = node_class if build is None else build
    work = _spin if work is None else work
    stop = shutdown.StopRequest()
    options = _signal_options(signals, stop)
    die_with_parent()
    try:
        # The teardown's bound is cancelled after the rclpy context's exit (its shutdown).
        with _Teardown(prog, teardown_timeout) as teardown, \
                init_rclpy(prog, args, context=context, **options):
            return _run(prog, build, work, stop, executor, dict(errors or {}), teardown)
    except CannotStart as error:
        print(error, file=sys.stderr)
        return 1

"""
The one ``main`` of every node process: init rclpy, build the node, run it, tear down.

:func:`run_node` gives each node a 3-line ``main`` (ros2/demos style) and turns
a bad parameters file or parameter into one line on stderr and exit status 1.
:func:`init_rclpy` checks the ``--params-file`` arguments before ``rclpy.init``.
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


def init_rclpy(prog, args, **kwargs):
    """
    Check the ``--params-file`` arguments, then ``rclpy.init(args=args, **kwargs)``.

    Returns
    -------
    bool
        False (after one line ``prog: cannot start: ...`` on stderr) if a
        parameters file or the ROS arguments are bad.

    """
    import rclpy

    problem = params_file_problem(args)
    if problem is not None:
        print(f'{prog}: cannot start: {problem}', file=sys.stderr)
        return False
    try:
        rclpy.init(args=args, **kwargs)
    except Exception as error:  # noqa: B902 - bad --ros-args: one line, no traceback
        print(f'{prog}: cannot start: {error}'.splitlines()[0], file=sys.stderr)
        return False
    return True


def _spin(node, stop, executor):
    shutdown.spin(node, stop, executor)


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
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from mjopd_ros.ros.lifetime import die_with_parent

    prog = node_class.NODE_NAME if prog is None else prog
    build = node_class if build is None else build
    work = _spin if work is None else work
    errors = dict(errors or {})
    stop = shutdown.StopRequest()
    options = None
    if signals == CALLER:
        options = SignalHandlerOptions.NO
    elif signals == STOP and stop.install():
        options = SignalHandlerOptions.NO
    # Outside the main thread Python cannot take the signals: rclpy's handlers then.
    die_with_parent()
    init = {} if context is None else {'context': context}
    if options is not None:
        init['signal_handler_options'] = options
    if not init_rclpy(prog, args, **init):
        return 1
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
        # Bounded: the middleware can hang in the teardown (see shutdown.ExitDeadline).
        deadline = None
        if teardown_timeout is not None:
            deadline = shutdown.ExitDeadline(
                teardown_timeout, status,
                f'{prog}: teardown still blocked after {teardown_timeout:g} s (in the '
                f'middleware), exiting with status {status}')
        try:
            for each in reversed(node if isinstance(node, list) else [node]):
                if each is not None:
                    each.destroy_node()
            rclpy.try_shutdown(context=context)
        finally:
            if deadline is not None:
                deadline.cancel()
    return status

"""
Parameter declaration and validation shared by the graph's nodes.

The ``to_*`` validators are pure functions (no rclpy.init needed): each returns
the converted value or raises :class:`ParameterError` whose message names the
parameter. :func:`check_gain_parameters` is the pd_controller's set-parameters
check; :func:`check_overrides` refuses an override the node does not declare.
:func:`run_node` is the common ``main`` (ros2/demos style) that turns a bad
parameters file or parameter into one line on stderr and exit status 1.
"""

import math
import sys

from mjopd_ros.core import gains as core_gains
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.msg import SetParametersResult

DEFAULT_JOINTS = ('joint1', 'joint2')
"""Joint names (base, elbow)."""

BURST_DEPTH = 20001
"""History depth of ``desired_joint_states`` (publisher and subscriber): the most
samples one lock-step rollout may have (20 s at 1 kHz)."""

NS_PER_S = 1_000_000_000

_NUMBER_TYPES = (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)


class ParameterError(ValueError):
    """A node parameter has a bad value; the message starts with its name."""


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def to_float(value, name, *, positive=False, nonnegative=False):
    """
    Return ``value`` as a finite float (integers accepted).

    Raises
    ------
    ParameterError
        If it is not a number, not finite, or violates the sign constraint.

    """
    if not _is_number(value):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'{name} must be finite, got {value}')
    if positive and not value > 0:
        raise ParameterError(f'{name} must be positive, got {value}')
    if nonnegative and value < 0:
        raise ParameterError(f'{name} must be >= 0, got {value}')
    return value


def to_float_list(value, name, size, *, nonnegative=False):
    """Return ``value`` as a list of ``size`` finite floats (integers accepted)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise ParameterError(f'{name} must be a list of {size} numbers, got {value!r}')
    values = list(value)
    if len(values) != size:
        raise ParameterError(f'{name} needs {size} values, got {len(values)}')
    return [to_float(v, name, nonnegative=nonnegative) for v in values]


def to_int(value, name, *, minimum=None):
    """Return ``value`` as an int, at least ``minimum`` when given."""
    if not isinstance(value, int) or isinstance(value, bool):
        raise ParameterError(f'{name} must be an integer, got {value!r}')
    if minimum is not None and value < minimum:
        raise ParameterError(f'{name} must be >= {minimum}, got {value}')
    return value


def to_bool(value, name):
    """Return ``value`` if it is a bool."""
    if not isinstance(value, bool):
        raise ParameterError(f'{name} must be true or false, got {value!r}')
    return value


def to_joints(value, name='joints', size=len(DEFAULT_JOINTS)):
    """Return the joint names: ``size`` distinct non-empty strings."""
    if isinstance(value, str) or not hasattr(value, '__len__'):
        raise ParameterError(f'{name} must be a list of {size} joint names, got {value!r}')
    names = list(value)
    if len(names) != size:
        raise ParameterError(f'{name} needs {size} joint names (the arm has {size} joints), '
                             f'got {len(names)}: {names}')
    for joint in names:
        if not isinstance(joint, str) or not joint:
            raise ParameterError(f'{name} must hold non-empty strings, got {joint!r}')
    if len(set(names)) != size:
        raise ParameterError(f'{name} must be distinct, got {names}')
    return names


def gain_parameter_names(joints):
    """Return {'gains.<joint>.p' or '.d': (joint index, 'p' or 'd')} for the joints."""
    names = {}
    for index, joint in enumerate(joints):
        names[f'gains.{joint}.p'] = (index, 'p')
        names[f'gains.{joint}.d'] = (index, 'd')
    return names


def check_gain_value(parameter_type, value, name):
    """
    Return the gain as a float or raise ParameterError.

    Only INTEGER and DOUBLE parameters are gains; BOOL, strings and arrays
    are rejected before :func:`mjopd_ros.core.gains.check_gain` sees them.
    """
    if parameter_type not in _NUMBER_TYPES:
        raise ParameterError(f'{name} must be an integer or double, got {value!r}')
    try:
        return core_gains.check_gain(value, name)
    except ValueError as error:
        raise ParameterError(str(error)) from None


def check_gain_parameters(parameters, gain_names):
    """
    Check a set of parameters the way pd_controller's set-parameters callback does.

    Parameters
    ----------
    parameters : list of rclpy.parameter.Parameter
        The parameters about to be set.
    gain_names : dict
        From :func:`gain_parameter_names`.

    Returns
    -------
    tuple
        (SetParametersResult, {name: float gain} of the accepted gains).

    """
    accepted = {}
    for parameter in parameters:
        if parameter.name not in gain_names:
            continue
        try:
            accepted[parameter.name] = check_gain_value(
                parameter.type_.value, parameter.value, parameter.name)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error)), {}
    return SetParametersResult(successful=True), accepted


def declare(node, name, default, *, read_only=False, description=''):
    """
    Declare a dynamically typed parameter and return its value.

    Dynamic typing lets ``ros2 param set`` send 5 for a double; the node's
    own validators check the type. Rejections by a set-parameters callback
    become :class:`ParameterError` naming the parameter.
    """
    from rclpy.exceptions import InvalidParameterTypeException
    from rclpy.exceptions import InvalidParameterValueException

    descriptor = ParameterDescriptor(dynamic_typing=True, read_only=read_only,
                                     description=description)
    try:
        return node.declare_parameter(name, default, descriptor).value
    except InvalidParameterValueException as error:
        reason = str(error).split('Reason: ', 1)[-1]
        reason = reason[:-len(f': {name}')] if reason.endswith(f': {name}') else reason
        raise ParameterError(reason if reason.startswith(name) else f'{name}: {reason}') \
            from None
    except InvalidParameterTypeException as error:
        raise ParameterError(f'{name}: {error}') from None


ROS_BUILTIN_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""Parameters rclpy declares on every node."""

QOS_OVERRIDES_PREFIX = 'qos_overrides.'
"""rclpy's QoS override parameters, declared only by entities that opt in."""


def check_overrides(node):
    """
    Raise ParameterError for an override (params file, ``-p``) that ``node`` does not declare.

    Call it once every parameter is declared. Catches a typo like
    ``link.m3`` or ``gains.joint3.p`` (or a joint not in ``joints``), which
    rclpy would otherwise ignore silently. rclpy's own parameters
    (:data:`ROS_BUILTIN_PARAMETERS`) and ``qos_overrides.*`` are always allowed.
    """
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    for name in sorted(overrides):
        if name.startswith(QOS_OVERRIDES_PREFIX) or node.has_parameter(name):
            continue
        known = sorted(n for n in node.get_parameters_by_prefix('')
                       if n not in ROS_BUILTIN_PARAMETERS)
        raise ParameterError(f'{name}: unknown parameter (known: {", ".join(known)})')


def bad_parameter_errors():
    """Return the exception types of a bad parameter: ParameterError and rclpy's own."""
    from rclpy.exceptions import InvalidParameterTypeException
    from rclpy.exceptions import InvalidParameterValueException

    return ParameterError, InvalidParameterTypeException, InvalidParameterValueException


def describe_bad_parameter(error):
    """
    Return one of :func:`bad_parameter_errors` as one line starting with the parameter name.

    rclpy's exceptions (e.g. ``use_sim_time:=5``, raised while the node is
    built) end with the name: it is moved to the front.
    """
    text = ' '.join(str(error).splitlines())
    if isinstance(error, ParameterError) or ': ' not in text:
        return text
    message, name = text.rsplit(': ', 1)
    return f'{name}: {message}'


def params_file_problem(args):
    """
    Return one line on the first ``--params-file`` in ``args`` that ROS cannot read, or None.

    ``args`` are the node's command-line arguments (``sys.argv`` if None).
    The files are checked with :func:`mjopd_ros.params_file.check_params_file`
    for the layout and values rcl can read (a mapping of node names to
    ``ros__parameters``, no mixed lists, no missing values), so a bad file
    gives one line naming the key instead of rcl's parse error.
    """
    from mjopd_ros import params_file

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


def stamp_ns(stamp):
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_stamp(stamp, ns):
    """Write integer nanoseconds into a builtin_interfaces/Time in place."""
    stamp.sec = ns // NS_PER_S
    stamp.nanosec = ns % NS_PER_S


def format_ns(ns):
    """Return integer nanoseconds as seconds with 9 decimals ('3.000000000')."""
    return f'{ns // NS_PER_S}.{ns % NS_PER_S:09d}'


def run_node(node_class, args=None, *, executor=None):
    """
    Init rclpy, build and spin one node, shut down; return the exit status.

    SIGINT and SIGTERM end the spin cleanly: status 0. They are handled in
    Python by :mod:`mjopd_ros.nodes.shutdown` (rclpy gets
    ``SignalHandlerOptions.NO``: its native handler thread races the
    teardown), and the handlers stay installed until the process exits; a
    teardown stuck in the middleware ends the process with the same status
    after :data:`mjopd_ros.nodes.shutdown.TEARDOWN_TIMEOUT` seconds. A
    bad parameters file (:func:`init_rclpy`) or a bad parameter while building
    the node (:func:`bad_parameter_errors`) prints one line naming the key or
    the parameter on stderr: status 1.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from mjopd_ros.nodes import shutdown
    from mjopd_ros.nodes.lifetime import die_with_parent

    stop = shutdown.StopRequest()
    # Outside the main thread Python cannot take the signals: rclpy's handlers then.
    options = SignalHandlerOptions.NO if stop.install() else None
    die_with_parent()
    if not init_rclpy(node_class.NODE_NAME, args, signal_handler_options=options):
        return 1
    node = None
    status = 1  # Until the node is built and has spun.
    try:
        node = node_class()
        shutdown.spin(node, stop, executor)
        status = 0
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except bad_parameter_errors() as error:
        print(f'{node_class.NODE_NAME}: bad parameter {describe_bad_parameter(error)}',
              file=sys.stderr)
    except Exception:  # noqa: B902 - whatever a forced stop cut short
        if not stop.forced:
            raise
        status = 0  # A second signal interrupted a callback: its error is part of the stop.
    finally:
        # Bounded: the middleware can hang in the teardown (see shutdown.ExitDeadline).
        deadline = shutdown.ExitDeadline(
            shutdown.TEARDOWN_TIMEOUT, status,
            f'{node_class.NODE_NAME}: teardown still blocked after '
            f'{shutdown.TEARDOWN_TIMEOUT:g} s (in the middleware), exiting with status {status}')
        try:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            deadline.cancel()
    return status

"""
Declaring a node's parameters and answering its set-parameters callback (rclpy).

:func:`declare` declares a dynamically typed parameter (the node's own
validators in :mod:`mjopd_ros.config` check the type); :func:`check_overrides`
refuses an override the node does not declare; :func:`check_result` and
:func:`check_gain_parameters` turn a validator's verdict into a
``SetParametersResult``.
"""

from mjopd_ros.config import robot as robot_config
from mjopd_ros.config.controller import gain_updates
from mjopd_ros.config.values import ParameterError
from mjopd_ros.config.values import QOS_OVERRIDES_PREFIX
from mjopd_ros.config.values import ROS_BUILTIN_PARAMETERS
from mjopd_ros.config.values import to_joints
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult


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


def declare_robot(node, who):
    """
    Declare the read-only ``robot``, ``robot_description`` and ``joints``; return the robot.

    The joints default to the robot's (the paper arm: ``joint1``, ``joint2``, renamable); given
    ones must be the URDF's (:func:`mjopd_ros.config.robot.check_joints`, naming ``who``).

    Returns
    -------
    tuple
        ``(model, joints)``: the robot model and the checked joint names.

    """
    values = {name: declare(node, name, default, read_only=True)
              for name, default in robot_config.ROBOT_PARAMETERS.items()}
    model = robot_config.node_robot(values['robot'], values['robot_description'])
    given = declare(node, 'joints', list(model.joints), read_only=True)
    size = model.n_joints if robot_config.traits(model).renamable_joints \
        else len(given) if isinstance(given, (list, tuple)) else model.n_joints
    return model, robot_config.check_joints(to_joints(given, size=size), model, who)


def check_overrides(node):
    """
    Raise ParameterError for an override (params file, ``-p``) that ``node`` does not declare.

    Call it once every parameter is declared. Catches a typo like
    ``link.m3`` or ``gains.joint3.p`` (or a joint not in ``joints``), which
    rclpy would otherwise ignore silently. rclpy's own parameters
    (:data:`~mjopd_ros.config.values.ROS_BUILTIN_PARAMETERS`) and
    ``qos_overrides.*`` are always allowed.
    """
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    for name in sorted(overrides):
        if name.startswith(QOS_OVERRIDES_PREFIX) or node.has_parameter(name):
            continue
        known = sorted(n for n in node.get_parameters_by_prefix('')
                       if n not in ROS_BUILTIN_PARAMETERS)
        raise ParameterError(f'{name}: unknown parameter (known: {", ".join(known)})')


def check_result(check, *args):
    """
    Return a SetParametersResult: successful unless ``check(*args)`` raises ParameterError.

    ``check`` None: successful (nothing to check).
    """
    try:
        if check is not None:
            check(*args)
    except ParameterError as error:
        return SetParametersResult(successful=False, reason=str(error))
    return SetParametersResult(successful=True)


def check_gain_parameters(parameters, gain_names, torque_limits=None):
    """
    Check a set of parameters the way pd_controller's set-parameters callback does.

    Parameters
    ----------
    parameters : list of rclpy.parameter.Parameter
        The parameters about to be set.
    gain_names : dict
        From :func:`mjopd_ros.config.controller.gain_parameter_names` (and the other
        ``*_names`` functions there).
    torque_limits : sequence of float, optional
        The joints' torque limits, the bounds of the output clamps.

    Returns
    -------
    tuple
        (SetParametersResult, {name: float gain} of the accepted gains).

    """
    try:
        accepted = gain_updates(((p.name, p.type_.value, p.value) for p in parameters),
                                gain_names, torque_limits)
    except ParameterError as error:
        return SetParametersResult(successful=False, reason=str(error)), {}
    return SetParametersResult(successful=True), accepted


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

"""
The rclpy message classes of the wire, and building a trajectory point and metrics values.

:data:`STREAM_CLASSES` maps every stream of :data:`mjopd_ros.interface.names.STREAMS`
to its message class; :func:`message_class` imports the class of any
``pkg/msg/Type`` name; :func:`metrics_values` builds the evaluator's
``~/metrics_values`` (labels :func:`metrics_labels`, numbers :func:`metrics_pairs`, one
set per joint of the robot).
"""

import importlib

from builtin_interfaces.msg import Duration
from mjopd_ros.core.metrics import UNITS
from mjopd_ros.core.objective import TERMS
from mjopd_ros.interface import cdr
from mjopd_ros.interface.names import NS_PER_S
from mjopd_ros.interface.names import STREAMS
import numpy as np
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint


def message_class(msgtype):
    """Return the rclpy message class of ``pkg/msg/Type``."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


STREAM_CLASSES = {name: message_class(msgtype) for name, msgtype in STREAMS.items()}
"""{stream name: rclpy message class}."""


def trajectory_point(positions, velocities, effort, offset_ns, accelerations=None):
    """Return a JointTrajectoryPoint with time_from_start = offset_ns exactly."""
    point = JointTrajectoryPoint(positions=positions, velocities=velocities)
    if effort is not None:
        point.effort = effort
    if accelerations is not None:
        point.accelerations = accelerations
    point.time_from_start = Duration(sec=offset_ns // NS_PER_S, nanosec=offset_ns % NS_PER_S)
    return point


def metrics_labels(joints):
    """Return the labels of ``~/metrics_values``: rollout fields, then per joint metrics."""
    labels = ['start_ns', 'samples', 'planned', 'level']
    for joint in joints:
        labels += [f'{joint}.{key}' for key in UNITS]
        labels += [f'{joint}.cost.{term}' for term in TERMS]
    return labels


def metrics_pairs(joints, values):
    """
    Return ``[(label, value)]`` of per joint metrics, in the order of :func:`metrics_labels`.

    Parameters
    ----------
    joints : sequence of str
        The joint names, in the order wanted.
    values : dict
        :func:`mjopd_ros.core.metrics.metrics` of a rollout whose record names these
        joints (any number of them).

    Raises
    ------
    ValueError
        If ``values`` lacks one of ``joints`` (naming the joints it has).

    """
    missing = [joint for joint in joints if joint not in values]
    if missing:
        raise ValueError(f'metrics of joints {list(values)} have no joint {missing[0]!r}')
    pairs = []
    for joint in joints:
        per_joint = values[joint]
        pairs += [(f'{joint}.{key}', per_joint[key]) for key in UNITS]
        pairs += [(f'{joint}.cost.{term}', per_joint['cost_terms'][term]) for term in TERMS]
    return pairs


def metrics_values(joints, start_ns, count, planned, level, values):
    """
    Return the ``~/metrics_values`` Float64MultiArray of one evaluated rollout.

    Parameters
    ----------
    joints : sequence of str
        The evaluator's joint names (labels ``<joint>.<metric>``).
    start_ns, count, planned, level : int
        Plan stamp, samples evaluated, samples planned, DiagnosticStatus level.
    values : dict or None
        :func:`mjopd_ros.core.metrics.metrics` of the rollout, keyed by ``joints``
        (None: NaN metrics).

    Returns
    -------
    std_msgs.msg.Float64MultiArray
        ``layout.dim[i].label`` names ``data[i]`` (size 1, stride 1: the dims
        label fields, they are not matrix axes).

    """
    if isinstance(level, bytes):  # rclpy's DiagnosticStatus.OK, ... are bytes.
        level = int.from_bytes(level, 'little')
    labels = metrics_labels(joints)
    numbers = [float(start_ns), float(count), float(planned), float(level)]
    if values is None:
        numbers += [float('nan')] * (len(labels) - len(numbers))
    else:
        numbers += [float(value) for _, value in metrics_pairs(joints, values)]
    msg = Float64MultiArray(data=numbers)
    msg.layout.dim = [MultiArrayDimension(label=label, size=1, stride=1) for label in labels]
    return msg


def executed_arrays(msg):
    """
    Return (joint names, positions, velocities, efforts) of an ``executed_trajectory``.

    ``msg`` is the message or its serialized bytes (decoded with numpy by
    :mod:`mjopd_ros.interface.cdr`; points of irregular sizes the slow way).
    The arrays have one row per point; ValueError if the points' sizes differ
    from the joint count.
    """
    if isinstance(msg, bytes):
        try:
            _, joints, arrays, _ = cdr.trajectory_arrays(
                msg, ('positions', 'velocities', 'effort'))
        except cdr.CdrError:
            msg = deserialize_message(msg, JointTrajectory)
        else:
            count, n = arrays['positions'].shape[0], len(joints)
            if count and not (arrays['positions'].shape[1] == arrays['velocities'].shape[1]
                              == arrays['effort'].shape[1] == n):
                raise ValueError(f'points need {n} positions, velocities and efforts')
            return (joints, *(arrays[name].reshape(count, n)
                              for name in ('positions', 'velocities', 'effort')))
    joints = list(msg.joint_names)
    q = np.empty((len(msg.points), len(joints)))
    qd = np.empty_like(q)
    tau = np.empty_like(q)
    for k, point in enumerate(msg.points):
        q[k] = point.positions
        qd[k] = point.velocities
        tau[k] = point.effort
    return joints, q, qd, tau

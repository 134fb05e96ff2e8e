"""
The rclpy message classes of the wire, and building a trajectory point.

:data:`STREAM_CLASSES` maps every stream of :data:`mjopd_ros.interface.names.STREAMS`
to its message class; :func:`message_class` imports the class of any
``pkg/msg/Type`` name.
"""

import importlib

from builtin_interfaces.msg import Duration
from mjopd_ros.interface.names import NS_PER_S
from mjopd_ros.interface.names import STREAMS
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

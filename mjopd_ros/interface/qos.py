"""
QoS profiles of the worker graph's topics (rclpy).

Every profile is RELIABLE KEEP_LAST (:func:`reliable`); what differs is the
depth and whether late joiners get the history (TRANSIENT_LOCAL).
"""

from mjopd_ros.interface.names import BURST_DEPTH
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

STATE_DEPTH = 10
"""Depth of the per-step topics between plant and controller (``joint_states``
subscribers, ``joint_commands``)."""

CLOCK_DEPTH = 1000
"""Depth of a worker's ``clock`` publisher."""

STATUS_DEPTH = 10
"""Depth of ``rollout_status`` (transient local)."""


def reliable(depth, transient_local=False):
    """Return a RELIABLE KEEP_LAST profile (TRANSIENT_LOCAL when asked)."""
    durability = DurabilityPolicy.TRANSIENT_LOCAL if transient_local \
        else DurabilityPolicy.VOLATILE
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


def step():
    """Return the profile of the per-step topics (depth :data:`STATE_DEPTH`)."""
    return reliable(STATE_DEPTH)


def burst():
    """
    Return the profile that holds a whole rollout (depth :data:`BURST_DEPTH`).

    ``desired_joint_states`` (published at once) and the deep writer history
    of ``joint_states``, so that a slow reliable reader loses no sample.
    """
    return reliable(BURST_DEPTH)


def clock():
    """Return the profile of a worker's ``clock`` publisher."""
    return reliable(CLOCK_DEPTH)


def latched(depth=1):
    """Return a TRANSIENT_LOCAL profile (``planned_trajectory``, ``executed_trajectory``)."""
    return reliable(depth, transient_local=True)


def live(depth=1):
    """
    Return the reader profile of a latched topic for a reader that wants no history.

    VOLATILE: it gets only what is published after it matched. The pd_controller
    reads ``planned_trajectory`` this way, so that one restarted in the middle of
    a rollout does not serve that rollout with gains nobody set on it.
    """
    return reliable(depth)


def status():
    """Return the profile of ``rollout_status``."""
    return latched(STATUS_DEPTH)

"""
Rollout streams: raw capture of a worker's topics, and their synthesis for the in-process backend.

:class:`StreamCapture` needs a node (raw subscriptions); :func:`synthesized_streams`
and :func:`header_stamp_ns` only build and read serialized messages (no DDS).
"""

from functools import partial
import struct

from builtin_interfaces.msg import Duration
from mjopd_ros.config.tuner import CLOCK_PERIOD_NS
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.interface import names
from mjopd_ros.interface.messages import STREAM_CLASSES
from mjopd_ros.interface.qos import reliable
from mjopd_ros.ros.inline import InlineServer
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint


PER_STEP_STREAMS = ('joint_states', 'desired_joint_states', 'joint_commands')
"""The streams with one message per control step."""

INLINE_IDLE = 0.001
"""A capture takes messages inline until none arrives for this long (s)."""


def header_stamp_ns(data):
    """Return the header stamp (ns) of a serialized JointState, JointTrajectory or Clock."""
    sec, nanosec = struct.unpack_from('<iI' if data[1] else '>iI', data, 4)
    return sec * names.NS_PER_S + nanosec


def synthesized_streams(namespace, start_ns, record, trajectory, joints=JOINT_NAMES):
    """
    Yield ``(topic, msgtype, data, stamp_ns)`` of the streams a graph would have sent.

    For the in-process backend, stamped ``start_ns + k dt``: ``joint_states`` as the
    plant publishes it (what the controller saw: the true state, or with sensing on
    the record's measured position ``qm`` and velocity estimate ``qdm``; effort = the
    torque applied over the interval that ended at the stamp, zeros at t_0),
    ``desired_joint_states``, ``joint_commands`` (the controller's command when the
    record keeps it, a delay or a rate limit being on; otherwise the saturated
    torque, which is the command unless the command went past the limits),
    ``planned_trajectory``, ``executed_trajectory`` (the true state and the applied
    torque) and ``clock``.
    """
    dt_ns = int(round(trajectory.dt * names.NS_PER_S))
    joints = list(joints)
    count = record.q.shape[0]
    topic = {name: names.stream_topic(namespace, name) for name in names.STREAMS}

    def stamped(msg, ns):
        names.set_stamp(msg.header.stamp, ns)
        return msg

    def point(k, **fields):
        p = JointTrajectoryPoint(**fields)
        offset = k * dt_ns
        p.time_from_start = Duration(sec=offset // names.NS_PER_S,
                                     nanosec=offset % names.NS_PER_S)
        return p

    position = trajectory.position.tolist()
    velocity = trajectory.velocity.tolist()
    acceleration = trajectory.acceleration.tolist()
    plan = stamped(JointTrajectory(joint_names=joints), start_ns)
    plan.points = [point(k, positions=position[k], velocities=velocity[k],
                         accelerations=acceleration[k]) for k in range(len(position))]
    yield topic['planned_trajectory'], names.TRAJECTORY_TYPE, serialize_message(plan), start_ns
    for k in range(len(position)):
        msg = stamped(JointState(name=joints, position=position[k], velocity=velocity[k]),
                      start_ns + k * dt_ns)
        yield (topic['desired_joint_states'], names.JOINT_STATE_TYPE, serialize_message(msg),
               start_ns + k * dt_ns)
    q, qd, tau = record.q.tolist(), record.qd.tolist(), record.tau.tolist()
    seen_q = q if record.qm is None else record.qm.tolist()
    seen_qd = qd if record.qdm is None else record.qdm.tolist()
    command = tau if record.command is None else record.command.tolist()
    for k in range(count):
        stamp = start_ns + k * dt_ns
        applied = tau[k - 1] if k > 0 else [0.0] * len(joints)
        msg = stamped(JointState(name=joints, position=seen_q[k], velocity=seen_qd[k],
                                 effort=applied), stamp)
        yield topic['joint_states'], names.JOINT_STATE_TYPE, serialize_message(msg), stamp
        msg = stamped(JointState(name=joints, effort=command[k]), stamp)
        yield topic['joint_commands'], names.JOINT_STATE_TYPE, serialize_message(msg), stamp
    end_ns = start_ns + max(count - 1, 0) * dt_ns
    for stamp in list(range(start_ns, end_ns, CLOCK_PERIOD_NS)) + [end_ns]:
        msg = Clock()
        names.set_stamp(msg.clock, stamp)
        yield topic['clock'], names.CLOCK_TYPE, serialize_message(msg), stamp
    executed = stamped(JointTrajectory(joint_names=joints), start_ns)
    executed.points = [point(k, positions=q[k], velocities=qd[k], effort=tau[k])
                       for k in range(count)]
    yield (topic['executed_trajectory'], names.TRAJECTORY_TYPE, serialize_message(executed),
           start_ns)


class StreamCapture:
    """
    Raw subscriptions to one worker's rollout streams, buffered with their header stamps.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the subscriptions.
    namespace : str
        The worker's namespace.

    """

    def __init__(self, node, namespace):
        self.node = node
        self.namespace = names.namespace_name(namespace)
        self.messages = {name: [] for name in names.STREAMS}
        self.stamps = {name: set() for name in names.STREAMS}
        self.received = 0  # messages taken so far (progress while waiting for a rollout)
        self.subscriptions = []
        for name in names.STREAMS:
            # As deep as the writers (a whole rollout): a lagging capture loses nothing.
            self.subscriptions.append(node.create_subscription(
                STREAM_CLASSES[name], names.stream_topic(namespace, name),
                partial(self._store, name), reliable(names.BURST_DEPTH), raw=True))
        # A rollout's streams come in bursts of thousands of messages: take what is waiting
        # in one go rather than one executor turn (and one wake of every task) per message.
        self._inline = InlineServer(node, self.subscriptions, idle=INLINE_IDLE)

    def _store(self, name, data):
        stamp = header_stamp_ns(data)
        self.messages[name].append((stamp, data))
        self.stamps[name].add(stamp)
        self.received += 1
        self._inline.serve()

    def matched(self):
        """Return True when every subscription has matched its publisher."""
        return all(sub.get_publisher_count() >= 1 for sub in self.subscriptions)

    def clear(self):
        """Drop everything buffered."""
        for name in self.messages:
            self.messages[name] = []
            self.stamps[name] = set()

    def _incomplete(self, start_ns, samples, dt_ns):
        """Yield the streams that lack a sample of the rollout at ``start_ns`` (no set built)."""
        expected = range(start_ns, start_ns + samples * dt_ns, dt_ns)
        for name in PER_STEP_STREAMS:
            stamps = self.stamps[name]
            if len(stamps) < samples or not stamps.issuperset(expected):
                yield name
        for name in ('planned_trajectory', 'executed_trajectory'):
            if start_ns not in self.stamps[name]:
                yield name

    def complete(self, start_ns, samples, dt_ns):
        """Return True when the streams hold every sample of the rollout at ``start_ns``."""
        return next(self._incomplete(start_ns, samples, dt_ns), None) is None

    def missing(self, start_ns, samples, dt_ns):
        """Return {stream: samples missing} of the rollout at ``start_ns`` (empty: complete)."""
        expected = set(range(start_ns, start_ns + samples * dt_ns, dt_ns))
        return {name: len(expected - self.stamps[name]) if name in PER_STEP_STREAMS else 1
                for name in self._incomplete(start_ns, samples, dt_ns)}

    def window(self, start_ns, last_ns):
        """Yield ``(topic, msgtype, data, stamp)`` of the messages stamped in [start, last]."""
        for name, messages in self.messages.items():
            topic = names.stream_topic(self.namespace, name)
            msgtype = names.STREAMS[name]
            for stamp, data in messages:
                if start_ns <= stamp <= last_ns:
                    yield topic, msgtype, data, stamp

    def destroy(self):
        """Destroy the subscriptions."""
        self._inline.close()
        for sub in self.subscriptions:
            self.node.destroy_subscription(sub)
        self.subscriptions = []

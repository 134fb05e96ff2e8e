"""
Bag replay: the node that publishes a recorded run's rollout streams with its sim clock, then exit.

``ros2 run mjopd_ros bag_replay --ros-args -p bag:=DIR [-p rate:=R]`` or
``mjopd replay DIR [--rate R] [--namespace NS] [--label L ...]``.

Every stream topic of the bag (``<ns>/joint_states``, ``desired_joint_states``,
``joint_commands``, ``planned_trajectory``, ``executed_trajectory`` and the
worker's ``clock``) is published in timestamp order, as the serialized bytes
that were recorded (rclpy's raw publish), so a live evaluator sees what the
tuner saw. After each rollout (from ``/mjopd/rollouts``) its publishers wait
until subscribers acknowledged everything, and a terminal ``rollout_status``
(diagnostic_msgs/DiagnosticStatus, as the plant sends it: message = status,
values start_ns, samples, reason) follows, so diverged rollouts end cleanly.

Parameters: ``bag`` (required), ``rate`` (0 = as fast as possible, the default;
1 = sim time in real time), ``namespace`` ('' keeps the recorded worker
namespaces; '/' or '/name' replays every worker there), ``labels`` (only these
rollouts; empty = all), ``wait_subscribers`` (wait, up to ``wait_timeout``
seconds, until each stream has that many subscribers).

The robot is republished first on ``robot_description`` (std_msgs/String, transient
local, the relative name, as robot_state_publisher does: ``/robot_description`` for
the node in the root namespace): the bag's ``/robot_description`` if it has one, else
the URDF of its settings (the paper arm: its shipped URDF).
"""

import time

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from mjopd_ros import bag
from mjopd_ros.config.values import ParameterError, to_float, to_int, to_string
from mjopd_ros.interface import names
from mjopd_ros.interface import qos
from mjopd_ros.interface.messages import message_class
from mjopd_ros.ros.parameters import check_overrides, declare
from mjopd_ros.ros.runner import RCLPY, run_node
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import String

ACK_TIMEOUT = 10.0
"""Wall seconds to wait for subscribers to acknowledge a rollout's messages."""

SETTLE = 1.0
"""Wall seconds to wait after the subscribers are matched: the publisher sees a
subscriber before that subscriber has matched the publisher, and a volatile subscriber
drops what arrives in between."""

ACK_EVERY = 4
"""Rollouts between waits for acknowledgements (flow control; each wait can last one
DDS heartbeat period, 3 s with Fast DDS defaults)."""

_LATCHED = (names.PLANNED_TRAJECTORY, names.EXECUTED_TRAJECTORY)
LATCHED_DEPTH = 100
"""History of the (transient-local) trajectory publishers."""
_WATCHED = (names.JOINT_STATES, names.DESIRED_JOINT_STATES, names.JOINT_COMMANDS,
            names.PLANNED_TRAJECTORY)
"""The streams whose subscribers ``wait_subscribers`` counts."""
_LEVELS = {'completed': DiagnosticStatus.OK, 'diverged': DiagnosticStatus.WARN}
ROBOT_DESCRIPTION = 'robot_description'
"""The relative topic the robot's URDF is republished on (as robot_state_publisher)."""


class ReplayError(Exception):
    """The replay cannot go on (no subscribers in time); the message is one line."""


def target_namespace(recorded, namespace):
    """Return where a recorded worker namespace is replayed ('' keeps it)."""
    if namespace == '':
        return recorded
    return names.namespace_name(namespace)


def robot_description(reader):
    """
    Return the URDF text of the bag ``reader`` opened, or None when it has none.

    Its ``/robot_description`` (the last message) if recorded, else its settings' robot:
    a URDF robot's text, the paper arm's shipped URDF.
    """
    from mjopd_ros.bag.tf import ROBOT_DESCRIPTION_TOPIC
    from mjopd_ros.config.robot import description_of

    text = None
    if ROBOT_DESCRIPTION_TOPIC in reader.topics:
        for _, msgtype, _, data in reader.messages([ROBOT_DESCRIPTION_TOPIC]):
            text = bag.deserialize(msgtype, data).data
    if text:
        return text
    return description_of(reader.task.robot) or None


class BagReplay(Node):
    """Publish the rollout streams of one bag."""

    NODE_NAME = 'bag_replay'

    def __init__(self, parameter_overrides=None):
        super().__init__(self.NODE_NAME, parameter_overrides=parameter_overrides or [])
        self.path = declare(self, 'bag', '', read_only=True)
        if not isinstance(self.path, str) or not self.path:
            raise ParameterError(f'bag must name a bag directory, got {self.path!r}')
        self.rate = to_float(declare(self, 'rate', 0.0), 'rate',
                             nonnegative=True)
        self.namespace = to_string(declare(self, 'namespace', '', read_only=True), 'namespace')
        labels = declare(self, 'labels', [''], read_only=True)
        if isinstance(labels, str) or not all(isinstance(v, str) for v in labels):
            raise ParameterError(f'labels must be a list of strings, got {labels!r}')
        self.labels = [label for label in labels if label]
        self.wait_subscribers = to_int(declare(self, 'wait_subscribers', 0),
                                       'wait_subscribers', minimum=0)
        self.wait_timeout = to_float(declare(self, 'wait_timeout', 10.0),
                                     'wait_timeout', positive=True)
        check_overrides(self)
        self.reader = bag.BagReader(self.path)  # BagError for a bad bag.
        self.run_data = self.reader.read(labels=())
        self.description = robot_description(self.reader)
        self._description_pub = None
        if self.description is not None:
            self._description_pub = self.create_publisher(String, ROBOT_DESCRIPTION,
                                                          qos.latched(1))
            self._description_pub.publish(String(data=self.description))
        self._stream_pubs = {}
        self._ended = 0
        self._status_pubs = {}
        self.streams = {}
        for topic, (msgtype, _) in self.reader.topics.items():
            split = names.split_stream_topic(topic)
            if split is None:
                continue
            recorded, name = split
            target = f'{target_namespace(recorded, self.namespace)}/{name}'
            self.streams[topic] = (recorded, name, target)
            if target not in self._stream_pubs:
                # Deep histories: a sample a slow subscriber dropped can only be re-sent
                # while the publisher still holds it (a depth-1 plan would be replaced).
                profile = qos.latched(LATCHED_DEPTH) if name in _LATCHED else qos.burst()
                self._stream_pubs[target] = self.create_publisher(
                    message_class(bag.msgtype_name(msgtype)), target, profile)
        rollouts = [r for r in self.run_data.rollouts
                    if not self.labels or r['label'] in self.labels]
        self.rollouts = {}
        for entry in rollouts:
            self.rollouts.setdefault(entry['namespace'], []).append(entry)
        for entries in self.rollouts.values():
            entries.sort(key=lambda r: r['end_ns'])
        for recorded in self.rollouts:
            target = f'{target_namespace(recorded, self.namespace)}/{names.ROLLOUT_STATUS}'
            if target not in self._status_pubs:
                self._status_pubs[target] = self.create_publisher(
                    DiagnosticStatus, target, qos.latched(LATCHED_DEPTH))

    def destroy_node(self):
        """Close the bag, then destroy the node."""
        self.reader.close()
        super().destroy_node()

    # -- replay ------------------------------------------------------------------------
    def _wait_for_subscribers(self):
        if not self.wait_subscribers:
            return
        watched = [p for topic, p in self._stream_pubs.items()
                   if topic.rpartition('/')[2] in _WATCHED]
        deadline = time.monotonic() + self.wait_timeout
        while any(p.get_subscription_count() < self.wait_subscribers for p in watched):
            if time.monotonic() > deadline:
                missing = [p.topic_name for p in watched
                           if p.get_subscription_count() < self.wait_subscribers]
                raise ReplayError(f'{missing[0]} has fewer than {self.wait_subscribers} '
                                  f'subscribers after {self.wait_timeout:g} s')
            time.sleep(0.05)
        time.sleep(SETTLE)

    def _acknowledged(self, publishers):
        for publisher in publishers:
            if not publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT)):
                self.get_logger().warning(f'{publisher.topic_name}: subscribers did not '
                                          f'acknowledge within {ACK_TIMEOUT:g} s')

    def _end_rollout(self, entry):
        """Send a rollout's terminal status (every ACK_EVERY rollouts, wait for acks first)."""
        recorded = entry['namespace']
        target_ns = target_namespace(recorded, self.namespace)
        self._ended += 1
        if self._ended % ACK_EVERY == 0:
            self._acknowledged([p for topic, p in self._stream_pubs.items()
                                if topic.rpartition('/')[0] == target_ns])
        status = DiagnosticStatus(level=_LEVELS.get(entry['status'], DiagnosticStatus.ERROR),
                                  name=self.get_fully_qualified_name(),
                                  message=entry['status'], hardware_id='')
        status.values = [KeyValue(key='start_ns', value=str(entry['start_ns'])),
                         KeyValue(key='samples', value=str(entry['samples'])),
                         KeyValue(key='reason', value=''),
                         KeyValue(key='time_ns', value=str(entry['end_ns'])),
                         KeyValue(key='label', value=entry['label'])]
        self._status_pubs[f'{target_ns}/{names.ROLLOUT_STATUS}'].publish(status)

    def _in_window(self, recorded, stamp):
        if not self.labels:
            return True
        return any(e['start_ns'] <= stamp <= e['end_ns']
                   for e in self.rollouts.get(recorded, ()))

    def replay(self):
        """Publish everything in timestamp order; return the number of messages sent."""
        self._wait_for_subscribers()
        queues = {ns: list(entries) for ns, entries in self.rollouts.items()}
        sent = 0
        first = None
        wall0 = time.monotonic()
        for topic, _, stamp, data in self.reader.messages(list(self.streams)):
            recorded, _, target = self.streams[topic]
            queue = queues.get(recorded)
            while queue and stamp > queue[0]['end_ns']:
                self._end_rollout(queue.pop(0))
            if not self._in_window(recorded, stamp):
                continue
            if self.rate > 0:
                first = stamp if first is None else first
                delay = wall0 + (stamp - first) / 1e9 / self.rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            self._stream_pubs[target].publish(bytes(data))
            sent += 1
        for queue in queues.values():
            for entry in queue:
                self._end_rollout(entry)
        self._acknowledged(list(self._stream_pubs.values())
                           + list(self._status_pubs.values())
                           + ([self._description_pub] if self._description_pub else []))
        count = sum(len(q) for q in self.rollouts.values())
        self.get_logger().info(f'replayed {sent} messages of {count} rollouts from '
                               f'{self.path}')
        return sent


def _replay(node, stop, executor):
    """Replay the bag once (then the process ends)."""
    del stop, executor
    node.replay()


def run(node_args=None, overrides=None, prog=BagReplay.NODE_NAME):
    """Init rclpy, build the node, replay, shut down; return the exit status."""
    return run_node(BagReplay, node_args, prog=prog, build=lambda: BagReplay(overrides),
                    work=_replay, errors={bag.BagError: 2, ReplayError: 1}, signals=RCLPY)

"""
Bag replay node: publish a recorded run's rollout streams with its sim clock, then exit.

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
"""

import importlib
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from mjopd_ros import bag as bag_mod
from mjopd_ros.nodes import params
from mjopd_ros.nodes.plant import reliable
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter

PROG = 'mjopd replay'
ACK_TIMEOUT = 10.0
"""Wall seconds to wait for subscribers to acknowledge a rollout's messages."""

SETTLE = 1.0
"""Wall seconds to wait after the subscribers are matched: the publisher sees a
subscriber before that subscriber has matched the publisher, and a volatile subscriber
drops what arrives in between."""

ACK_EVERY = 4
"""Rollouts between waits for acknowledgements (flow control; each wait can last one
DDS heartbeat period, 3 s with Fast DDS defaults)."""

_LATCHED = ('planned_trajectory', 'executed_trajectory')
LATCHED_DEPTH = 100
"""History of the (transient-local) trajectory publishers."""
_LEVELS = {'completed': DiagnosticStatus.OK, 'diverged': DiagnosticStatus.WARN}


class ReplayError(Exception):
    """The replay cannot go on (no subscribers in time); the message is one line."""


def message_class(msgtype):
    """Return the rclpy message class of ``pkg/msg/Type``."""
    package, kind, name = bag_mod.msgtype_name(msgtype).split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def target_namespace(recorded, namespace):
    """Return where a recorded worker namespace is replayed ('' keeps it)."""
    if namespace == '':
        return recorded
    return bag_mod.namespace_name(namespace)


class BagReplay(Node):
    """Publish the rollout streams of one bag."""

    NODE_NAME = 'bag_replay'

    def __init__(self, parameter_overrides=None):
        super().__init__(self.NODE_NAME, parameter_overrides=parameter_overrides or [])
        self.path = params.declare(self, 'bag', '', read_only=True)
        if not isinstance(self.path, str) or not self.path:
            raise params.ParameterError(f'bag must name a bag directory, got {self.path!r}')
        self.rate = params.to_float(params.declare(self, 'rate', 0.0), 'rate',
                                    nonnegative=True)
        self.namespace = params.declare(self, 'namespace', '', read_only=True)
        if not isinstance(self.namespace, str):
            raise params.ParameterError(f'namespace must be a string, got '
                                        f'{self.namespace!r}')
        labels = params.declare(self, 'labels', [''], read_only=True)
        if isinstance(labels, str) or not all(isinstance(v, str) for v in labels):
            raise params.ParameterError(f'labels must be a list of strings, got {labels!r}')
        self.labels = [label for label in labels if label]
        self.wait_subscribers = params.to_int(params.declare(self, 'wait_subscribers', 0),
                                              'wait_subscribers', minimum=0)
        self.wait_timeout = params.to_float(params.declare(self, 'wait_timeout', 10.0),
                                            'wait_timeout', positive=True)
        params.check_overrides(self)
        self.reader = bag_mod.BagReader(self.path)  # BagError for a bad bag.
        self.run_data = self.reader.read(labels=())
        self._stream_pubs = {}
        self._ended = 0
        self._status_pubs = {}
        self.streams = {}
        for topic, (msgtype, _) in self.reader.topics.items():
            split = bag_mod.split_stream_topic(topic)
            if split is None:
                continue
            recorded, name = split
            target = f'{target_namespace(recorded, self.namespace)}/{name}'
            self.streams[topic] = (recorded, name, target)
            if target not in self._stream_pubs:
                # Deep histories: a sample a slow subscriber dropped can only be re-sent
                # while the publisher still holds it (a depth-1 plan would be replaced).
                qos = reliable(LATCHED_DEPTH, transient_local=True) if name in _LATCHED \
                    else reliable(params.BURST_DEPTH)
                self._stream_pubs[target] = self.create_publisher(
                    message_class(msgtype), target, qos)
        rollouts = [r for r in self.run_data.rollouts
                    if not self.labels or r['label'] in self.labels]
        self.rollouts = {}
        for entry in rollouts:
            self.rollouts.setdefault(entry['namespace'], []).append(entry)
        for entries in self.rollouts.values():
            entries.sort(key=lambda r: r['end_ns'])
        for recorded in self.rollouts:
            target = f'{target_namespace(recorded, self.namespace)}/rollout_status'
            if target not in self._status_pubs:
                self._status_pubs[target] = self.create_publisher(
                    DiagnosticStatus, target, reliable(LATCHED_DEPTH, transient_local=True))

    def destroy_node(self):
        """Close the bag, then destroy the node."""
        self.reader.close()
        super().destroy_node()

    # -- replay ------------------------------------------------------------------------
    def _wait_for_subscribers(self):
        if not self.wait_subscribers:
            return
        watched = [p for topic, p in self._stream_pubs.items()
                   if topic.rpartition('/')[2] in ('joint_states', 'desired_joint_states',
                                                   'joint_commands', 'planned_trajectory')]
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
        self._status_pubs[f'{target_ns}/rollout_status'].publish(status)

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
                           + list(self._status_pubs.values()))
        count = sum(len(q) for q in self.rollouts.values())
        self.get_logger().info(f'replayed {sent} messages of {count} rollouts from '
                               f'{self.path}')
        return sent


def _run(node_args=None, overrides=None, prog=BagReplay.NODE_NAME):
    """Init rclpy, build the node, replay, shut down; return the exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    if not params.init_rclpy(prog, node_args):
        return 1
    node = None
    try:
        node = BagReplay(overrides)
        node.replay()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except params.bad_parameter_errors() as error:
        print(f'{prog}: bad parameter {params.describe_bad_parameter(error)}', file=sys.stderr)
        return 1
    except bag_mod.BagError as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        return 2
    except ReplayError as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def namespace_argument(text):
    """Parse ``--namespace``: '' (keep), '/' (root) or a ROS namespace (rclpy's rules)."""
    import argparse

    from rclpy.validate_namespace import validate_namespace

    if text == '':
        return text
    name = bag_mod.namespace_name(text) or '/'
    try:
        validate_namespace(name)
    except Exception as exc:  # noqa: B902 - rclpy's InvalidNamespaceException, multi-line
        reason = str(exc).splitlines()[0].replace('Invalid namespace: ', '').rstrip(':')
        raise argparse.ArgumentTypeError(
            f'{text!r} is not a ROS namespace ({reason}); expected / or /name with '
            'alphanumerics and _, no token starting with a digit') from None
    return text


def add_arguments(parser):
    """Add the ``mjopd replay`` arguments to an argparse parser."""
    from mjopd_ros.cli.args import integer, number

    parser.add_argument('bag', metavar='DIR', help='the bag directory of a run')
    parser.add_argument('--rate', type=number(0.0, 1000.0), default=0.0, metavar='R',
                        help='sim seconds per wall second (0 to 1000); 0 (default) = as fast '
                             'as possible')
    parser.add_argument('--namespace', default='', metavar='NS', type=namespace_argument,
                        help="replay every worker's streams under NS ('/' = root); default: "
                             'the recorded namespaces')
    parser.add_argument('--label', action='append', default=[], metavar='LABEL',
                        help='replay only the rollouts with this label (repeatable; a label '
                             'the bag does not hold is an error)')
    parser.add_argument('--wait-subscribers', type=integer(0, 100), default=0, metavar='N',
                        help='first wait until every stream has N subscribers (0 to 100)')
    parser.add_argument('--wait-timeout', type=number(0.0, 3600.0, low_open=True,
                                                      unit='seconds'),
                        default=10.0, metavar='S',
                        help='how long to wait for them (> 0 and <= 3600), default 10 s')


def replay_main(argv=None):
    """Run ``mjopd replay`` on ``argv`` (without the subcommand); return the exit status."""
    from mjopd_ros.cli.args import ArgumentParser

    parser = ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].strip())
    add_arguments(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    try:  # Fail before starting ROS.
        reader = bag_mod.BagReader(args.bag)
        try:
            labels = sorted({r['label'] for r in reader.read(labels=()).rollouts})
        finally:
            reader.close()
    except bag_mod.BagError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return 2
    unknown = [label for label in args.label if label not in labels]
    if unknown:
        parser.error(f'argument --label: {unknown[0]!r} is not a rollout label of '
                     f'{args.bag}; expected one of {", ".join(labels) or "(none recorded)"}')
    overrides = [Parameter('bag', value=str(args.bag)),
                 Parameter('rate', value=float(args.rate)),
                 Parameter('namespace', value=args.namespace),
                 Parameter('labels', value=list(args.label) or ['']),
                 Parameter('wait_subscribers', value=args.wait_subscribers),
                 Parameter('wait_timeout', value=float(args.wait_timeout))]
    return _run(node_args=[], overrides=overrides, prog=PROG)


def main(args=None):
    """Run the bag_replay node; return the exit status."""
    return _run(node_args=args)


if __name__ == '__main__':
    sys.exit(main())

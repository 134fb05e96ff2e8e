"""
Hostile messages on a running lock-step graph's topics.

``joint_commands``: the pd_controller process is frozen (SIGSTOP) so that the
plant waits at the first sample of a rollout; the test then publishes a bad
command stamped exactly the plant's current time. NaN or infinite effort, the
wrong number of efforts and unknown joint names end the rollout as failed
(nothing integrated); stale and future stamps are ignored, so after the
controller is thawed (SIGCONT) the rollout completes exactly like the core one.
``joint_states``: malformed states injected into the controller during a
rollout are dropped with a throttled warning and the rollout stays exact.
After every fault the graph serves the next rollout exactly.
"""

import math
import os
import signal
import time

from graph_fixtures import graph, ros_node  # noqa: F401
import numpy as np
import pytest

from sensor_msgs.msg import JointState  # noqa: I100

from mjopd_ros.core import gains as core_gains  # noqa: I100
from mjopd_ros.core.rollout import simulate
from mjopd_ros.interface.names import DEFAULT_JOINTS, set_stamp, stamp_ns
from mjopd_ros.interface.qos import reliable
from mjopd_ros.robots.models import paper_task

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GRAPH_WORKERS = 1
DT_NS = 1_000_000
KP, KD = core_gains.preset('mj-opd-paper')
JOINTS = list(DEFAULT_JOINTS)


class Wire:
    """The test's side of the worker's topics: latest plant state, injectors."""

    def __init__(self, ros):
        self.ros = ros
        self.latest_ns = -1
        node = ros.node
        self.state_sub = node.create_subscription(JointState, 'joint_states', self._state,
                                                  reliable(10000))
        self.command_pub = node.create_publisher(JointState, 'joint_commands', reliable(10))
        self.state_pub = node.create_publisher(JointState, 'joint_states', reliable(10))
        assert ros.spin_until(lambda: self.state_sub.get_publisher_count() >= 1
                              and self.command_pub.get_subscription_count() >= 1
                              and self.state_pub.get_subscription_count() >= 2, 30)

    def _state(self, msg):
        self.latest_ns = max(self.latest_ns, stamp_ns(msg.header.stamp))


def message(stamp_ns, names, position=(), velocity=(), effort=()):
    msg = JointState()
    set_stamp(msg.header.stamp, stamp_ns)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


@pytest.fixture(scope='module')
def wire(graph, ros_node):  # noqa: F811
    client = ros_node.client('')
    assert ros_node.spin_until(client.services_ready, 30)
    yield Wire(ros_node)


def assert_exact(record, reference, label):
    assert record.status == reference.status == 'completed', (label, record.reason)
    for name in ('q', 'qd', 'tau', 'q_des', 'qd_des'):
        assert np.array_equal(getattr(record, name), getattr(reference, name)), (label, name)


def assert_next_rollout_exact(ros, graph, label):  # noqa: F811
    dead = {name: p.poll() for name, p in graph.children.items() if p.poll() is not None}
    assert not dead, dead
    client = ros.client('')
    record = ros.wait(client.rollout_async(KP, KD, timeout=60.0), 70.0)
    assert_exact(record, simulate(paper_task(), KP, KD), f'after {label}')


class FrozenController:
    """SIGSTOP the pd_controller for the block (SIGCONT on exit)."""

    def __init__(self, graph):  # noqa: F811
        self.pid = graph.children['/pd_controller'].pid

    def __enter__(self):
        os.kill(self.pid, signal.SIGSTOP)
        return self

    def __exit__(self, *exc):
        os.kill(self.pid, signal.SIGCONT)


def start_frozen_rollout(ros, wire):
    """Start a rollout with the controller frozen; return (future, start_ns)."""
    client = ros.client('')
    previous = client.last_start_ns
    future = client.rollout_async(timeout=60.0)
    assert ros.spin_until(lambda: client.last_start_ns not in (None, previous), 30)
    start_ns = client.last_start_ns
    assert ros.spin_until(lambda: wire.latest_ns >= start_ns, 30)
    assert wire.latest_ns == start_ns  # The plant waits at k = 0 for its command.
    return future, start_ns


BAD_COMMANDS = {
    'nan effort': (JOINTS, (math.nan, 0.0), 'non-finite effort'),
    'inf effort': (JOINTS, (0.0, -math.inf), 'non-finite effort'),
    'one effort': (JOINTS, (1.0,), 'need 2 names and 2 efforts'),
    'three efforts': (JOINTS, (1.0, 2.0, 3.0), 'need 2 names and 2 efforts'),
    'three names': (JOINTS + ['joint3'], (1.0, 2.0, 3.0), 'need 2 names and 2 efforts'),
    'unknown joint': (['joint1', 'elbow'], (1.0, 2.0), 'differ from'),
    'repeated joint': (['joint1', 'joint1'], (1.0, 2.0), 'differ from'),
}


@pytest.mark.parametrize('case', sorted(BAD_COMMANDS))
def test_bad_command_at_the_current_stamp_fails_the_rollout(graph, ros_node, wire,  # noqa
                                                            case):
    names, effort, expected = BAD_COMMANDS[case]
    client = ros_node.client('')
    ros_node.wait(client.set_gains_async(KP, KD), 30.0)
    with FrozenController(graph):
        future, start_ns = start_frozen_rollout(ros_node, wire)
        wire.command_pub.publish(message(start_ns, names, effort=effort))
        record = ros_node.wait(future, 30.0)
    assert record.status == 'failed', (case, record.status)
    assert 'bad joint_commands' in record.reason and expected in record.reason, record.reason
    assert record.q.shape[0] == 0  # Nothing recorded, nothing integrated.
    info = client.rollout_info[start_ns]
    assert info['samples'] == '0' and expected in info['reason']
    assert_next_rollout_exact(ros_node, graph, case)


def test_stale_and_future_commands_are_ignored(graph, ros_node, wire):  # noqa: F811
    client = ros_node.client('')
    ros_node.wait(client.set_gains_async(KP, KD), 30.0)
    with FrozenController(graph):
        future, start_ns = start_frozen_rollout(ros_node, wire)
        for stamp in (start_ns - DT_NS, start_ns - 10 ** 9, start_ns + DT_NS,
                      start_ns + 10 ** 12):
            wire.command_pub.publish(message(stamp, JOINTS, effort=(1e6, math.nan)))
        deadline = time.monotonic() + 0.5
        ros_node.spin_until(lambda: time.monotonic() > deadline, 1.0)
        assert wire.latest_ns == start_ns  # The plant did not move on any of them.
        assert not future.done()
    record = ros_node.wait(future, 60.0)  # The thawed controller drives it to the end.
    assert_exact(record, simulate(paper_task(), KP, KD), 'stale/future commands')
    log = graph.log_path.read_text()
    assert 'future joint_commands' in log


BAD_STATES = {
    'nan position': lambda s: message(s, JOINTS, (math.nan, 0.0), (0.0, 0.0)),
    'inf velocity': lambda s: message(s, JOINTS, (0.0, 0.0), (0.0, math.inf)),
    'one position': lambda s: message(s, JOINTS, (0.0,), (0.0, 0.0)),
    'no velocity': lambda s: message(s, JOINTS, (0.0, 0.0)),
    'unknown joint': lambda s: message(s, ['joint1', 'wrist'], (0.0, 0.0), (0.0, 0.0)),
    'repeated joint': lambda s: message(s, ['joint2', 'joint2'], (0.0, 0.0), (0.0, 0.0)),
    'three joints': lambda s: message(s, JOINTS + ['joint3'], (0.0,) * 3, (0.0,) * 3),
}


def test_malformed_states_are_dropped_by_the_controller(graph, ros_node, wire):  # noqa: F811
    client = ros_node.client('')
    ros_node.wait(client.set_gains_async(KP, KD), 30.0)
    with FrozenController(graph):
        future, start_ns = start_frozen_rollout(ros_node, wire)
        for make in BAD_STATES.values():
            for stamp in (start_ns, start_ns - DT_NS, start_ns + DT_NS):
                wire.state_pub.publish(make(stamp))
    # Whatever of the garbage the frozen controller still takes, it drops.
    record = ros_node.wait(future, 60.0)
    assert_exact(record, simulate(paper_task(), KP, KD), 'malformed joint_states')
    for make in BAD_STATES.values():  # And with the controller running.
        wire.state_pub.publish(make(wire.latest_ns))
    log_has = lambda: 'dropped joint state' in graph.log_path.read_text()  # noqa: E731
    assert ros_node.spin_until(log_has, 5.0), graph.log_path.read_text()[-2000:]
    log = graph.log_path.read_text()
    # Throttled: one warning per second at most, not one per bad message.
    assert log.count('dropped joint state') < len(BAD_STATES) * 3


def test_future_state_does_not_stall_the_controller(graph, ros_node, wire):  # noqa: F811
    client = ros_node.client('')
    ros_node.wait(client.set_gains_async(KP, KD), 30.0)
    with FrozenController(graph):
        future, start_ns = start_frozen_rollout(ros_node, wire)
    assert ros_node.spin_until(lambda: wire.latest_ns >= start_ns + 100 * DT_NS, 30)
    ahead = start_ns + 1500 * DT_NS
    wire.state_pub.publish(message(ahead, JOINTS, (0.1, 0.1), (0.0, 0.0)))
    record = ros_node.wait(future, 30.0)
    assert_exact(record, simulate(paper_task(), KP, KD), 'future joint_states')

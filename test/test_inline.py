"""
Tests of ``ros.inline``: the inline loop and its in-process delivery, on real rclpy nodes.

Two nodes of one context play ping-pong like a composed worker's plant and
controller. Their DDS publishes are counted (the publisher handle wrapped), so the
tests see which messages went through DDS and which were handed over in the loop.
"""

import time

from mjopd_ros.ros import inline
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

ROUNDS = 200


class _CountingHandle:
    """A publisher handle whose publish_raw calls are recorded."""

    def __init__(self, handle):
        self._handle = handle
        self.sent = []

    def publish_raw(self, data):
        self.sent.append(data)
        self._handle.publish_raw(data)

    def get_subscription_count(self):
        return self._handle.get_subscription_count()


class _Counted:
    """A publisher stand-in whose DDS publishes are counted."""

    def __init__(self, publisher):
        self.topic_name = publisher.topic_name
        self.handle = _CountingHandle(publisher.handle)


def _context():
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    return context


def _spin_until(executor, condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return condition()


class PingPong:
    """Node ``a`` pings, node ``b`` answers each ping with the same text on ``pong``."""

    def __init__(self, context, budget):
        self.a = Node('a', context=context)
        self.b = Node('b', context=context)
        # Deep histories: a reader in another process lags behind a loop this fast.
        ping = self.a.create_publisher(String, 'ping', ROUNDS)
        pong = self.b.create_publisher(String, 'pong', ROUNDS)
        self.ping_dds, self.pong_dds = _Counted(ping), _Counted(pong)
        self.ping = inline.local_publisher(self.a, self.ping_dds)
        self.pong = inline.local_publisher(self.b, self.pong_dds)
        self.received = []
        pong_sub = self.a.create_subscription(String, 'pong', self.pong_callback, 10,
                                              raw=True)
        ping_sub = self.b.create_subscription(String, 'ping', self.ping_callback, 10,
                                              raw=True)
        self.server_a = inline.InlineServer(self.a, [pong_sub], budget=budget)
        self.server_b = inline.InlineServer(self.b, [ping_sub], budget=budget)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.a)
        self.executor.add_node(self.b)

    def wait_matched(self, pings=1, pongs=1):
        assert _spin_until(self.executor, lambda: (
            self.ping_dds.handle.get_subscription_count() == pings
            and self.pong_dds.handle.get_subscription_count() == pongs))

    def ping_callback(self, data):
        self.pong(data)
        if deserialize_message(data, String).data == str(ROUNDS - 1):
            # Like the controller at a plan's last sample: the loop still delivers this pong.
            self.server_b.release()
        self.server_b.serve()

    def pong_callback(self, data):
        self.received.append(deserialize_message(data, String).data)
        if len(self.received) < ROUNDS:
            self.ping(serialize_message(String(data=str(len(self.received)))))
        else:
            self.server_a.release()
        self.server_a.serve()

    def start(self):
        self.ping(serialize_message(String(data='0')))  # Outside the loop: through DDS.
        self.server_a.serve()

    def destroy(self):
        self.server_a.close()
        self.server_b.close()
        self.executor.shutdown()
        self.a.destroy_node()
        self.b.destroy_node()


@pytest.fixture
def context():
    context = _context()
    yield context
    context.try_shutdown()


def test_in_the_loop_messages_skip_dds_when_no_one_else_listens(context):
    game = PingPong(context, budget=10.0)
    try:
        game.wait_matched()
        game.start()
        # All within one serve(), in order, and only the first ping (published outside the
        # loop) went through DDS.
        assert game.received == [str(i) for i in range(ROUNDS)]
        assert len(game.ping_dds.handle.sent) == 1
        assert game.pong_dds.handle.sent == []
    finally:
        game.destroy()


def test_another_reader_gets_every_message_through_dds(context):
    game = PingPong(context, budget=10.0)
    other_context = _context()
    other = Node('recorder', context=other_context)
    heard = []
    other.create_subscription(String, 'pong', lambda msg: heard.append(msg.data), ROUNDS)
    other_executor = SingleThreadedExecutor(context=other_context)
    other_executor.add_node(other)
    try:
        game.wait_matched(pongs=2)
        game.start()
        # b releases the loop with its last pong on the wire: the executor delivers that one.
        assert len(game.received) >= ROUNDS - 1
        assert _spin_until(game.executor, lambda: len(game.received) == ROUNDS)
        assert game.received == [str(i) for i in range(ROUNDS)]
        assert len(game.pong_dds.handle.sent) == ROUNDS  # Through DDS: the recorder listens.
        assert len(game.ping_dds.handle.sent) == 1  # Nobody else listens to the pings.
        assert _spin_until(other_executor, lambda: len(heard) == ROUNDS)
        assert heard == game.received
    finally:
        game.destroy()
        other_executor.shutdown()
        other.destroy_node()
        other_context.try_shutdown()


def test_a_message_queued_when_the_budget_runs_out_goes_through_dds(context):
    game = PingPong(context, budget=0.0)  # Back to the executor after every message.
    try:
        game.wait_matched()
        game.start()
        assert len(game.received) < ROUNDS
        assert _spin_until(game.executor, lambda: len(game.received) == ROUNDS)
        # Nothing lost or doubled on the way between the loop and the executor.
        assert game.received == [str(i) for i in range(ROUNDS)]
        sent = len(game.ping_dds.handle.sent) + len(game.pong_dds.handle.sent)
        assert 1 < sent <= 2 * ROUNDS
    finally:
        game.destroy()


def test_outside_the_loop_a_publish_goes_through_dds(context):
    game = PingPong(context, budget=10.0)
    try:
        game.wait_matched()
        data = serialize_message(String(data='x'))
        game.pong(data)
        assert game.pong_dds.handle.sent == [data]
        assert _spin_until(game.executor, lambda: game.received)
        assert game.received[0] == 'x'
    finally:
        game.destroy()

"""
A JointState ping-pong between two processes, to time a control step's messages across hosts.

``python -m mjopd_ros.bench_hosts echo`` republishes every message of
:data:`PING_TOPIC` on :data:`PONG_TOPIC`; ``python -m mjopd_ros.bench_hosts ping
--count N`` waits for the echo (the time it takes is the discovery time), sends
a warm-up batch, then N pings one at a time, each sent when the previous pong
came back, and prints one JSON line: ``discovery_s``, ``round_trips``, and the
mean, median, 10th and 90th percentile of the round trips in microseconds. A
lock-step control step is the same exchange (the plant's ``joint_states`` out,
the controller's ``joint_commands`` back), so where the two processes run (one
host, two hosts over a link) shows in these figures as it would in a rollout.
Run each side wherever it should run (``ip netns exec``, ssh); the
environment chooses the DDS domain and discovery (``ROS_DOMAIN_ID``,
``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``ROS_STATIC_PEERS``).

The message and QoS are those of the graph: a two-joint JointState (position,
velocity, effort), RELIABLE, KEEP_LAST 10, VOLATILE, a SingleThreadedExecutor.
"""

import argparse
import json
import statistics
import sys
import time

PING_TOPIC = 'mjopd_hosts_ping'
PONG_TOPIC = 'mjopd_hosts_pong'
WARM_UP = 200
"""Round trips sent before the measured ones (not counted)."""


def _qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _joint_state():
    from sensor_msgs.msg import JointState
    return JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0],
                      effort=[0.0, 0.0])


def echo(timeout):
    """Republish pings as pongs for ``timeout`` seconds (or until SIGINT); return 0."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = Node('mjopd_hosts_echo')
    publisher = node.create_publisher(JointState, PONG_TOPIC, _qos())
    node.create_subscription(JointState, PING_TOPIC, publisher.publish, _qos())
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def summarize(round_trips_s):
    """Return the figures (microseconds) of a list of round trips in seconds."""
    us = sorted(t * 1e6 for t in round_trips_s)
    deciles = statistics.quantiles(us, n=10) if len(us) > 1 else [us[0]] * 9
    return {'round_trips': len(us), 'mean_us': round(statistics.fmean(us), 1),
            'median_us': round(statistics.median(us), 1), 'p10_us': round(deciles[0], 1),
            'p90_us': round(deciles[-1], 1)}


def ping(count, timeout):
    """Time ``count`` round trips against an echo; return the figures (see the module)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = Node('mjopd_hosts_ping')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    got = []
    try:
        publisher = node.create_publisher(JointState, PING_TOPIC, _qos())
        node.create_subscription(JointState, PONG_TOPIC, got.append, _qos())
        begin = time.monotonic()
        deadline = begin + timeout
        while publisher.get_subscription_count() < 1 or node.count_publishers(PONG_TOPIC) < 1:
            if time.monotonic() > deadline:
                raise RuntimeError(f'no echo found within {timeout:g} s')
            executor.spin_once(timeout_sec=0.01)
        discovery = time.monotonic() - begin
        msg = _joint_state()
        times = []
        for k in range(WARM_UP + count):
            del got[:]
            msg.header.stamp.nanosec = k % 1_000_000_000
            start = time.perf_counter()
            publisher.publish(msg)
            while not got:
                if time.monotonic() > deadline:
                    raise RuntimeError(f'no pong {k} within {timeout:g} s (lost?)')
                executor.spin_once(timeout_sec=0.5)
            if k >= WARM_UP:
                times.append(time.perf_counter() - start)
        return dict(summarize(times), discovery_s=round(discovery, 3))
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    """Run ``python -m mjopd_ros.bench_hosts echo|ping``; return the exit status."""
    parser = argparse.ArgumentParser(prog='python -m mjopd_ros.bench_hosts',
                                     description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('role', choices=('echo', 'ping'))
    parser.add_argument('--count', type=int, default=2000, help='measured round trips')
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='seconds the echo runs / the ping may take')
    args = parser.parse_args(argv)
    if args.role == 'echo':
        return echo(args.timeout)
    try:
        print(json.dumps(ping(args.count, args.timeout)), flush=True)
    except RuntimeError as error:
        print(f'bench_hosts ping: {error}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
A JointState ping-pong between two processes, to time a control step's messages across hosts.

``python -m mjopd_ros.bench.hosts echo`` republishes every message of
:data:`PING_TOPIC` on :data:`PONG_TOPIC`; ``python -m mjopd_ros.bench.hosts ping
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

``mjopd bench hosts`` (:func:`hosts_main`) runs both on simulated hosts
(:mod:`mjopd_ros.graph.netns`; needs root): across a veth link and bridge against one
host (UDP loopback, and shared memory), then a small GA with ``workers: [auto]``
from a tuner host through worker graphs on one host and on two hosts.

The message and QoS are those of the graph: a two-joint JointState (position,
velocity, effort), RELIABLE, KEEP_LAST 10, VOLATILE, a SingleThreadedExecutor.
"""

import argparse
import json
import os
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

    from mjopd_ros.ros.runner import rclpy_init

    try:
        with rclpy_init():
            node = Node('mjopd_hosts_echo')
            try:
                publisher = node.create_publisher(JointState, PONG_TOPIC, _qos())
                node.create_subscription(JointState, PING_TOPIC, publisher.publish, _qos())
                deadline = time.monotonic() + timeout
                while time.monotonic() < deadline:
                    rclpy.spin_once(node, timeout_sec=0.5)
            finally:
                node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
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
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from mjopd_ros.ros.runner import rclpy_init

    with rclpy_init():
        node = Node('mjopd_hosts_ping')
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            return _round_trips(node, executor, count, timeout)
        finally:
            executor.shutdown()
            node.destroy_node()


def _round_trips(node, executor, count, timeout):
    """Find the echo, then time ``count`` round trips after :data:`WARM_UP` (see :func:`ping`)."""
    from sensor_msgs.msg import JointState

    got = []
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


TUNER_SCRIPT = """
import json, sys
from rclpy.logging import LoggingSeverity
from mjopd_ros.tuner.run import run_tuner
status, node = run_tuner(json.loads(sys.argv[1]), log_level=LoggingSeverity.WARN)
print(json.dumps([status, node.stats, node.timings]), flush=True)
"""


def _start_sims(hosts, layout, directory):
    """Start ``mjopd sim`` per ``layout`` [(host, workers, prefix)]; wait until ready."""
    import subprocess

    started = []
    for host, workers, prefix in layout:
        log = os.path.join(directory, f'sim-{prefix}.log')
        with open(log, 'w') as output:
            process = hosts.popen(host, [sys.executable, '-m', 'mjopd_ros.cli', 'sim',
                                         '--workers', str(workers), '--prefix', prefix],
                                  stdout=output, stderr=subprocess.STDOUT)
        started.append((process, log))
    deadline = time.monotonic() + 300.0
    for process, log in started:
        while 'ready:' not in open(log).read():
            if process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f'mjopd sim did not come up: {open(log).read()[-500:]}')
            time.sleep(0.2)
    return started


def _stop_sims(started):
    import signal

    for process, _ in started:
        os.killpg(process.pid, signal.SIGINT)
    for process, _ in started:
        process.wait(30)


def ga_rate(hosts, layout, values, directory):
    """Return {rollouts, ga_s, rollouts_per_s} of the GA from host 0 on workers per ``layout``."""
    started = _start_sims(hosts, layout, directory)
    try:
        workers = sum(n for _, n, _ in layout)
        values = dict(values, workers=['auto'], min_workers=workers)
        run = hosts.run(0, [sys.executable, '-c', TUNER_SCRIPT, json.dumps(values)],
                        timeout=900.0)
    finally:
        _stop_sims(started)
    lines = [line for line in run.stdout.splitlines() if line.startswith('[')]
    if run.returncode != 0 or not lines or json.loads(lines[-1])[0] != 0:
        raise RuntimeError(f'the tuner failed: {run.stderr[-1000:]}')
    _, stats, timings = json.loads(lines[-1])
    return {'rollouts': stats['rollouts'], 'ga_s': round(timings['ga'], 2),
            'rollouts_per_s': round(stats['rollouts'] / timings['ga'], 2)}


def hosts_main(argv=None):
    """Run ``mjopd bench hosts``; return the exit status."""
    import tempfile

    from mjopd_ros.cli.args import ArgumentParser, integer, parse_args
    from mjopd_ros.graph.netns import netns_hosts_available, NetnsHosts, ping_pong

    parser = ArgumentParser(
        prog='mjopd bench hosts',
        description='Control-step round trips across a veth link against loopback, and GA '
                    'rollouts per second with workers on one and two simulated hosts '
                    '(network namespaces on this machine; needs root).')
    parser.add_argument('--pings', type=integer(1, 1_000_000), default=2000,
                        help='measured JointState round trips per case (1 to 1000000, '
                             'default 2000)')
    parser.add_argument('--population', type=integer(2, 1000), default=4)
    parser.add_argument('--generations', type=integer(1, 1000), default=3)
    args, status = parse_args(parser, argv)
    if args is None:
        return status
    reason = netns_hosts_available()
    if reason:
        print(f'mjopd bench hosts: {reason}', file=sys.stderr)
        return 1
    env = {'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', '0'),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    udp = {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    values = {'population': args.population, 'generations': args.generations,
              'task.duration': 0.5, 'compare': False}
    figures = {}
    try:
        with NetnsHosts(3, env) as hosts, tempfile.TemporaryDirectory() as directory:
            for key, a, b, extra in (('step_two_hosts_veth', 0, 1, {}),
                                     ('step_one_host_udp_loopback', 0, 0, udp),
                                     ('step_one_host_shm', 0, 0, {})):
                figures[key] = ping_pong(hosts, a, b, args.pings, env=extra)
                print(f'{key}: {json.dumps(figures[key])}', flush=True)
            for key, layout in (('ga_workers_on_one_host', [(1, 2, 'hostA')]),
                                ('ga_workers_on_two_hosts', [(1, 1, 'hostA'),
                                                             (2, 1, 'hostB')])):
                figures[key] = ga_rate(hosts, layout, values, directory)
                print(f'{key}: {json.dumps(figures[key])}', flush=True)
    except (RuntimeError, OSError) as error:
        print(f'mjopd bench hosts: {error}', file=sys.stderr)
        return 1
    print(json.dumps(figures), flush=True)
    return 0


def main(argv=None):
    """Run ``python -m mjopd_ros.bench.hosts echo|ping``; return the exit status."""
    parser = argparse.ArgumentParser(prog='python -m mjopd_ros.bench.hosts',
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

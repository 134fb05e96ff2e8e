"""
Benchmark of the node graph (``mjopd bench graph``).

In one run it measures (a) the wall time per lock-step control step of
rollouts through a one-worker graph (median over rollouts, timed by the plant
from its first published state to its last received command), (b) the round
trip of a plain rclpy JointState ping-pong between two processes with the same
QoS and executor, and their ratio, (c) the real-time factor of a rollout, and
(d) rollouts per second with one and with two workers running concurrently.

``--robot NAME`` measures that shipped robot too, in the same run: the paper arm's
graph step first, then the robot's (its default task, its holding gains) and its
in-process step (:func:`mjopd_ros.core.rollout.simulate`, best of a few rollouts); the
goal of issue 18 is the robot's graph step at most the paper arm's graph step plus the
robot's in-process step plus :data:`GOAL_MARGIN_US`.
"""

import json
import os
import statistics
import subprocess
import sys
import time

from mjopd_ros.cli.args import add_compose_argument
from mjopd_ros.cli.args import ArgumentParser
from mjopd_ros.cli.args import integer
from mjopd_ros.cli.args import parse_args
from mjopd_ros.graph.bringup import child_environment
from mjopd_ros.graph.bringup import GraphBringup

PING_TOPIC = 'mjopd_bench_ping'
PONG_TOPIC = 'mjopd_bench_pong'

GOAL_MARGIN_US = 20.0
"""Issue 18: a robot's graph step may cost its in-process step plus this over the paper's."""


def bench_parser():
    """Return the argument parser of ``mjopd bench graph``."""
    parser = ArgumentParser(prog='mjopd bench graph',
                            description='Time lock-step rollouts through the node graph '
                                        'against a plain rclpy ping-pong.')
    parser.add_argument('--rollouts', type=integer(1, 10_000), default=5, metavar='N',
                        help='rollouts per measurement (1 to 10000), default 5')
    parser.add_argument('--pings', type=integer(1, 1_000_000), default=2000, metavar='N',
                        help='ping-pong round trips (1 to 1000000), default 2000')
    add_compose_argument(parser)
    parser.add_argument('--robot', default=None, metavar='NAME',
                        help='also measure this shipped robot (mjopd robots), in the same run')
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object of the figures instead of text')
    parser.add_argument('--echo', action='store_true', help=argparse_suppress())
    return parser


def argparse_suppress():
    """Return argparse.SUPPRESS (hides the internal --echo option)."""
    import argparse
    return argparse.SUPPRESS


def _qos():
    from mjopd_ros.interface.qos import reliable
    return reliable(10)


def echo_main():
    """Run the echo side of the ping-pong: republish every ping as a pong."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from mjopd_ros.ros.runner import rclpy_init

    try:
        with rclpy_init():
            node = Node('mjopd_bench_echo')
            try:
                publisher = node.create_publisher(JointState, PONG_TOPIC, _qos())
                node.create_subscription(JointState, PING_TOPIC, publisher.publish, _qos())
                rclpy.spin(node)
            finally:
                node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def ping_pong(context, count):
    """Return the median-free mean round trip (s) of ``count`` callback-driven pings."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    echo = subprocess.Popen([sys.executable, '-m', 'mjopd_ros.bench.graph', '--echo'],
                            env=child_environment(), stdin=subprocess.DEVNULL)
    node = Node('mjopd_bench_ping', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0],
                         velocity=[0.0, 0.0], effort=[0.0, 0.0])
        state = {'left': 0, 'start': 0.0, 'end': 0.0}
        publisher = node.create_publisher(JointState, PING_TOPIC, _qos())

        def pong(_):
            state['left'] -= 1
            if state['left'] > 0:
                publisher.publish(msg)
            else:
                state['end'] = time.perf_counter()
        node.create_subscription(JointState, PONG_TOPIC, pong, _qos())
        deadline = time.monotonic() + 60
        while publisher.get_subscription_count() < 1 or node.count_publishers(PONG_TOPIC) < 1:
            if time.monotonic() > deadline or echo.poll() is not None:
                raise RuntimeError('the echo process did not come up')
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)  # Let the subscriptions match both ways.
        results = []
        for batch in (min(200, count), count):  # warm-up, then the measurement
            state['left'] = batch
            state['end'] = 0.0
            state['start'] = time.perf_counter()
            publisher.publish(msg)
            deadline = time.monotonic() + 120
            while state['end'] == 0.0 and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.5)
            if state['end'] == 0.0:
                raise RuntimeError('ping-pong stalled (a message was lost)')
            results.append((state['end'] - state['start']) / batch)
        return results[-1]
    finally:
        executor.shutdown()
        node.destroy_node()
        echo.send_signal(2)
        try:
            echo.wait(10)
        except subprocess.TimeoutExpired:
            echo.kill()
            echo.wait()


def cpu_seconds(pids):
    """Return the user + system CPU seconds used so far by the processes ``pids``."""
    total = 0
    for pid in pids:
        try:
            with open(f'/proc/{pid}/stat') as handle:
                fields = handle.read().rpartition(')')[2].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])  # utime, stime (clock ticks)
    return total / os.sysconf('SC_CLK_TCK')


def _run_rollouts(ros, clients, per_worker, gains=(None, None)):
    """Run ``per_worker`` rollouts on every client concurrently; return (wall s, infos)."""
    left = {id(c): per_worker for c in clients}
    infos = []
    futures = {}

    def launch(client):
        futures[id(client)] = (client, client.rollout_async(*gains, timeout=120.0))

    begin = time.perf_counter()
    for client in clients:
        launch(client)
    while futures:
        ros.executor.spin_once(timeout_sec=0.1)
        for key, (client, future) in list(futures.items()):
            if future.done():
                record = future.result()
                if not record.ok:
                    raise RuntimeError(f'rollout {record.status}: {record.reason}')
                infos.append(client.rollout_info[client.last_start_ns])
                left[key] -= 1
                del futures[key]
                if left[key] > 0:
                    launch(client)
    return time.perf_counter() - begin, infos


def inprocess_step(task, kp, kd, repeats=5):
    """Return the best in-process wall time (s) per control step of ``task``'s rollout."""
    from mjopd_ros.core.rollout import simulate

    simulate(task, kp, kd)  # compile / warm the caches
    steps = task.trajectory.n_samples
    best = float('inf')
    for _ in range(repeats):
        begin = time.perf_counter()
        simulate(task, kp, kd)
        best = min(best, time.perf_counter() - begin)
    return best / steps


def measure_arm(context, args, robot=None):
    """
    Return the figures of one arm through 1 and 2 worker graphs (a dict, seconds).

    ``robot`` None is the paper arm with the graph's default task and gains; a shipped
    robot's name runs its default task with its holding gains.
    """
    from mjopd_ros.client.worker import WorkerClient
    from mjopd_ros.core.rollout import for_robot
    from mjopd_ros.core.ziegler_nichols import holding_gains
    from mjopd_ros.robots.models import paper_task, robot_model

    if robot is None:
        task, gains, node_parameters = paper_task(), (None, None), None
    else:
        task = for_robot(robot_model(robot))
        gains, node_parameters = holding_gains(task), {'robot': robot}
    steps = task.trajectory.n_samples
    figures = {'joints': len(task.start), 'inprocess_step': inprocess_step(
        task, *holding_gains(task))}
    rates = {}
    step_times = {}
    for workers in (1, 2):
        ros = _Ros(context, f'mjopd_bench_{workers}')
        graph = GraphBringup(workers, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             compose=args.compose, node_parameters=node_parameters)
        graph.start()
        try:
            if not graph.wait_ready(120.0):
                raise RuntimeError(f'{workers} worker graph(s) did not come up')
            clients = [WorkerClient(ros.node, ns, executor=ros.executor)
                       for ns in graph.namespaces]
            if robot is not None:
                for client in clients:
                    client.wait(client.set_task_parameters_async(
                        start=task.start, goal=task.goal, duration=task.duration,
                        control_period=task.control_period), 30.0)
            _run_rollouts(ros, clients, 1, gains)  # warm-up (JIT caches, discovery)
            pids = [child.pid for child in graph.children.values()]
            cpu = cpu_seconds(pids)
            wall, infos = _run_rollouts(ros, clients, args.rollouts, gains)
            rates[workers] = len(infos) / wall
            step_times[workers] = [int(info['wall_ns']) / steps * 1e-9 for info in infos]
            if workers == 1:
                end_to_end = wall / len(infos)
                # Outside the plant's step loop: gains, reset, start and plan, executed.
                figures['overhead'] = end_to_end - statistics.mean(
                    int(info['wall_ns']) * 1e-9 for info in infos)
                figures['cpu_step'] = (cpu_seconds(pids) - cpu) / (len(infos) * steps)
                figures['end_to_end'] = end_to_end
            for client in clients:
                client.destroy()
        finally:
            ros.close()
            graph.stop()
    figures.update(step=statistics.median(step_times[1]),
                   step2=statistics.median(step_times[2]), rates=rates, steps=steps,
                   sim_seconds=task.duration, rollouts=len(step_times[1]))
    return figures


def _json_figures(arm, rtt):
    return {'step_us': round(arm['step'] * 1e6, 1), 'pingpong_us': round(rtt * 1e6, 1),
            'ratio': round(arm['step'] / rtt, 3),
            'cpu_us_per_step': round(arm['cpu_step'] * 1e6, 1),
            'overhead_ms_per_rollout': round(arm['overhead'] * 1e3, 1),
            'rollouts_per_s': {str(k): round(v, 3) for k, v in arm['rates'].items()},
            'step_us_2_workers': round(arm['step2'] * 1e6, 1),
            'inprocess_step_us': round(arm['inprocess_step'] * 1e6, 2)}


def _print_arm(name, arm, rtt, compose):
    steps = arm['steps']
    layout = 'one process per worker' if compose else 'one process per node'
    print(f'{name} ({arm["joints"]} joints), worker graphs: {layout}')
    print(f'graph lock-step control step (1 worker, median of {arm["rollouts"]} '
          f'rollouts of {steps} steps): {arm["step"] * 1e6:.1f} us', flush=True)
    print(f'ratio step / ping-pong: {arm["step"] / rtt:.2f} (goal <= 1.2)')
    print(f'real-time factor: {arm["sim_seconds"] / (arm["step"] * steps):.2f} (step loop), '
          f'{arm["sim_seconds"] / arm["end_to_end"]:.2f} (whole rollout incl. reset, plan, '
          f'record)')
    print(f'rollouts per second: {arm["rates"][1]:.2f} with 1 worker, {arm["rates"][2]:.2f} '
          f'with 2 workers concurrently')
    print(f'control step with 2 workers busy: {arm["step2"] * 1e6:.1f} us; outside the step '
          f'loop: {arm["overhead"] * 1e3:.1f} ms per rollout; CPU of the worker processes: '
          f'{arm["cpu_step"] * 1e6:.1f} us per step; in-process step: '
          f'{arm["inprocess_step"] * 1e6:.2f} us')


def bench_main(argv=None):
    """Run ``mjopd bench graph``; return the exit status."""
    args, status = parse_args(bench_parser(), argv)
    if args is None:
        return status
    if args.echo:
        return echo_main()
    robot = None if args.robot in (None, 'paper_2dof') else args.robot
    if robot is not None:
        from mjopd_ros.robots.catalog import SHIPPED
        if robot not in SHIPPED:
            print(f'mjopd bench graph: argument --robot: unknown robot {robot!r} (one of '
                  f'{", ".join(SHIPPED)})', file=sys.stderr)
            return 2
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from mjopd_ros.ros.runner import rclpy_init

    sys.path.insert(0, '')
    context = rclpy.Context()
    with rclpy_init(context=context, signal_handler_options=SignalHandlerOptions.NO):
        try:
            _measure(context, args, robot)
        except Exception as error:  # noqa: B902 - one line, no traceback
            print(f'mjopd bench graph: {error}', file=sys.stderr)
            return 1
    return 0


def _measure(context, args, robot):
    """Measure the ping-pong, the paper arm and ``robot`` (or None) in ``context``; print."""
    say = (lambda *a, **k: None) if args.json else print
    load_before = os.getloadavg()[0]
    rtt = ping_pong(context, args.pings)
    say(f'ping-pong round trip (JointState, 2 processes): {rtt * 1e6:.1f} us', flush=True)
    paper = measure_arm(context, args)
    arm = measure_arm(context, args, robot) if robot is not None else paper
    goal = paper['step'] + arm['inprocess_step'] + GOAL_MARGIN_US * 1e-6
    if args.json:
        result = dict(_json_figures(arm, rtt), compose=args.compose,
                      load=round(os.getloadavg()[0], 2), robot=robot or 'paper_2dof',
                      joints=arm['joints'])
        if robot is not None:
            result.update(paper_arm=_json_figures(paper, rtt),
                          goal_step_us=round(goal * 1e6, 1),
                          goal_met=bool(arm['step'] <= goal),
                          load_before=round(load_before, 2))
        print(json.dumps(result))
        return
    _print_arm('paper_2dof', paper, rtt, args.compose)
    if robot is not None:
        _print_arm(robot, arm, rtt, args.compose)
        print(f'goal: {robot} graph step <= paper step + {robot} in-process step + '
              f'{GOAL_MARGIN_US:.0f} us = {goal * 1e6:.1f} us: '
              f'{"met" if arm["step"] <= goal else "not met"} '
              f'({arm["step"] * 1e6:.1f} us)')
    print(f'load average (1 min): {load_before:.2f} before, {os.getloadavg()[0]:.2f} after')


class _Ros:
    def __init__(self, context, name):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.node = Node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


if __name__ == '__main__':
    sys.exit(bench_main())

"""
Replay + live evaluator end to end on this session's isolated DDS domain.

A bag is written from in-process rollouts; ``mjopd replay`` publishes it under
another namespace, a live ``evaluator`` there measures every rollout, and its
metrics must equal the offline metrics of the same bag and the metrics of
the original in-process rollouts exactly.
"""

import json
import os
import subprocess
import sys
import time

from mjopd_ros import bag
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.robot import RobotModel
from mjopd_ros.core.rollout import simulate, Task
import pytest
from test_bag import DIVERGING_GAINS, MJ, NS_PER_S, record_rollout, write_run_bag, ZN

pytestmark = pytest.mark.ros

# Without saturation the paper's MJ-OPD gains diverge on this plant within a few samples,
# so this short task has one completed and two diverged rollouts.
TASK = Task(duration=0.5, robot=RobotModel(torque_limits=(1e5, 1e5)))
EVALUATOR_ARGS = ['-p', 'duration:=0.5', '-p', 'torque_limits:=[100000.0, 100000.0]']


def _end(process):
    """End a process we started (SIGINT, then SIGKILL) and return its output."""
    if process.poll() is None:
        process.send_signal(2)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)
    out, err = process.communicate(timeout=10)
    return out, err


def _spawn(args):
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))


@pytest.fixture(scope='module')
def replay_bag(tmp_path_factory):
    """Return (path, {label: in-process record}) of a bag with three rollouts in /w0."""
    path = tmp_path_factory.mktemp('replay') / 'bag'
    made = write_run_bag(path, task=TASK, tune=False, close=False)
    recorder = made['recorder']
    records = dict(made['records'])
    label = 'candidate/joint2/1/0'
    records[label], _, _ = record_rollout(recorder, '/w0', label, TASK, *DIVERGING_GAINS,
                                          7 * NS_PER_S)
    recorder.close('completed')
    return path, records


class Listener:
    """An rclpy subscriber of the evaluator's ~/metrics_json, in its own context."""

    def __init__(self, topic):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('metrics_listener', context=self.context)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.received = []
        self.node.create_subscription(String, topic,
                                      lambda m: self.received.append(json.loads(m.data)), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.topic = topic

    def wait_for_publisher(self, timeout):
        """Wait until the evaluator's publisher is discovered (so its result reaches us)."""
        deadline = time.monotonic() + timeout
        while self.node.count_publishers(self.topic) < 1:
            assert time.monotonic() < deadline, f'no publisher of {self.topic}'
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for(self, count, timeout):
        deadline = time.monotonic() + timeout
        while len(self.received) < count and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.1)
        return self.received

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def test_live_metrics_of_a_replay_equal_offline_and_in_process_metrics(replay_bag):
    path, records = replay_bag
    run = bag.read_run(path)
    offline = {entry['start_ns']: (entry['label'], metrics(entry['record']))
               for entry in run.rollouts}
    assert [e['status'] for e in run.rollouts] == ['completed', 'diverged', 'diverged']

    listener = Listener('/replay/evaluator/metrics_json')
    evaluator = _spawn(['-m', 'mjopd_ros.nodes.evaluator', '--ros-args', '-r',
                        '__ns:=/replay', '-p', 'count:=3', *EVALUATOR_ARGS])
    replay = None
    try:
        listener.wait_for_publisher(30)
        replay = _spawn(['-m', 'mjopd_ros.cli', 'replay', str(path), '--namespace', '/replay',
                         '--wait-subscribers', '1', '--wait-timeout', '30'])
        out, err = replay.communicate(timeout=60)
        assert replay.returncode == 0, err
        assert 'replayed' in err and 'of 3 rollouts' in err
        live = listener.wait_for(3, timeout=30)
        evaluator.wait(timeout=30)
        assert evaluator.returncode == 0
    finally:
        listener.close()
        if replay is not None:
            _end(replay)
        log = _end(evaluator)[1]
    assert len(live) == 3, log
    assert log.count('[replay.evaluator]: rollout t=') == 3
    for document in live:
        label, expected = offline[document['start_ns']]
        assert document['namespace'] == '/replay'
        assert document['status'] == run.rollout(label)['status'], (document['reason'], log)
        assert document['samples'] == records[label].q.shape[0]
        assert document['metrics'] == expected  # Live == offline, exactly.
        assert document['metrics'] == metrics(simulate(TASK, *{
            'zn-pd': ZN, 'mj-opd': MJ, 'candidate/joint2/1/0': DIVERGING_GAINS}[label]))


def test_bag_replay_node_with_labels_and_rate(replay_bag):
    path, _ = replay_bag
    listener = Listener('/w0/evaluator/metrics_json')
    evaluator = _spawn(['-m', 'mjopd_ros.nodes.evaluator', '--ros-args', '-r', '__ns:=/w0',
                        '-p', 'count:=1', *EVALUATOR_ARGS])
    replay = None
    try:
        listener.wait_for_publisher(30)
        replay = _spawn(['-m', 'mjopd_ros.nodes.bag_replay', '--ros-args', '-p',
                         f'bag:={path}', '-p', 'labels:=[mj-opd]', '-p', 'rate:=1.0',
                         '-p', 'wait_subscribers:=1', '-p', 'wait_timeout:=30.0'])
        out, err = replay.communicate(timeout=60)
        assert replay.returncode == 0, err
        assert 'of 1 rollouts' in err
        live = listener.wait_for(1, timeout=30)
        evaluator.wait(timeout=30)
    finally:
        listener.close()
        if replay is not None:
            _end(replay)
        _end(evaluator)
    assert [d['status'] for d in live] == ['diverged']
    assert live[0]['metrics'] == metrics(simulate(TASK, *MJ))


@pytest.mark.parametrize('args, message', [
    (['-m', 'mjopd_ros.cli', 'replay', '{missing}'], 'mjopd replay: error: {missing}: no such '
                                                     'bag directory'),
    (['-m', 'mjopd_ros.nodes.bag_replay', '--ros-args', '-p', 'bag:={missing}'],
     'bag_replay: error: {missing}: no such bag directory'),
    (['-m', 'mjopd_ros.nodes.evaluator', '--ros-args', '-p', 'bag:={missing}'],
     'evaluator: error: {missing}: no such bag directory'),
    (['-m', 'mjopd_ros.cli', 'replay', '{missing}', '--rate', '-1'],
     'mjopd replay: error: argument --rate: -1 is too small; expected a number from 0 to 1000'),
])
def test_bad_bag_or_argument_is_one_line(tmp_path, args, message):
    missing = tmp_path / 'missing'
    args = [a.format(missing=missing) for a in args]
    result = subprocess.run([sys.executable, *args], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [message.format(missing=missing)]

"""
Replay + live evaluator end to end on this session's isolated DDS domain.

A bag is written from in-process rollouts; ``mjopd replay`` publishes it under
another namespace, a live ``evaluator`` there measures every rollout, and its
metrics must equal the offline metrics of the same bag and the metrics of
the original in-process rollouts exactly: for the paper arm, with sensing on, and for
the UR5e (a ``mjopd tune --robot ur5e`` bag, the evaluator given the bag's robot).
"""

from dataclasses import replace
import json
import os
import subprocess
import sys
import time

from mjopd_ros import bag
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.record import build_record
from mjopd_ros.core.rollout import simulate, Task
from mjopd_ros.core.sensing import preset
from mjopd_ros.robots.models import paper_robot, paper_task
from mjopd_ros.tuner.streams import synthesized_streams
import numpy as np
import pytest
from test_bag import DIVERGING_GAINS, MJ, NS_PER_S, record_rollout, write_run_bag, ZN

pytestmark = pytest.mark.ros

# Without saturation the paper's MJ-OPD gains diverge on this plant within a few samples,
# so this short task has one completed and two diverged rollouts.
TASK = Task(duration=0.5, robot=replace(paper_robot(), torque_limits=(1e5, 1e5)))
EVALUATOR_ARGS = ['-p', 'duration:=0.5', '-p', 'torque_limits:=[100000.0, 100000.0]']
# Sensing on (docs/design.md section 7): the typical preset with position noise, the paper's
# limits.
SENSED_TASK = paper_task(duration=0.5, seed=4,
                         sensing=replace(preset('typical'), position_noise=1e-5))
SENSED_ARGS = ['-p', 'duration:=0.5', '-p', 'sensing.seed:=4'] + [
    arg for name, value in SENSED_TASK.sensing.as_dict().items()
    for arg in ('-p', f'sensing.{name}:={value}')]
# A small UR5e tuning run (in-process backend) recorded into a bag.
UR5E_TUNE = ['--robot', 'ur5e', '--duration', '0.3', '--population', '4', '--generations', '1']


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


def _live_metrics(path, namespace, count, evaluator_args, replay_args=(), values=None):
    """
    Return (metrics_json documents, evaluator log) of a live evaluator on a replay.

    ``values``: a :class:`Listener` of another evaluator output, also waited for.
    """
    listener = Listener(f'{namespace}/evaluator/metrics_json')
    evaluator = _spawn(['-m', 'mjopd_ros.nodes.evaluator', '--ros-args', '-r',
                        f'__ns:={namespace}', '-p', f'count:={count}', *evaluator_args])
    replay = None
    try:
        listener.wait_for_publisher(30)
        if values is not None:
            values.wait_for_publisher(30)
        replay = _spawn(['-m', 'mjopd_ros.cli', 'replay', str(path), '--namespace', namespace,
                         '--wait-subscribers', '1', '--wait-timeout', '30', *replay_args])
        out, err = replay.communicate(timeout=60)
        assert replay.returncode == 0, err
        assert 'replayed' in err and f'of {count} rollouts' in err
        live = listener.wait_for(count, timeout=30)
        if values is not None:
            values.wait_for(count, timeout=30)
        evaluator.wait(timeout=30)
        assert evaluator.returncode == 0
    finally:
        listener.close()
        if replay is not None:
            _end(replay)
        log = _end(evaluator)[1]
    return live, log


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
    """An rclpy subscriber of the evaluator's ~/metrics_json (or ``kind``), in its own context."""

    def __init__(self, topic, kind=None, convert=None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        if kind is None:
            kind, convert = String, (lambda m: json.loads(m.data))
        convert = convert or (lambda m: m)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('metrics_listener', context=self.context)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.received = []
        self.node.create_subscription(kind, topic,
                                      lambda m: self.received.append(convert(m)), qos)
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
    live, log = _live_metrics(path, '/replay', 3, EVALUATOR_ARGS)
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


def test_live_metrics_of_a_sensed_replay_are_those_of_the_true_state(tmp_path):
    """
    With the plant's sensing parameters the evaluator measures the true state.

    The bag holds what the in-process backend writes (the streams a sensed graph sends:
    ``joint_states`` is what the controller saw, ``executed_trajectory`` the truth).
    """
    path = tmp_path / 'sensed'
    recorder = bag.BagRecorder(path, {'task': SENSED_TASK})
    references = {}
    dt_ns = round(SENSED_TASK.control_period * NS_PER_S)
    for i, (label, gains) in enumerate((('zn-pd', ZN), ('mj-opd', MJ))):
        record = simulate(SENSED_TASK, *gains)
        start_ns = (i + 1) * NS_PER_S
        for topic, msgtype, data, stamp in synthesized_streams(
                '/w0', start_ns, record, SENSED_TASK.trajectory):
            recorder.write_raw(topic, msgtype, data, stamp)
        count = record.q.shape[0]
        recorder.rollout(label, '/w0', start_ns, start_ns + (count - 1) * dt_ns,
                         count, record.status, *gains)
        references[start_ns] = record
    recorder.close('completed')
    run = bag.read_run(path)
    live, log = _live_metrics(path, '/sensed', 2, SENSED_ARGS)
    assert sorted(d['start_ns'] for d in live) == sorted(references), log
    for document in live:
        record = references[document['start_ns']]
        assert (document['status'], document['reason']) == ('completed', ''), log
        assert document['samples'] == record.q.shape[0] == SENSED_TASK.trajectory.n_samples
        expected = metrics(record)
        assert document['metrics'] == expected  # Live == in-process, exactly.
        entry = next(e for e in run.rollouts if e['start_ns'] == document['start_ns'])
        assert metrics(entry['record']) == expected  # == offline (the bag reader)
        # Measuring what the controller saw instead would give other numbers.
        seen = build_record(SENSED_TASK.trajectory, SENSED_TASK.robot.torque_limits,
                            record.qm, record.qdm, record.q_des, record.qd_des,
                            record.command, record.status)
        assert metrics(seen) != expected


@pytest.fixture(scope='module')
def ur5e_bag(tmp_path_factory):
    """Return the path of the bag of ``mjopd tune --robot ur5e`` (a small GA, in-process)."""
    path = tmp_path_factory.mktemp('ur5e') / 'bag'
    done = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'tune', *UR5E_TUNE, '--bag',
                           str(path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return path


def test_live_metrics_of_a_ur5e_replay_equal_evaluate_and_in_process(ur5e_bag, tmp_path,
                                                                     capsys):
    """
    A UR5e bag replayed to an evaluator given the bag's robot: six joints' metrics.

    The evaluator gets the robot the way a worker's nodes do (``robot`` and the bag's URDF
    text as ``robot_description``); its joints, torque limits and task come from it.
    """
    from mjopd_ros import cli
    from mjopd_ros.graph.processes import robot_params_text
    from mjopd_ros.interface.messages import metrics_labels, metrics_values
    from std_msgs.msg import Float64MultiArray

    run = bag.read_run(ur5e_bag)
    robot = run.task.robot
    joints = list(robot.joints)
    assert len(joints) == 6 and run.settings['task']['robot']['urdf'] == robot.urdf
    assert not run.task.sensing.ideal and run.task.control_period == 0.002  # its profile
    assert cli.main(['evaluate', str(ur5e_bag), '--json', '--out',
                     str(tmp_path / 'report')]) == 0
    evaluated = {e['start_ns']: e for e in json.loads(capsys.readouterr().out)['rollouts']}
    labels = ['zn-pd', 'mj-opd']
    entries = {e['start_ns']: e for e in run.rollouts if e['label'] in labels}
    assert sorted(e['label'] for e in entries.values()) == sorted(labels)
    params = tmp_path / 'evaluator.yaml'
    # The plant's control period and sensing (the UR5e's profile: 2 ms, typical sensing),
    # as the evaluator's documentation asks (robot_params_text gives sensing.* to plants).
    text = robot_params_text({'robot': robot.name, 'robot_description': robot.urdf,
                              'duration': run.task.duration,
                              'control_period': run.task.control_period})
    text += '/**/evaluator:\n  ros__parameters:\n' + ''.join(
        f'    sensing.{k}: {json.dumps(v)}\n' for k, v in run.task.sensing.as_dict().items())
    params.write_text(text)
    arrays = Listener('/ur5e/evaluator/metrics_values', Float64MultiArray)
    try:
        live, log = _live_metrics(ur5e_bag, '/ur5e', 2, ['--params-file', str(params)],
                                  [arg for label in labels for arg in ('--label', label)],
                                  values=arrays)
    finally:
        arrays.close()
    assert sorted(d['start_ns'] for d in live) == sorted(entries), log
    assert len(arrays.received) == 2, log
    for document in live:
        start_ns = document['start_ns']
        entry = entries[start_ns]
        assert (document['status'], document['reason']) == ('completed', ''), log
        assert document['samples'] == entry['samples'] == run.task.trajectory.n_samples
        expected = metrics(entry['record'])  # What mjopd evaluate measures (the bag reader).
        assert list(document['metrics']) == joints
        assert document['metrics'] == expected == evaluated[start_ns]['metrics']  # Exactly.
        assert expected == metrics(simulate(run.task, entry['kp'], entry['kd']))  # In-process.
        msg = next(m for m in arrays.received if m.data[0] == float(start_ns))
        assert [d.label for d in msg.layout.dim] == metrics_labels(joints)
        assert list(msg.data) == list(metrics_values(joints, start_ns, entry['samples'],
                                                     entry['samples'], 0, expected).data)
    assert log.count('[ur5e.evaluator]: rollout t=') == 2


def test_metrics_values_need_the_metrics_of_every_joint():
    """~/metrics_values of a UR5e names 6 x 14 numbers; metrics of other joints are refused."""
    from mjopd_ros.core.rollout import for_robot
    from mjopd_ros.core.ziegler_nichols import holding_gains
    from mjopd_ros.interface.messages import metrics_labels, metrics_pairs, metrics_values
    from mjopd_ros.robots.models import robot_model

    task = for_robot(robot_model('ur5e'), duration=0.05)
    values = metrics(simulate(task, *holding_gains(task)))
    joints = list(task.joints)
    msg = metrics_values(joints[::-1], 1, 51, 51, 0, values)
    labels = metrics_labels(joints[::-1])
    assert [d.label for d in msg.layout.dim] == labels and len(labels) == 4 + 6 * 14
    got = dict(zip(labels, msg.data))
    assert got['wrist_3_joint.jerk_max'] == values['wrist_3_joint']['jerk_max']
    assert got['shoulder_pan_joint.cost.dT'] == values['shoulder_pan_joint']['cost_terms']['dT']
    assert labels[4] == 'wrist_3_joint.accel_sq_error'
    with pytest.raises(ValueError, match=r"^metrics of joints \['shoulder_pan_joint', .*\] "
                                         r"have no joint 'joint1'$"):
        metrics_pairs(['joint1', 'joint2'], values)


@pytest.mark.slow
def test_live_metrics_of_a_sensed_graph_are_those_of_the_true_state(tmp_path):
    """An evaluator beside a sensed graph (executed_trajectory comes last) measures the truth."""
    from graph_fixtures import RosTestNode

    from mjopd_ros.graph.bringup import GraphBringup

    sensing = {f'sensing.{name}': value for name, value in SENSED_TASK.sensing.as_dict().items()}
    log = tmp_path / 'nodes.log'
    evaluator = ros = listener = None
    with open(log, 'w') as output:
        graph = GraphBringup(1, compose=True, stdout=output, stderr=subprocess.STDOUT,
                             node_parameters=dict(sensing, **{'sensing.seed': SENSED_TASK.seed}))
        graph.start()
        try:
            assert graph.wait_ready(120.0), log.read_text()[-2000:]
            ros = RosTestNode('mjopd_test_sensed_evaluator')
            client = ros.client('')
            assert client.wait_for_services(30.0)
            ros.wait(client.set_task_parameters_async(duration=SENSED_TASK.duration))
            before = ros.node.count_subscribers('/executed_trajectory')
            listener = Listener('/evaluator/metrics_json')
            evaluator = _spawn(['-m', 'mjopd_ros.nodes.evaluator', '--ros-args', '-p',
                                'count:=2', *SENSED_ARGS])
            listener.wait_for_publisher(30)
            assert ros.spin_until(
                lambda: ros.node.count_subscribers('/executed_trajectory') > before, 30.0)
            time.sleep(1.0)  # Until the graph's publishers matched the evaluator too.
            records = [ros.wait(client.rollout_async(*gains, timeout=60.0), 70.0)
                       for gains in (ZN, MJ)]
            live = listener.wait_for(2, timeout=30)
            evaluator.wait(timeout=30)
        finally:
            if listener is not None:
                listener.close()
            if ros is not None:
                ros.close()
            evaluator_log = _end(evaluator)[1] if evaluator is not None else ''
            codes = graph.stop()
    assert all(code == 0 for code in codes.values()), (codes, log.read_text()[-3000:])
    assert len(live) == 2, evaluator_log
    for document, record, gains in zip(sorted(live, key=lambda d: d['start_ns']), records,
                                       (ZN, MJ)):
        expected = simulate(SENSED_TASK, *gains)
        assert np.array_equal(record.q, expected.q)  # The graph ran the in-process rollout.
        assert (document['status'], document['reason']) == ('completed', ''), evaluator_log
        assert document['metrics'] == metrics(expected)  # Live == in-process, exactly.


def test_the_evaluator_checks_sensing_as_the_plant_does():
    """The plant's ``sensing.*`` names, defaults and messages, at start and on a change."""
    import rclpy
    from rclpy.parameter import Parameter

    from mjopd_ros.config.plant import SENSING_PARAMETERS
    from mjopd_ros.config.values import ParameterError
    from mjopd_ros.nodes.evaluator import Evaluator

    rclpy.init(args=['--ros-args', '-p', 'sensing.command_delay:=-1'])
    try:
        with pytest.raises(ParameterError, match=r'^sensing.command_delay must be >= 0, got -1$'):
            Evaluator()
    finally:
        rclpy.try_shutdown()
    rclpy.init()
    try:
        node = Evaluator()
        try:
            assert {name: node.get_parameter(name).value for name in SENSING_PARAMETERS} \
                == SENSING_PARAMETERS
            result, = node.set_parameters([Parameter('sensing.velocity_estimate', value='fast')])
            assert (result.successful, result.reason) == (
                False, "sensing.velocity_estimate must be one of ['exact', 'difference'], got "
                       "'fast'")
            result, = node.set_parameters([Parameter('sensing.command_delay', value=2)])
            assert result.successful and node.get_parameter('sensing.command_delay').value == 2
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def _evaluator(args):
    """Return (joints, torque_limits, trajectory) of an Evaluator built with ``args``."""
    import rclpy

    from mjopd_ros.nodes.evaluator import Evaluator

    rclpy.init(args=['--ros-args', *args])
    try:
        node = Evaluator()
        try:
            return (node.joints, list(node.get_parameter('torque_limits').value),
                    node.trajectory)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_the_evaluator_takes_the_robot_as_the_worker_nodes_do():
    """Joints, torque limits and task from ``robot``; the paper arm's as before by default."""
    from mjopd_ros.config.values import ParameterError
    from mjopd_ros.core.rollout import for_robot
    from mjopd_ros.robots.models import robot_model

    joints, limits, trajectory = _evaluator([])
    assert (joints, limits) == (['joint1', 'joint2'], [150.0, 15.0])
    paper = paper_task().trajectory
    assert np.array_equal(trajectory.jerk, paper.jerk) and trajectory.n_samples == 2001
    ur5e = robot_model('ur5e')
    task = for_robot(ur5e)
    for order in (list(ur5e.joints), list(ur5e.joints)[::-1]):
        columns = [list(ur5e.joints).index(j) for j in order]
        joints, limits, trajectory = _evaluator(['-p', 'robot:=ur5e', '-p',
                                                 f'joints:=[{", ".join(order)}]'])
        assert joints == order
        assert limits == [ur5e.torque_limits[i] for i in columns]
        assert np.array_equal(trajectory.acceleration, task.trajectory.acceleration[:, columns])
        assert np.array_equal(trajectory.jerk, task.trajectory.jerk[:, columns])
    with pytest.raises(ParameterError, match=r"^joints \['joint1', 'joint2'\] of evaluator does "
                                             r'not name shoulder_pan_joint, .*: the robot ur5e '
                                             r'has joints \[.*\]$'):
        _evaluator(['-p', 'robot:=ur5e', '-p', 'joints:=[joint1, joint2]'])
    with pytest.raises(ParameterError, match=r"^robot must be one of .*, got 'ur6'$"):
        _evaluator(['-p', 'robot:=ur6'])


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

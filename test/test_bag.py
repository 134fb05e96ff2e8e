"""
Bag layer: BagRecorder -> read_run round trip, layout, errors and recovery.

The rollout streams are built exactly as a raw rclpy subscription hands them
over: rclpy message classes serialized with ``rclpy.serialization``. The
helpers here (:func:`write_run_bag`) are shared with test_evaluate and
test_replay.
"""

from dataclasses import replace
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import textwrap

from builtin_interfaces.msg import Duration
from mjopd_ros import bag
from mjopd_ros import cli
from mjopd_ros.core import gains
from mjopd_ros.core.control_law import pd_law
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import simulate, Task
from mjopd_ros.core.tuning import SequentialTuning, TuningSettings
from mjopd_ros.robots.models import paper_robot, paper_task
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
import trajectory_msgs.msg
import yaml

NS_PER_S = 1_000_000_000
ZN = gains.preset('zn-pd-paper')
MJ = gains.preset('mj-opd-paper')
# A task on which large gains diverge within a few samples (huge torque limits).
DIVERGING_TASK = Task(duration=0.05, robot=replace(paper_robot(), torque_limits=(1e5, 1e5)))
DIVERGING_GAINS = ((5000.0, 1000.0), (1000.0, 1000.0))


def _stamp(msg_stamp, ns):
    msg_stamp.sec = ns // NS_PER_S
    msg_stamp.nanosec = ns % NS_PER_S


def _point(positions, velocities, offset_ns, accelerations=None, effort=None):
    point = trajectory_msgs.msg.JointTrajectoryPoint(positions=list(positions),
                                                     velocities=list(velocities))
    if accelerations is not None:
        point.accelerations = list(accelerations)
    if effort is not None:
        point.effort = list(effort)
    point.time_from_start = Duration(sec=offset_ns // NS_PER_S, nanosec=offset_ns % NS_PER_S)
    return point


def _joint_state(ns, joints, position=None, velocity=None, effort=None):
    msg = JointState()
    _stamp(msg.header.stamp, ns)
    msg.name = list(joints)
    if position is not None:
        msg.position = [float(v) for v in position]
    if velocity is not None:
        msg.velocity = [float(v) for v in velocity]
    if effort is not None:
        msg.effort = [float(v) for v in effort]
    return msg


def rollout_wire(task, record, kp, kd, start_ns, joints=JOINT_NAMES, clock_period_ns=10**7):
    """
    Return the wire messages of one lock-step rollout, in the order a recorder sees them.

    Each item is ``(stream name, msgtype, serialized bytes, stamp_ns)``.
    """
    traj = task.trajectory
    dt_ns = int(round(task.control_period * NS_PER_S))
    out = []

    def add(name, msgtype, msg, stamp):
        out.append((name, msgtype, serialize_message(msg), stamp))

    plan = trajectory_msgs.msg.JointTrajectory()
    _stamp(plan.header.stamp, start_ns)
    plan.joint_names = list(joints)
    plan.points = [_point(traj.position[k], traj.velocity[k], k * dt_ns,
                          accelerations=traj.acceleration[k]) for k in range(traj.n_samples)]
    add('planned_trajectory', bag.TRAJECTORY, plan, start_ns)
    for k in range(traj.n_samples):
        add('desired_joint_states', bag.JOINT_STATE,
            _joint_state(start_ns + k * dt_ns, joints, traj.position[k], traj.velocity[k]),
            start_ns + k * dt_ns)
    count = record.q.shape[0]
    next_clock = start_ns
    for k in range(count):
        t = start_ns + k * dt_ns
        applied = record.tau[k - 1] if k > 0 else (0.0, 0.0)
        add('joint_states', bag.JOINT_STATE,
            _joint_state(t, joints, record.q[k], record.qd[k], applied), t)
        if t >= next_clock:
            clock = Clock()
            _stamp(clock.clock, t)
            add('clock', bag.CLOCK, clock, t)
            next_clock += clock_period_ns
        command = [pd_law((kp[j], kd[j]), (), traj.position[k, j], record.q[k, j],
                          traj.velocity[k, j], record.qd[k, j], 0.0)[0] for j in range(2)]
        add('joint_commands', bag.JOINT_STATE, _joint_state(t, joints, effort=command), t)
    executed = trajectory_msgs.msg.JointTrajectory()
    _stamp(executed.header.stamp, start_ns)
    executed.joint_names = list(joints)
    executed.points = [_point(record.q[k], record.qd[k], k * dt_ns, effort=record.tau[k])
                       for k in range(count)]
    add('executed_trajectory', bag.TRAJECTORY, executed, start_ns)
    return out


def record_rollout(recorder, namespace, label, task, kp, kd, start_ns, *, streams=True):
    """Simulate one rollout, write its wire messages and its /mjopd/rollouts entry."""
    record = simulate(task, kp, kd)
    dt_ns = int(round(task.control_period * NS_PER_S))
    wire = rollout_wire(task, record, kp, kd, start_ns) if streams else []
    for name, msgtype, data, stamp in wire:
        recorder.write_raw(bag.stream_topic(namespace, name), msgtype, data, stamp)
    count = record.q.shape[0]
    end_ns = start_ns + (count - 1) * dt_ns
    recorder.rollout(label, namespace, start_ns, end_ns, count, record.status, kp, kd)
    return record, end_ns, wire


def small_tuning(task, recorder, stamp_ns, *, population=4, generations=2):
    """Run a tiny in-process GA, recording candidates, progress and checkpoints."""
    tuning = SequentialTuning(TuningSettings(population=population, generations=generations,
                                             seed=3))
    written = []
    while not tuning.done:
        batch = tuning.ask()
        results = tuning.tell([simulate(task, c.kp, c.kd) for c in batch])
        for result in results:
            values = bag.candidate_values(result, worker='/w0')
            recorder.candidate(values, stamp_ns)
            written.append(values)
            stamp_ns += 1
        first = results[0].candidate
        if first.kind == 'candidate':
            solver = tuning.solver if first.joint not in tuning.results else None
            history = (tuning.results[first.joint] if solver is None else solver).history
            costs = [r.evaluation.cost for r in results]
            finite = [c for c in costs if math.isfinite(c)]
            best = min(results, key=lambda r: r.evaluation.cost).candidate
            j = JOINT_NAMES.index(first.joint)
            recorder.progress({'joint': first.joint, 'generation': first.generation,
                               'best_cost': history[-1],
                               'mean_cost': float(np.mean(finite)) if finite else math.inf,
                               'best_kp': best.kp[j], 'best_kd': best.kd[j],
                               'evaluations': tuning.evaluations, 'rollouts_per_s': 100.0,
                               'eta_s': 0.0}, stamp_ns)
            recorder.checkpoint(tuning.state(), stamp_ns)
    return tuning, written


def write_run_bag(path, *, namespace='/w0', task=None, tune=True, close=True,
                  chunk_size=bag.DEFAULT_CHUNK_SIZE):
    """
    Write a complete run bag: settings, a tiny GA, zn-pd and mj-opd rollouts, status.

    Returns a dict with the task, the records by label, the tuning and the candidates.
    """
    task = paper_task() if task is None else task
    settings = {'task': task, 'tuner': TuningSettings(population=4, generations=2, seed=3),
                'backend': 'test'}
    recorder = bag.BagRecorder(path, settings, chunk_size=chunk_size)
    tuning, candidates = small_tuning(task, recorder, 1) if tune else (None, [])
    records = {}
    wires = {}
    start = NS_PER_S
    for label, (kp, kd) in (('zn-pd', ZN), ('mj-opd', MJ)):
        records[label], end, wires[label] = record_rollout(recorder, namespace, label, task,
                                                           kp, kd, start)
        start = (end // NS_PER_S + 1) * NS_PER_S
    if close:
        recorder.close('completed', '', {'generations_done': {'joint2': 2, 'joint1': 2},
                                         'evaluations': len(candidates)})
    return {'task': task, 'records': records, 'wires': wires, 'tuning': tuning,
            'candidates': candidates, 'recorder': recorder}


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory):
    """Return (bag path, what write_run_bag returned) for one complete run bag."""
    path = tmp_path_factory.mktemp('run') / 'bag'
    return path, write_run_bag(path)


# -- round trip -------------------------------------------------------------------------
def test_metadata_is_version_9_mcap(run_bag):
    path, _ = run_bag
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['bag.mcap']
    assert info['custom_data'] == {'mjopd_layout': 'mjopd-bag/2'}
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/w0/joint_states']['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert topics['/mjopd/settings']['message_count'] == 1
    assert topics['/w0/joint_commands']['message_count'] == 2 * 2001
    assert (path / 'bag.mcap').read_bytes()[:8] == b'\x89MCAP0\r\n'


def test_streams_are_stored_unchanged(run_bag):
    path, made = run_bag
    expected = [(stamp, data) for label in ('zn-pd', 'mj-opd')
                for name, _, data, stamp in made['wires'][label] if name == 'joint_commands']
    with bag.BagReader(path) as reader:
        stored = [(t, bytes(data)) for _, _, t, data in reader.messages(['/w0/joint_commands'])]
    assert stored == expected


def test_round_trip_metrics_equal_in_process_metrics(run_bag):
    path, made = run_bag
    run = bag.read_run(path)
    assert [r['label'] for r in run.rollouts] == ['zn-pd', 'mj-opd']
    for label, (kp, kd) in (('zn-pd', ZN), ('mj-opd', MJ)):
        entry = run.rollout(label)
        assert entry['gains'] == {'joint1': {'p': kp[0], 'd': kd[0]},
                                  'joint2': {'p': kp[1], 'd': kd[1]}}
        assert entry['namespace'] == '/w0'
        assert entry['executed'] == 'match'
        record = entry['record']
        expected = simulate(made['task'], kp, kd)
        for name in ('q', 'qd', 'tau', 'q_des', 'qd_des', 'qdd_des', 'jerk_des', 't'):
            np.testing.assert_array_equal(getattr(record, name), getattr(expected, name))
        assert metrics(record) == metrics(expected)


def test_run_records_round_trip(run_bag):
    path, made = run_bag
    run = bag.read_run(path)
    assert run.settings['layout'] == 'mjopd-bag/2'
    assert run.settings['tuner']['population'] == 4
    assert bag.task_settings(run.task) == bag.task_settings(made['task'])
    # The reference, then per joint 4 + 3 (the elite is not evaluated again).
    assert len(run.candidates) == len(made['candidates']) == 1 + 2 * (4 + 3)
    for got, wrote in zip(run.candidates, made['candidates']):
        stamp = got.pop('stamp_ns')
        assert isinstance(stamp, int)
        assert got == wrote  # Floats in full precision, ints, booleans.
    assert [p['generation'] for p in run.progress] == [1, 2, 1, 2]
    assert [p['joint'] for p in run.progress] == ['joint2', 'joint2', 'joint1', 'joint1']
    assert run.checkpoints[-1] == json.loads(json.dumps(made['tuning'].state()))
    restored = SequentialTuning(made['tuning'].settings).restore(run.checkpoints[-1])
    assert restored.done and restored.gains() == made['tuning'].gains()
    assert run.status == {'state': 'completed', 'reason': '',
                          'generations_done': {'joint2': 2, 'joint1': 2}, 'evaluations': 15}


def test_labels_select_the_rebuilt_records(run_bag):
    path, _ = run_bag
    run = bag.read_run(path, labels=['mj-opd'])
    assert run.rollout('zn-pd')['record'] is None
    assert run.rollout('mj-opd')['record'] is not None


def test_diverged_rollout_round_trip(tmp_path):
    path = tmp_path / 'bag'
    kp, kd = DIVERGING_GAINS
    with bag.BagRecorder(path, {'task': DIVERGING_TASK}) as recorder:
        expected, _, _ = record_rollout(recorder, '', 'candidate/joint2/1/0',
                                        DIVERGING_TASK, kp, kd, 5 * NS_PER_S)
    assert expected.status == 'diverged' and 2 <= expected.q.shape[0] < 51
    run = bag.read_run(path)
    entry = run.rollout('candidate/joint2/1/0')
    assert entry['namespace'] == '' and entry['status'] == 'diverged'
    assert entry['record'].status == 'diverged'
    assert metrics(entry['record']) == metrics(expected)
    assert run.task.robot.torque_limits == (1e5, 1e5)


def test_rollout_entry_without_streams_has_no_record(tmp_path):
    path = tmp_path / 'bag'
    with bag.BagRecorder(path, {'task': paper_task()}) as recorder:
        record_rollout(recorder, '/w1', 'best/joint2/1', paper_task(), *ZN, NS_PER_S,
                       streams=False)
    entry = bag.read_run(path).rollout('best/joint2/1')
    assert entry['record'] is None and entry['samples'] == 2001


def test_rollout_entry_keeps_integral_gains_sampled_plant_and_seed(tmp_path):
    path = tmp_path / 'bag'
    seed = 2 ** 62 + 12345  # More digits than a float keeps.
    with bag.BagRecorder(path, {'task': paper_task()}) as recorder:
        recorder.rollout('best/joint1/2', '/w0', NS_PER_S, 2 * NS_PER_S, 1001, 'completed',
                         (100.0, 50.0), (10.0, 5.0), ki=(7.5, 0.0), plant=3, seed=seed)
        recorder.rollout('mj-opd', '/w0', 3 * NS_PER_S, 4 * NS_PER_S, 1001, 'completed',
                         (100.0, 50.0), (10.0, 5.0))
    run = bag.read_run(path)
    pid = run.rollout('best/joint1/2')
    assert pid['ki'] == (7.5, 0.0) and pid['plant'] == 3 and pid['seed'] == seed
    assert pid['gains'] == {'joint1': {'p': 100.0, 'd': 10.0, 'i': 7.5},
                            'joint2': {'p': 50.0, 'd': 5.0, 'i': 0.0}}
    pd = run.rollout('mj-opd')
    assert pd['ki'] is None and pd['plant'] is None and 'seed' not in pd
    assert pd['gains'] == {'joint1': {'p': 100.0, 'd': 10.0}, 'joint2': {'p': 50.0, 'd': 5.0}}


def test_write_accepts_dicts_and_rosbags_messages(tmp_path):
    path = tmp_path / 'bag'
    with bag.BagRecorder(path, {'task': paper_task()}) as recorder:
        recorder.write('/w0/clock', 'rosgraph_msgs/Clock', {'clock': {'sec': 3}}, 3 * NS_PER_S)
        msg = bag.from_dict(bag.JOINT_STATE, {'name': ['joint1'], 'position': [1.5]})
        recorder.write('/extra', bag.JOINT_STATE, msg, 7)
        with pytest.raises(ValueError, match="has no field 'bogus'"):
            recorder.write('/extra', bag.JOINT_STATE, {'bogus': 1}, 8)
        with pytest.raises(bag.BagError, match='holds sensor_msgs/msg/JointState, not'):
            recorder.write('/extra', bag.CLOCK, {}, 9)
    with bag.BagReader(path) as reader:
        found = {topic: bag.deserialize(t, data) for topic, t, _, data in
                 reader.messages(['/w0/clock', '/extra'])}
    assert found['/w0/clock'].clock.sec == 3
    assert found['/extra'].position.tolist() == [1.5]


def test_context_manager_records_failure(tmp_path):
    path = tmp_path / 'bag'
    with pytest.raises(RuntimeError):
        with bag.BagRecorder(path, {'task': paper_task()}):
            raise RuntimeError('worker lost')
    assert bag.read_run(path).status == {'state': 'failed', 'reason': 'RuntimeError: worker lost'}


def test_rosbags_and_rclpy_serialize_alike():
    # rclpy leaves its alignment padding uninitialized, so compare decoded messages.
    msg = _joint_state(12 * NS_PER_S + 5, JOINT_NAMES, (0.1, 0.2), (0.3, 0.4), (1.0, -2.0))
    as_dict = {'header': {'stamp': {'sec': 12, 'nanosec': 5}}, 'name': list(JOINT_NAMES),
               'position': [0.1, 0.2], 'velocity': [0.3, 0.4], 'effort': [1.0, -2.0]}
    ours = bag.serialize(bag.JOINT_STATE, as_dict)
    assert deserialize_message(ours, JointState) == msg
    theirs = bag.deserialize(bag.JOINT_STATE, serialize_message(msg))
    assert bytes(bag.serialize(bag.JOINT_STATE, theirs)) == ours
    # Bytes 17-19 are the alignment padding after the empty frame_id: uninitialized in rclpy.
    assert bag.serialize(bag.JOINT_STATE, msg)[:17] == ours[:17]


# -- errors -----------------------------------------------------------------------------
def _foreign_bag(path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = bag.typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/chatter', bag.STRING, typestore=store)
        writer.write(connection, 1, bag.serialize(bag.STRING, {'data': 'hello'}))


def _disagreeing_metadata(path):
    write_run_bag(path, tune=False)
    meta = path / 'metadata.yaml'
    info = yaml.safe_load(meta.read_text())
    for topic in info['rosbag2_bagfile_information']['topics_with_message_count']:
        if topic['topic_metadata']['name'] == '/w0/joint_states':
            topic['message_count'] = 7
    meta.write_text(yaml.safe_dump(info))


def _truncated(path):
    write_run_bag(path, tune=False)
    mcap = path / 'bag.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])


def _random_mcap(path):
    path.mkdir()
    (path / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': {
        'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': ['bag.mcap'],
        'duration': {'nanoseconds': 0}, 'starting_time': {'nanoseconds_since_epoch': 0},
        'message_count': 0, 'topics_with_message_count': []}}))
    (path / 'bag.mcap').write_bytes(np.random.default_rng(1).bytes(4096))


def _random_file(path):
    path.write_bytes(np.random.default_rng(2).bytes(1000))


def _unknown_layout(path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = bag.typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(bag.SETTINGS_TOPIC, bag.STRING, typestore=store)
        writer.write(connection, 0, bag.serialize(bag.STRING, {'data': json.dumps(
            {'layout': 'mjopd-bag/3', 'task': bag.task_settings(paper_task())})}))


def _no_metadata(path):
    write_run_bag(path, tune=False)
    (path / 'metadata.yaml').unlink()


ERROR_CASES = [
    ('missing', lambda p: None, '{p}: no such bag directory'),
    ('empty directory', lambda p: p.mkdir(), '{p}: not a rosbag2 bag (no metadata.yaml)'),
    ('random bytes', _random_file, '{p}: not a bag directory (a rosbag2 bag is a directory '
                                   'with metadata.yaml)'),
    ('random mcap', _random_mcap, '{p}: bag.mcap is not a readable MCAP file (File magic is '
                                  'invalid)'),
    ('truncated', _truncated, '{p}: bag.mcap is truncated (File end magic is invalid); an '
                              'interrupted recording? Rebuild it with: mjopd evaluate '
                              '--recover {p}'),
    ('no metadata', _no_metadata, '{p}: no metadata.yaml beside bag.mcap; an interrupted '
                                  'recording? Rebuild it with: mjopd evaluate --recover {p}'),
    ('disagreeing metadata', _disagreeing_metadata,
     '{p}: metadata.yaml disagrees with bag.mcap: topic /w0/joint_states '
     '(sensor_msgs/msg/JointState) has 7 messages in metadata.yaml and 4002 in the file'),
    ('foreign bag', _foreign_bag, '{p}: not an MJ-OPD bag: none of its 1 topics (/chatter) is '
                                  'one of /mjopd/settings, /mjopd/rollouts, ...'),
    ('unknown layout', _unknown_layout, "{p}: unknown layout version 'mjopd-bag/3' (this "
                                        'mjopd reads mjopd-bag/1 and mjopd-bag/2)'),
]


@pytest.mark.parametrize('make, expected', [c[1:] for c in ERROR_CASES],
                         ids=[c[0] for c in ERROR_CASES])
def test_bad_bags_raise_one_clear_line(tmp_path, capsys, make, expected):
    path = tmp_path / 'bag'
    path = make(path) or path
    message = expected.format(p=path)
    with pytest.raises(bag.BagError) as info:
        bag.read_run(path)
    assert str(info.value) == message
    assert cli.main(['evaluate', str(path), '--out', str(tmp_path / 'report')]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err == f'mjopd evaluate: error: {message}\n'


def test_evaluate_error_is_one_line_without_traceback(tmp_path):
    path = tmp_path / 'bag'
    _random_mcap(path)
    result = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'evaluate', str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stdout == ''
    assert result.stderr.splitlines() == [
        f'mjopd evaluate: error: {path}: bag.mcap is not a readable MCAP file (File magic is '
        f'invalid)']


# -- interrupted recordings -------------------------------------------------------------
KILLED_WRITER = textwrap.dedent("""
    import os, signal, sys
    sys.path.insert(0, {test_dir!r})
    from test_bag import write_run_bag
    made = write_run_bag({path!r}, close=False, chunk_size=4096)
    os.kill(os.getpid(), signal.SIGKILL)
""")


def test_sigkilled_recording_recovers_to_its_last_chunk(tmp_path):
    path = tmp_path / 'bag'
    script = KILLED_WRITER.format(test_dir=str(Path(__file__).parent), path=str(path))
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == -9, result.stderr
    assert not (path / 'metadata.yaml').exists()
    with pytest.raises(bag.BagError, match='no metadata.yaml beside bag.mcap'):
        bag.read_run(path)
    summary = bag.recover(path)
    assert summary['action'] == 'rewritten' and summary['chunks'] > 10
    assert (path / 'bag.mcap.orig').exists()
    run = bag.read_run(path)
    assert run.status is None  # The recorder never closed.
    assert len(run.checkpoints) == 4  # Each checkpoint closes a chunk.
    assert len(run.candidates) == 15
    # Everything but the unflushed tail of the mj-opd rollout survived.
    zn = run.rollout('zn-pd')
    assert zn['executed'] == 'match'
    assert metrics(zn['record']) == metrics(simulate(paper_task(), *ZN))
    assert bag.recover(path)['action'] == 'none'


def test_recover_rebuilds_lost_metadata_from_the_summary(tmp_path):
    path = tmp_path / 'bag'
    write_run_bag(path, tune=False)
    expected = bag.read_run(path)
    before = yaml.safe_load((path / 'metadata.yaml').read_text())
    (path / 'metadata.yaml').unlink()
    summary = bag.recover(path)
    assert summary == {'action': 'metadata',
                       'messages': before['rosbag2_bagfile_information']['message_count'],
                       'chunks': summary_chunks(path)}
    after = yaml.safe_load((path / 'metadata.yaml').read_text())
    assert after == before
    run = bag.read_run(path)
    assert metrics(run.rollout('mj-opd')['record']) == metrics(
        expected.rollout('mj-opd')['record'])


def summary_chunks(path):
    """Return the number of chunks in the MCAP summary of a bag."""
    from rosbags.rosbag2.storage_mcap import McapReader
    reader = McapReader(path / 'bag.mcap')
    reader.open()
    try:
        return len(reader.chunks)
    finally:
        reader.close()


def test_recover_errors(tmp_path):
    with pytest.raises(bag.BagError, match='no such bag directory'):
        bag.recover(tmp_path / 'none')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(bag.BagError, match=r'expected one \.mcap file to recover from, '
                                           r'found 0'):
        bag.recover(tmp_path / 'empty')
    (tmp_path / 'cut').mkdir()
    (tmp_path / 'cut' / 'cut.mcap').write_bytes(b'\x89MCAP0\r\n\x01\x05')
    with pytest.raises(bag.BagError, match='cut.mcap holds no complete chunk to recover'):
        bag.recover(tmp_path / 'cut')
    assert not (tmp_path / '.cut.recovering').exists()
    assert os.listdir(tmp_path / 'cut') == ['cut.mcap']


def test_recover_a_truncated_file_with_stale_metadata(tmp_path):
    path = tmp_path / 'bag'
    _truncated(path)
    summary = bag.recover(path)
    assert summary['action'] == 'rewritten' and summary['chunks'] >= 1
    run = bag.read_run(path)
    assert run.status is None and run.settings['layout'] == 'mjopd-bag/2'
    assert (path / 'bag.mcap.orig').stat().st_size > 0

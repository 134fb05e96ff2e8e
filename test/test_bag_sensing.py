"""
Bags recorded with sensing on (docs/design.md section 7): settings, rebuilt records, evaluate.

With sensing on, ``joint_states`` carries what the controller saw; the bag's settings
record the task's sensing and noise seed, and the record rebuilt from the bag takes the
true state and the applied torque from ``executed_trajectory``, so that it (and
``mjopd evaluate``) equals the in-process record of the same gains and task. The
in-process backend's bag carries the streams the sensed graph sends, bit for bit.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from mjopd_ros.bag import BagReader, read_run, task_from_settings, task_settings  # noqa: I100
from mjopd_ros.bag.codec import deserialize
from mjopd_ros.bag.layout import NS_PER_S, stream_topic
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.record import build_record
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.sensing import preset, Sensing
from mjopd_ros.robots.models import paper_task

SMALL = ['--duration', '0.3', '--population', '4', '--generations', '2']
SENSED = ['--sensing', 'typical', '--position-noise', '2e-5', '--noise-seed', '4', *SMALL]
STREAMS = ('joint_states', 'desired_joint_states', 'joint_commands', 'planned_trajectory',
           'executed_trajectory')
"""The streams of a rollout (clock aside: its period is the graph's)."""
FIELDS = ('q', 'qd', 'tau', 'qm', 'qdm', 'command', 't', 'q_des', 'qd_des')


def _tune(*args, timeout=300):
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', *args, '--json']
    done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


def test_settings_of_an_ideal_task_are_as_before_and_sensing_round_trips():
    ideal = task_settings(paper_task(duration=0.3))
    assert 'sensing' not in ideal and 'seed' not in ideal
    sensing = preset('typical')
    task = paper_task(duration=0.3, seed=7,
                      sensing=Sensing(**dict(sensing.as_dict(), position_noise=1e-4)))
    entry = task_settings(task)
    assert entry['sensing']['encoder_counts'] == sensing.encoder_counts
    assert entry['seed'] == 7
    back = task_from_settings({'task': json.loads(json.dumps(entry))})
    assert back.sensing == task.sensing and back.seed == 7
    with pytest.raises(ValueError, match='unknown sensing setting'):
        task_from_settings({'task': dict(entry, sensing={'encoder_bits': 3})})


def test_build_record_with_sensing_equals_the_in_process_record():
    task = paper_task(duration=0.2, sensing=Sensing(**dict(preset('typical').as_dict(),
                                                           position_noise=1e-4)), seed=3)
    ref = simulate(task, (3000.0, 300.0), (300.0, 20.0))
    record = build_record(task.trajectory, task.robot.torque_limits, ref.qm, ref.qdm,
                          ref.q_des, ref.qd_des, ref.command, 'completed',
                          sensing=task.sensing, seed=task.seed,
                          executed=(ref.q, ref.qd, ref.tau))
    for field in FIELDS:
        assert np.array_equal(getattr(record, field), getattr(ref, field)), field
    assert record.seed == 3 and record.status == ref.status
    with pytest.raises(ValueError, match='executed'):
        build_record(task.trajectory, task.robot.torque_limits, ref.qm, ref.qdm, ref.q_des,
                     ref.qd_des, ref.command, 'completed', sensing=task.sensing)


def test_build_record_with_ideal_sensing_is_todays():
    task = paper_task(duration=0.2)
    ref = simulate(task, (3000.0, 300.0), (300.0, 20.0))
    args = (task.trajectory, task.robot.torque_limits, ref.q, ref.qd, ref.q_des, ref.qd_des,
            ref.tau, 'completed')
    plain = build_record(*args)
    ideal = build_record(*args, sensing=Sensing(), seed=5, executed=(ref.q, ref.qd, ref.tau))
    for field in FIELDS + ('seed', 'status', 'joints'):
        a, b = getattr(plain, field), getattr(ideal, field)
        assert (a is None and b is None) or np.array_equal(a, b), field
    assert ideal.qm is None and ideal.command is None and ideal.seed is None


@pytest.mark.parametrize('robot', ['paper_2dof', 'ur5e'])
def test_synthesized_streams_of_a_sensed_rollout_rebuild_it(robot, tmp_path):
    """The in-process backend's streams: the measured state, the command, the truth."""
    from dataclasses import replace

    from mjopd_ros.bag import BagRecorder
    from mjopd_ros.core.rollout import for_robot
    from mjopd_ros.core.ziegler_nichols import holding_gains
    from mjopd_ros.robots.models import robot_model
    from mjopd_ros.tuner.streams import synthesized_streams

    task = replace(for_robot(robot_model(robot), duration=0.1), seed=6,
                   sensing=replace(preset('typical'), position_noise=1e-5))
    kp, kd = holding_gains(task)
    ref = simulate(task, kp, kd)
    start_ns = 3 * NS_PER_S
    recorder = BagRecorder(tmp_path / 'bag', {'task': task})
    for topic, msgtype, data, stamp in synthesized_streams('/inprocess', start_ns, ref,
                                                           task.trajectory, task.joints):
        recorder.write_raw(topic, msgtype, data, stamp)
    count = ref.q.shape[0]
    recorder.rollout('mj-opd', '/inprocess', start_ns, start_ns + (count - 1) * 1_000_000,
                     count, ref.status, kp, kd)
    recorder.close('completed')
    entry = read_run(tmp_path / 'bag').rollout('mj-opd')
    assert entry['executed'] == 'match'
    for field in FIELDS:
        assert np.array_equal(getattr(entry['record'], field), getattr(ref, field)), field
    with BagReader(tmp_path / 'bag') as reader:
        first = next(deserialize(msgtype, data) for _, msgtype, _, data
                     in reader.messages(['/inprocess/joint_states']))
    # t_0: what the controller saw, no torque applied yet (one zero per joint).
    assert np.array_equal(first.position, ref.qm[0]) and not np.array_equal(ref.qm[0],
                                                                            ref.q[0])
    assert np.array_equal(first.velocity, ref.qdm[0])
    assert first.effort.tolist() == [0.0] * len(task.joints)


@pytest.fixture(scope='module')
def sensed_bag(tmp_path_factory):
    """Return ``bag(backend)``: the bag of one sensed ``mjopd tune`` run (made once)."""
    made = {}

    def bag(backend):
        if backend not in made:
            path = tmp_path_factory.mktemp(backend) / 'sensed'
            workers = ['--workers', '1'] if backend == 'graph' else []
            _tune('--backend', backend, *workers, *SENSED, '--bag', str(path))
            made[backend] = path
        return made[backend]

    return bag


@pytest.mark.slow
@pytest.mark.parametrize('backend', ['inprocess', pytest.param('graph', marks=pytest.mark.ros)])
def test_a_sensed_bag_rebuilds_the_in_process_record(sensed_bag, backend, tmp_path):
    bag = sensed_bag(backend)
    run = read_run(bag)
    assert run.settings['task']['sensing']['encoder_counts'] == preset('typical').encoder_counts
    assert run.task.sensing.position_noise == 2e-5
    entry = run.rollout('mj-opd')
    assert entry['executed'] == 'match'
    assert entry['namespace'] == {'inprocess': '/inprocess', 'graph': ''}[backend]
    for label in ('mj-opd', 'zn-pd', 'best/joint1/2'):
        entry = run.rollout(label)
        record = entry['record']
        ref = simulate(run.task, entry['kp'], entry['kd'])
        for field in FIELDS:
            assert np.array_equal(getattr(record, field), getattr(ref, field)), (label, field)
        assert record.seed == ref.seed == run.task.seed
        assert record.status == ref.status
        # What the controller saw differs from the truth: the encoder and the noise.
        assert not np.array_equal(record.qm, record.q)
        assert not np.array_equal(record.command, record.tau)  # Delayed and rate-limited.
    done = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'evaluate', str(bag),
                           '--json', '--out', str(tmp_path / 'out')], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    rollouts = json.loads(done.stdout)['rollouts']
    ref = simulate(run.task, *(run.rollout('mj-opd')[k] for k in ('kp', 'kd')))
    assert [r for r in rollouts if r['label'] == 'mj-opd'][-1]['metrics'] == metrics(ref)


def _streams(path, entry, dt_ns):
    """Return {stream: {k: message}} of a bag rollout, the first message of each sample."""
    streams = {}
    with BagReader(path) as reader:
        end = entry['start_ns'] + (entry['samples'] - 1) * dt_ns
        topics = {stream_topic(entry['namespace'], name): name for name in STREAMS}
        for topic, msgtype, _, data in reader.messages(topics, entry['start_ns'], end + 1):
            msg = deserialize(msgtype, data)
            offset = msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec \
                - entry['start_ns']
            streams.setdefault(topics[topic], {}).setdefault(offset // dt_ns, msg)
    return streams


def _same(a, b, where):
    """Assert two decoded messages are equal but for their stamps, arrays exactly."""
    for field in a.__dataclass_fields__:
        x, y = getattr(a, field), getattr(b, field)
        if field == 'header':
            continue
        if field == 'points':
            assert len(x) == len(y), where
            for k, (p, q) in enumerate(zip(x, y)):
                _same(p, q, f'{where} point {k}')
        elif isinstance(x, np.ndarray):
            assert np.array_equal(x, y), f'{where}: {field}'
        else:
            assert x == y, f'{where}: {field}'


@pytest.mark.ros
@pytest.mark.slow
def test_the_sensed_in_process_streams_are_the_graphs(sensed_bag):
    """The in-process backend's synthesized streams: what the sensed graph sent, bit for bit."""
    inprocess, graph = read_run(sensed_bag('inprocess')), read_run(sensed_bag('graph'))
    dt_ns = round(inprocess.task.control_period * NS_PER_S)
    for label in ('mj-opd', 'zn-pd'):
        a, b = inprocess.rollout(label), graph.rollout(label)
        assert (a['kp'], a['kd'], a['samples']) == (b['kp'], b['kd'], b['samples'])
        ours = _streams(inprocess.path, a, dt_ns)
        theirs = _streams(graph.path, b, dt_ns)
        assert sorted(ours) == sorted(theirs) == sorted(STREAMS)
        assert [len(ours[name]) for name in STREAMS] == [a['samples']] * 3 + [1, 1]
        for name in STREAMS:
            assert sorted(ours[name]) == sorted(theirs[name]), (label, name)
            for k, msg in ours[name].items():
                _same(msg, theirs[name][k], f'{label} {name} sample {k}')

"""
Bags recorded with sensing on (DESIGN.md section 7): settings, rebuilt records, evaluate.

With sensing on, ``joint_states`` carries what the controller saw; the bag's settings
record the task's sensing and noise seed, and the record rebuilt from the bag takes the
true state and the applied torque from ``executed_trajectory``, so that it (and
``mjopd evaluate``) equals the in-process record of the same gains and task.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from mjopd_ros.bag import read_run, task_from_settings, task_settings  # noqa: I100
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.record import build_record
from mjopd_ros.core.rollout import simulate, Task
from mjopd_ros.core.sensing import preset, Sensing

SMALL = ['--duration', '0.3', '--population', '4', '--generations', '2']
FIELDS = ('q', 'qd', 'tau', 'qm', 'qdm', 'command', 't', 'q_des', 'qd_des')


def _tune(*args, timeout=300):
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', *args, '--json']
    done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


def test_settings_of_an_ideal_task_are_as_before_and_sensing_round_trips():
    ideal = task_settings(Task(duration=0.3))
    assert 'sensing' not in ideal and 'seed' not in ideal
    sensing = preset('typical')
    task = Task(duration=0.3, sensing=Sensing(**dict(sensing.as_dict(), position_noise=1e-4)),
                seed=7)
    entry = task_settings(task)
    assert entry['sensing']['encoder_counts'] == sensing.encoder_counts
    assert entry['seed'] == 7
    back = task_from_settings({'task': json.loads(json.dumps(entry))})
    assert back.sensing == task.sensing and back.seed == 7
    with pytest.raises(ValueError, match='unknown sensing setting'):
        task_from_settings({'task': dict(entry, sensing={'encoder_bits': 3})})


def test_build_record_with_sensing_equals_the_in_process_record():
    task = Task(duration=0.2, sensing=Sensing(**dict(preset('typical').as_dict(),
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
    task = Task(duration=0.2)
    ref = simulate(task, (3000.0, 300.0), (300.0, 20.0))
    args = (task.trajectory, task.robot.torque_limits, ref.q, ref.qd, ref.q_des, ref.qd_des,
            ref.tau, 'completed')
    plain = build_record(*args)
    ideal = build_record(*args, sensing=Sensing(), seed=5, executed=(ref.q, ref.qd, ref.tau))
    for field in FIELDS + ('seed', 'status', 'joints'):
        a, b = getattr(plain, field), getattr(ideal, field)
        assert (a is None and b is None) or np.array_equal(a, b), field
    assert ideal.qm is None and ideal.command is None and ideal.seed is None


@pytest.mark.ros
@pytest.mark.slow
def test_a_sensed_graph_bag_rebuilds_the_in_process_record(tmp_path):
    bag = tmp_path / 'sensed'
    _tune('--backend', 'graph', '--workers', '1', '--sensing', 'typical', '--position-noise',
          '2e-5', '--bag', str(bag), *SMALL)
    run = read_run(bag)
    assert run.settings['task']['sensing']['encoder_counts'] == preset('typical').encoder_counts
    assert run.task.sensing.position_noise == 2e-5
    entry = run.rollout('mj-opd')
    assert entry['executed'] == 'match'
    record = entry['record']
    ref = simulate(run.task, entry['kp'], entry['kd'])
    for field in FIELDS:
        assert np.array_equal(getattr(record, field), getattr(ref, field)), field
    assert record.seed == ref.seed == run.task.seed
    # What the controller saw differs from the truth: the encoder and the noise.
    assert not np.array_equal(record.qm, record.q)
    done = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'evaluate', str(bag),
                           '--json', '--out', str(tmp_path / 'out')], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    rollouts = json.loads(done.stdout)['rollouts']
    assert [r for r in rollouts if r['label'] == 'mj-opd'][-1]['metrics'] == metrics(ref)

"""
Tests of the tuner node.

The graph backend gives exactly the gains and cost history of the in-process
tuning with one and two workers; mode zn gives the in-process Ku, Tu, Kp, Kd;
a rollout that times out is retried on the other worker without changing the
result; SIGINT closes the bag as interrupted and a resumed run ends with the
gains and history of an uninterrupted one; ``mjopd tune --backend graph --json``
prints what ``--backend inprocess`` prints. One two-worker graph (/w0, /w1)
serves the module; small settings keep it fast.
"""

import json
import os
import signal
import subprocess
import sys
import time

from graph_fixtures import graph  # noqa: F401
import numpy as np
import pytest
from tuner_fixtures import inprocess_summary, logged_process, QUIET, SMALL, tuner_command
from tuner_fixtures import tuning_part, wait_for_line

from mjopd_ros.bag import read_run  # noqa: I100
from mjopd_ros.config.tuner import PARAMETERS, tuner_config
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core import gains
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.tuning import TuningSettings
from mjopd_ros.core.ziegler_nichols import zn_json
from mjopd_ros.graph.bringup import child_environment
from mjopd_ros.params.gains import read_gains
from mjopd_ros.robots.models import paper_task
from mjopd_ros.tuner.run import run_tuner

GRAPH_WORKERS = 2
GRAPH_COMPOSE = True  # One process per worker, as mjopd sim runs them (per node: test_faults).

LONG_GENERATIONS = 10
"""Generations of the runs interrupted mid-way: enough left to run after the interruption
lands (3 generations of 0.5 s rollouts take the composed workers well under a second)."""


def check_recorded_rollouts(run, labels):
    """Every rollout of ``labels`` is indexed, rebuilt from the wire and equals core simulate."""
    found = {entry['label']: entry for entry in run.rollouts}
    assert set(labels) <= set(found), sorted(found)
    for label in labels:
        entry = found[label]
        record = entry['record']
        assert record is not None, label
        assert entry['executed'] == 'match', (label, entry['executed'])
        expected = simulate(run.task, entry['kp'], entry['kd'])
        assert record.status == expected.status, label
        np.testing.assert_array_equal(record.q, expected.q, err_msg=label)
        np.testing.assert_array_equal(record.qd, expected.qd, err_msg=label)
        np.testing.assert_array_equal(record.tau, expected.tau, err_msg=label)


# -- parameters (no ROS graph) --------------------------------------------------------------
@pytest.mark.parametrize('name, value, match', [
    ('population', 1, 'population must be >= 2'),
    ('generations', 0, 'generations must be >= 1'),
    ('crossover_probability', 1.5, r'crossover_probability must be in \[0, 1\]'),
    ('sigma', -0.1, 'sigma must be >= 0'),
    ('seed', -1, 'seed must be >= 0'),
    ('elitism', 'yes', 'elitism must be true or false'),
    ('kp_bounds', [10.0, 1.0], 'kp_bounds needs low < high'),
    ('kd_bounds', [1.0], 'kd_bounds needs 2 values'),
    ('weights.beta', -1.0, 'weights.beta must be >= 0'),
    ('normalization', 'max', 'normalization must be one of'),
    ('initial_gains', 'pid', 'initial_gains must be one of'),
    ('initial_kp', [1.0, 2.0], 'initial_kp: give initial_kp and initial_kd together'),
    ('task.duration', 0.0, 'task.duration must be positive'),
    ('task.start_positions', [0.0], 'task.start_positions needs 2 values'),
    ('task.friction', 'sticky', 'task.friction must be one of'),
    ('mode', 'pso', 'mode must be one of'),
    ('zn_duration', 0.001, 'zn_duration must be at least 10 control periods'),
    ('zn_hold_gains', 'x', 'zn_hold_gains must be one of'),
    ('record', 'some', 'record must be one of'),
    ('backend', 'gpu', 'backend must be one of'),
    ('rollout_timeout', 0, 'rollout_timeout must be positive'),
    ('workers', ['/w0', 'w0'], "workers: 'w0' is listed twice"),
    ('workers', ['/0bad'], 'is not a valid namespace'),
    ('joint_order', ['joint1', 'joint3'], 'joint_order must name each of'),
    ('resume', True, 'resume: true needs the bag'),
])
def test_bad_parameter_is_named(name, value, match):
    values = dict(PARAMETERS)
    values[name] = value
    with pytest.raises(ParameterError, match=match):
        tuner_config(values)


def test_defaults_are_the_paper_settings():
    config = tuner_config(PARAMETERS)
    assert config.settings == TuningSettings()
    assert config.workers == ('/w0', '/w1')
    assert paper_task(start=config.start, goal=config.goal) == paper_task()
    assert config.values['record'] == 'best' and config.values['backend'] == 'graph'


@pytest.mark.ros
def test_bad_parameter_exits_1_with_one_line():
    result = subprocess.run(
        [sys.executable, '-m', 'mjopd_ros.nodes.tuner', '--ros-args', '-p', 'population:=1'],
        env=child_environment(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if 'RTPS_TRANSPORT_SHM' not in line]
    assert lines == ['tuner: bad parameter population must be >= 2, got 1'], result.stderr


@pytest.mark.ros
def test_inprocess_backend_equals_core_and_records_a_readable_bag(tmp_path):
    bag = tmp_path / 'bag'
    status, node = run_tuner(dict(SMALL, backend='inprocess', bag=str(bag),
                                  output=str(tmp_path / 'gains.yaml')),
                             log_level=QUIET)
    assert status == 0
    expected = inprocess_summary()
    assert node.summary == expected
    run = read_run(bag)
    assert run.status['state'] == 'completed'
    assert run.status['summary'] == expected
    assert len(run.candidates) == 1 + 2 * (4 + 2 * 3)
    assert len(run.progress) == 6
    labels = [f'best/{j}/{g}' for j in ('joint2', 'joint1') for g in (1, 2, 3)]
    check_recorded_rollouts(run, labels + ['zn-pd', 'mj-opd', 'zn-pd-paper', 'mj-opd-paper'])
    kp, kd = read_gains(tmp_path / 'gains.yaml')
    assert kp == tuple(expected['gains'][j]['p'] for j in ('joint1', 'joint2'))
    assert kd == tuple(expected['gains'][j]['d'] for j in ('joint1', 'joint2'))


# -- through the graph ----------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('workers, record', [(['/w0'], 'best'), (['/w0', '/w1'], 'best'),
                                             (['/w0', '/w1'], 'all')],
                         ids=['1-worker', '2-workers', '2-workers-record-all'])
def test_graph_equals_inprocess(graph, tmp_path, workers, record):  # noqa: F811
    bag = tmp_path / 'bag'
    status, node = run_tuner(dict(SMALL, workers=workers, bag=str(bag), record=record),
                             log_level=QUIET)
    assert status == 0
    expected = inprocess_summary()
    assert node.summary == expected
    assert node.stats['retries'] == 0 and node.stats['failed'] == 0
    assert node.stats['mismatches'] == 0
    run = read_run(bag)
    assert run.status['state'] == 'completed'
    assert run.status['summary'] == expected
    assert {c['worker'] for c in run.candidates} == set(workers)
    labels = [f'best/{j}/{g}' for j in ('joint2', 'joint1') for g in (1, 2, 3)]
    if record == 'all':
        labels += ['reference'] + [f'candidate/{c["joint"]}/{c["generation"]}/{c["index"]}'
                                   for c in run.candidates if c['joint']]
    check_recorded_rollouts(run, labels + ['zn-pd', 'mj-opd', 'zn-pd-paper', 'mj-opd-paper'])
    costs = [p['best_cost'] for p in run.progress]
    assert costs == expected['history']['joint2'] + expected['history']['joint1']


@pytest.mark.ros
@pytest.mark.slow
def test_zn_through_the_graph_equals_inprocess(graph):  # noqa: F811
    duration = 0.3
    status, node = run_tuner({'mode': 'zn', 'zn_duration': duration, 'compare': False},
                             log_level=QUIET)
    assert status == 0
    hold = gains.preset('zn-pd-paper')
    expected = {name: ziegler_nichols.run(paper_task(), j, simulate, step=0.001, duration=duration,
                                          hold_gains=hold)
                for j, name in enumerate(('joint1', 'joint2'))}
    assert node.zn == zn_json(expected)
    assert node.stats['failed'] == 0


@pytest.mark.ros
@pytest.mark.slow
def test_sigint_then_resume_gives_the_uninterrupted_result(graph, tmp_path):  # noqa: F811
    bag = tmp_path / 'bag'
    log = tmp_path / 'tuner.log'
    # 10 generations: the composed workers run the 24 rollouts left of joint2 in about a
    # second, long after the SIGINT lands.
    settings = dict(SMALL, generations=LONG_GENERATIONS)
    argv = tuner_command(dict(settings, bag=str(bag)))
    with logged_process(argv, log) as process:
        wait_for_line(log, f'joint2 generation 2/{LONG_GENERATIONS}', process)
        process.send_signal(signal.SIGINT)
        assert process.wait(30) == 0
    text = log.read_text()
    assert 'Traceback' not in text, text
    run = read_run(bag)
    assert run.status['state'] == 'interrupted', run.status
    assert run.status['summary']['history'] == {}  # joint2 was not finished
    assert run.checkpoints

    status, node = run_tuner(dict(settings, bag=str(bag), resume=True), log_level=QUIET)
    assert status == 0
    expected = inprocess_summary(generations=LONG_GENERATIONS)
    assert node.summary == expected
    resumed = tmp_path / 'bag-resumed-1'
    assert node.bag_path == resumed
    run = read_run(resumed)
    assert run.status['state'] == 'completed'
    assert run.status['summary'] == expected
    assert run.settings['resumed_from'] == str(bag)
    # Copied and new, no duplicate.
    assert len(run.candidates) == 1 + 2 * (4 + (LONG_GENERATIONS - 1) * 3)
    labels = [f'best/{j}/{g}' for j in ('joint2', 'joint1')
              for g in range(1, LONG_GENERATIONS + 1)]
    check_recorded_rollouts(run, labels + ['zn-pd', 'mj-opd'])
    assert any(e['namespace'].startswith('/part0/') for e in run.rollouts)


@pytest.mark.ros
@pytest.mark.slow
def test_cli_tune_graph_json_equals_inprocess():
    argv = ['--population', '4', '--generations', '2', '--duration', '0.5', '--json']
    # One worker in the root namespace: no clash with the module's /w0 and /w1.
    graph_run = subprocess.run(
        [sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--backend', 'graph', '--workers', '1',
         *argv], env=child_environment(), capture_output=True, text=True, timeout=300)
    assert graph_run.returncode == 0, graph_run.stderr[-3000:]
    inprocess_run = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'tune', *argv],
                                   env=child_environment(), capture_output=True, text=True,
                                   timeout=120)
    assert inprocess_run.returncode == 0
    assert graph_run.stdout == inprocess_run.stdout
    summary = json.loads(graph_run.stdout)
    assert tuning_part(summary) == tuning_part(inprocess_summary(generations=2))
    assert summary['final']['status'] == 'passed'  # ... and the final check as in-process


@pytest.mark.ros
@pytest.mark.slow
def test_timeout_is_retried_on_another_worker(graph, tmp_path):  # noqa: F811
    bag = tmp_path / 'bag'
    log = tmp_path / 'tuner.log'
    argv = tuner_command(dict(SMALL, bag=str(bag), rollout_timeout=2.0, compare=False,
                              generations=LONG_GENERATIONS))
    controller = graph.children['/w1/worker']  # Its pd_controller stops with it.
    try:
        with logged_process(argv, log) as process:
            # Stop /w1 in the middle of the run: its rollout times out.
            wait_for_line(log, f'joint2 generation 1/{LONG_GENERATIONS}', process)
            controller.send_signal(signal.SIGSTOP)
            assert process.wait(120) == 0
    finally:
        controller.send_signal(signal.SIGCONT)
    text = log.read_text()
    assert 'retrying on another worker' in text, text
    run = read_run(bag)
    assert run.status['state'] == 'completed'
    assert run.status['summary'] == inprocess_summary(generations=LONG_GENERATIONS)
    assert run.status['stats']['retries'] >= 1
    assert run.status['stats']['failed'] == 0
    time.sleep(1.0)  # The worker answers what queued up while it was stopped.
    assert os.kill(controller.pid, 0) is None

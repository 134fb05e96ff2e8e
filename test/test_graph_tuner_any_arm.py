"""
The tuner node on URDF arms through composed worker graphs.

``mjopd tune --backend graph --robot NAME`` gives exactly the in-process JSON (gains,
history, evaluations), with 1 and 2 composed workers, and still does after a worker is
SIGKILLed in the middle of the run.
"""

import json
import os
import signal
import subprocess
import sys

from domains import reserve_domain
from graph_fixtures import node_processes
import pytest
from test_bad_input import run_cli
from tuner_fixtures import logged_process, wait_for_line

from mjopd_ros.bag import read_run  # noqa: I100

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SMALL = ['--duration', '0.3', '--population', '4', '--generations', '2']


def _tune(*args, timeout=300):
    """Run ``mjopd tune ARGS --json`` in a subprocess; return its JSON."""
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', *args, '--json']
    done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


def _inprocess(capsys, *args):
    """
    Run the in-process ``mjopd tune ARGS --json`` in this process; return its JSON.

    The oracle of the graph runs: the same command and output as in a subprocess of its
    own, without the 1.5 CPU-s a new interpreter takes to import the package.
    """
    status, out, err = run_cli(['tune', *args, '--json'], capsys)
    assert status == 0, err[-3000:]
    return json.loads(out)


@pytest.mark.parametrize('robot, workers', [('ur5e', 1), ('panda', 2)])
def test_graph_tuning_of_a_urdf_arm_equals_inprocess(robot, workers, capsys):
    inprocess = _inprocess(capsys, '--robot', robot, *SMALL)
    graph = _tune('--backend', 'graph', '--workers', str(workers), '--robot', robot, *SMALL)
    assert graph == inprocess
    assert list(inprocess['gains'])[0] != 'joint1'


def test_graph_tuning_of_a_urdf_file_equals_inprocess(tmp_path, capsys):
    from mjopd_ros.robots.catalog import robot_path

    urdf = tmp_path / 'my_arm.urdf'
    urdf.write_text(robot_path('ur5e').read_text())
    inprocess = _inprocess(capsys, '--urdf', str(urdf), *SMALL)
    graph = _tune('--backend', 'graph', '--workers', '1', '--urdf', str(urdf), *SMALL)
    assert graph == inprocess


def test_a_worker_sigkill_mid_run_on_the_ur5e_gives_the_undisturbed_result(tmp_path, capsys):
    # The kill comes after the first generation of the first joint tuned (wrist_3_joint):
    # 66 of the run's 79 rollouts are still to come, for the other worker, the retry and
    # the restarted worker, which is all the assertions below need. 12 generations (223
    # rollouts, 218 after the kill) cost three times as much for the same assertions.
    args = ['--robot', 'ur5e', '--duration', '0.3', '--population', '4',
            '--generations', '4']
    expected = _inprocess(capsys, *args)
    bag = tmp_path / 'bag'
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--backend', 'graph', '--workers',
            '2', '--rollout-timeout', '3', '--bag', str(bag), *args]
    log = tmp_path / 'tune.log'
    domain = reserve_domain(exclude={int(os.environ['ROS_DOMAIN_ID'])})
    with logged_process(argv, log, env={'ROS_DOMAIN_ID': str(domain)}) as process:
        wait_for_line(log, 'wrist_3_joint generation 1/4', process, timeout=240.0)
        pid = next(pid for pid, cmdline in node_processes(process.pid).items()
                   if 'mjopd_ros.nodes.worker ' in cmdline and '__ns:=/w0' in cmdline)
        os.kill(pid, signal.SIGKILL)
        wait_for_line(log, '/w0/worker restarted (pid ', process)
        assert process.wait(300) == 0, log.read_text()[-3000:]
    text = log.read_text()
    assert '/w0/worker exited with status -9 (SIGKILL)' in text, text
    assert 'Traceback' not in text, text
    run = read_run(bag)
    assert run.status['state'] == 'completed'
    summary = run.status['summary']
    for key in ('gains', 'history', 'evaluations'):
        assert summary[key] == expected[key], key
    assert run.settings['task']['robot']['urdf'].startswith('<?xml')
    assert run.status['stats']['failed'] == 0


def test_graph_tuning_with_sensing_equals_inprocess(capsys):
    sensed = ['--sensing', 'typical', '--position-noise', '1e-5', '--noise-seed', '5', *SMALL]
    inprocess = _inprocess(capsys, *sensed)
    assert inprocess['gains'] != _inprocess(capsys, *SMALL)['gains']
    assert _tune('--backend', 'graph', '--workers', '1', *sensed) == inprocess

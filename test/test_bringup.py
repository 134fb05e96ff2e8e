"""
End-to-end tests of ``mjopd sim`` (mjopd_ros.graph.bringup) and of the nodes' signal handling.

Each test starts its own processes with sys.executable and ends every one.
"""

import os
import signal
import subprocess
import sys
import time

from graph_fixtures import node_command, node_processes, RosTestNode  # noqa: I100
from graph_fixtures import wait_no_node_processes
import numpy as np
import pytest

from rosgraph_msgs.msg import Clock  # noqa: I100

from mjopd_ros.cli import sim  # noqa: I100
from mjopd_ros.client.worker import WorkerClient
from mjopd_ros.core import gains
from mjopd_ros.core.rollout import simulate
from mjopd_ros.graph import bringup
from mjopd_ros.interface.qos import reliable
from mjopd_ros.robots.models import paper_task

pytestmark = [pytest.mark.ros]

SIM = [sys.executable, '-m', 'mjopd_ros.cli', 'sim']


def start_sim(*args):
    """Start ``mjopd sim`` with ``args``; return (process, ready line)."""
    process = subprocess.Popen(SIM + list(args), env=bringup.child_environment(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = process.stdout.readline()
    if 'ready' not in line:
        process.kill()
        _, err = process.communicate(10)
        pytest.fail(f'no ready line: {line!r}; stderr: {err[-2000:]}')
    return process, line


def stop_sim(process, sig):
    """Send ``sig`` and return (exit status, stderr)."""
    process.send_signal(sig)
    try:
        out, err = process.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        _, err = process.communicate()
        pytest.fail(f'mjopd sim did not exit on {sig!r}: {err[-2000:]}')
    # Its stdout is its ready line alone: the nodes' output (a Fast DDS log line) is on stderr.
    assert out == '', out
    return process.returncode, err


@pytest.mark.parametrize('argv, text', [
    (['--workers', '0'], '--workers'),
    (['--workers', 'two'], '--workers'),
    (['--params-file', '/nonexistent/params.yaml'], '--params-file'),
    (['--bogus'], '--bogus'),
])
def test_sim_bad_arguments_one_line_exit_2(argv, text, capsys):
    assert sim.sim_main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith('mjopd sim: error:') and text in err


def test_sim_help_exits_0(capsys):
    assert sim.sim_main(['--help']) == 0
    assert 'mjopd sim' in capsys.readouterr().out


def test_node_commands():
    assert bringup.worker_namespaces(1) == ['']
    assert bringup.worker_namespaces(3) == ['/w0', '/w1', '/w2']
    argv = bringup.node_command('pd_controller', '/w1', params_file='p.yaml',
                                free_running=True, python='py')
    assert argv == ['py', '-m', 'mjopd_ros.nodes.pd_controller', '--ros-args',
                    '-r', '__ns:=/w1', '-r', '/clock:=/w1/clock', '--params-file', 'p.yaml',
                    '-p', 'use_sim_time:=true']
    argv = bringup.node_command('plant', '', free_running=True, python='py')
    assert argv == ['py', '-m', 'mjopd_ros.nodes.plant', '--ros-args', '-p', 'lockstep:=false']
    # The whole worker in one process: its own flag, no global -p (the nodes differ).
    argv = bringup.node_command('worker', '/w0', free_running=True, python='py')
    assert argv == ['py', '-m', 'mjopd_ros.nodes.worker', '--free-running', '--ros-args', '-r',
                    '__ns:=/w0', '-r', '/clock:=/w0/clock']
    env = bringup.child_environment({'PYTHONPATH': '/x', 'ROS_DOMAIN_ID': '7'})
    assert env['PYTHONPATH'].split(os.pathsep) == [str(bringup.PACKAGE_ROOT), '/x']
    assert env['ROS_DOMAIN_ID'] == '7'


@pytest.mark.slow
def test_sim_one_worker_root_namespace_sigint():
    process, line = start_sim('--workers', '1')
    ros = RosTestNode(f'mjopd_test_sim1_{os.getpid()}')
    try:
        assert line.startswith('ready: 1 worker (/), 3 nodes in 1 process')
        clocks = []
        ros.node.create_subscription(Clock, '/clock', clocks.append, reliable(100))
        client = ros.client('')
        kp, kd = gains.preset('zn-pd-paper')
        record = ros.wait(client.rollout_async(kp, kd, timeout=60.0), 70.0)
        reference = simulate(paper_task(), kp, kd)
        assert record.ok
        assert np.array_equal(record.q, reference.q)
        assert np.array_equal(record.tau, reference.tau)
        assert ros.spin_until(lambda: clocks, 10)
    finally:
        ros.close()
        code, err = stop_sim(process, signal.SIGINT)
    assert code == 0, err
    assert 'Traceback' not in err, err
    assert not wait_no_node_processes()


def _child_pid(parent, *words):
    for pid, cmdline in node_processes(parent).items():
        if all(word in cmdline for word in words):
            return pid
    return None


@pytest.mark.slow
def test_sim_two_workers_isolated_clocks_child_exit_sigterm():
    process, line = start_sim('--workers', '2', '--no-compose')
    ros = RosTestNode(f'mjopd_test_sim2_{os.getpid()}')
    try:
        assert line.startswith('ready: 2 workers (/w0, /w1), 6 nodes')
        foreign = []
        ros.node.create_subscription(Clock, '/w1/clock', foreign.append, reliable(100))
        ros.node.create_subscription(Clock, '/clock', foreign.append, reliable(100))
        w0, w1 = ros.client('/w0'), ros.client('/w1')
        kp, kd = gains.preset('mj-opd-paper')
        for _ in range(2):
            assert ros.wait(w0.rollout_async(kp, kd, timeout=60.0), 70.0).ok
        assert w0.last_start_ns == 4_000_000_000  # Rollouts at t = 1 s and 4 s.
        ros.spin_until(lambda: False, 0.5)
        assert foreign == []  # Nothing of /w0's clock reaches /w1/clock or /clock.
        # /w1 never saw /w0's clock (now at 6 s): its first rollout starts at t = 1 s.
        assert ros.wait(w1.rollout_async(kp, kd, timeout=60.0), 70.0).ok
        assert w1.last_start_ns == 1_000_000_000

        pid = _child_pid(process.pid, 'pd_controller', '__ns:=/w1')
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        # mjopd sim reports the death, restarts the node 1 s later and keeps running.
        deadline = time.monotonic() + 30
        new_pid = None
        while new_pid in (None, pid) and time.monotonic() < deadline:
            time.sleep(0.1)
            new_pid = _child_pid(process.pid, 'pd_controller', '__ns:=/w1')
        assert new_pid not in (None, pid)
        assert process.poll() is None
        # The restarted controller serves /w1 exactly (its gains come from the rollout).
        # Fast DDS may keep the killed participant in the graph for a minute, and the new
        # controller gets no joint_states until it leaves (docs/reliability.md; one fresh-
        # clone CI run timed out at 60 s): give the rollout the time a tuner's retry would.
        record = ros.wait(w1.rollout_async(kp, kd, timeout=150.0), 160.0)
        reference = simulate(paper_task(), kp, kd)
        assert np.array_equal(record.q, reference.q)
        assert np.array_equal(record.tau, reference.tau)
    finally:
        ros.close()
        code, err = stop_sim(process, signal.SIGTERM)
    assert code == 0, err
    assert '/w1/pd_controller exited with status -9 (SIGKILL); restarting it in 1 s' in err
    assert f'/w1/pd_controller restarted (pid {new_pid}, restart 1)' in err
    assert 'Traceback' not in err, err
    assert not wait_no_node_processes()


@pytest.mark.slow
def test_sim_no_respawn_reports_and_keeps_running():
    process, line = start_sim('--workers', '1', '--no-respawn', '--no-compose')
    try:
        pid = _child_pid(process.pid, 'mjopd_ros.nodes.plant')
        os.kill(pid, signal.SIGKILL)
        time.sleep(2.0)
        assert process.poll() is None
        assert _child_pid(process.pid, 'mjopd_ros.nodes.plant') is None
    finally:
        code, err = stop_sim(process, signal.SIGINT)
    assert code == 0, err
    assert '/plant exited with status -9 (SIGKILL)\n' in err
    assert 'restart' not in err, err
    assert not wait_no_node_processes()


def test_crash_loop_is_not_restarted_forever(tmp_path):
    reports = []
    graph = bringup.GraphBringup(1, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                 respawn=True, respawn_delay=0.0, report=reports.append)
    graph.start()
    try:
        assert graph.wait_ready(60.0)
        # From now on the plant cannot start: each restart exits 1 at once.
        bad = tmp_path / 'bad.yaml'
        bad.write_text('/**/plant:\n  ros__parameters:\n    substeps: 0\n')
        graph.params_file = str(bad)
        graph.children['/plant'].kill()
        deadline = time.monotonic() + 60
        while not any('not restarting it' in r for r in reports) and \
                time.monotonic() < deadline:
            graph.supervise()
            time.sleep(0.05)
    finally:
        codes = graph.stop()
    assert reports[0] == '/plant exited with status -9 (SIGKILL); restarting it in 0 s'
    assert reports[-1] == ('/plant exited with status 1; not restarting it: it exited 3 times '
                           'in a row within 10 s of its restart')
    assert graph.restarts == {'/plant': 3}
    assert codes['/plant'] == 1 and codes['/pd_controller'] == 0
    assert not wait_no_node_processes()


def test_graph_bringup_poll_and_stop():
    graph = bringup.GraphBringup(1, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    graph.start()
    try:
        assert graph.wait_ready(60.0)
        assert graph.poll() == []
        graph.children['/plant'].send_signal(signal.SIGTERM)
        graph.children['/plant'].wait(20)
        assert graph.poll() == [('/plant', 0)]
        assert graph.poll() == []
    finally:
        codes = graph.stop()
    assert codes == {'/plant': 0, '/pd_controller': 0, '/trajectory_publisher': 0}
    for process in graph.children.values():
        assert 'Traceback' not in process.stderr.read().decode()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_nodes_exit_0_on_signal(sig):
    modules = ('plant', 'pd_controller', 'trajectory_publisher')
    processes = {m: subprocess.Popen(node_command(m), env=bringup.child_environment(),
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for m in modules}
    ros = RosTestNode(f'mjopd_test_signal_{os.getpid()}')
    try:
        client = WorkerClient(ros.node, '', executor=ros.executor)
        assert client.wait_for_services(60.0)
        client.destroy()
    finally:
        ros.close()
        for process in processes.values():
            process.send_signal(sig)
    for module, process in processes.items():
        try:
            out, err = process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            out, err = process.communicate()
            pytest.fail(f'{module} did not exit on {sig!r}')
        assert process.returncode == 0, (module, err)
        assert 'Traceback' not in err, (module, err)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_composed_worker_exits_0_on_signal(sig):
    process = subprocess.Popen(node_command('worker'), env=bringup.child_environment(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ros = RosTestNode(f'mjopd_test_worker_signal_{os.getpid()}')
    try:
        client = WorkerClient(ros.node, '', executor=ros.executor)
        assert client.wait_for_services(60.0)
        client.destroy()
        expected = {'plant', 'pd_controller', 'trajectory_publisher'}
        assert ros.spin_until(lambda: expected <= {
            name for name, _ in ros.node.get_node_names_and_namespaces()}, 30)
    finally:
        ros.close()
        process.send_signal(sig)
    try:
        _, err = process.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail(f'the worker did not exit on {sig!r}')
    assert process.returncode == 0, err
    assert 'Traceback' not in err, err


def test_composed_worker_refuses_an_unknown_flag():
    result = subprocess.run(node_command('worker')[:-1] + ['--lockstep'],
                            env=bringup.child_environment(), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert result.stderr == 'worker: error: unrecognized arguments: --lockstep\n'


@pytest.mark.slow
@pytest.mark.parametrize('compose', [False, True], ids=['processes', 'composed'])
def test_free_running_graph_completes_a_rollout(compose):
    graph = bringup.GraphBringup(1, free_running=True, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, compose=compose)
    graph.start()
    ros = None
    try:
        assert graph.wait_ready(60.0)
        ros = RosTestNode(f'mjopd_test_free_{os.getpid()}')
        record = ros.wait(ros.client('').rollout_async(timeout=30.0), 40.0)
        assert record.ok and record.q.shape == (2001, 2)
        # Not lock-step, so not bit-exact: the arm still ends near the goal.
        assert np.all(np.abs(record.q[-1] - record.q_des[-1]) < 0.05)
    finally:
        if ros is not None:
            ros.close()
        codes = graph.stop()
    assert set(codes.values()) == {0}


def test_no_node_process_left():
    assert not wait_no_node_processes(timeout=5.0)

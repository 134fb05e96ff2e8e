"""
Faults during tuning, injected for real into running processes.

- A worker's ``plant`` (then its ``pd_controller``) is SIGKILLed while a rollout
  runs: the tuner retries that candidate on the other worker within its rollout
  timeout, ``mjopd sim`` reports the death and restarts the node, and the run
  ends with exactly the gains and history of the in-process run (same seed).
- Every node of every worker is SIGKILLed: the tuner stops with one error
  saying how far it got, the bag is closed as failed, and ``resume`` on a new
  graph completes with the undisturbed result.
- The tuner is SIGKILLed in the middle of a generation: its bag recovers to the
  last completed generation and ``resume`` completes with the undisturbed result.
- SIGTERM to the tuner, SIGINT/SIGTERM to ``mjopd tune --backend graph``
  (which starts its own graphs), Ctrl-C (SIGINT to the process group) and
  SIGTERM to ``make demo``: bag closed, every child reaped, no traceback.
  (SIGINT to the tuner: test_tuner.py; to ``mjopd sim``: test_bringup.py.)

One ``mjopd sim --workers 2 --no-compose`` (/w0, /w1: one process per node, restarting
dead nodes) serves the module.
"""

import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from domains import reserve_domain
from graph_fixtures import node_processes, RosTestNode, wait_no_node_processes
import numpy as np
import pytest
from tuner_fixtures import alive, inprocess_summary, logged_process, QUIET, SMALL
from tuner_fixtures import tuner_command
from tuner_fixtures import wait_for_line

from sensor_msgs.msg import JointState  # noqa: I100

from mjopd_ros.bag import BagError, read_run, recover  # noqa: I100
from mjopd_ros.client.worker import RolloutError, WorkerClient
from mjopd_ros.core import gains
from mjopd_ros.core.rollout import simulate
from mjopd_ros.graph.bringup import child_environment, GraphBringup
from mjopd_ros.interface.names import stamp_ns
from mjopd_ros.interface.qos import reliable
from mjopd_ros.robots.models import paper_task
from mjopd_ros.tuner.run import run_tuner

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROLLOUT_TIMEOUT = 3.0
"""The tuner's rollout timeout in these tests (wall s)."""


class Sim:
    """A running ``mjopd sim --workers 2`` process and its stderr log."""

    def __init__(self, log_path):
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.process = subprocess.Popen(
            [sys.executable, '-m', 'mjopd_ros.cli', 'sim', '--workers', '2', '--no-compose',
             '--respawn-delay', '0.5'],
            env=child_environment(), stdout=subprocess.PIPE, stderr=self._log, text=True)
        self.ready_line = self.process.stdout.readline()

    def log(self):
        """Return what ``mjopd sim`` wrote on stderr so far."""
        return self.log_path.read_text(errors='replace')

    def child_pid(self, namespace, node):
        """Return the pid of the running node ``namespace/node`` (None if there is none)."""
        for pid, cmdline in node_processes(self.process.pid).items():
            if f'mjopd_ros.nodes.{node} ' in cmdline and f'__ns:={namespace}' in cmdline:
                return pid
        return None

    def stop(self):
        """SIGINT; return (exit status, stderr)."""
        self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(60)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.process.stdout.close()
        self._log.close()
        return self.process.returncode, self.log()


@pytest.fixture(scope='module')
def sim(tmp_path_factory):
    """Yield a Sim with two workers; stop it and check nothing is left after."""
    sim = Sim(tmp_path_factory.mktemp('sim') / 'sim.log')
    try:
        assert sim.ready_line.startswith('ready: 2 workers'), (sim.ready_line, sim.log())
        yield sim
    finally:
        code, log = sim.stop()
    assert code == 0, log[-3000:]
    assert 'Traceback' not in log, log[-3000:]
    assert not wait_no_node_processes(), 'node processes left running'


@pytest.fixture(scope='module')
def ros():
    """Yield a RosTestNode for the module."""
    node = RosTestNode(f'mjopd_test_faults_{os.getpid()}')
    yield node
    node.close()


def wait_until(predicate, timeout, what):
    """Poll ``predicate`` every 50 ms; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f'{what} not within {timeout} s'
        time.sleep(0.05)


def kill_during_rollout(ros, sim, namespace, node, process):
    """SIGKILL ``namespace/node`` once its worker's joint_states flow; return the wall time."""
    states = []
    subscription = ros.node.create_subscription(
        JointState, f'{namespace}/joint_states', states.append, reliable(10))
    try:
        deadline = time.monotonic() + 120
        while len(states) < 20:
            assert time.monotonic() < deadline, 'no rollout seen on the worker'
            assert process.poll() is None, 'the tuner exited before the fault'
            ros.executor.spin_once(timeout_sec=0.01)
        pid = sim.child_pid(namespace, node)
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        return time.time(), pid
    finally:
        ros.node.destroy_subscription(subscription)


def log_times(text, pattern):
    """Return the wall times (s) of the ROS log lines of ``text`` that match ``pattern``."""
    times = []
    for line in text.splitlines():
        match = re.match(r'\[\w+\] \[(\d+\.\d+)\] \[[^]]*\]: (.*)', line)
        if match and re.search(pattern, match.group(2)):
            times.append(float(match.group(1)))
    return times


# This test comes first in the module, on nodes that have not been killed yet. After the
# SIGKILL tests below, the controller restarted here got no joint_states from the (itself
# restarted) plant for about 50 s in 5 of 6 runs, until the killed participant left the
# graph, and the next rollout took that long (within its 60 s timeout; with Fast DDS on
# UDP only, 2 of 3 runs and one past the timeout).
def test_a_restarted_controller_does_not_join_the_rollout_in_progress(sim, ros):
    # The plan is latched, but the gains of that rollout were set on the pd_controller that
    # was killed: its successor must not finish the rollout with its own (default) gains.
    # The plant waits at the sample it was at, and the rollout times out.
    kp, kd = gains.preset('zn-pd-paper')
    client = ros.client('/w0')
    assert ros.spin_until(client.services_ready, 60)
    client.set_task_parameters(duration=0.5)
    client.set_gains(kp, kd)
    states = []
    subscription = ros.node.create_subscription(
        JointState, '/w0/joint_states', lambda msg: states.append(stamp_ns(msg.header.stamp)),
        reliable(10000))
    pid = sim.child_pid('/w0', 'pd_controller')
    os.kill(pid, signal.SIGSTOP)
    try:
        future = client.rollout_async(timeout=8.0)  # Gains set: the controller is stopped.
        assert ros.spin_until(lambda: client.last_start_ns is not None
                              and client.last_start_ns in states, 30)
        start_ns = client.last_start_ns
    finally:
        os.kill(pid, signal.SIGKILL)
    restarts = sim.log().count('/w0/pd_controller restarted')
    wait_until(lambda: sim.log().count('/w0/pd_controller restarted') > restarts, 30,
               'the restart')
    with pytest.raises(RolloutError, match='timed out'):
        ros.wait(future, 30.0)
    assert max(states) == start_ns, 'the restarted controller drove the old rollout'
    ros.node.destroy_subscription(subscription)
    # The restarted controller serves the next rollout exactly.
    future = client.rollout_async(kp, kd, timeout=60.0)
    assert ros.spin_until(future.done, 90.0), sim.log()[-4000:]
    assert future.exception() is None, (future.exception(), sim.log()[-4000:])
    record = future.result()
    reference = simulate(paper_task(duration=0.5), kp, kd)
    assert np.array_equal(record.q, reference.q)
    assert np.array_equal(record.tau, reference.tau)


@pytest.mark.parametrize('node', ['plant', 'pd_controller'])
def test_sigkill_of_a_worker_node_mid_rollout_gives_the_undisturbed_result(
        sim, ros, tmp_path, node):
    bag = tmp_path / 'bag'
    log = tmp_path / 'tuner.log'
    values = dict(SMALL, bag=str(bag), rollout_timeout=ROLLOUT_TIMEOUT)
    with logged_process(tuner_command(values), log) as process:
        wait_for_line(log, 'joint2 generation 1/3', process)
        killed_at, pid = kill_during_rollout(ros, sim, '/w0', node, process)
        assert process.wait(180) == 0, log.read_text()[-3000:]
    text = log.read_text()
    assert 'Traceback' not in text, text
    # The tuner noticed within its rollout timeout and retried on /w1.
    retries = [t for t in log_times(text, r'^/w0: .*retrying on another worker') if
               t >= killed_at - 0.5]
    assert retries, text
    assert retries[0] - killed_at < ROLLOUT_TIMEOUT + 5.0, (retries[0] - killed_at, text)
    # mjopd sim reported the death with the name and the status, and restarted the node.
    wait_until(lambda: f'/w0/{node} restarted' in sim.log(), 30, 'the restart')
    assert f'/w0/{node} exited with status -9 (SIGKILL); restarting it' in sim.log()
    new_pid = sim.child_pid('/w0', node)
    assert new_pid is not None and new_pid != pid
    # Exactly the undisturbed result.
    run = read_run(bag)
    expected = inprocess_summary()
    assert run.status['state'] == 'completed', run.status
    assert run.status['summary'] == expected
    assert run.status['stats']['retries'] >= 1
    assert run.status['stats']['failed'] == 0
    assert run.status['stats']['mismatches'] == 0
    # The restarted node serves the next rollout exactly.
    kp, kd = gains.preset('zn-pd-paper')
    client = ros.client('/w0')
    record = ros.wait(client.rollout_async(kp, kd, timeout=60.0), 90.0)
    reference = simulate(paper_task(duration=0.5), kp, kd)
    assert np.array_equal(record.q, reference.q)
    assert np.array_equal(record.tau, reference.tau)


def test_tuner_sigkill_mid_generation_recovers_and_resumes(sim, tmp_path):
    bag = tmp_path / 'bag'
    log = tmp_path / 'tuner.log'
    with logged_process(tuner_command(dict(SMALL, bag=str(bag))), log) as process:
        wait_for_line(log, 'checkpoint saved after joint2 generation 2/3', process)
        time.sleep(0.3)  # Into generation 3 of joint2.
        process.kill()
        assert process.wait(30) == -signal.SIGKILL
        saved = log.read_text().count('checkpoint saved after')
    with pytest.raises(BagError, match='no metadata.yaml .* an interrupted recording'):
        read_run(bag)
    done = recover(bag)
    assert done['action'] in ('metadata', 'rewritten'), done
    run = read_run(bag)
    assert run.status is None or run.status.get('state') != 'completed'
    # Readable up to the last completed generation: every checkpoint saved before the kill
    # (the reference rollout's, then one per generation) and its progress entry.
    expected = inprocess_summary()
    assert len(run.checkpoints) == saved >= 3
    costs = [p['best_cost'] for p in run.progress]
    assert costs == (expected['history']['joint2'] + expected['history']['joint1'])[:saved - 1]

    status, node = run_tuner(dict(SMALL, bag=str(bag), resume=True), log_level=QUIET)
    assert status == 0
    assert node.summary == expected
    resumed = read_run(tmp_path / 'bag-resumed-1')
    assert resumed.status['state'] == 'completed'
    assert resumed.status['summary'] == expected


def test_sigterm_to_the_tuner_closes_the_bag(sim, tmp_path):
    bag = tmp_path / 'bag'
    log = tmp_path / 'tuner.log'
    with logged_process(tuner_command(dict(SMALL, bag=str(bag))), log) as process:
        wait_for_line(log, 'joint2 generation 1/3', process)
        process.send_signal(signal.SIGTERM)
        assert process.wait(30) == 0
    text = log.read_text()
    assert 'Traceback' not in text, text
    run = read_run(bag)
    assert run.status['state'] == 'interrupted'
    assert 'SIGTERM' in run.status['reason'], run.status


def test_all_workers_gone_stops_with_one_error_then_resume_completes(tmp_path):
    bag = tmp_path / 'bag'
    log = tmp_path / 'tuner.log'
    # 12 generations: a composed worker runs 3 in well under a second, maybe before the kill.
    settings = dict(SMALL, generations=12)
    values = dict(settings, bag=str(bag), workers="['/']", rollout_timeout=ROLLOUT_TIMEOUT,
                  ready_timeout=8.0)
    nodes_log = open(tmp_path / 'nodes.log', 'w')
    graph = GraphBringup(1, stdout=nodes_log, stderr=subprocess.STDOUT, compose=True)
    try:
        graph.start()
        assert graph.wait_ready(120.0)
        with logged_process(tuner_command(values), log) as process:
            wait_for_line(log, 'joint2 generation 1/12', process)
            for child in graph.children.values():
                child.kill()
            assert process.wait(120) == 1
    finally:
        graph.stop()
        nodes_log.close()
    text = log.read_text()
    assert 'Traceback' not in text, text
    errors = [line for line in text.splitlines() if line.startswith('[ERROR]')]
    assert len(errors) == 1, text
    assert 'all worker graphs are gone: none of / has answered' in errors[0]
    assert 'generations done: joint2 ' in errors[0]
    run = read_run(bag)
    assert run.status['state'] == 'failed'
    assert 'all worker graphs are gone' in run.status['reason']
    assert 'generations done: joint2 ' in run.status['reason']
    assert run.checkpoints

    graph = GraphBringup(1, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, compose=True)
    try:
        graph.start()
        assert graph.wait_ready(120.0)
        status, node = run_tuner(dict(settings, bag=str(bag), resume=True, workers=['/']),
                                 log_level=QUIET)
    finally:
        codes = graph.stop()
    assert set(codes.values()) == {0}, codes
    assert status == 0
    expected = inprocess_summary(generations=12)
    assert node.summary == expected
    assert read_run(tmp_path / 'bag-resumed-1').status['summary'] == expected


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_to_tune_with_its_own_graphs_reaps_every_child(tmp_path, sig):
    bag = tmp_path / 'bag'
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--backend', 'graph', '--workers',
            '1', '--population', '4', '--generations', '30', '--duration', '0.5', '--bag',
            str(bag)]
    log = tmp_path / 'tune.log'
    with logged_process(argv, log) as process:
        wait_for_line(log, 'joint2 generation 1/30', process)
        children = node_processes(process.pid)  # One composed worker process.
        assert len(children) == 1, children
        assert 'mjopd_ros.nodes.worker' in next(iter(children.values())), children
        process.send_signal(sig)
        process.wait(60)
    text = log.read_text()
    assert process.returncode == 128 + sig, text[-3000:]  # The shell's convention.
    assert f'mjopd tune: interrupted by {sig.name}; bag {bag} closed' in text, text
    assert 'Traceback' not in text, text
    wait_until(lambda: not any(alive(pid) for pid in children), 10, 'the end of the nodes')
    run = read_run(bag)
    assert run.status['state'] == 'interrupted'


REPO = Path(__file__).resolve().parent.parent
MAKE = shutil.which('make')


@pytest.mark.skipif(MAKE is None or not (REPO / 'Makefile').is_file()
                    or not (REPO / '.venv' / 'bin' / 'mjopd').is_file(),
                    reason="needs make and the checkout's .venv (make test builds it)")
@pytest.mark.parametrize('sig, to_group', [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=['ctrl-c-to-the-group', 'SIGTERM-to-make'])
def test_signal_to_make_demo_reaps_every_child_and_closes_the_bag(tmp_path, sig, to_group):
    demo_args = f'--workers 1 --population 4 --generations 3 --duration 0.5 --out {tmp_path}'
    # -o: never rebuild the venv here, even if a file it depends on is newer.
    argv = [MAKE, '-s', '-C', str(REPO), '-o', '.venv/.stamp', 'demo', f'DEMO_ARGS={demo_args}']
    log = tmp_path / 'demo.log'
    with logged_process(argv, log, new_session=True) as process:
        wait_for_line(log, 'Ziegler-Nichols: Kd = 0', process)  # The tuner is running.
        children = node_processes(process.pid)  # One composed worker process.
        assert len(children) == 1, children
        if to_group:  # What a terminal does on Ctrl-C.
            os.killpg(process.pid, sig)
        else:
            process.send_signal(sig)
        process.wait(120)
    text = log.read_text()
    # make reports the interrupted recipe, then exits 2 or dies by the same signal.
    assert process.returncode in (2, -sig), text[-3000:]
    # make[N] under another make (make test).
    pattern = rf'make(\[\d+\])?: \*\*\* \[Makefile:\d+: demo\] Error {128 + sig}'
    assert re.search(pattern, text), text
    assert 'Traceback' not in text, text
    assert 'mjopd demo: interrupted in' in text, text
    wait_until(lambda: not any(alive(pid) for pid in children), 10, 'the end of the nodes')
    bags = list(tmp_path.glob('*/bag'))
    assert len(bags) == 1, bags
    run = read_run(bags[0])
    assert run.status['state'] == 'interrupted'
    assert run.status['reason'] == f'stopped by {sig.name}'
    assert (bags[0].parent / 'report.md').is_file()


def test_tune_with_its_own_graphs_restarts_a_killed_worker(tmp_path):
    bag = tmp_path / 'bag'
    # 30 generations (183 rollouts): the run goes on for seconds after the worker restarted
    # (3 generations took the composed workers under a second, sometimes before the kill).
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--backend', 'graph', '--workers',
            '2', '--population', '4', '--generations', '30', '--duration', '0.5',
            '--rollout-timeout', str(ROLLOUT_TIMEOUT), '--bag', str(bag)]
    log = tmp_path / 'tune.log'
    # Its graphs are /w0 and /w1, like the module's sim: a domain of their own, or the two
    # graphs would answer each other's requests.
    domain = reserve_domain(exclude={int(os.environ['ROS_DOMAIN_ID'])})
    with logged_process(argv, log, env={'ROS_DOMAIN_ID': str(domain)}) as process:
        wait_for_line(log, 'joint2 generation 1/30', process)
        # The whole composed worker /w0 (its three nodes in one process).
        pid = next(pid for pid, cmdline in node_processes(process.pid).items()
                   if 'mjopd_ros.nodes.worker ' in cmdline and '__ns:=/w0' in cmdline)
        os.kill(pid, signal.SIGKILL)
        wait_for_line(log, '/w0/worker restarted (pid ', process)
        assert process.wait(180) == 0, log.read_text()[-3000:]
    text = log.read_text()
    assert '/w0/worker exited with status -9 (SIGKILL); restarting it in 1 s' in text, text
    assert 'Traceback' not in text, text
    run = read_run(bag)
    assert run.status['state'] == 'completed'
    assert run.status['summary'] == inprocess_summary(generations=30)
    assert run.status['stats']['failed'] == 0


def test_a_restarted_worker_repeating_a_start_stamp_gets_its_own_record(ros, tmp_path):
    # A restarted worker's sim time starts again from 0, so its first rollout has the start
    # stamp of the dead worker's first rollout: the client must answer with the new
    # rollout's record, not with what the old worker published under that stamp.
    nodes_log = open(tmp_path / 'nodes.log', 'w')
    graph = GraphBringup(1, stdout=nodes_log, stderr=subprocess.STDOUT, compose=True)
    client = None
    try:
        graph.start()
        assert graph.wait_ready(120.0)
        client = WorkerClient(ros.node, '', executor=ros.executor)
        assert ros.spin_until(client.services_ready, 60)
        first_gains = gains.preset('zn-pd-paper')
        first = ros.wait(client.rollout_async(*first_gains, timeout=60.0), 70.0)
        first_start = client.last_start_ns
        graph.children['/worker'].kill()
        graph.children['/worker'].wait()
        graph.restart('/worker')
        second_gains = gains.preset('mj-opd-paper')
        second = ros.wait(client.rollout_async(*second_gains, timeout=60.0), 70.0)
        assert client.last_start_ns == first_start  # The stamp repeats ...
        reference = simulate(paper_task(), *second_gains)  # ... the record does not.
        assert np.array_equal(second.q, reference.q)
        assert np.array_equal(second.tau, reference.tau)
        assert not np.array_equal(second.tau, first.tau)
    finally:
        if client is not None:
            client.destroy()
        codes = graph.stop()
        nodes_log.close()
    assert codes == {'/worker': 0}, codes

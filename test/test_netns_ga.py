"""
The GA across simulated hosts: a tuner with ``workers: [auto]`` and two ``mjopd sim --prefix``.

Three network namespaces on one bridge (test/netns_hosts.py), each process
inside its own with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``: host 0 runs the
tuner (``workers: [auto]``, ``min_workers: 2``), hosts 1 and 2 run ``mjopd sim
--workers 1 --prefix hostA`` and ``--prefix hostB``. The GA equals the
in-process GA (gains, cost history, evaluations), its traffic crosses the veths,
and after SIGKILL of host 2's whole ``mjopd sim`` process group mid-run the
tuner still ends with the same gains. The fixture removes every namespace and
process afterwards, also on a failure. Skipped where namespaces cannot be made.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

from netns_hosts import HOST_INTERFACE, netns_hosts, netns_hosts_available  # noqa: F401
import pytest

pytestmark = [pytest.mark.skipif(netns_hosts_available() is not None,
                                 reason=str(netns_hosts_available())),
              pytest.mark.ros, pytest.mark.slow]

NETNS_HOSTS = 3
MJOPD = os.path.join(os.path.dirname(sys.executable), 'mjopd')

TUNER = textwrap.dedent("""
    import json, sys
    from rclpy.logging import LoggingSeverity
    from mjopd_ros.tuner.run import run_tuner
    values = json.loads(sys.argv[1])
    status, node = run_tuner(values, log_level=LoggingSeverity.INFO)
    print(json.dumps([status, node.summary, node.stats]), flush=True)
""")

# 21 rollouts of 501 samples, each sample at least a joint state and a command
# (2 x 2 doubles + header), from the workers' hosts to the tuner's.
MESSAGE_VOLUME = 21 * 501 * 2 * 32


def _wait_for(path, text, process, timeout):
    deadline = time.monotonic() + timeout
    while text not in path.read_text(errors='replace'):
        assert process.poll() is None, path.read_text(errors='replace')[-3000:]
        assert time.monotonic() < deadline, path.read_text(errors='replace')[-3000:]
        time.sleep(0.05)


def _grown(before, after, host):
    return {k: after[host][HOST_INTERFACE][k] - before[host][HOST_INTERFACE][k]
            for k in ('rx_bytes', 'tx_bytes')}


def _result(text):
    lines = [line for line in text.splitlines() if line.startswith('[')]
    assert lines, text[-3000:]
    return json.loads(lines[-1])


def _expected(robot, values):
    """Return the in-process summary of the tuner with ``values`` for ``robot``."""
    from tuner_fixtures import inprocess_summary

    if robot == 'paper_2dof':
        return json.loads(json.dumps(inprocess_summary()))
    inprocess = dict(values, backend='inprocess', robot=robot)
    del inprocess['workers'], inprocess['min_workers']
    run = subprocess.run([sys.executable, '-c', TUNER, json.dumps(inprocess)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    status, summary, _ = _result(run.stdout)
    assert status == 0, run.stderr[-3000:]
    return summary


@pytest.mark.parametrize('robot', ['paper_2dof', 'ur5e'])
def test_ga_on_two_worker_hosts_found_by_auto(netns_hosts, tmp_path, robot):  # noqa: F811
    """
    Run the GA on two hosts' workers found by ``workers: [auto]``; then kill one host.

    The UR5e's tuner names no robot: it tunes the one its first worker describes
    (``robot_description``), for six joints, and equals the in-process tuner.
    """
    from tuner_fixtures import SMALL

    values = dict(SMALL, workers=['auto'], min_workers=2, rollout_timeout=10.0,
                  ready_timeout=60.0)
    expected = _expected(robot, values)
    sims = {}
    for host, prefix in ((1, 'hostA'), (2, 'hostB')):
        log = tmp_path / f'sim-{prefix}.log'
        with open(log, 'w') as output:
            sims[host] = (netns_hosts.popen(
                host, [MJOPD, 'sim', '--workers', '1', '--prefix', prefix, '--robot', robot],
                stdout=output, stderr=subprocess.STDOUT), log)
    for host, (process, log) in sims.items():
        _wait_for(log, 'ready:', process, 180.0)
    assert 'ready: 1 worker (/hostA)' in sims[1][1].read_text()

    # 1. Both hosts' workers, found by the tuner: the in-process result.
    before = netns_hosts.all_counters()
    run = netns_hosts.run(0, [sys.executable, '-c', TUNER, json.dumps(values)], timeout=600.0)
    after = netns_hosts.all_counters()
    assert run.returncode == 0, run.stderr[-3000:]
    status, summary, stats = _result(run.stdout)
    assert status == 0, run.stderr[-3000:]
    assert summary == expected
    assert len(summary['gains']) == (2 if robot == 'paper_2dof' else 6)
    assert 'workers [auto]: found 2: /hostA, /hostB' in run.stderr, run.stderr[-3000:]
    assert _grown(before, after, 0)['rx_bytes'] >= MESSAGE_VOLUME
    for host in (1, 2):  # Each worker host sent rollouts' worth over its link.
        assert _grown(before, after, host)['tx_bytes'] >= MESSAGE_VOLUME / 21, host

    # 2. SIGKILL of host 2's whole mjopd sim process group mid-run: the same gains.
    log = tmp_path / 'tuner.log'
    with open(log, 'w') as output:
        tuner = netns_hosts.popen(0, [sys.executable, '-c', TUNER, json.dumps(values)],
                                  stdout=output, stderr=subprocess.STDOUT)
    # Kill as soon as the GA runs (the 21 rollouts take only a few seconds on an idle machine).
    _wait_for(log, 'reference rollout with the initial gains', tuner, 120.0)
    assert tuner.poll() is None, log.read_text()[-3000:]
    os.killpg(sims[2][0].pid, signal.SIGKILL)
    sims[2][0].wait(10)
    assert tuner.wait(600) == 0, log.read_text()[-3000:]
    text = log.read_text()
    status, summary, stats = _result(text)
    assert status == 0
    # The dead host's rollout went elsewhere (or it left while free).
    assert '/hostB: ' in text[text.index('workers [auto]: found 2'):], text[-3000:]
    assert summary['gains'] == expected['gains'], log.read_text()[-3000:]
    assert summary == expected
    assert sims[1][0].poll() is None, sims[1][1].read_text()[-2000:]

"""
DDS across simulated hosts: network namespaces joined by veths and a bridge (test/netns_hosts.py).

With ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` Fast DDS (the rclpy wheel)
discovers and delivers across hosts by multicast over the bridge, with ``lo``
down in both hosts (no loopback needed) and the bytes on the hosts' veths;
``LOCALHOST`` does not reach another host, ``LOCALHOST`` plus
``ROS_STATIC_PEERS`` does. A tuner on one host runs the GA through ``mjopd
sim`` workers on another and gets the gains and history of the in-process GA.
The harness removes its namespaces and processes on the way out, on an
exception and on SIGTERM. Skipped, with the reason, where network namespaces
cannot be made (not root, no ``ip netns``).
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

from netns_hosts import HOST_INTERFACE, netns_hosts, netns_hosts_available  # noqa: F401
from netns_hosts import NetnsHosts, PREFIX
import pytest

pytestmark = pytest.mark.skipif(netns_hosts_available() is not None,
                                reason=str(netns_hosts_available()))

TALKER = textwrap.dedent("""
    import sys, time
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('netns_talker')
    publisher = node.create_publisher(String, 'netns_chatter', 10)
    end = time.monotonic() + float(sys.argv[1])
    k = 0
    while time.monotonic() < end:
        publisher.publish(String(data=f'hello {k} ' + 'x' * 1000))
        k += 1
        rclpy.spin_once(node, timeout_sec=0.05)
""")

LISTENER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('netns_listener')
    got = []
    begin = time.monotonic()
    node.create_subscription(String, 'netns_chatter',
                             lambda m: got.append((time.monotonic() - begin, m.data)), 10)
    while len(got) < int(sys.argv[2]) and time.monotonic() - begin < float(sys.argv[1]):
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({'count': len(got), 'first_s': got[0][0] if got else None,
                      'first': got[0][1][:12] if got else None}))
""")

MJOPD = os.path.join(os.path.dirname(sys.executable), 'mjopd')
"""The console script of the venv running the tests."""

MESSAGES = 20
"""Messages the listener waits for (each carries 1 kB)."""


def talk_listen(hosts, talker_env=None, listener_env=None, timeout=20.0):
    """Run the talker in host 0 and the listener in host 1; return the listener's result."""
    talker = hosts.popen(0, [sys.executable, '-c', TALKER, str(timeout + 10.0)],
                         env=talker_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        result = hosts.run(1, [sys.executable, '-c', LISTENER, str(timeout), str(MESSAGES)],
                           env=listener_env, timeout=timeout + 30.0)
    finally:
        os.killpg(talker.pid, signal.SIGKILL)
        talker.wait()
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def grown(before, after):
    """Return {host: {interface: rx/tx byte growth}} between two all_counters()."""
    return {h: {i: {k: after[h][i][k] - before[h][i][k] for k in ('rx_bytes', 'tx_bytes')}
                for i in before[h]} for h in before}


# -- the harness ----------------------------------------------------------------------------
def _namespaces():
    out = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def test_hosts_are_linked_and_removed_afterwards():
    with NetnsHosts(2) as hosts:
        made = set(hosts.names) | {hosts.switch}
        assert made <= _namespaces()
        assert all(name.startswith(f'{PREFIX}{os.getpid()}x') for name in made)
        # Only lo and eth0 in a host: its one way out is the veth to the bridge.
        links = hosts.run(0, ['ip', '-o', 'link', 'show']).stdout
        assert [line.split(':')[1].strip().split('@')[0] for line in links.splitlines()] \
            == ['lo', HOST_INTERFACE]
        ports = subprocess.run(['ip', '-n', hosts.switch, '-o', 'link', 'show', 'master',
                                'br0'], capture_output=True, text=True).stdout
        assert ports.count('master br0') == 2
        before = hosts.counters(1)
        script = ('import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); '
                  f's.sendto(b"x" * 1000, ("{hosts.addresses[1]}", 9))')
        assert hosts.run(0, [sys.executable, '-c', script]).returncode == 0
        deadline = time.monotonic() + 5.0
        while hosts.counters(1)['rx_bytes'] - before['rx_bytes'] < 1000:
            assert time.monotonic() < deadline, 'the datagram did not reach host 1'
            time.sleep(0.05)
        sleeper = hosts.popen(1, ['sleep', '300'])
    assert not made & _namespaces()
    assert sleeper.poll() is not None


def test_hosts_are_removed_on_an_exception():
    with pytest.raises(ZeroDivisionError):
        with NetnsHosts(1) as hosts:
            made = set(hosts.names) | {hosts.switch}
            sleeper = hosts.popen(0, ['sleep', '300'])
            1 / 0
    assert not made & _namespaces()
    assert sleeper.poll() is not None


def test_hosts_are_removed_on_sigterm(tmp_path):
    here = os.path.dirname(os.path.abspath(__file__))
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {here!r})
        from netns_hosts import NetnsHosts
        with NetnsHosts(2) as hosts:
            sleeper = hosts.popen(1, ['sleep', '300'])
            print(' '.join([hosts.switch, *hosts.names]), sleeper.pid, flush=True)
            time.sleep(300)
    """)
    process = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                               text=True)
    try:
        line = process.stdout.readline().split()
        made, sleeper = set(line[:-1]), int(line[-1])
        assert made <= _namespaces()
        process.send_signal(signal.SIGTERM)
        assert process.wait(30) == 128 + signal.SIGTERM
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert not made & _namespaces()
    with pytest.raises(ProcessLookupError):
        os.kill(sleeper, 0)


def test_not_root_is_a_skip_reason(monkeypatch):
    monkeypatch.setattr(os, 'geteuid', lambda: 1000)
    assert netns_hosts_available() == 'network namespaces need root (not running as root)'


# -- DDS across hosts -----------------------------------------------------------------------
@pytest.mark.ros
def test_subnet_discovery_crosses_the_bridge_without_loopback(netns_hosts):  # noqa: F811
    for name in netns_hosts.names:
        subprocess.run(['ip', '-n', name, 'link', 'set', 'lo', 'down'], check=True)
    before = netns_hosts.all_counters()
    result = talk_listen(netns_hosts)
    growth = grown(before, netns_hosts.all_counters())
    assert result['count'] == MESSAGES, result
    assert result['first'].startswith('hello'), result
    assert growth[0][HOST_INTERFACE]['tx_bytes'] >= MESSAGES * 1000, growth
    assert growth[1][HOST_INTERFACE]['rx_bytes'] >= MESSAGES * 1000, growth
    assert growth[0]['lo'] == growth[1]['lo'] == {'rx_bytes': 0, 'tx_bytes': 0}, growth


@pytest.mark.ros
def test_localhost_stays_on_the_host_and_static_peers_reach_across(netns_hosts):  # noqa: F811
    a, b = netns_hosts.addresses
    local = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    assert talk_listen(netns_hosts, local, local, timeout=8.0)['count'] == 0
    result = talk_listen(netns_hosts, dict(local, ROS_STATIC_PEERS=b),
                         dict(local, ROS_STATIC_PEERS=a))
    assert result['count'] == MESSAGES, result


@pytest.mark.ros
@pytest.mark.slow
def test_tuner_on_one_host_runs_the_ga_on_workers_of_another(netns_hosts, tmp_path):  # noqa: F811,E501
    from tuner_fixtures import inprocess_summary, SMALL

    log = tmp_path / 'sim.log'
    with open(log, 'w') as output:
        sim = netns_hosts.popen(0, [MJOPD, 'sim', '--workers', '2'], stdout=output,
                                stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120.0
    while 'ready:' not in log.read_text():
        assert sim.poll() is None and time.monotonic() < deadline, log.read_text()[-2000:]
        time.sleep(0.2)
    script = textwrap.dedent(f"""
        import json
        from rclpy.logging import LoggingSeverity
        from mjopd_ros.nodes import tuner
        values = dict({SMALL!r}, workers=['/w0', '/w1'])
        status, node = tuner.run_tuner(values, log_level=LoggingSeverity.WARN)
        print(json.dumps([status, node.summary]))
    """)
    before = netns_hosts.all_counters()
    result = netns_hosts.run(1, [sys.executable, '-c', script], timeout=400.0)
    growth = grown(before, netns_hosts.all_counters())
    assert result.returncode == 0, result.stderr[-3000:]
    status, summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert status == 0
    assert summary == json.loads(json.dumps(inprocess_summary()))
    # 21 rollouts of 501 samples, each sample at least a joint state and a command
    # (2 x 2 doubles + header) from the workers' host to the tuner's.
    assert growth[1][HOST_INTERFACE]['rx_bytes'] >= 21 * 501 * 2 * 32, growth
    assert sim.poll() is None, log.read_text()[-2000:]

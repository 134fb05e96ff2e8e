"""
Simulated hosts: network namespaces joined by veth pairs and a bridge.

:class:`NetnsHosts` builds ``hosts`` network namespaces (``<tag>-h0`` ..) and one
more, ``<tag>-sw``, that holds only a bridge (the switch). Each host has one
interface, ``eth0``, a veth whose peer ``vhI`` is a port of the bridge, an
address ``10.213.0.(I + 1)/24``, ``lo`` up, and a route for multicast
(224.0.0.0/4) on ``eth0``. Nothing of it exists in the root namespace: the
addresses live only inside the namespaces, so traffic between two hosts goes
host veth -> bridge -> host veth, with no loopback shortcut, and never leaves
this machine. The tag holds this process's pid and a counter, so sessions
running at the same time never share a name (their switches are separate, so
the same subnet in each is fine).

:meth:`NetnsHosts.popen` runs a command inside a host (``ip netns exec``) in a
session of its own; :meth:`NetnsHosts.close` kills every process group it
started and every process left in the namespaces (``ip netns pids``), then
deletes the namespaces (which deletes the veths and the bridge). It runs on
the way out of the ``with`` block, also on an exception, on SIGTERM (turned
into SystemExit while the block runs), and at exit; namespaces of a tag whose
process is dead are swept when the next harness starts.

``netns_hosts_available()`` says why the harness cannot run (not root, no
``ip netns``); the tests' ``netns_hosts`` fixture (test/netns_hosts.py) skips
with that reason, and ``mjopd bench hosts`` (:mod:`mjopd_ros.bench.hosts`)
stops with it.
"""

import atexit
import contextlib
import itertools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time


PREFIX = 'mjopdnet'
"""First part of every namespace name the harness makes (``mjopdnet<pid>x<n>-h0``)."""

SUBNET = '10.213.0'
"""The private /24 of the hosts (only inside the namespaces): host I is ``SUBNET.(I + 1)``."""

HOST_INTERFACE = 'eth0'
"""The name of each host's one interface (a veth)."""

_counter = itertools.count()
_live = set()  # NetnsHosts not yet closed, for the atexit and SIGTERM paths
_lock = threading.Lock()


def _ip(*args, check=True):
    """Run ``ip args``; return its stdout (raise CalledProcessError with stderr on failure)."""
    result = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)
    if check and result.returncode != 0:
        raise subprocess.CalledProcessError(result.returncode, ['ip', *args],
                                            result.stdout, result.stderr)
    return result.stdout


def netns_hosts_available():
    """Return None if the harness can run here, else the reason it cannot."""
    if os.geteuid() != 0:
        return 'network namespaces need root (not running as root)'
    if shutil.which('ip') is None:
        return "no 'ip' command (install iproute2)"
    probe = f'{PREFIX}probe{os.getpid()}'
    try:
        _ip('netns', 'add', probe)
    except (subprocess.CalledProcessError, OSError) as error:
        return f"'ip netns add' fails here: {getattr(error, 'stderr', '') or error}".strip()
    try:
        _ip('-n', probe, 'link', 'add', 'br0', 'type', 'bridge')
    except subprocess.CalledProcessError as error:
        return f'no bridges in a network namespace: {error.stderr.strip()}'
    finally:
        _ip('netns', 'del', probe, check=False)
    return None


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_stale():
    """Delete namespaces of this harness whose creating process is gone; return their names."""
    pattern = re.compile(rf'^{PREFIX}(\d+)x\d+-')
    removed = []
    for line in _ip('netns', 'list', check=False).splitlines():
        name = line.split()[0] if line.split() else ''
        match = pattern.match(name)
        if match and not _pid_alive(int(match.group(1))):
            _kill_namespace_processes(name)
            _ip('netns', 'del', name, check=False)
            removed.append(name)
    return removed


def _namespace_pids(name):
    return [int(p) for p in _ip('netns', 'pids', name, check=False).split() if p.isdigit()]


def _kill_namespace_processes(name, grace=2.0):
    """SIGTERM, then SIGKILL after ``grace`` s, every process inside namespace ``name``."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        pids = _namespace_pids(name)
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, sig)
        deadline = time.monotonic() + grace
        while pids and time.monotonic() < deadline:
            time.sleep(0.05)
            pids = [p for p in _namespace_pids(name) if _pid_alive(p)]
        if not pids:
            return


class NetnsHosts:
    """
    ``hosts`` simulated hosts on one bridge (see the module docstring).

    Parameters
    ----------
    hosts : int
        Number of host namespaces.
    env : dict, optional
        Variables every command gets on top of the caller's environment (e.g.
        ``ROS_DOMAIN_ID``); :meth:`popen` adds its own on top.
    multicast_route : bool
        Add ``224.0.0.0/4 dev eth0`` in every host (a host with no default
        route has no route for multicast without it).
    snooping : bool
        IGMP snooping of the bridge (off by default: every port gets every
        multicast packet, like a plain switch).

    """

    def __init__(self, hosts=2, env=None, *, multicast_route=True, snooping=False):
        if hosts < 1:
            raise ValueError(f'hosts must be >= 1, got {hosts}')
        self.tag = f'{PREFIX}{os.getpid()}x{next(_counter)}'
        self.names = [f'{self.tag}-h{i}' for i in range(hosts)]
        self.switch = f'{self.tag}-sw'
        self.addresses = [f'{SUBNET}.{i + 1}' for i in range(hosts)]
        self.env = dict(env or {})
        self.multicast_route = bool(multicast_route)
        self.snooping = bool(snooping)
        self.processes = []  # Popen started in the hosts (each its own process group)
        self._made = []  # namespaces created, in order
        self._previous_sigterm = None

    # -- set-up and tear-down ---------------------------------------------------------------
    def start(self):
        """Create the namespaces, the bridge and the veths; return self."""
        with _lock:
            _live.add(self)
        try:
            sweep_stale()
            for name in [self.switch, *self.names]:
                _ip('netns', 'add', name)
                self._made.append(name)
                _ip('-n', name, 'link', 'set', 'lo', 'up')
            snooping = '1' if self.snooping else '0'
            _ip('-n', self.switch, 'link', 'add', 'br0', 'type', 'bridge',
                'mcast_snooping', snooping)
            _ip('-n', self.switch, 'link', 'set', 'br0', 'up')
            for i, (name, address) in enumerate(zip(self.names, self.addresses)):
                port = f'vh{i}'
                # Both ends are made inside namespaces: none ever shows in the root one.
                _ip('-n', self.switch, 'link', 'add', port, 'type', 'veth',
                    'peer', 'name', HOST_INTERFACE, 'netns', name)
                _ip('-n', self.switch, 'link', 'set', port, 'master', 'br0', 'up')
                _ip('-n', name, 'addr', 'add', f'{address}/24', 'dev', HOST_INTERFACE)
                _ip('-n', name, 'link', 'set', HOST_INTERFACE, 'up')
                if self.multicast_route:
                    _ip('-n', name, 'route', 'add', '224.0.0.0/4', 'dev', HOST_INTERFACE)
        except BaseException:
            self.close()
            raise
        return self

    def close(self):
        """Kill every process started here or left in the namespaces; delete the namespaces."""
        for process in self.processes:
            if process.poll() is None:
                with contextlib.suppress(OSError):
                    os.killpg(process.pid, signal.SIGTERM)
        deadline = time.monotonic() + 3.0
        for process in self.processes:
            try:
                process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(OSError):
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            # Children of the group leader that outlived it (same group id).
            with contextlib.suppress(OSError):
                os.killpg(process.pid, signal.SIGKILL)
        for name in reversed(self._made):
            _kill_namespace_processes(name)
            _ip('netns', 'del', name, check=False)
        self._made.clear()
        with _lock:
            _live.discard(self)

    def __enter__(self):
        """Start (see :meth:`start`); SIGTERM becomes SystemExit until the block ends."""
        if threading.current_thread() is threading.main_thread():
            self._previous_sigterm = signal.signal(signal.SIGTERM, _sigterm_to_exit)
        return self.start()

    def __exit__(self, *exc):
        """Close (see :meth:`close`) and give SIGTERM its previous handler back."""
        try:
            self.close()
        finally:
            if self._previous_sigterm is not None:
                signal.signal(signal.SIGTERM, self._previous_sigterm)
                self._previous_sigterm = None

    # -- running things ---------------------------------------------------------------------
    def command(self, host, argv):
        """Return the argv that runs ``argv`` inside host ``host`` (an index)."""
        return ['ip', 'netns', 'exec', self.names[host], *argv]

    def environment(self, env=None):
        """Return os.environ updated with the harness's ``env`` and then ``env``."""
        merged = dict(os.environ)
        merged.update(self.env)
        merged.update(env or {})
        return merged

    def popen(self, host, argv, env=None, **kwargs):
        """Start ``argv`` inside host ``host`` in a new session; return the Popen."""
        process = subprocess.Popen(self.command(host, argv), env=self.environment(env),
                                   start_new_session=True, **kwargs)
        self.processes.append(process)
        return process

    def run(self, host, argv, env=None, timeout=60.0, **kwargs):
        """Run ``argv`` inside host ``host`` to its end; return the CompletedProcess."""
        kwargs.setdefault('capture_output', True)
        kwargs.setdefault('text', True)
        return subprocess.run(self.command(host, argv), env=self.environment(env),
                              timeout=timeout, **kwargs)

    def counters(self, host, interface=HOST_INTERFACE):
        """Return {rx_bytes, tx_bytes, rx_packets, tx_packets} of an interface of a host."""
        text = _ip('-n', self.names[host], '-j', '-s', 'link', 'show', 'dev', interface)
        stats = json.loads(text)[0]['stats64']
        return {'rx_bytes': stats['rx']['bytes'], 'tx_bytes': stats['tx']['bytes'],
                'rx_packets': stats['rx']['packets'], 'tx_packets': stats['tx']['packets']}

    def all_counters(self):
        """Return {host index: {eth0: counters, lo: counters}}."""
        return {i: {name: self.counters(i, name) for name in (HOST_INTERFACE, 'lo')}
                for i in range(len(self.names))}


def ping_pong(hosts, ping_host, echo_host, count=2000, env=None, timeout=120.0):
    """
    Return the figures of ``mjopd_ros.bench.hosts`` ping (host ``ping_host``) against echo.

    ``ping_host == echo_host`` runs both in one namespace (the same simulated host).
    """
    echo = hosts.popen(echo_host, [sys.executable, '-m', 'mjopd_ros.bench.hosts', 'echo',
                                   '--timeout', str(timeout + 10.0)], env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        result = hosts.run(ping_host, [sys.executable, '-m', 'mjopd_ros.bench.hosts', 'ping',
                                       '--count', str(count), '--timeout', str(timeout)],
                           env=env, timeout=timeout + 30.0)
    finally:
        with contextlib.suppress(OSError):
            os.killpg(echo.pid, signal.SIGINT)
        try:
            echo.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(echo.pid, signal.SIGKILL)
            echo.wait()
    if result.returncode != 0:
        raise RuntimeError(f'ping failed ({result.returncode}): {result.stderr[-1000:]}')
    return json.loads(result.stdout.strip().splitlines()[-1])


def _sigterm_to_exit(signum, frame):
    del frame
    raise SystemExit(128 + signum)


def _close_all():
    with _lock:
        live = list(_live)
    for hosts in live:
        hosts.close()


atexit.register(_close_all)

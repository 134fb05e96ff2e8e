"""
Session-wide test settings: an isolated ROS 2 domain and a check for leaked processes.

Fixtures for particular tests live in their own modules (e.g. test/graph_fixtures.py).
"""

import os
import signal
import time

from domains import reserve_domain, try_reserve
import pytest

# Set before any test module can import rclpy: each test session gets its own DDS domain
# (MJOPD_TEST_DOMAIN_ID pins it), reserved against the other sessions on this machine
# (test/domains.py), and discovery never leaves this host.
if os.environ.get('MJOPD_TEST_DOMAIN_ID'):
    TEST_DOMAIN_ID = os.environ['MJOPD_TEST_DOMAIN_ID']
    try_reserve(int(TEST_DOMAIN_ID))
else:
    TEST_DOMAIN_ID = str(reserve_domain())
os.environ['ROS_DOMAIN_ID'] = TEST_DOMAIN_ID
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def pytest_report_header(config):
    """Say which ROS domain the session uses (a failure can then be matched to it)."""
    del config
    return f'ROS_DOMAIN_ID={TEST_DOMAIN_ID} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST'


@pytest.fixture(scope='session', autouse=True)
def ros_test_environment():
    """Yield the ROS environment the session runs in (set when this module was imported)."""
    yield {
        'ROS_DOMAIN_ID': os.environ['ROS_DOMAIN_ID'],
        'ROS_AUTOMATIC_DISCOVERY_RANGE': os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'],
    }


def _live_descendants(root_pid):
    """Return {pid: name} of the running (non-zombie) descendants of root_pid."""
    try:
        import psutil
    except ImportError:
        psutil = None
    if psutil is not None:
        children = psutil.Process(root_pid).children(recursive=True)
        return {p.pid: p.name() for p in children if p.status() != psutil.STATUS_ZOMBIE}
    parent, name, state = {}, {}, {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as stat:
                text = stat.read()
        except OSError:  # The process ended while we looked.
            continue
        pid = int(entry)
        # "pid (comm) state ppid ...": comm may itself hold spaces and parentheses.
        name[pid] = text[text.index('(') + 1:text.rindex(')')]
        state[pid], ppid = text[text.rindex(')') + 2:].split()[:2]
        parent[pid] = int(ppid)
    found, frontier = {}, [root_pid]
    while frontier:
        ppid = frontier.pop()
        for pid, pp in parent.items():
            if pp == ppid and pid not in found:
                found[pid] = name[pid]
                frontier.append(pid)
    return {pid: n for pid, n in found.items() if state[pid] != 'Z'}


def _is_resource_tracker(pid):
    """
    Say whether pid is multiprocessing's resource tracker of this interpreter.

    A ``spawn`` pool (core/parallel.py, the study) starts it once per interpreter and it
    ends when the interpreter does (it reads EOF on its pipe), as it does after every
    ``mjopd tune --jobs N``: it is no process a test left behind.
    """
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as cmdline:
            words = cmdline.read().split(b'\0')
    except OSError:
        return False
    return any(b'multiprocessing.resource_tracker' in word for word in words)


def _leftovers():
    """Return {pid: name} of the descendants a test left running."""
    return {pid: name for pid, name in _live_descendants(os.getpid()).items()
            if not _is_resource_tracker(pid)}


def pytest_sessionfinish(session, exitstatus):
    """Fail the run if the tests left child processes running, then end them."""
    deadline = time.monotonic() + 2.0  # Grace for children that are already exiting.
    leftovers = _leftovers()
    while leftovers and time.monotonic() < deadline:
        time.sleep(0.1)
        leftovers = _leftovers()
    if not leftovers:
        return
    listing = ', '.join(f'{n} (pid {pid})' for pid, n in sorted(leftovers.items()))
    message = f'test session left {len(leftovers)} child process(es) running: {listing}'
    reporter = session.config.pluginmanager.get_plugin('terminalreporter')
    if reporter is not None:
        reporter.write('\n')  # End the progress line.
        reporter.write_line(f'ERROR: {message}', red=True)
    else:
        print(f'ERROR: {message}')
    for pid in leftovers:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    session.exitstatus = pytest.ExitCode.TESTS_FAILED

"""
Session-wide test settings: an isolated ROS 2 domain and a check for leaked processes.

Under pytest-xdist (``make test``) every worker gets a ROS domain of its own and checks
its own child processes; the controller, which runs no test, reserves the workers'
domains and fails the run when a worker reports a leftover process.
Fixtures for particular tests live in their own modules (e.g. test/graph_fixtures.py).
"""

import os
import signal
import time

from domains import reserve_domain, try_reserve, worker_domains
import pytest

DOMAIN_KEY = 'mjopd_ros_domain_id'
"""The key of an xdist worker's ``workerinput`` that carries its domain."""

LEFTOVERS_KEY = 'mjopd_ros_leftovers'
"""The key of an xdist worker's ``workeroutput`` that names the processes it left."""

TEST_DOMAIN_ID = None
"""This process's domain (a string); None in an xdist controller, which runs no test."""

_worker_domains = {}  # xdist controller: worker id -> domain, reserved for the session
_worker_leftovers = []  # xdist controller: the leftover messages the workers reported

# Discovery never leaves this host (set before any test module can import rclpy).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

LONGEST_FIRST = (
    'test_tune_deployable', 'test_faults', 'test_graph_tuner_any_arm', 'test_bringup',
    'test_graph_pid_robust', 'test_tuner', 'test_cli_margins', 'test_bag_viewers',
    'test_lossless', 'test_evaluate', 'test_replay', 'test_report_n_joints', 'test_netns_ga',
    'test_parallel', 'test_ros2_control', 'test_hostile_bags', 'test_figure_text',
    'test_robustness', 'test_flake8', 'test_bag_sensing', 'test_figures',
    'test_worker_composed', 'test_study', 'test_config_files', 'test_isolation',
    'test_free_running_sensing', 'test_bag', 'test_motion', 'test_compare_any_arm',
    'test_bad_input', 'test_no_traceback', 'test_netns', 'test_nodes_graph',
    'test_hostile_topics', 'test_evaluate_any_arm', 'test_params_validation', 'test_soak',
    'test_config', 'test_layout', 'test_cli_any_arm', 'test_margins', 'test_bag_tf',
)
"""The modules that take longest (15 s or more of a ``make test``), longest first.

Under ``--dist loadfile`` a worker takes the next module when it has two tests or fewer
left, so a long module handed out late keeps one worker busy while the other has run out
of modules. :func:`pytest_collection_modifyitems` runs these first and every other module
after them (in the order collected), so the run ends on short modules
(docs/testing.md, "Time and coverage")."""


def _is_xdist_controller(config):
    """Say whether this process hands tests to xdist workers (and runs none itself)."""
    return (not hasattr(config, 'workerinput') and config.pluginmanager.hasplugin('xdist')
            and config.getoption('dist', 'no') != 'no' and bool(config.getoption('tx', None)))


def pytest_configure(config):
    """
    Choose this process's ROS domain before any test module is collected.

    A plain session reserves a random domain (MJOPD_TEST_DOMAIN_ID pins it) against the
    other sessions on this machine (test/domains.py). An xdist controller reserves one per
    worker (gwN gets MJOPD_TEST_DOMAIN_ID + N when it is set); a worker takes its own.
    """
    global TEST_DOMAIN_ID
    pinned = os.environ.get('MJOPD_TEST_DOMAIN_ID') or None
    if hasattr(config, 'workerinput') and DOMAIN_KEY in config.workerinput:
        TEST_DOMAIN_ID = config.workerinput[DOMAIN_KEY]
    elif _is_xdist_controller(config):
        # Hand the modules out in the collected order (pytest_collection_modifyitems),
        # not xdist's default of the modules with the most tests first.
        config.option.loadscopereorder = False
        try:
            _worker_domains.update(worker_domains(len(config.getoption('tx')), pinned))
        except ValueError as error:
            raise pytest.UsageError(str(error)) from None
        return
    elif pinned:
        TEST_DOMAIN_ID = pinned
        try_reserve(int(TEST_DOMAIN_ID))
    else:
        TEST_DOMAIN_ID = str(reserve_domain())
    os.environ['ROS_DOMAIN_ID'] = TEST_DOMAIN_ID


def pytest_collection_modifyitems(session, config, items):
    """Run the modules of :data:`LONGEST_FIRST` first, in its order; keep each module's order."""
    del session, config
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    last = len(LONGEST_FIRST)
    order = {}
    for item in items:  # The modules in the order collected (the rest keep theirs).
        name = item.path.stem
        order.setdefault(name, (rank.get(name, last), len(order)))
    items.sort(key=lambda item: order[item.path.stem])


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    """Hand an xdist worker its domain (a restarted worker, with a new id, draws a new one)."""
    workerid = node.workerinput['workerid']
    if workerid not in _worker_domains:
        _worker_domains[workerid] = reserve_domain()
    node.workerinput[DOMAIN_KEY] = str(_worker_domains[workerid])


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """Keep what an xdist worker reports about the processes its tests left running."""
    del error
    message = getattr(node, 'workeroutput', {}).get(LEFTOVERS_KEY)
    if message:
        _worker_leftovers.append(f'[{node.workerinput["workerid"]}] {message}')


def pytest_report_header(config):
    """Say which ROS domain the session (or each xdist worker) uses."""
    del config
    if TEST_DOMAIN_ID is None:
        domains = ' '.join(f'{w}={d}' for w, d in sorted(_worker_domains.items(),
                                                         key=lambda item: int(item[0][2:])))
        return f'ROS_DOMAIN_ID per xdist worker: {domains}; ' \
               f'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST'
    return f'ROS_DOMAIN_ID={TEST_DOMAIN_ID} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST'


@pytest.fixture(scope='session', autouse=True)
def ros_test_environment():
    """Yield the ROS environment the session (or xdist worker) runs in (pytest_configure)."""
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


def _fail_session(session, message):
    """Print ``message`` as an error line and make the session fail."""
    reporter = session.config.pluginmanager.get_plugin('terminalreporter')
    if reporter is not None:
        reporter.write('\n')  # End the progress line.
        reporter.write_line(f'ERROR: {message}', red=True)
    else:
        print(f'ERROR: {message}')
    session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_sessionfinish(session, exitstatus):
    """Fail the run if the tests left child processes running, then end them."""
    if _is_xdist_controller(session.config):  # Its children are the workers.
        for message in _worker_leftovers:
            _fail_session(session, message)
        return
    deadline = time.monotonic() + 2.0  # Grace for children that are already exiting.
    leftovers = _leftovers()
    while leftovers and time.monotonic() < deadline:
        time.sleep(0.1)
        leftovers = _leftovers()
    if not leftovers:
        return
    listing = ', '.join(f'{n} (pid {pid})' for pid, n in sorted(leftovers.items()))
    message = f'test session left {len(leftovers)} child process(es) running: {listing}'
    for pid in leftovers:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    if hasattr(session.config, 'workeroutput'):  # An xdist worker: the controller reports.
        session.config.workeroutput[LEFTOVERS_KEY] = message
    _fail_session(session, message)

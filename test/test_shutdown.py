"""
Tests of mjopd_ros.ros.shutdown: signals recorded, a bounded teardown, nodes that stop.

The ExitDeadline tests run their stuck process as a child (it ends the
process it runs in); the node test starts a pd_controller process.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time

from graph_fixtures import node_command, RosTestNode  # noqa: I100
import pytest

from mjopd_ros.client.worker import WorkerClient  # noqa: I100
from mjopd_ros.graph import bringup
from mjopd_ros.ros import shutdown

linux_only = pytest.mark.skipif(not sys.platform.startswith('linux'),
                                reason='ExitDeadline uses POSIX timers of Linux')


def test_stop_request_records_the_first_signal():
    stop = shutdown.StopRequest()
    assert not stop
    stop(signal.SIGTERM, None)
    stop(signal.SIGINT, None)
    assert stop
    assert stop.signum == signal.SIGTERM


def test_stop_request_interrupts_once_on_a_later_signal_while_spinning():
    stop = shutdown.StopRequest()
    stop(signal.SIGINT, None)
    stop(signal.SIGTERM, None)  # Not spinning (building the node, tearing it down): recorded.
    assert not stop.forced
    stop.interruptible = True
    with pytest.raises(KeyboardInterrupt):
        stop(signal.SIGTERM, None)
    assert stop.forced
    stop(signal.SIGTERM, None)  # Once only.
    assert stop.signum == signal.SIGINT


def run_child(code, timeout=30):
    """Run ``code`` in a child interpreter; return (status, stderr, seconds)."""
    start = time.monotonic()
    process = subprocess.run([sys.executable, '-c', textwrap.dedent(code)],
                             env=bringup.child_environment(), capture_output=True, text=True,
                             timeout=timeout)
    return process.returncode, process.stderr, time.monotonic() - start


@linux_only
def test_exit_deadline_ends_a_process_stuck_in_native_code_holding_the_gil():
    status, err, seconds = run_child("""
        import ctypes
        from mjopd_ros.ros import shutdown
        shutdown.ExitDeadline(0.5, 3, 'stuck: giving up')
        ctypes.PyDLL(None).sleep(60)  # Native, with the GIL held: no Python code runs.
        """)
    assert status == 3, err
    assert 'stuck: giving up' in err
    assert seconds < 30


@linux_only
def test_exit_deadline_cancelled_lets_the_process_go_on():
    status, err, _ = run_child("""
        import time
        from mjopd_ros.ros import shutdown
        deadline = shutdown.ExitDeadline(0.3, 3, 'stuck: giving up')
        deadline.cancel()
        time.sleep(1.0)
        print('done')
        """)
    assert status == 0, err
    assert 'stuck' not in err


@pytest.mark.ros
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_node_ends_on_a_signal_python_ignored_on_entry(sig):
    # A background job starts with SIGINT ignored: the node must end on it all the same,
    # with status 0 and no traceback (rclpy's native handler used to leave it waiting).
    def ignore_sigint():
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    process = subprocess.Popen(node_command('pd_controller'), env=bringup.child_environment(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=ignore_sigint)
    ros = RosTestNode(f'mjopd_test_shutdown_{os.getpid()}')
    try:
        client = WorkerClient(ros.node, '', executor=ros.executor)
        ready = ros.spin_until(client.controller_parameters.services_are_ready, 60.0)
        client.destroy()
    finally:
        ros.close()
    try:
        assert ready, 'the pd_controller did not come up'
        process.send_signal(sig)
        _, err = process.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        process.kill()
        _, err = process.communicate()
        pytest.fail(f'the pd_controller did not end on {sig!r}: {err[-2000:]}')
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
    assert 'Traceback' not in err


@pytest.mark.ros
def test_a_second_signal_ends_a_node_stuck_in_a_long_callback():
    # The first signal waits for the running callback; the second one interrupts it.
    code = textwrap.dedent("""
        import sys
        import time
        from mjopd_ros.ros.runner import run_node
        from rclpy.node import Node

        class Busy(Node):
            NODE_NAME = 'mjopd_test_busy'

            def __init__(self):
                super().__init__(self.NODE_NAME)
                self.create_timer(0.01, self.work)

            def work(self):
                print('busy', flush=True)
                end = time.monotonic() + 60.0
                while time.monotonic() < end:
                    pass

        sys.exit(run_node(Busy, ['busy']))
        """)
    process = subprocess.Popen([sys.executable, '-c', code], env=bringup.child_environment(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline() == 'busy\n'
        process.send_signal(signal.SIGINT)
        time.sleep(1.0)
        assert process.poll() is None, 'the first signal cut the callback short'
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
    assert 'Traceback' not in err

"""
Helpers shared by the tests that run the tuner: small settings, the in-process oracle.

``from tuner_fixtures import SMALL, inprocess_summary`` in a test module.
"""

import contextlib
import os
import signal
import subprocess
import sys
import time

from rclpy.logging import LoggingSeverity

from mjopd_ros.core.tuning import tune_inprocess, TuningSettings  # noqa: I100
from mjopd_ros.graph.bringup import child_environment
from mjopd_ros.robots.models import paper_task

SMALL = {'population': 4, 'generations': 3, 'task.duration': 0.5}
"""Small settings: 1 reference + 2 x (4 + 2 x 3) = 21 rollouts of 501 samples."""

QUIET = LoggingSeverity.WARN


def inprocess_summary(population=4, generations=3, duration=0.5):
    """Return the summary of the core in-process tuning with the same settings."""
    settings = TuningSettings(population=population, generations=generations)
    return tune_inprocess(paper_task(duration=duration), settings).summary()


def alive(pid):
    """Return True if process ``pid`` exists and is not a zombie."""
    try:
        with open(f'/proc/{pid}/stat') as handle:
            return handle.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def wait_for_line(path, text, process, timeout=120.0):
    """Wait until the file at ``path`` holds ``text``; fail if ``process`` exits first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors='replace'):
            return
        assert process.poll() is None, f'exited early: {path.read_text()[-2000:]}'
        time.sleep(0.05)
    raise AssertionError(f'{text!r} not seen within {timeout} s: {path.read_text()[-2000:]}')


def tuner_command(values):
    """Return the argv of a tuner node process with the parameters ``values``."""
    argv = [sys.executable, '-m', 'mjopd_ros.nodes.tuner', '--ros-args']
    for name, value in values.items():
        argv += ['-p', f'{name}:={value}']
    return argv


@contextlib.contextmanager
def logged_process(argv, log, *, new_session=False, env=None):
    """
    Start ``argv`` with its stdout and stderr in the file ``log``; yield the Popen.

    ``env`` holds variables to set on top of :func:`child_environment`.

    On the way out a process still running is killed (its whole process group
    with ``new_session``) and reaped.
    """
    with open(log, 'w') as output:
        process = subprocess.Popen(argv, env=dict(child_environment(), **(env or {})),
                                   stdout=output,
                                   stderr=subprocess.STDOUT, start_new_session=new_session)
        try:
            yield process
        finally:
            if process.poll() is None:
                if new_session:
                    os.killpg(process.pid, signal.SIGKILL)
                else:
                    process.kill()
                process.wait()


def tuning_part(summary):
    """Return a ``mjopd tune`` summary without what the final check adds (its ``improved``)."""
    return {k: v for k, v in summary.items()
            if k not in ('final', 'profile', 'task', 'sweeps', 'reference', 'improved')}

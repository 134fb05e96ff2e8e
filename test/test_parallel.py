"""A tuning batch spread over worker processes gives the serial run's result bit for bit."""

import os
import signal
import subprocess
import sys
import time

from mjopd_ros.core.objective import cost_terms
from mjopd_ros.core.parallel import auto_jobs, RolloutPool
from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.core.sensing import preset
from mjopd_ros.core.tuning import tune_inprocess, TuningSettings
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.models import paper_task, robot_model
import numpy as np
import pytest
from tuner_fixtures import alive


def test_robust_pid_tuning_with_two_jobs_equals_the_serial_run():
    task = paper_task(duration=0.3, sensing=preset('typical'))
    settings = TuningSettings(population=4, generations=2, robust_samples=3,
                              controller='pid', i_clamp=(150.0, 15.0),
                              bounds=None)
    serial = tune_inprocess(task, settings).summary()
    parallel = tune_inprocess(task, settings, jobs=2).summary()
    assert parallel == serial


def test_pool_records_equal_simulate_for_a_urdf_arm():
    task = for_robot(robot_model('ur5e'), duration=0.2)
    kp, kd = holding_gains(task)
    with RolloutPool([task], 2) as pool:
        records = pool.run([(0, kp, kd, None), (0, tuple(2 * p for p in kp), kd, None)])
    for record, gains in zip(records, ((kp, kd), (tuple(2 * p for p in kp), kd))):
        reference = simulate(task, *gains)
        assert record.joints == reference.joints and record.status == reference.status
        for name in ('t', 'q', 'qd', 'tau', 'q_des', 'qd_des', 'qdd_des', 'jerk_des'):
            assert np.array_equal(getattr(record, name), getattr(reference, name)), name


def test_pool_outcomes_are_the_status_and_terms_of_simulate():
    task = paper_task(duration=0.2)
    jobs = [(0, (5000.0, 5000.0), (300.0, 30.0), None), (0, (50.0, 5.0), (1.0, 0.1), None)]
    with RolloutPool([task], 2) as pool:
        outcomes, terms = pool.outcomes(jobs)
    for outcome, got, (_, kp, kd, _) in zip(outcomes, terms, jobs):
        reference = simulate(task, kp, kd)
        assert outcome.status == reference.status and outcome.ok == reference.ok
        want = cost_terms(reference)
        assert got.keys() == want.keys()
        assert all(np.array_equal(got[k], want[k], equal_nan=True) for k in want)
    assert terms[0]['E'][0] != terms[1]['E'][0]  # Each job's own terms, in order.


@pytest.mark.parametrize('jobs', [0, 1, 33, True, 2.0])
def test_bad_job_counts_name_themselves(jobs):
    with pytest.raises(ValueError, match=r'jobs must be an integer from 2 to 32'):
        RolloutPool([paper_task()], jobs)


def test_auto_jobs_is_one_per_core_for_robust_tuning_only():
    assert auto_jobs(16, cores=2) == 2
    assert auto_jobs(16, cores=1) == 1
    assert auto_jobs(16, cores=64) == 32  # At most MAX_JOBS.
    assert auto_jobs(0, cores=8) == 1  # Nominal: this process.
    assert 1 <= auto_jobs(16) <= 32  # This machine's usable cores.


def test_cli_default_jobs_gives_the_serial_json():
    import json

    args = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--robust-samples', '3',
            '--duration', '0.3', '--population', '4', '--generations', '1', '--json']
    default = subprocess.run(args, capture_output=True, text=True, timeout=300)
    serial = subprocess.run([*args, '--jobs', '1'], capture_output=True, text=True,
                            timeout=300)
    assert default.returncode == 0 and serial.returncode == 0, default.stderr + serial.stderr
    assert json.loads(default.stdout) == json.loads(serial.stdout)


def pool_children(pid):
    """Return the pids of the processes whose parent is ``pid``."""
    found = []
    for entry in os.listdir('/proc'):
        try:
            with open(f'/proc/{entry}/stat') as handle:
                fields = handle.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if fields[1] == str(pid) and fields[0] != 'Z':
            found.append(int(entry))
    return found


def gone(pids, timeout=10.0):
    """Return True once none of ``pids`` is a live process (within ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not any(alive(pid) for pid in pids):
            return True
        time.sleep(0.05)
    return False


TUNE = ['tune', '--robust-samples', '4', '--jobs', '2', '--generations', '200']
STUDY = ['study', '--seeds', '0,1,2,3', '--workers', '2']


@pytest.mark.parametrize('verb, sig, to_group, status', [
    (TUNE, signal.SIGINT, True, 130), (TUNE, signal.SIGTERM, False, 143),
    (TUNE, signal.SIGKILL, False, -9), (STUDY, signal.SIGTERM, False, 143),
    (STUDY, signal.SIGKILL, False, -9)],
    ids=['tune-ctrl-c-to-the-group', 'tune-SIGTERM', 'tune-SIGKILL', 'study-SIGTERM',
         'study-SIGKILL'])
def test_a_signal_to_a_pooled_command_ends_every_worker_without_a_traceback(
        verb, sig, to_group, status, tmp_path):
    log = tmp_path / 'command.log'
    with open(log, 'w') as output:
        process = subprocess.Popen([sys.executable, '-m', 'mjopd_ros.cli', *verb],
                                   stdout=output, stderr=subprocess.STDOUT,
                                   start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        # The pool at work: its two workers and the resource tracker; then a moment more.
        while len(pool_children(process.pid)) < 3:
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        # The tune's pool at work on its GA (its first generation printed), not still
        # compiling: a Ctrl-C that lands in numba's first compilation may be swallowed
        # there (once in the parallel suite the tune then ran to its end).
        while verb is TUNE and 'generation 1:' not in log.read_text():
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        time.sleep(2.0)
        workers = pool_children(process.pid)
        signalled_at = len(log.read_text())
        if to_group:  # What a terminal does on Ctrl-C.
            os.killpg(process.pid, sig)
        else:
            os.kill(process.pid, sig)
        # On failure: what the command printed once it had the signal, and its end.
        assert process.wait(90) == status, \
            (log.read_text()[signalled_at:][:1500], log.read_text()[-1000:])
        assert gone(workers), f'workers left running: {workers}'
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert 'Traceback' not in log.read_text(), log.read_text()[-3000:]

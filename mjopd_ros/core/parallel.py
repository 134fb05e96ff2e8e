"""
A tuning batch's rollouts spread over worker processes, each record unchanged.

:class:`RolloutPool` starts ``jobs`` processes with an explicit ``spawn`` context (never
a fork of a process that may hold DDS threads), gives each the run's tasks once (the
nominal and the sampled plants), and sends it only the gains of a rollout; a worker
returns the rollout's own arrays (state, torque, what the controller saw) and the
parent rebuilds the record with the planned trajectory it already has, so the records,
and every result built from them, equal those of a serial run bit for bit.
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
import multiprocessing
import os
import signal
import threading
import time

from mjopd_ros.core.objective import cost_terms
from mjopd_ros.core.rollout import COMPLETED, RolloutRecord, simulate

MAX_JOBS = 32
"""The most worker processes of a pool."""


def auto_jobs(robust_samples, cores=None):
    """
    Return the processes ``--jobs auto`` means: one per usable core for robust tuning.

    A nominal run (``robust_samples`` 0: 20 rollouts of about 2 ms per batch) gains less
    than a pool's start costs, so it stays in this process (1).
    """
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') \
            else os.cpu_count() or 1
    return max(1, min(cores, MAX_JOBS)) if robust_samples > 0 else 1


_TASKS = []

PARENT_POLL_S = 0.2
"""How often a worker process checks that the process that started it is alive (s)."""


def _watch_parent(parent):
    """End this worker process as soon as ``parent`` is no longer its parent."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def end_with_parent(parent):
    """
    Tie a pool worker's life to the process that started it (a pool's initializer).

    A parent that dies without shutting its pool down (SIGKILL, or a signal it does not
    handle) takes the worker with it within :data:`PARENT_POLL_S` s; without this the
    worker would wait for work on its queue for ever.
    """
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _initialize(tasks, parent):
    """
    Keep the run's tasks in the worker process; tie its life to the parent's.

    Ctrl-C reaches the whole process group: the worker ignores SIGINT and the parent,
    which gets it too, shuts the pool down after the chunks in progress (a few
    rollouts). A parent that dies without doing so takes its workers with it
    (:func:`end_with_parent`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with_parent(parent)
    _TASKS[:] = tasks


def _simulate(job):
    index, kp, kd, integral = job
    task = _TASKS[index]
    return simulate(task, kp, kd) if integral is None else simulate(task, kp, kd, *integral)


def _rollout(job):
    """Run one rollout in a worker; return its own arrays and its Eq. 14 terms."""
    record = _simulate(job)
    return (record.q, record.qd, record.tau, record.status, record.qm, record.qdm,
            record.command, record.seed), cost_terms(record)


def _outcome(job):
    """Run one rollout in a worker; return only its status and its Eq. 14 terms."""
    record = _simulate(job)
    return record.status, cost_terms(record)


@dataclass(frozen=True)
class Outcome:
    """What the cost of a rollout needs besides its terms: its status."""

    status: str

    @property
    def ok(self):
        """Return True when every planned sample was produced."""
        return self.status == COMPLETED


class RolloutPool:
    """
    Worker processes for the rollouts of one tuning run.

    Parameters
    ----------
    tasks : sequence of Task
        The run's tasks: index 0 the nominal task, then the sampled plants.
    jobs : int
        Worker processes (2 to :data:`MAX_JOBS`).

    """

    def __init__(self, tasks, jobs):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or not 2 <= jobs <= MAX_JOBS:
            raise ValueError(f'jobs must be an integer from 2 to {MAX_JOBS}, got {jobs!r}')
        self.tasks = list(tasks)
        self.jobs = jobs
        context = multiprocessing.get_context('spawn')  # Never fork: DDS may hold threads.
        self.executor = ProcessPoolExecutor(jobs, mp_context=context,
                                            initializer=_initialize,
                                            initargs=(self.tasks, os.getpid()))

    def run(self, jobs, terms=False):
        """
        Return the records of ``(task index, kp, kd, integral or None)`` jobs, in order.

        With ``terms`` return ``(records, terms)``: also each record's
        :func:`~mjopd_ros.core.objective.cost_terms`, computed in the workers.
        """
        chunk = max(1, len(jobs) // (16 * self.jobs))  # Small: little idle at a batch end.
        records = []
        all_terms = []
        for (index, *_), (arrays, record_terms) in zip(jobs, self.executor.map(
                _rollout, jobs, chunksize=chunk)):
            task = self.tasks[index]
            q, qd, tau, status, qm, qdm, command, seed = arrays
            joints = task.joints
            record = RolloutRecord.from_arrays(task.trajectory, q, qd, tau, status=status,
                                               joints=joints)
            records.append(replace(record, qm=qm, qdm=qdm, command=command, seed=seed))
            all_terms.append(record_terms)
        return (records, all_terms) if terms else records

    def outcomes(self, jobs):
        """
        Return ``(outcomes, terms)`` of the jobs, in order: no arrays come back.

        For the GA's batches, whose costs need only each rollout's status
        (:class:`Outcome`) and :func:`~mjopd_ros.core.objective.cost_terms`.
        """
        chunk = max(1, len(jobs) // (16 * self.jobs))
        results = list(self.executor.map(_outcome, jobs, chunksize=chunk))
        return [Outcome(status) for status, _ in results], [terms for _, terms in results]

    def close(self):
        """Stop the worker processes."""
        self.executor.shutdown(wait=True, cancel_futures=True)

    def __enter__(self):
        """Return the pool."""
        return self

    def __exit__(self, *exc):
        """Stop the worker processes."""
        self.close()

"""
The tuner's worker pool without rclpy: jobs, workers and the decisions about them.

The node keeps a queue of :class:`Job` and a list of :class:`Worker`; these
functions decide which free worker runs which job (:func:`plan_dispatch`), what
a failed attempt means for the job and the worker (:func:`record_failure`: retry
elsewhere once, probation of a worker that failed in a suspect way, then give
up), and when every worker is gone (:func:`idle_since`, :func:`gone_message`).
Worker states: ``new``, ``free``, ``busy``, ``probation``, ``down``.
"""

from dataclasses import dataclass, field, KW_ONLY

from mjopd_ros.core.rollout import FAILED, RolloutRecord
from mjopd_ros.interface import names
import numpy as np

ATTEMPTS = 2
"""Attempts of a job (on different workers when there are) before it counts as failed."""


@dataclass(frozen=True)
class Window:
    """
    Where a recorded rollout is in the bag: its streams' namespace and time window.

    ``ki`` are its integral gains (None: PD), ``plant`` the sampled plant it ran on
    (None: the nominal one) and ``seed`` its position noise seed (None: no noise).
    """

    namespace: str
    start_ns: int
    end_ns: int
    samples: int
    status: str
    ki: tuple = None
    plant: int = None
    seed: int = None


@dataclass(frozen=True)
class Alias:
    """An index entry that points at a rollout recorded before (an elite that stays best)."""

    label: str
    window: Window
    kp: tuple
    kd: tuple


@dataclass
class PendingGeneration:
    """
    What to write once a generation's best is recorded (after the next batch is queued).

    Attributes
    ----------
    state : dict
        The checkpoint.
    progress : dict or None
        The progress entry (None after the reference rollout).
    joint : str or None
        The joint of the generation (None for the reference rollout).
    job : Job or None
        The re-run of the best candidate being recorded.
    alias : Alias or None
        Or the index entry to write for it.

    """

    state: dict
    progress: dict = None
    joint: str = None
    job: 'Job' = None
    alias: Alias = None


@dataclass(eq=False)
class Job:
    """
    One rollout to run: gains, task, and whether (and as what) to record it.

    ``ki`` are the integral gains of a PID candidate (None: PD); ``plant`` the index of
    its sampled plant (robust objective; None: the nominal plant). ``future`` is set by
    the node when the job is submitted; ``tried``, ``failures``, ``worker`` and ``window``
    (a :class:`Window` once recorded) are filled as it runs.
    """

    kp: tuple
    kd: tuple
    task: object
    _: KW_ONLY
    label: str = None
    ki: tuple = None
    plant: int = None
    expected: RolloutRecord = None
    what: str = ''
    future: object = None
    tried: set = field(default_factory=set)
    failures: int = 0
    worker: str = None
    window: Window = None

    def __post_init__(self):
        self.kp = tuple(float(v) for v in self.kp)
        self.kd = tuple(float(v) for v in self.kd)
        if self.ki is not None:
            self.ki = tuple(float(v) for v in self.ki)
        self.what = self.what or self.label or 'rollout'


@dataclass(eq=False)
class Worker:
    """
    A worker graph as the tuner sees it (``client``: its WorkerClient).

    ``plant`` is the sampled plant its plant is set to (None: the nominal one);
    ``integral`` True once an integral gain was set on its controller.
    """

    namespace: str
    client: object
    state: str = 'new'
    task: object = None
    checked: bool = False
    capture: object = None
    rollouts: int = 0
    plant: int = None
    integral: bool = False

    @property
    def name(self):
        """Return the namespace for messages ('/' for the root)."""
        return self.namespace or '/'


@dataclass(frozen=True)
class FailureDecision:
    """What a failed attempt leads to."""

    worker_state: str
    """The worker's state from now on."""
    probe: bool
    """True to probe the worker until it answers again (it is on probation)."""
    retry: bool
    """True to queue the job again (first in line), False to count it as failed."""


def failed_record(task, reason):
    """Return an empty 'failed' RolloutRecord of ``task`` (its cost is the worst)."""
    empty = np.empty((0, 2))
    return RolloutRecord.from_arrays(task.trajectory, empty, empty, empty, status=FAILED,
                                     reason=reason)


def records_equal(a, b):
    """Return True when two rollout records are bit for bit the same."""
    return (a.status == b.status and a.q.shape == b.q.shape and np.array_equal(a.q, b.q)
            and np.array_equal(a.qd, b.qd) and np.array_equal(a.tau, b.tau))


def queue_order(candidates):
    """
    Return the indices of a batch's candidates in the order to queue their jobs.

    Plant by plant (the nominal first, then sampled plant 0, 1, ...), the candidates'
    order kept within a plant: with :func:`choose_worker` preferring a worker already set
    to the job's plant, each worker sets a sampled plant once per batch instead of once
    per rollout. Without sampled plants the order is the batch's.
    """
    return sorted(range(len(candidates)), key=lambda i: (
        -1 if candidates[i].sample is None else candidates[i].sample))


def choose_worker(job, workers, states=None):
    """
    Return the worker that runs ``job`` next, or None to let it wait.

    A free worker that has not tried the job comes first, one that already has the
    job's task before the others, then one already set to the job's plant, then in the
    order of ``workers``. When every free
    worker has tried it, the job waits while a worker that has not is busy (it may
    become free); else it goes to a free worker that tried it.

    Parameters
    ----------
    job : Job
        The job.
    workers : list of Worker
        Every worker, in their order.
    states : dict, optional
        ``{id(worker): state}`` to use instead of the workers' own states.

    """
    if states is None:
        states = {id(w): w.state for w in workers}
    free = [w for w in workers if states[id(w)] == 'free']
    if not free:
        return None
    untried = [w for w in free if w.namespace not in job.tried]
    if not untried:
        if any(w.namespace not in job.tried and states[id(w)] == 'busy' for w in workers):
            return None
        untried = free
    return min(untried, key=lambda w: (w.task != job.task, w.plant != job.plant,
                                       workers.index(w)))


def plan_dispatch(queue, workers):
    """
    Return ``[(job, worker)]``: the queued jobs that start now, in queue order, and where.

    Each worker takes at most one job (:func:`choose_worker`); nothing is changed.
    """
    states = {id(w): w.state for w in workers}
    plan = []
    for job in queue:
        if 'free' not in states.values():
            break
        worker = choose_worker(job, workers, states)
        if worker is None:
            continue
        states[id(worker)] = 'busy'
        plan.append((job, worker))
    return plan


def idle_since(workers, waiting, since, now):
    """
    Return since when no worker is alive while jobs wait (None while a worker is alive).

    Parameters
    ----------
    workers : list of Worker
        Every worker (alive: free or busy).
    waiting : bool
        True when jobs are queued.
    since : float or None
        The previous value.
    now : float
        The time now (monotonic seconds).

    """
    if any(w.state in ('free', 'busy') for w in workers):
        return None
    if waiting and since is None:
        return now
    return since


def gone_message(workers, since, now, ready_timeout):
    """Return the error line once no worker has been alive for ``ready_timeout`` s, else None."""
    if since is None or not now - since > ready_timeout:
        return None
    names = ', '.join(w.name for w in workers)
    return (f'all worker graphs are gone: none of {names} has answered for '
            f'{now - since:.0f} s (ready_timeout {ready_timeout:g} s)')


def decide_failure(failures, worker_state, suspect):
    """
    Return the :class:`FailureDecision` after a failed attempt.

    Parameters
    ----------
    failures : int
        The job's failed attempts, this one included.
    worker_state : str
        The worker's state ('busy' unless it was taken out meanwhile).
    suspect : bool
        True when the worker itself may be at fault (no answer, an error of
        the client); it then goes on probation.

    """
    if worker_state == 'busy':
        worker_state = 'probation' if suspect else 'free'
    return FailureDecision(worker_state=worker_state, probe=worker_state == 'probation',
                           retry=failures < ATTEMPTS)


def record_failure(job, worker, suspect):
    """Count a failed attempt of ``job`` on ``worker``; return the :class:`FailureDecision`."""
    job.tried.add(worker.namespace)
    job.failures += 1
    decision = decide_failure(job.failures, worker.state, suspect)
    worker.state = decision.worker_state
    return decision


def record_success(job, worker):
    """Count a completed attempt of ``job`` on ``worker``; the worker is free again."""
    worker.rollouts += 1
    job.worker = worker.namespace
    if worker.state == 'busy':
        worker.state = 'free'


def reinstate(worker):
    """Put a worker on probation back to work (its task is set again before its next job)."""
    worker.task = None
    worker.checked = False  # A restarted plant has its own settings: set and check them again.
    worker.state = 'free'


WORKER_SERVICES = (f'{names.PLANT}/{names.RESET}', f'{names.TRAJECTORY_PUBLISHER}/{names.START}',
                   f'{names.PD_CONTROLLER}/set_parameters')
"""The services (relative to a namespace) that make a namespace a worker graph."""


def graph_workers(service_names):
    """
    Return the sorted namespaces that offer every one of :data:`WORKER_SERVICES`.

    Parameters
    ----------
    service_names : iterable
        Absolute service names, or ``(name, types)`` pairs as
        ``Node.get_service_names_and_types()`` returns them.

    Returns
    -------
    list of str
        The namespaces ('' for the root namespace), e.g. ``['/hostA/w0', '/hostB']``.

    """
    offered = set()
    for entry in service_names:
        offered.add(entry if isinstance(entry, str) else entry[0])
    found = set()
    first = WORKER_SERVICES[0]
    for name in offered:
        if not name.endswith(f'/{first}'):
            continue
        namespace = name[:-len(first) - 1]
        if all(f'{namespace}/{service}' in offered for service in WORKER_SERVICES[1:]):
            found.add(namespace)
    return sorted(found)


def scan_changes(workers, found):
    """
    Return ``(new, vanished)``: namespaces in ``found`` without a worker; workers not found.

    Parameters
    ----------
    workers : list of Worker
        The workers the tuner has.
    found : list of str
        The namespaces :func:`graph_workers` found now.

    Returns
    -------
    tuple
        ``(list of str, list of Worker)``; a vanished worker counts only while it
        is ``free`` (a busy one finds out by its rollout; one on probation or down
        is handled already).

    """
    known = {w.namespace for w in workers}
    here = set(found)
    new = [ns for ns in found if ns not in known]
    vanished = [w for w in workers if w.namespace not in here and w.state == 'free']
    return new, vanished

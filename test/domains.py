"""
ROS domain IDs reserved for one test session, or one pytest-xdist worker, on this machine.

Two test sessions that drew the same ``ROS_DOMAIN_ID`` would see each other's
nodes (same names, e.g. ``/w0/plant``) and mix up their rollouts; so would two
xdist workers of one session. A session therefore holds an exclusive ``flock`` on
``<tmp>/mjopd_ros_test_domains/<id>.lock`` for every domain it uses (under xdist the
controller holds one per worker, :func:`worker_domains`, and hands it to the worker);
the kernel drops the lock when the process ends, so a killed session never leaves a
stale reservation.
"""

import fcntl
import os
import random
import tempfile

DOMAIN_RANGE = range(1, 102)
"""Domain IDs the tests use (0 is the default of every other ROS user; above 101 the
ports collide with the ephemeral range on Linux)."""

_held = {}  # domain -> open lock file, kept for the life of the process


def _lock_path(domain):
    folder = os.path.join(tempfile.gettempdir(), 'mjopd_ros_test_domains')
    os.makedirs(folder, exist_ok=True)
    return os.path.join(folder, f'{domain}.lock')


def try_reserve(domain):
    """Reserve ``domain`` for this process; return False if another process holds it."""
    if domain in _held:
        return True
    handle = open(_lock_path(domain), 'w')
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return False
    handle.write(f'{os.getpid()}\n')
    handle.flush()
    _held[domain] = handle
    return True


def reserve_domain(exclude=()):
    """
    Return a random domain of :data:`DOMAIN_RANGE`, not in ``exclude``, reserved for us.

    Raises
    ------
    RuntimeError
        If every domain is reserved by other processes.

    """
    candidates = [d for d in DOMAIN_RANGE if d not in exclude]
    random.SystemRandom().shuffle(candidates)
    for domain in candidates:
        if try_reserve(domain):
            return domain
    raise RuntimeError(f'every ROS domain in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1} '
                       f'is reserved by another test session')


def worker_domains(workers, pinned=None):
    """
    Return ``{worker id: domain}`` for ``workers`` pytest-xdist workers, each reserved for us.

    Worker ``gwN`` gets its own domain, so two workers of one session never share one.
    With ``pinned`` (``MJOPD_TEST_DOMAIN_ID``), ``gwN`` gets ``pinned + N``; otherwise each
    domain is drawn at random as for a session (:func:`reserve_domain`).

    Raises
    ------
    ValueError
        If ``pinned + workers - 1`` leaves :data:`DOMAIN_RANGE`.
    RuntimeError
        If every domain is reserved by other processes.

    """
    if pinned is None:
        return {f'gw{n}': reserve_domain() for n in range(workers)}
    pinned = int(pinned)
    last = pinned + workers - 1
    if pinned not in DOMAIN_RANGE or last not in DOMAIN_RANGE:
        raise ValueError(f'MJOPD_TEST_DOMAIN_ID={pinned} with {workers} xdist workers needs '
                         f'domains {pinned}..{last}; allowed: {DOMAIN_RANGE.start}..'
                         f'{DOMAIN_RANGE.stop - 1 - (workers - 1)}')
    domains = {f'gw{n}': pinned + n for n in range(workers)}
    for domain in domains.values():
        try_reserve(domain)  # As for a pinned session: the pin wins over a reservation.
    return domains

"""
Run the study: one in-process GA per reading and seed, over every core, and its ratios.

Each GA run is exactly ``mjopd tune`` in-process
(:func:`mjopd_ros.core.tuning.tune_inprocess`, see :func:`tune`, with the paper's settings, the
reading's normalization and search intervals, initial gains ``zn-pd-paper``)
on the task at the reading's control period, substeps and sensing preset (``ideal``:
the paper's plant; ``typical``: :func:`mjopd_ros.core.sensing.preset`); the tuned gains are
then rolled out once more and measured (:func:`mjopd_ros.core.metrics.metrics`).
ZN-PD is the paper's ZN gains rolled out on the same task (same sensing). The ratios
MJ-OPD / ZN-PD of the eight claims give, over the seeds, a median, min and max,
and the median gives the verdict (:func:`mjopd_ros.study.paper.verdict`).

The GA runs are independent, so they go to a process pool (``spawn`` start:
safe beside threads, and no fork server left running): each process imports
the numba-compiled core from its on-disk cache. The resource tracker the
pool starts is ended with it. The longest runs (smallest
control period) start first; results are collected in grid order, so the
output does not depend on the number of processes.
"""

from collections import OrderedDict
from concurrent.futures import as_completed, ProcessPoolExecutor
from dataclasses import replace
import math
import multiprocessing
import os

from mjopd_ros.core.bounds import zn_bounds, ZN_KD_FACTORS, ZN_KP_FACTORS
from mjopd_ros.core.gains import preset
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.parallel import end_with_parent
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.sensing import preset as sensing_preset
from mjopd_ros.core.tuning import SequentialTuning, TuningSettings
from mjopd_ros.study.paper import CLAIMS, PAPER_RATIOS, ratios, verdict
import numpy as np


def task_for(base, reading):
    """Return ``base`` at the reading's control period, substeps and sensing preset."""
    sensing = getattr(reading, 'sensing', 'ideal')
    return replace(base, control_period=reading.control_period, substeps=reading.substeps,
                   sensing=sensing_preset(sensing, base.robot.name))


def zn_key(control_period, substeps, sensing='ideal'):
    """
    Return the key of ``details['zn']``: ``(dt, substeps)``, with the sensing if not ideal.

    The ideal plant keeps the two-element key of the study before the sensing axis.
    """
    return (control_period, substeps) if sensing == 'ideal' else \
        (control_period, substeps, sensing)


def key_sensing(key):
    """Return the sensing preset of a :func:`zn_key`."""
    return key[2] if len(key) > 2 else 'ideal'


def settings_for(reading, seed, kp_factors=ZN_KP_FACTORS, kd_factors=ZN_KD_FACTORS):
    """Return the :class:`TuningSettings` of one GA run of a reading (paper's GA)."""
    bounds = None
    if reading.bounds == 'zn':
        bounds = zn_bounds(kp_factors=kp_factors, kd_factors=kd_factors)
    return TuningSettings(seed=int(seed), normalization=reading.normalization, bounds=bounds)


def gain_vectors(gains):
    """Return ``(kp, kd)`` tuples of ``{joint: {'p', 'd'}}``."""
    return (tuple(gains[j]['p'] for j in JOINT_NAMES),
            tuple(gains[j]['d'] for j in JOINT_NAMES))


def measure(task, kp, kd):
    """Return ``(metrics, status)`` of one rollout (metrics None under two samples)."""
    record = simulate(task, kp, kd)
    return (metrics(record) if record.q.shape[0] >= 2 else None), record.status


def chatter(record, limits):
    """
    Return per joint the samples whose torque is at its limit and flips sign.

    A sampled loop past its stability limit settles into a saturated period-2
    oscillation (bang-bang at the torque limit) rather than diverging.
    """
    tau = record.tau
    if tau.shape[0] < 2:
        return [0] * tau.shape[1]
    flips = (np.abs(tau[1:]) >= np.asarray(limits)) & (tau[1:] * tau[:-1] < 0)
    return [int(v) for v in flips.sum(axis=0)]


def tune(task, settings, memory=None):
    """
    Run :func:`~mjopd_ros.core.tuning.tune_inprocess`'s loop, rolling out each gain pair once.

    About one GA candidate in five is an unmutated copy of a parent (no
    crossover, no mutation: probability 0.2 x 0.9^2), whose rollout is the
    parent's, bit for bit (rollouts are deterministic). The records of the
    last ``memory`` distinct gain pairs (default two populations) are kept
    and reused, so the result is exactly ``tune_inprocess(task, settings)``
    with about a fifth fewer rollouts.
    """
    tuning = SequentialTuning(settings)
    memory = 2 * tuning.settings.population if memory is None else int(memory)
    cache = OrderedDict()
    while not tuning.done:
        records = []
        for c in tuning.ask():
            key = (c.kp, c.kd)
            record = cache.get(key)
            if record is None:
                record = simulate(task, c.kp, c.kd)
                cache[key] = record
                if len(cache) > memory:
                    cache.popitem(last=False)
            else:
                cache.move_to_end(key)
            records.append(record)
        tuning.tell(records)
    return tuning


def run_one(job):
    """
    Run one GA and measure its gains; ``job`` is ``(task, settings)``.

    Returns
    -------
    dict
        ``gains``, ``metrics`` and ``status`` of the tuned gains' rollout,
        ``at_bound`` and ``evaluations``.

    """
    task, settings = job
    tuning = tune(task, settings)
    summary = tuning.summary()
    per_joint, status = measure(task, *gain_vectors(summary['gains']))
    return {'gains': summary['gains'], 'metrics': per_joint, 'status': status,
            'at_bound': tuning.at_bound(), 'evaluations': summary['evaluations']}


def default_workers():
    """Return the number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_jobs(jobs, workers=None, progress=None):
    """
    Return ``[run_one(job) for job in jobs]``, computed by ``workers`` processes.

    Parameters
    ----------
    jobs : list of (Task, TuningSettings)
        GA runs.
    workers : int or None
        Processes (None: every core; 1: in this process).
    progress : callable or None
        Called with (done, total) after each run.

    """
    workers = default_workers() if workers is None else int(workers)
    total = len(jobs)
    if workers <= 1 or total <= 1:
        out = []
        for job in jobs:
            out.append(run_one(job))
            if progress is not None:
                progress(len(out), total)
        return out
    context = multiprocessing.get_context('spawn')
    tracker_was_running = _tracker_pid() is not None
    # Longest first: the run's cost grows with its samples per rollout.
    order = sorted(range(total), key=lambda i: (jobs[i][0].control_period, i))
    # Its workers end with this process even if it is killed (SIGKILL) mid-study.
    pool = ProcessPoolExecutor(max_workers=min(workers, total), mp_context=context,
                               initializer=end_with_parent, initargs=(os.getpid(),))
    try:
        futures = {pool.submit(run_one, jobs[i]): i for i in order}
        results = [None] * total
        done = 0
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            done += 1
            if progress is not None:
                progress(done, total)
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)
        if not tracker_was_running:
            _stop_tracker()
    return results


def _tracker_pid():
    from multiprocessing import resource_tracker
    return getattr(resource_tracker._resource_tracker, '_pid', None)


def _stop_tracker():
    """End the resource tracker process the pool started (it would outlive the pool)."""
    from multiprocessing import resource_tracker
    stop = getattr(resource_tracker._resource_tracker, '_stop', None)
    if stop is not None:
        try:
            stop()
        except Exception:  # noqa: BLE001 - best effort; it ends with this process anyway
            pass


def _finite(value):
    return float(value) if value is not None and math.isfinite(value) else None


def summarize(values):
    """Return ``{'median', 'min', 'max'}`` of ratios (None when any is not finite)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0 or not np.all(np.isfinite(values)):
        return {'median': None, 'min': None, 'max': None}
    return {'median': float(np.median(values)), 'min': float(values.min()),
            'max': float(values.max())}


def run_study(base_task, grid, seeds, *, kp_factors=ZN_KP_FACTORS, kd_factors=ZN_KD_FACTORS,
              workers=None, progress=None):
    """
    Run every reading of ``grid`` with every seed; return ``(data, details)``.

    Parameters
    ----------
    base_task : Task
        The task (start, goal, duration, friction); the control period and
        substeps come from each reading.
    grid : list of Reading
        The readings.
    seeds : sequence of int
        GA seeds of every reading.
    kp_factors, kd_factors : (float, float)
        ZN interval factors of the ``zn`` readings.
    workers : int or None
        Processes.
    progress : callable or None
        ``progress(done, total)``.

    Returns
    -------
    tuple
        ``data`` in the JSON schema of ``mjopd study --json``; ``details``:
        ``{'zn': {zn_key(dt, substeps, sensing): (metrics, status)}, 'paper_gains': [...],
        'runs': [[run_one result per seed] per reading]}``.

    """
    seeds = [int(s) for s in seeds]
    jobs = [(task_for(base_task, r), settings_for(r, s, kp_factors, kd_factors))
            for r in grid for s in seeds]
    results = run_jobs(jobs, workers, progress)
    zn_kp, zn_kd = preset('zn-pd-paper')
    mj_kp, mj_kd = preset('mj-opd-paper')
    zn = {}
    for r in grid:
        key = zn_key(r.control_period, r.substeps, r.sensing)
        if key not in zn:
            zn[key] = measure(task_for(base_task, r), zn_kp, zn_kd)
    # Each reading names its sensing when the grid has the axis (not the default ideal only).
    sensed = any(r.sensing != 'ideal' for r in grid)
    readings_out = []
    runs = []
    for i, r in enumerate(grid):
        per_seed = results[i * len(seeds):(i + 1) * len(seeds)]
        runs.append(per_seed)
        zn_metrics = zn[zn_key(r.control_period, r.substeps, r.sensing)][0]
        seed_ratios = [ratios(run['metrics'], zn_metrics) if run['metrics'] and zn_metrics
                       else {c: math.nan for c in CLAIMS} for run in per_seed]
        summary = {c: summarize([sr[c] for sr in seed_ratios]) for c in CLAIMS}
        verdicts = {c: verdict(PAPER_RATIOS[c], summary[c]['median']) for c in CLAIMS}
        reading = {'control_period': r.control_period, 'substeps': r.substeps,
                   'bounds': r.bounds, 'normalization': r.normalization}
        if sensed:
            reading['sensing'] = r.sensing
        readings_out.append({
            **reading, 'seeds': list(seeds),
            'gains': [run['gains'] for run in per_seed],
            'ratios': summary, 'verdicts': verdicts, 'holds': sum(verdicts.values()),
            'at_bound': [dict(hit, seed=s) for s, run in zip(seeds, per_seed)
                         for hit in run['at_bound']],
        })
    paper_gains = []
    details_paper = []
    for key, (zn_metrics, _) in zn.items():
        dt, substeps, sensing = key[0], key[1], key_sensing(key)
        if any(p['control_period'] == dt and p.get('sensing', 'ideal') == sensing
               for p in paper_gains):
            continue
        task = replace(base_task, control_period=dt, substeps=substeps,
                       sensing=sensing_preset(sensing, base_task.robot.name))
        record = simulate(task, mj_kp, mj_kd)
        mj_metrics, status = metrics(record), record.status
        values = ratios(mj_metrics, zn_metrics) if mj_metrics and zn_metrics else {
            c: math.nan for c in CLAIMS}
        entry = {'control_period': dt}
        if sensed:
            entry['sensing'] = sensing
        paper_gains.append({**entry, 'ratios': {c: _finite(values[c]) for c in CLAIMS}})
        details_paper.append({'control_period': dt, 'substeps': substeps, 'sensing': sensing,
                              'status': status, 'metrics': mj_metrics,
                              'chatter': chatter(record, task.robot.torque_limits)})
    data = {'paper': dict(PAPER_RATIOS), 'readings': readings_out, 'paper_gains': paper_gains}
    return data, {'zn': zn, 'paper_gains': details_paper, 'runs': runs}

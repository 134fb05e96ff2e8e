"""
Resume a tuning run from its bag (no rclpy).

Read the bag (rebuilding an interrupted recording's metadata first:
:func:`read_recovering`), check that it was recorded with the same result-changing
parameters and task (:func:`check_resumable`), find its last checkpoint and how far
it got (:func:`last_checkpoint`, :func:`resume_point`), copy its records up to that
checkpoint into the new bag (:func:`copy_records`, the old streams moved under
``/part<k>``) and find the recorded best rollouts to index again (:func:`best_windows`).
"""

import os
from pathlib import Path
import re

from mjopd_ros import bag
from mjopd_ros.config.tuner import PARAMETERS, RESULT_PARAMETERS
from mjopd_ros.tuner.errors import TunerError
from mjopd_ros.tuner.pool import Window


class UnreadableBag(Exception):
    """A bag that neither reads nor reads after its recovery; ``first`` and ``last`` errors."""

    def __init__(self, first, last):
        super().__init__(str(last))
        self.first = first
        self.last = last


def read_recovering(path, read, on_recover=None):
    """
    Return ``read(path)``; on a BagError rebuild the bag (:func:`~mjopd_ros.bag.recover`), retry.

    Parameters
    ----------
    path : Path
        The bag directory.
    read : callable
        ``read(path)`` returns what is wanted of the bag or raises BagError.
    on_recover : callable, optional
        Called with the result of the recovery, before the second read.

    Raises
    ------
    UnreadableBag
        With the first read's error and the error of the recovery or second read.

    """
    try:
        return read(path)
    except bag.BagError as first:
        try:
            done = bag.recover(path)
            if on_recover is not None:
                on_recover(done)
            return read(path)
        except bag.BagError as last:
            raise UnreadableBag(first, last) from None


def read_resume_run(path, on_recover=None):
    """Return the :class:`mjopd_ros.bag.Run` of the bag to resume (TunerError if unreadable)."""
    try:
        return read_recovering(path, lambda p: bag.read_run(p, labels=[]), on_recover)
    except UnreadableBag as error:
        raise TunerError(f'resume: {error.first}') from None


ADDED_PARAMETERS = ('bounds', 'kp_factors', 'kd_factors', 'zn_source', 'controller',
                    'initial_ki', 'i_clamp', 'robust_samples', 'robust_aggregate',
                    'robust_seed', 'seed_initial')
"""Result parameters added after the first bags were written (absent means the default)."""


def check_resumable(run, path, values, task_settings):
    """
    Raise TunerError unless ``run`` was recorded with these parameters and this task.

    Parameters
    ----------
    run : mjopd_ros.bag.Run
        The bag to resume.
    path : Path
        Its path (for messages).
    values : dict
        This run's canonical parameter values (:attr:`TunerConfig.values`).
    task_settings : dict
        This run's task as :func:`mjopd_ros.bag.task_settings` gives it.

    """
    old = run.settings.get('tuner') or {}
    for name in RESULT_PARAMETERS:
        if old and name not in old and name in ADDED_PARAMETERS:
            # A bag from before the parameter existed searched with its default.
            old = dict(old, **{name: PARAMETERS[name]})
        if name not in old:
            raise TunerError(f'resume: {path} has no tuner setting {name}; not a tuner bag?')
        if old[name] != values[name]:
            raise TunerError(f'resume: {path} was recorded with {name}={old[name]!r}, '
                             f'this run has {name}={values[name]!r}')
    if run.settings.get('task') != task_settings:
        raise TunerError(f'resume: {path} was recorded on another task or plant '
                         f'({run.settings.get("task")})')


def done_generations(state, settings):
    """Return ``(reference done, {joint: generations done})`` of a tuning checkpoint."""
    done = {}
    for i, joint in enumerate(settings.joint_order):
        if i < state['joint_index']:
            done[joint] = settings.generations
        elif i == state['joint_index'] and state.get('solver'):
            done[joint] = int(state['solver']['generation'])
        else:
            done[joint] = 0
    return state.get('reference_terms') is not None, done


def last_checkpoint(run):
    """Return the last checkpoint of ``run`` (None if it has none)."""
    return run.checkpoints[-1] if run.checkpoints else None


def resume_point(state, settings):
    """Return ``(reference done, {joint: generations done})`` of a checkpoint or None."""
    if state is None:
        return False, dict.fromkeys(settings.joint_order, 0)
    return done_generations(state, settings)


def resumed_path(path):
    """Return the first free ``<base>-resumed-<n>`` for a bag at ``path``."""
    base = re.sub(r'-resumed-\d+$', '', str(Path(path)))
    n = 1
    while os.path.exists(f'{base}-resumed-{n}'):
        n += 1
    return Path(f'{base}-resumed-{n}')


def part_namespace(namespace, part):
    """Return the namespace of old streams in a resumed bag: under ``/part<part>`` (once)."""
    namespace = bag.namespace_name(namespace)
    if re.match(r'^/part\d+(/|$)', namespace):
        return namespace
    return f'/part{part}{namespace}'


def keep(label_or_values, reference_done, done):
    """Return True when a rollout label or a candidate/progress entry is before the checkpoint."""
    if isinstance(label_or_values, dict):
        joint = label_or_values.get('joint') or ''
        generation = label_or_values.get('generation', 0)
        if not joint or joint == 'reference':
            return reference_done
        return isinstance(generation, int) and generation <= done.get(joint, 0)
    label = label_or_values
    if label == 'reference':
        return reference_done
    match = re.fullmatch(r'(?:best|candidate)/(\w+)/(\d+)(?:/\d+)?', label)
    return bool(match) and int(match.group(2)) <= done.get(match.group(1), 0)


def copy_records(path, recorder, part, reference_done, done):
    """
    Copy the records of the bag at ``path`` up to the checkpoint into ``recorder``.

    Settings and status are left out; streams go under ``/part<part>``; candidates,
    progress and rollout index entries after the checkpoint are dropped; the
    Float64MultiArray values of the kept candidates and progress are written anew.

    Returns
    -------
    copied : int
        Messages copied (the Float64MultiArray values written anew included).
    last_ns : int or None
        The latest stamp copied.

    """
    copied = 0
    last_ns = None
    with bag.BagReader(path) as reader:
        for topic, msgtype, stamp, data in reader.messages():
            if topic in (bag.SETTINGS_TOPIC, bag.STATUS_TOPIC, bag.CANDIDATE_VALUES_TOPIC,
                         bag.PROGRESS_VALUES_TOPIC):
                continue  # The values topics are written again from the kept records.
            stream = bag.split_stream_topic(topic)
            if stream is not None:
                namespace, name = stream
                recorder.write_raw(bag.stream_topic(part_namespace(namespace, part), name),
                                   msgtype, data, stamp)
            elif topic in (bag.CANDIDATES_TOPIC, bag.PROGRESS_TOPIC, bag.ROLLOUTS_TOPIC):
                msg = bag.deserialize(msgtype, data)
                values = {kv.key: bag.parse_value(kv.key, kv.value) for kv in msg.values}
                if topic == bag.ROLLOUTS_TOPIC:
                    if not keep(values.get('label', ''), reference_done, done):
                        continue
                    for kv in msg.values:
                        if kv.key == 'namespace':
                            kv.value = part_namespace(kv.value, part)
                    data = bag.serialize(msgtype, msg)
                elif not keep(values, reference_done, done):
                    continue
                recorder.write_raw(topic, msgtype, data, stamp)
                if topic != bag.ROLLOUTS_TOPIC:
                    recorder.values(topic, values, stamp)
                    copied += 1
            else:
                recorder.write_raw(topic, msgtype, data, stamp)
            last_ns = stamp if last_ns is None else max(last_ns, int(stamp))
            copied += 1
    recorder.flush()
    return copied, last_ns


def best_windows(rollouts, part, done):
    """Return ``{joint: Window}`` of the last recorded best of each joint up to the checkpoint."""
    windows = {}
    for entry in rollouts:
        match = re.fullmatch(r'best/(\w+)/(\d+)', entry['label'])
        if match and int(match.group(2)) <= done.get(match.group(1), 0):
            windows[match.group(1)] = Window(
                part_namespace(entry['namespace'], part), entry['start_ns'], entry['end_ns'],
                entry['samples'], entry['status'], ki=entry.get('ki'),
                plant=entry.get('plant'), seed=entry.get('seed'))
    return windows


def resume_parameters(path):
    """
    Return the result-changing tuner parameters recorded in the bag at ``path``.

    An interrupted recording (no metadata.yaml) is rebuilt first.

    Raises
    ------
    TunerError
        If ``path`` is not a readable tuner bag.

    """
    path = Path(path)
    if not path.exists():
        raise TunerError(f'{path}: no such bag directory')

    def read_settings(bag_path):
        with bag.BagReader(bag_path) as reader:
            return reader.settings

    try:
        settings = read_recovering(path, read_settings)
    except UnreadableBag as error:
        raise TunerError(str(error.last)) from None
    values = settings.get('tuner')
    if not isinstance(values, dict):
        raise TunerError(f'{path}: not a tuner bag (its settings have no tuner parameters)')
    return {name: values[name] for name in RESULT_PARAMETERS if name in values}

"""Reading a bag: :class:`BagReader` checks it and rebuilds each recorded rollout's record."""

import bisect
import dataclasses
import json
from pathlib import Path
import struct

from mjopd_ros.bag.codec import deserialize, numbers_values, parse_value
from mjopd_ros.bag.executed import check_executed, executed_arrays
from mjopd_ros.bag.layout import BagError, CANDIDATES_TOPIC, CHECKPOINT_TOPIC, LAYOUTS
from mjopd_ros.bag.layout import namespace_name, NS_PER_S, OFFSET_KEY, PROGRESS_TOPIC
from mjopd_ros.bag.layout import ROLLOUTS_TOPIC, RUN_TOPICS, SETTINGS_TOPIC, STATUS_TOPIC
from mjopd_ros.bag.layout import stream_topic, VALUES_TOPICS
from mjopd_ros.bag.settings import dt_ns_of, task_from_settings
from mjopd_ros.core.joints import reorder_joints
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.record import build_record
from mjopd_ros.core.rollout import COMPLETED, Task
import numpy as np
from rosbags.rosbag2 import Reader, ReaderError

# The streams of one rollout, each one message per control sample.
_STREAMS = ('joint_states', 'desired_joint_states', 'joint_commands')


@dataclasses.dataclass
class Run:
    """
    One run read back from a bag.

    Attributes
    ----------
    path : Path
        The bag directory.
    settings : dict
        ``/mjopd/settings``.
    task : Task
        The core task the settings describe.
    candidates, progress : list of dict
        Parsed ``/mjopd/candidates`` and ``/mjopd/progress`` values (numbers as numbers),
        each with its ``stamp_ns``.
    checkpoints : list of dict
        ``/mjopd/checkpoint`` states.
    rollouts : list of dict
        ``/mjopd/rollouts`` entries with ``gains``, ``kp``, ``kd``, ``record``
        (a RolloutRecord, None when its streams were not recorded or not read)
        and ``executed`` ('match', 'absent' or 'mismatch: ...').
    status : dict or None
        ``/mjopd/status`` (None when the recording was interrupted).
    topics : dict
        ``{topic: (msgtype, message count)}``.

    """

    path: Path
    settings: dict
    task: Task
    candidates: list
    progress: list
    checkpoints: list
    rollouts: list
    status: dict
    topics: dict

    def rollout(self, label):
        """Return the last rollout entry labelled ``label``, or None."""
        found = [r for r in self.rollouts if r['label'] == label]
        return found[-1] if found else None


def _describe_reader_error(path, storage_file, error):
    message = (str(error).splitlines() or [''])[0].rstrip('.') or (
        'a record length is corrupt' if isinstance(error, MemoryError)
        else type(error).__name__)
    if 'end magic' in message or 'Truncated' in message or 'footer' in message:
        return (f'{path}: {storage_file} is truncated ({message}); an interrupted '
                f'recording? Rebuild it with: mjopd evaluate --recover {path}')
    return f'{path}: {storage_file} is not a readable MCAP file ({message})'


def _storage_files(path):
    return sorted(p.name for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))


class BagReader:
    """
    Open and check an MJ-OPD bag; read its run (:meth:`read`) or raw messages.

    Parameters
    ----------
    path : str or Path
        The bag directory.

    Raises
    ------
    BagError
        If the path is not a readable rosbag2 bag, its metadata disagrees with
        its data, it holds none of the MJ-OPD topics or its layout is unknown.

    """

    def __init__(self, path):
        self.path = Path(path)
        self._reader = None
        self.log_time_offset_ns = 0  # From the settings (mjopd-bag/2); see messages().
        self._open()
        try:
            self._check()
        except (TypeError, KeyError, AttributeError) as error:  # metadata.yaml of wrong shape
            self.close()
            raise BagError(f'{self.path}: bad bag metadata: {type(error).__name__}: '
                           f'{error}'.splitlines()[0]) from None
        except BaseException:
            self.close()
            raise

    def _open(self):
        path = self.path
        if not path.exists():
            raise BagError(f'{path}: no such bag directory')
        if not path.is_dir():
            raise BagError(f'{path}: not a bag directory (a rosbag2 bag is a directory with '
                           f'metadata.yaml)')
        if not (path / 'metadata.yaml').exists():
            files = _storage_files(path)
            if files:
                raise BagError(f'{path}: no metadata.yaml beside {files[0]}; an interrupted '
                               f'recording? Rebuild it with: mjopd evaluate --recover {path}')
            raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml)')
        try:
            reader = Reader(path)
            reader.open()
        except ReaderError as error:
            message = (str(error).splitlines() or [''])[0].rstrip('.')  # YAML errors: 8 lines
            files = _storage_files(path)
            if files and ('magic' in message or 'Truncated' in message
                          or 'MCAP' in message or 'record' in message):
                raise BagError(_describe_reader_error(path, files[0], error)) from None
            raise BagError(f'{path}: bad bag metadata: {message}') from None
        except (MemoryError, OverflowError) as error:  # A corrupt length field.
            files = _storage_files(path)
            raise BagError(_describe_reader_error(path, files[0] if files else '?',
                                                  error)) from None
        except (OSError, ValueError, KeyError, TypeError, struct.error) as error:
            raise BagError(f'{path}: cannot open the bag: {error}'.splitlines()[0]) from None
        self._reader = reader

    def _check(self):
        """Compare metadata.yaml with the storage; find our topics and the settings."""
        path = self.path
        reader = self._reader
        storages = getattr(reader.storage, 'storages', [])
        meta_counts = {(c.topic, c.msgtype): c.msgcount for c in reader.connections}
        data_counts = {}
        for storage in storages:
            for c in storage.connections:
                key = (c.topic, c.msgtype)
                data_counts[key] = data_counts.get(key, 0) + c.msgcount
        if storages:
            data_file = Path(storages[0].path).name
            for key in sorted(set(meta_counts) | set(data_counts), key=str):
                meta = meta_counts.get(key)
                data = data_counts.get(key)
                if meta != data:
                    said = 'no' if meta is None else meta
                    has = 'no' if data is None else data
                    raise BagError(f'{path}: metadata.yaml disagrees with {data_file}: topic '
                                   f'{key[0]} ({key[1]}) has {said} messages in metadata.yaml '
                                   f'and {has} in the file')
        self.topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        ours = [t for t in self.topics if t in RUN_TOPICS]
        if not ours:
            listing = ', '.join(sorted(self.topics)[:3]) or 'no topics'
            more = ' ...' if len(self.topics) > 3 else ''
            raise BagError(f'{path}: not an MJ-OPD bag: none of its {len(self.topics)} topics '
                           f'({listing}{more}) is one of {SETTINGS_TOPIC}, {ROLLOUTS_TOPIC}, '
                           f'...')
        for topic in ours:
            if self.topics[topic][0] != RUN_TOPICS[topic]:
                raise BagError(f'{path}: {topic} holds {self.topics[topic][0]}, expected '
                               f'{RUN_TOPICS[topic]}')
        custom = reader.storage.metadata.custom or {}
        layout = custom.get('mjopd_layout')
        if layout is not None and layout not in LAYOUTS:
            raise BagError(f'{path}: unknown layout version {layout!r} (this mjopd reads '
                           f'{" and ".join(LAYOUTS)})')
        settings = self._json(SETTINGS_TOPIC)  # Not JSON (a flipped byte): one line.
        if not settings:
            raise BagError(f'{path}: no {SETTINGS_TOPIC} message')
        self.settings = settings[0]
        if not isinstance(self.settings, dict):
            raise BagError(f'{path}: {SETTINGS_TOPIC} is not a JSON object')
        layout = self.settings.get('layout')
        if layout not in LAYOUTS:
            raise BagError(f'{path}: unknown layout version {layout!r} (this mjopd reads '
                           f'{" and ".join(LAYOUTS)})')
        offset = self.settings.get(OFFSET_KEY, 0)
        if not isinstance(offset, int) or isinstance(offset, bool) or offset < 0:
            raise BagError(f'{path}: {SETTINGS_TOPIC}: {OFFSET_KEY} must be an integer '
                           f'>= 0, got {offset!r}')
        self.log_time_offset_ns = offset
        try:
            self.task = task_from_settings(self.settings)
        except (ValueError, TypeError) as error:
            raise BagError(f'{path}: {SETTINGS_TOPIC}: bad task settings: {error}') from None

    # -- raw access ------------------------------------------------------------------
    def messages(self, topics=None, start=None, stop=None):
        """
        Yield ``(topic, msgtype, timestamp, data)`` in timestamp order.

        Timestamps here are sim time: the bag's log time minus the setting
        ``log_time_offset_ns`` (0 in ``mjopd-bag/1`` bags).

        Parameters
        ----------
        topics : iterable of str or None
            Topics to read (None: every topic).
        start, stop : int or None
            Timestamp (sim ns) range [start, stop).

        """
        reader = self._reader
        wanted = None if topics is None else set(topics)
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        offset = self.log_time_offset_ns
        start = None if start is None else start + offset
        stop = None if stop is None else stop + offset
        try:
            for connection, timestamp, data in reader.messages(connections, start, stop):
                yield connection.topic, connection.msgtype, timestamp - offset, data
        except (ReaderError, struct.error, ValueError, MemoryError, OverflowError) as error:
            files = _storage_files(self.path)
            raise BagError(_describe_reader_error(self.path, files[0] if files else '?',
                                                  error)) from None

    def _decoded(self, topics, start=None, stop=None):
        for topic, msgtype, timestamp, data in self.messages(topics, start, stop):
            try:
                yield timestamp, deserialize(msgtype, data)
            except Exception as error:  # noqa: B902 - any decoding failure is a bad bag
                raise BagError(f'{self.path}: cannot decode a {msgtype} on {topic} at '
                               f'{timestamp} ns: {error}'.splitlines()[0]) from None

    def _statuses(self, topic):
        out = []
        if topic not in self.topics:
            return out
        for stamp, msg in self._decoded([topic]):
            values = {kv.key: parse_value(kv.key, kv.value) for kv in msg.values}
            values['stamp_ns'] = stamp
            out.append(values)
        return out

    def values(self, topic):
        """
        Return the Float64MultiArray twin of ``/mjopd/candidates`` or ``/mjopd/progress``.

        Parameters
        ----------
        topic : str
            :data:`CANDIDATES_TOPIC` or :data:`PROGRESS_TOPIC`.

        Returns
        -------
        list of dict
            ``{label: float, ..., 'stamp_ns': int}`` per message (empty for a bag
            without the topic, e.g. ``mjopd-bag/1``).

        """
        values_topic = VALUES_TOPICS[topic][0]
        if values_topic not in self.topics:
            return []
        out = []
        for stamp, msg in self._decoded([values_topic]):
            try:
                values = numbers_values(msg)
            except ValueError as error:
                raise BagError(f'{self.path}: {values_topic} at {stamp} ns: {error}') from None
            values['stamp_ns'] = stamp
            out.append(values)
        return out

    def _json(self, topic):
        if topic not in self.topics:
            return []
        out = []
        for stamp, msg in self._decoded([topic]):
            try:
                out.append(json.loads(msg.data))
            except ValueError as error:
                raise BagError(f'{self.path}: {topic} at {stamp} ns is not JSON: '
                               f'{error}') from None
        return out

    # -- the run ---------------------------------------------------------------------
    def read(self, labels=None):
        """
        Return the :class:`Run`, rebuilding the records of the rollouts in ``labels``.

        Parameters
        ----------
        labels : iterable of str or None
            Labels whose records to rebuild (None: every recorded rollout).

        """
        rollouts = []
        joints = self._joint_order()
        for entry in self._statuses(ROLLOUTS_TOPIC):
            kp = tuple(entry.get(f'kp_{joint}') for joint in joints)
            kd = tuple(entry.get(f'kd_{joint}') for joint in joints)
            entry['namespace'] = namespace_name(entry.get('namespace', ''))
            entry['kp'] = kp
            entry['kd'] = kd
            entry['gains'] = {name: {'p': kp[j], 'd': kd[j]}
                              for j, name in enumerate(joints)}
            entry['ki'] = None
            if any(f'ki_{joint}' in entry for joint in joints):  # A PID rollout.
                entry['ki'] = tuple(entry.get(f'ki_{joint}') for joint in joints)
                for j, name in enumerate(joints):
                    entry['gains'][name]['i'] = entry['ki'][j]
            entry.setdefault('plant', None)  # The sampled plant (robust tuning), or None.
            entry['record'] = None
            entry['executed'] = 'absent'
            for key in ('start_ns', 'end_ns', 'samples'):
                if not isinstance(entry.get(key), int):
                    raise BagError(f'{self.path}: {ROLLOUTS_TOPIC} entry '
                                   f'{entry.get("label")!r} has no integer {key}')
            rollouts.append(entry)
        wanted = None if labels is None else set(labels)
        selected = [r for r in rollouts if wanted is None or r['label'] in wanted]
        self._rebuild(selected)
        statuses = self._json(STATUS_TOPIC)
        return Run(path=self.path, settings=self.settings, task=self.task,
                   candidates=self._statuses(CANDIDATES_TOPIC),
                   progress=self._statuses(PROGRESS_TOPIC),
                   checkpoints=self._json(CHECKPOINT_TOPIC), rollouts=rollouts,
                   status=statuses[-1] if statuses else None, topics=dict(self.topics))

    def _joint_order(self):
        joints = (self.settings.get('task') or {}).get('joints') or list(JOINT_NAMES)
        return list(joints)

    def _rebuild(self, rollouts):
        """Fill ``record`` and ``executed`` of each rollout from its recorded streams."""
        dt_ns = dt_ns_of(self.task)
        by_namespace = {}
        for entry in rollouts:
            by_namespace.setdefault(entry['namespace'], []).append(entry)
        names = ('joint_states', 'desired_joint_states', 'joint_commands',
                 'executed_trajectory')
        for namespace, entries in by_namespace.items():
            topic_of = {stream_topic(namespace, n): n for n in names
                        if stream_topic(namespace, n) in self.topics}
            if not topic_of:
                continue
            spans = sorted((e['start_ns'], e['start_ns'] + max(e['samples'] - 1, 0) * dt_ns)
                           for e in entries)
            starts = [span[0] for span in spans]
            data = {name: {} for name in names}
            for topic, msgtype, timestamp, raw in self.messages(
                    topic_of, spans[0][0], max(span[1] for span in spans) + 1):
                i = bisect.bisect_right(starts, timestamp) - 1
                if i < 0 or timestamp > spans[i][1]:
                    continue
                try:
                    msg = deserialize(msgtype, raw)
                    stamp = msg.header.stamp
                except Exception as error:  # noqa: B902 - any decoding failure is a bad bag
                    raise BagError(f'{self.path}: cannot decode a {msgtype} on {topic} at '
                                   f'{timestamp} ns: {error}'.splitlines()[0]) from None
                data[topic_of[topic]].setdefault(stamp.sec * NS_PER_S + stamp.nanosec, msg)
            for entry in entries:
                self._rebuild_one(entry, data, dt_ns)

    def _ordered(self, entry, topic, names, values, joints):
        """Return the 2 values of a message mapped to the run's joint order."""
        names = list(names)
        if len(values) != len(joints):
            raise BagError(f'{self.path}: rollout {entry["label"]!r}: {topic} has '
                           f'{len(values)} values, expected {len(joints)}')
        if not names:
            return values
        try:
            return reorder_joints(names, values, joints)
        except ValueError:
            raise BagError(f'{self.path}: rollout {entry["label"]!r}: {topic} names joints '
                           f'{names}, the run has {joints}') from None

    def _rebuild_one(self, entry, data, dt_ns):
        """Set ``entry['record']`` and ``entry['executed']`` from its recorded streams."""
        label = entry['label']
        start = entry['start_ns']
        count = entry['samples']
        namespace = entry['namespace']
        stamps = [start + k * dt_ns for k in range(count)]
        present = {name: sum(1 for s in stamps if s in data[name]) for name in _STREAMS}
        if count < 1 or not any(present.values()):
            return  # Its streams were not recorded.
        where = f'{self.path}: rollout {label!r} (start {start} ns)'
        for name in _STREAMS:
            if present[name] < count:
                raise BagError(f'{where}: {stream_topic(namespace, name)} has '
                               f'{present[name]} of its {count} samples')
        trajectory = self.task.trajectory
        if count > trajectory.n_samples:
            raise BagError(f'{where}: {count} samples, but the recorded task plans '
                           f'{trajectory.n_samples}')
        joints = self._joint_order()
        q, qd, q_des, qd_des, command = self._sampled_arrays(entry, data, stamps, joints)
        gap = float(np.max(np.abs(q_des - trajectory.position[:count])))
        if not gap <= 1e-9:
            raise BagError(f'{where}: desired_joint_states differ from the plan of the '
                           f'recorded task by {gap:.3g} rad')
        status = entry.get('status')
        if status == COMPLETED and count != trajectory.n_samples:
            raise BagError(f'{where}: status completed with {count} of '
                           f'{trajectory.n_samples} samples')
        executed = data['executed_trajectory'].get(start)
        sensing = self.task.sensing
        if not sensing.ideal:  # joint_states: what the controller saw; the truth: executed.
            entry['record'] = self._sensed(entry, where, executed, q, qd, q_des, qd_des,
                                           command, status, joints)
            record = entry['record']
            limits = np.asarray(self.task.robot.torque_limits, dtype=float)
            gap = 0.0 if record.command is not None else float(np.max(np.abs(
                np.clip(command, -limits, limits) - record.tau)))
            entry['executed'] = 'match' if gap == 0 else \
                f'mismatch: executed effort differs from the saturated command by {gap:.3g}'
            return
        record = build_record(trajectory, self.task.robot.torque_limits, q, qd, q_des, qd_des,
                              command, status, joints=joints)
        entry['record'] = record
        entry['executed'] = check_executed(executed, q, qd, record.tau, joints)

    def _sampled_arrays(self, entry, data, stamps, joints):
        """
        Return a rollout's streams at its stamps as arrays in the run's joint order.

        ``(q, qd, q_des, qd_des, command)``, each ``(len(stamps), len(joints))``:
        the position and velocity of joint_states and desired_joint_states, the
        effort of joint_commands (every stamp is present in each stream).
        """
        shape = (len(stamps), len(joints))
        q, qd, q_des, qd_des, command = (np.empty(shape) for _ in range(5))
        topic = {name: stream_topic(entry['namespace'], name) for name in _STREAMS}
        fields = (('joint_states', 'position', q), ('joint_states', 'velocity', qd),
                  ('desired_joint_states', 'position', q_des),
                  ('desired_joint_states', 'velocity', qd_des),
                  ('joint_commands', 'effort', command))
        for k, s in enumerate(stamps):
            for stream, field, out in fields:
                m = data[stream][s]
                out[k] = self._ordered(entry, topic[stream], m.name, getattr(m, field), joints)
        return q, qd, q_des, qd_des, command

    def _sensed(self, entry, where, executed, qm, qdm, q_des, qd_des, command, status, joints):
        """Return the record of a sensed rollout: true state and torque from executed."""
        if executed is None:
            raise BagError(f'{where}: sensing is on and executed_trajectory (the true state '
                           f'and applied torque) was not recorded')
        try:
            arrays = executed_arrays(executed, self._joint_order())
        except ValueError as error:
            raise BagError(f'{where}: {error}') from None
        if arrays[0].shape[0] != qm.shape[0]:
            raise BagError(f'{where}: {arrays[0].shape[0]} executed points, '
                           f'{qm.shape[0]} samples recorded')
        return build_record(self.task.trajectory, self.task.robot.torque_limits, qm, qdm,
                            q_des, qd_des, command, status, joints=joints,
                            sensing=self.task.sensing, seed=entry.get('seed', self.task.seed),
                            executed=arrays)

    def close(self):
        """Close the underlying rosbags reader."""
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()

    def __enter__(self):
        """Return the reader."""
        return self

    def __exit__(self, *exc):
        """Close the reader."""
        self.close()
        return False


def read_run(path, *, labels=None):
    """Open the bag at ``path`` and return its :class:`Run` (see :meth:`BagReader.read`)."""
    with BagReader(path) as reader:
        return reader.read(labels)

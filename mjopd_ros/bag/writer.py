"""Writing a bag: :class:`BagRecorder` (MCAP chunks flushed as they close) and its records."""

from io import StringIO
import json
import os
from pathlib import Path
import struct
import threading
import time

from mjopd_ros.bag.codec import _status, _string, json_ready, msgtype_name, numbers_message
from mjopd_ros.bag.codec import serialize, typestore
from mjopd_ros.bag.layout import BAG_VERSION, BagError, CANDIDATE_KEYS, CANDIDATES_TOPIC
from mjopd_ros.bag.layout import CHECKPOINT_TOPIC, DEFAULT_CHUNK_SIZE, END_STATES
from mjopd_ros.bag.layout import FLOAT64_ARRAY, LAYOUT, namespace_name, NS_PER_S, OFFSET_KEY
from mjopd_ros.bag.layout import PROGRESS_KEYS, PROGRESS_TOPIC, ROLLOUTS_TOPIC, ROS_DISTRO
from mjopd_ros.bag.layout import SETTINGS_TOPIC, STATUS, STATUS_TOPIC, STRING, VALUES_TOPICS
from mjopd_ros.bag.settings import run_settings
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import COMPLETED, DIVERGED, FAILED
from mjopd_ros.interface.names import ABORTED
from rosbags.rosbag2 import storage_mcap
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from ruamel.yaml import YAML

_LEVELS = {COMPLETED: 0, DIVERGED: 1, FAILED: 2, ABORTED: 1}


class _ChunkedMcapWriter(storage_mcap.McapWriter):
    """rosbags' MCAP writer with a settable chunk size and a flush after every chunk."""

    chunk_size = DEFAULT_CHUNK_SIZE

    def write(self, connection, timestamp, data):
        """Append one message to the pending chunk; close the chunk when it is full."""
        self.message_start_time = min(timestamp, self.message_start_time)
        self.message_end_time = max(timestamp, self.message_end_time)
        self.channel_stats[connection.id] += 1
        chunk = self.chunk
        chunk.message_start_time = min(timestamp, chunk.message_start_time)
        chunk.message_end_time = max(timestamp, chunk.message_end_time)
        chunk.msgs[connection.id].append((timestamp, chunk.bio.tell()))
        header = struct.pack('<HIQQ', connection.id, 0, timestamp, timestamp)
        chunk.bio.write(b'\x05' + struct.pack('<Q', len(header) + len(data)) + header)
        chunk.bio.write(data)
        if chunk.bio.tell() > self.chunk_size:
            self.close_chunk()

    def close_chunk(self):
        """Write the pending chunk and its message indexes, then flush the file."""
        super().close_chunk()
        self.bio.flush()

    def flush(self):
        """Close the pending chunk if it holds messages (so it survives a kill)."""
        if self.chunk.msgs:
            self.close_chunk()

    def close(self, version, metadata):
        """Write the summary; the metadata record gets ``ros_distro`` :data:`ROS_DISTRO`."""
        super().close(version, _with_distro(metadata, root=False))


def _yaml():
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False  # As rosbags' Writer dumps metadata.yaml.
    return yaml


def _with_distro(text, *, root=True):
    """Return rosbags' metadata YAML ``text`` with ``ros_distro`` set to :data:`ROS_DISTRO`."""
    yaml = _yaml()
    info = yaml.load(text)
    (info['rosbag2_bagfile_information'] if root else info)['ros_distro'] = ROS_DISTRO
    out = StringIO()
    yaml.dump(info, out)
    return out.getvalue() if root else out.getvalue().strip()


class _Writer(Writer):
    """
    rosbags' Writer with chunked MCAP storage and ``ros_distro: jazzy``.

    rosbags (0.11) writes ``ros_distro: rosbags`` and has no option for it, so
    :meth:`close` rewrites the finished metadata.yaml (and the copy in the MCAP
    metadata record) with the same YAML dumper, atomically (temp file + rename).
    """

    STORAGE_PLUGINS = {StoragePlugin.MCAP: _ChunkedMcapWriter}

    def close(self):
        """Close the storage, write metadata.yaml, then set its ``ros_distro``."""
        super().close()
        tmp = self.metapath.with_suffix('.yaml.tmp')
        tmp.write_text(_with_distro(self.metapath.read_text('utf-8')), 'utf-8')
        os.replace(tmp, self.metapath)


class BagRecorder:
    """
    Write one MJ-OPD run as a rosbag2 bag (MCAP, version 9).

    Parameters
    ----------
    path : str or Path
        The bag directory to create (it must not exist).
    settings : dict
        The run's settings; a :class:`~mjopd_ros.core.rollout.Task` value is
        converted with :func:`task_settings`. Written first on ``/mjopd/settings``.
    chunk_size : int
        Bytes per MCAP chunk. Every closed chunk is flushed, and
        :meth:`checkpoint` closes the current one, so a killed recorder leaves
        a file :func:`recover` can read up to the last closed chunk.
    start_ns : int
        Timestamp of the settings message.
    log_time_offset_ns : int or None
        Added to every timestamp to give the bag's log times (the MCAP
        ``log_time``/rosbag2 timestamp that ``ros2 bag info``, Foxglove and
        PlotJuggler show); None: the wall time now, rounded down to a whole
        second. Stored as the setting ``log_time_offset_ns``; the reader
        subtracts it, so every timestamp this API takes or a reader returns is
        sim time, and message contents (header stamps) are never changed.

    """

    def __init__(self, path, settings, *, chunk_size=DEFAULT_CHUNK_SIZE, start_ns=0,
                 log_time_offset_ns=None):
        self.path = Path(path)
        if int(chunk_size) < 1:
            raise BagError(f'{self.path}: chunk_size must be >= 1, got {chunk_size}')
        if log_time_offset_ns is None:
            log_time_offset_ns = time.time_ns() // NS_PER_S * NS_PER_S
        if isinstance(log_time_offset_ns, bool) or int(log_time_offset_ns) < 0:
            raise BagError(f'{self.path}: log_time_offset_ns must be >= 0, got '
                           f'{log_time_offset_ns}')
        self.log_time_offset_ns = int(log_time_offset_ns)
        self.settings = run_settings(settings)
        self.settings[OFFSET_KEY] = self.log_time_offset_ns
        task = self.settings.get('task')
        self._joints = tuple((task.get('joints') if isinstance(task, dict) else None)
                             or JOINT_NAMES)
        self._lock = threading.Lock()
        self._connections = {}
        self._closed = False
        self._writer = _Writer(self.path, version=BAG_VERSION,
                               storage_plugin=StoragePlugin.MCAP)
        self._writer.set_custom_data('mjopd_layout', LAYOUT)
        try:
            self._writer.open()
        except (WriterError, OSError) as error:
            raise BagError(f'{self.path}: cannot create the bag: {error}') from None
        self._writer.storage.chunk_size = int(chunk_size)
        self.write_raw(SETTINGS_TOPIC, STRING,
                       _string(json.dumps(self.settings, allow_nan=True)), start_ns)

    # -- generic ---------------------------------------------------------------------
    def _connection(self, topic, msgtype):
        connection = self._connections.get(topic)
        if connection is None:
            if msgtype not in typestore().types:
                raise BagError(f'{self.path}: unknown message type {msgtype!r} for {topic}')
            connection = self._writer.add_connection(topic, msgtype, typestore=typestore())
            self._connections[topic] = connection
        elif connection.msgtype != msgtype:
            raise BagError(f'{self.path}: topic {topic} holds {connection.msgtype}, '
                           f'not {msgtype}')
        return connection

    def write_raw(self, topic, msgtype, data, stamp_ns):
        """
        Store serialized CDR ``data`` (e.g. from a raw rclpy subscription) unchanged.

        Parameters
        ----------
        topic : str
            Absolute topic name.
        msgtype : str
            ``pkg/msg/Type`` (``pkg/Type`` accepted).
        data : bytes
            The serialized message.
        stamp_ns : int
            Timestamp (sim ns, the message's header stamp for streams).

        """
        msgtype = msgtype_name(msgtype)
        with self._lock:
            if self._closed:
                raise BagError(f'{self.path}: the bag is closed')
            self._writer.write(self._connection(topic, msgtype),
                               int(stamp_ns) + self.log_time_offset_ns, bytes(data))

    def write(self, topic, msgtype, msg, stamp_ns):
        """Serialize ``msg`` (rosbags message, dict or rclpy message) and store it."""
        self.write_raw(topic, msgtype, serialize(msgtype, msg), stamp_ns)

    def flush(self):
        """Close the current chunk now, so everything written so far survives a kill."""
        with self._lock:
            if not self._closed:
                self._writer.storage.flush()

    # -- run records -----------------------------------------------------------------
    def candidate(self, result, stamp_ns):
        """
        Record one evaluated candidate on ``/mjopd/candidates``.

        Parameters
        ----------
        result : dict
            Keys of :data:`CANDIDATE_KEYS` (see :func:`candidate_values`);
            further keys are stored after them.
        stamp_ns : int
            Timestamp.

        """
        keys = [k for k in CANDIDATE_KEYS if k in result]
        keys += [k for k in result if k not in CANDIDATE_KEYS]
        joint = result.get('joint') or 'reference'
        message = f'{joint} generation {result.get("generation", 0)} #{result.get("index", 0)}'
        level = 1 if result.get('diverged') else 0
        self.write_raw(CANDIDATES_TOPIC, STATUS,
                       _status('candidate', message, [(k, result[k]) for k in keys], level),
                       stamp_ns)
        self.values(CANDIDATES_TOPIC, result, stamp_ns)

    def progress(self, values, stamp_ns):
        """Record one completed generation (keys of :data:`PROGRESS_KEYS`)."""
        keys = [k for k in PROGRESS_KEYS if k in values]
        keys += [k for k in values if k not in PROGRESS_KEYS]
        message = f'{values.get("joint", "")} generation {values.get("generation", 0)}'
        self.write_raw(PROGRESS_TOPIC, STATUS,
                       _status('progress', message, [(k, values[k]) for k in keys]), stamp_ns)
        self.values(PROGRESS_TOPIC, values, stamp_ns)

    def values(self, topic, values, stamp_ns):
        """
        Record the numbers of a candidate or progress dict on its Float64MultiArray topic.

        :meth:`candidate` and :meth:`progress` call this; a copy of their
        DiagnosticStatus records (resume) calls it with the parsed values.

        Parameters
        ----------
        topic : str
            :data:`CANDIDATES_TOPIC` or :data:`PROGRESS_TOPIC` (the record's topic).
        values : dict
            The record's values.
        stamp_ns : int
            Timestamp (that of the record).

        """
        values_topic, keys = VALUES_TOPICS[topic]
        self.write_raw(values_topic, FLOAT64_ARRAY, numbers_message(keys, values), stamp_ns)

    def checkpoint(self, state, stamp_ns):
        """Record the tuning state (JSON) and close the chunk so that it survives a kill."""
        self.write_raw(CHECKPOINT_TOPIC, STRING, _string(json.dumps(json_ready(state))),
                       stamp_ns)
        self.flush()

    def rollout(self, label, namespace, start_ns, end_ns, samples, status, kp, kd, *, ki=None,
                plant=None, seed=None):
        """
        Record that a rollout ended (its streams are written with :meth:`write_raw`).

        Parameters
        ----------
        label : str
            'zn-pd', 'mj-opd', f'best/{joint}/{generation}', ...
        namespace : str
            Worker namespace ('' for the root).
        start_ns, end_ns : int
            Stamps of its first and last sample (timestamp of this record: end_ns).
        samples : int
            Samples recorded (commands answered).
        status : str
            completed, diverged, failed or aborted.
        kp, kd : sequence of float
            Gains of (joint1, joint2).
        ki : sequence of float or None
            Integral gains of a PID rollout (written as ``ki_<joint>``; None: PD).
        plant : int or None
            The sampled plant it ran on (robust tuning; None: the nominal plant).
        seed : int or None
            Its position noise seed, when the sensing has noise.

        """
        values = [('label', label), ('namespace', namespace_name(namespace)),
                  ('start_ns', int(start_ns)), ('end_ns', int(end_ns)),
                  ('samples', int(samples)), ('status', status)]
        joints = self._joints if len(self._joints) == len(kp) else JOINT_NAMES
        values += [(f'kp_{joint}', float(kp[j])) for j, joint in enumerate(joints)]
        values += [(f'kd_{joint}', float(kd[j])) for j, joint in enumerate(joints)]
        if ki is not None:
            values += [(f'ki_{joint}', float(ki[j])) for j, joint in enumerate(joints)]
        values += [(key, int(value)) for key, value in (('plant', plant), ('seed', seed))
                   if value is not None]
        self.write_raw(ROLLOUTS_TOPIC, STATUS,
                       _status('rollout', label, values, _LEVELS.get(status, 2)), end_ns)

    def close(self, state='completed', reason='', extra=None):
        """
        Write ``/mjopd/status`` (the last message) and close the bag (writes metadata.yaml).

        Parameters
        ----------
        state : str
            completed, interrupted or failed.
        reason : str
            Why it ended that way.
        extra : dict or None
            More status fields (generations_done per joint, evaluations, ...).

        """
        if self._closed:
            return
        if state not in END_STATES:
            raise BagError(f'{self.path}: state must be one of {list(END_STATES)}, '
                           f'got {state!r}')
        payload = {'state': state, 'reason': reason}
        payload.update(json_ready(extra or {}))
        stamp = max(self._writer.max_timestamp - self.log_time_offset_ns, 0)
        self.write_raw(STATUS_TOPIC, STRING, _string(json.dumps(payload)), stamp)
        with self._lock:
            self._closed = True
            try:
                self._writer.close()
            except (WriterError, OSError) as error:
                raise BagError(f'{self.path}: cannot close the bag: {error}') from None

    def __enter__(self):
        """Return the recorder."""
        return self

    def __exit__(self, exc_type, exc, traceback):
        """Close as completed, interrupted (KeyboardInterrupt) or failed (an exception)."""
        if exc_type is None:
            self.close('completed')
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close('interrupted', 'interrupted')
        else:
            self.close('failed', f'{exc_type.__name__}: {exc}'.splitlines()[0])
        return False


def candidate_values(candidate_result, *, worker='', joints=JOINT_NAMES):
    """
    Return the :meth:`BagRecorder.candidate` dict of a core CandidateResult.

    Parameters
    ----------
    candidate_result : mjopd_ros.core.tuning.CandidateResult
        A candidate and its evaluation.
    worker : str
        The worker namespace that ran it.
    joints : sequence of str
        The robot's joints (the order of the candidate's gain vectors).

    """
    c = candidate_result.candidate
    e = candidate_result.evaluation
    joints = tuple(joints)
    j = joints.index(c.joint) if c.joint in joints else None
    values = {'joint': c.joint or '', 'generation': c.generation, 'index': c.index}
    if j is not None:
        values['kp'] = float(c.kp[j])
        values['kd'] = float(c.kd[j])
    values.update({f'kp_{joint}': float(c.kp[i]) for i, joint in enumerate(joints)})
    values.update({f'kd_{joint}': float(c.kd[i]) for i, joint in enumerate(joints)})
    values.update({'cost': float(e.cost), 'status': e.status,
                   'diverged': e.status == DIVERGED})
    for term in ('E', 'J', 'T', 'dT'):
        values[f'raw_{term}'] = float(e.raw[term])
    for term in ('E', 'J', 'T', 'dT'):
        values[f'norm_{term}'] = float(e.normalized[term])
    values['worker'] = namespace_name(worker)
    return values

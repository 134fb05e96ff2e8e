"""
Rosbag2 recording and reading of MJ-OPD runs (layout ``mjopd-bag/1``).

A bag is a rosbag2 directory (MCAP storage, metadata version 9) written with
the ``rosbags`` library and its ROS 2 Jazzy typestore; every message is
serialized CDR and every timestamp is sim time in nanoseconds. Topics:

==========================  =====================================  =============================
topic                       type                                   what
==========================  =====================================  =============================
``/mjopd/settings``         std_msgs/String                        JSON settings, first message
``/mjopd/candidates``       diagnostic_msgs/DiagnosticStatus       one per evaluated candidate
``/mjopd/progress``         diagnostic_msgs/DiagnosticStatus       one per completed generation
``/mjopd/checkpoint``       std_msgs/String                        JSON tuning state per generation
``/mjopd/rollouts``         diagnostic_msgs/DiagnosticStatus       one per recorded rollout
``<ns>/joint_states`` ...   as on the wire                         raw bytes, stamp = header
``/mjopd/status``           std_msgs/String                        JSON end state, last message
==========================  =====================================  =============================

:class:`BagRecorder` writes a bag, :func:`read_run` reads one back and rebuilds
each recorded rollout as a core :class:`~mjopd_ros.core.rollout.RolloutRecord`
the one way DESIGN.md defines: q and qd from ``joint_states`` at each t_k, the
desired point from ``desired_joint_states`` (acceleration and jerk from the
core plan of the recorded task) and tau_k = ``joint_commands`` effort saturated
with the recorded torque limits. :func:`recover` makes an interrupted recording
(no ``metadata.yaml``, MCAP cut after the last flushed chunk) readable again.

Every problem with a bag raises :class:`BagError` with one line that starts
with the bag's path. This module does not import rclpy.
"""

import bisect
import dataclasses
from functools import lru_cache
import json
import os
from pathlib import Path
import shutil
import struct
import threading

from mjopd_ros import __version__
from mjopd_ros.core.robot import JOINT_NAMES, RobotModel
from mjopd_ros.core.rollout import COMPLETED, DIVERGED, FAILED, RolloutRecord, Task
from mjopd_ros.interface.names import ABORTED, namespace_name, NS_PER_S, stream_topic
from mjopd_ros.interface.names import split_stream_topic, STREAMS  # noqa: F401 - bag.X
import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2 import storage_mcap
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import get_typestore, Stores

LAYOUT = 'mjopd-bag/1'
"""Layout version written into the settings and ``custom_data`` of every bag."""

BAG_VERSION = 9
"""rosbag2 metadata version."""

DEFAULT_CHUNK_SIZE = 1 << 20
"""Bytes of messages per MCAP chunk; each closed chunk is flushed to the file."""

STRING = 'std_msgs/msg/String'
STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'
JOINT_STATE = 'sensor_msgs/msg/JointState'
TRAJECTORY = 'trajectory_msgs/msg/JointTrajectory'
CLOCK = 'rosgraph_msgs/msg/Clock'

SETTINGS_TOPIC = '/mjopd/settings'
CANDIDATES_TOPIC = '/mjopd/candidates'
PROGRESS_TOPIC = '/mjopd/progress'
CHECKPOINT_TOPIC = '/mjopd/checkpoint'
ROLLOUTS_TOPIC = '/mjopd/rollouts'
STATUS_TOPIC = '/mjopd/status'
RUN_TOPICS = {SETTINGS_TOPIC: STRING, CANDIDATES_TOPIC: STATUS, PROGRESS_TOPIC: STATUS,
              CHECKPOINT_TOPIC: STRING, ROLLOUTS_TOPIC: STATUS, STATUS_TOPIC: STRING}
"""Topics of the run itself and their types."""

CANDIDATE_KEYS = ('joint', 'generation', 'index', 'kp', 'kd', 'kp_joint1', 'kp_joint2',
                  'kd_joint1', 'kd_joint2', 'cost', 'status', 'diverged', 'raw_E', 'raw_J',
                  'raw_T', 'raw_dT', 'norm_E', 'norm_J', 'norm_T', 'norm_dT', 'worker')
PROGRESS_KEYS = ('joint', 'generation', 'best_cost', 'mean_cost', 'best_kp', 'best_kd',
                 'evaluations', 'rollouts_per_s', 'eta_s')
ROLLOUT_KEYS = ('label', 'namespace', 'start_ns', 'end_ns', 'samples', 'status', 'kp_joint1',
                'kp_joint2', 'kd_joint1', 'kd_joint2')
END_STATES = ('completed', 'interrupted', 'failed')

_INT_KEYS = frozenset(('generation', 'index', 'evaluations', 'start_ns', 'end_ns', 'samples'))
_BOOL_KEYS = frozenset(('diverged',))
_TEXT_KEYS = frozenset(('joint', 'status', 'worker', 'label', 'namespace', 'reason'))
_LEVELS = {COMPLETED: 0, DIVERGED: 1, FAILED: 2, ABORTED: 1}


class BagError(Exception):
    """A bag cannot be written or read; the message is one line naming the bag."""


@lru_cache(maxsize=1)
def typestore():
    """Return the ROS 2 Jazzy typestore of rosbags (built once)."""
    return get_typestore(Stores.ROS2_JAZZY)


def msgtype_name(msgtype):
    """Return ``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``."""
    parts = str(msgtype).split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    return str(msgtype)


# -- JSON and message helpers -----------------------------------------------------------
def json_ready(value):
    """Return ``value`` with dataclasses, tuples and numpy values turned into JSON types."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: json_ready(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def text(value):
    """Return one KeyValue string: floats in full precision (repr), booleans true/false."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if value is None:
        return ''
    return str(value)


def parse_value(key, value):
    """Return a KeyValue string of ``key`` as int, bool, float or str (the reverse of text)."""
    if key in _TEXT_KEYS:
        return value
    if key in _BOOL_KEYS:
        return value == 'true'
    if key in _INT_KEYS:
        try:
            return int(value)
        except ValueError:
            return value
    try:
        return float(value)
    except ValueError:
        return value


_ARRAY_DTYPES = {'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8,
                 'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16,
                 'int32': np.int32, 'uint32': np.uint32, 'int64': np.int64,
                 'uint64': np.uint64, 'float32': np.float32, 'float64': np.float64}


def _convert_field(store, node, value):
    kind, desc = node
    if kind == Nodetype.BASE:
        base = desc[0]
        if base == 'string' or base == 'wstring':
            return '' if value is None else str(value)
        if base == 'bool':
            return bool(value)
        if base.startswith('float'):
            return 0.0 if value is None else float(value)
        return 0 if value is None else int(value)
    if kind == Nodetype.NAME:
        return from_dict(desc, {} if value is None else value, store)
    sub, length = desc
    if sub[0] == Nodetype.BASE and sub[1][0] in _ARRAY_DTYPES:
        if value is None:
            value = np.zeros(length) if kind == Nodetype.ARRAY else []
        return np.asarray(value, dtype=_ARRAY_DTYPES[sub[1][0]])
    items = [None] * length if value is None and kind == Nodetype.ARRAY else (value or [])
    return [_convert_field(store, sub, v) for v in items]


def from_dict(msgtype, value, store=None):
    """
    Return a rosbags message of ``msgtype`` built from a (nested) dict.

    Missing fields get their zero value, numeric sequences become numpy arrays,
    and values that are already message objects pass through.

    Raises
    ------
    ValueError
        For a field the type does not have.

    """
    store = typestore() if store is None else store
    msgtype = msgtype_name(msgtype)
    if not isinstance(value, dict):
        return value
    _, fields = store.fielddefs[msgtype]
    names = [name for name, _ in fields]
    unknown = sorted(set(value) - set(names))
    if unknown:
        raise ValueError(f'{msgtype} has no field {unknown[0]!r} (fields: {names})')
    return store.types[msgtype](**{name: _convert_field(store, node, value.get(name))
                                   for name, node in fields})


def serialize(msgtype, msg):
    """Return CDR bytes of a rosbags message, a dict, or an rclpy message of ``msgtype``."""
    msgtype = msgtype_name(msgtype)
    if hasattr(msg, 'get_fields_and_field_types'):  # An rclpy message.
        from rclpy.serialization import serialize_message
        return serialize_message(msg)
    return bytes(typestore().serialize_cdr(from_dict(msgtype, msg), msgtype))


def deserialize(msgtype, data):
    """
    Return the rosbags message of CDR ``data``, ignoring bytes after the payload.

    ``rclpy.serialization.serialize_message`` can return a few words of
    uninitialized padding after the payload (a raw subscription delivers the
    trimmed payload); rosbags' ``deserialize_cdr`` rejects more than 3 such
    bytes, so this runs the same generated decoder without that check.

    Raises
    ------
    ValueError
        If ``data`` is not CDR of ``msgtype``.

    """
    store = typestore()
    msgtype = msgtype_name(msgtype)
    if len(data) < 4 or bytes(data[:2]) not in (b'\x00\x00', b'\x00\x01'):
        raise ValueError('invalid or unsupported CDR encapsulation')
    msgdef = store.get_msgdef(msgtype)
    decode = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    try:
        message, _ = decode(memoryview(data)[4:], 0, msgdef.cls, store)
    except (struct.error, UnicodeDecodeError, IndexError) as error:
        raise ValueError(f'cannot decode {msgtype}: {error}') from None
    return message


def _string(payload):
    return serialize(STRING, {'data': payload})


def _status(name, message, values, level=0):
    return serialize(STATUS, {'level': level, 'name': name, 'message': message,
                              'hardware_id': '',
                              'values': [{'key': k, 'value': text(v)} for k, v in values]})


# -- settings ---------------------------------------------------------------------------
def task_settings(task, joints=JOINT_NAMES):
    """Return the JSON-ready ``task`` settings of a core :class:`Task`."""
    robot = json_ready(task.robot)
    return {'start': list(task.start), 'goal': list(task.goal), 't0': task.t0,
            'duration': task.duration, 'control_period': task.control_period,
            'substeps': task.substeps,
            'initial_positions': None if task.initial_positions is None
            else list(task.initial_positions),
            'joints': list(joints), 'robot': robot}


def task_from_settings(settings):
    """
    Return the core :class:`Task` of a bag's settings dict.

    Raises
    ------
    ValueError
        For a missing or bad task setting.

    """
    entry = settings.get('task')
    if not isinstance(entry, dict):
        raise ValueError('no task settings')
    robot_fields = {f.name for f in dataclasses.fields(RobotModel)}
    robot = entry.get('robot') or {}
    unknown = sorted(set(robot) - robot_fields)
    if unknown:
        raise ValueError(f'unknown robot parameter {unknown[0]!r}')
    robot = RobotModel(**{k: tuple(v) if isinstance(v, list) else v for k, v in robot.items()})
    kwargs = {}
    for key in ('t0', 'duration', 'control_period'):
        if key in entry:
            kwargs[key] = float(entry[key])
    for key in ('start', 'goal'):
        if key in entry:
            kwargs[key] = tuple(float(v) for v in entry[key])
    if 'substeps' in entry:
        kwargs['substeps'] = entry['substeps']
    if entry.get('initial_positions') is not None:
        kwargs['initial_positions'] = tuple(float(v) for v in entry['initial_positions'])
    return Task(robot=robot, **kwargs)


def run_settings(settings):
    """Return the settings JSON object a bag stores: Task/dataclasses converted, layout set."""
    out = {}
    for key, value in dict(settings).items():
        out[key] = task_settings(value) if isinstance(value, Task) else json_ready(value)
    out['layout'] = LAYOUT
    out.setdefault('version', __version__)
    return out


def dt_ns_of(task):
    """Return the control period of ``task`` in integer nanoseconds."""
    return int(round(task.control_period * NS_PER_S))


# -- writing ----------------------------------------------------------------------------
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


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.MCAP: _ChunkedMcapWriter}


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

    """

    def __init__(self, path, settings, *, chunk_size=DEFAULT_CHUNK_SIZE, start_ns=0):
        self.path = Path(path)
        if int(chunk_size) < 1:
            raise BagError(f'{self.path}: chunk_size must be >= 1, got {chunk_size}')
        self.settings = run_settings(settings)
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
            self._writer.write(self._connection(topic, msgtype), int(stamp_ns), bytes(data))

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

    def progress(self, values, stamp_ns):
        """Record one completed generation (keys of :data:`PROGRESS_KEYS`)."""
        keys = [k for k in PROGRESS_KEYS if k in values]
        keys += [k for k in values if k not in PROGRESS_KEYS]
        message = f'{values.get("joint", "")} generation {values.get("generation", 0)}'
        self.write_raw(PROGRESS_TOPIC, STATUS,
                       _status('progress', message, [(k, values[k]) for k in keys]), stamp_ns)

    def checkpoint(self, state, stamp_ns):
        """Record the tuning state (JSON) and close the chunk so that it survives a kill."""
        self.write_raw(CHECKPOINT_TOPIC, STRING, _string(json.dumps(json_ready(state))),
                       stamp_ns)
        self.flush()

    def rollout(self, label, namespace, start_ns, end_ns, samples, status, kp, kd):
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

        """
        values = [('label', label), ('namespace', namespace_name(namespace)),
                  ('start_ns', int(start_ns)), ('end_ns', int(end_ns)),
                  ('samples', int(samples)), ('status', status),
                  ('kp_joint1', float(kp[0])), ('kp_joint2', float(kp[1])),
                  ('kd_joint1', float(kd[0])), ('kd_joint2', float(kd[1]))]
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
        stamp = max(self._writer.max_timestamp, 0)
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


def candidate_values(candidate_result, *, worker=''):
    """
    Return the :meth:`BagRecorder.candidate` dict of a core CandidateResult.

    Parameters
    ----------
    candidate_result : mjopd_ros.core.tuning.CandidateResult
        A candidate and its evaluation.
    worker : str
        The worker namespace that ran it.

    """
    c = candidate_result.candidate
    e = candidate_result.evaluation
    j = JOINT_NAMES.index(c.joint) if c.joint in JOINT_NAMES else None
    values = {'joint': c.joint or '', 'generation': c.generation, 'index': c.index}
    if j is not None:
        values['kp'] = float(c.kp[j])
        values['kd'] = float(c.kd[j])
    values.update({'kp_joint1': float(c.kp[0]), 'kp_joint2': float(c.kp[1]),
                   'kd_joint1': float(c.kd[0]), 'kd_joint2': float(c.kd[1]),
                   'cost': float(e.cost), 'status': e.status,
                   'diverged': e.status == DIVERGED})
    for term in ('E', 'J', 'T', 'dT'):
        values[f'raw_{term}'] = float(e.raw[term])
    for term in ('E', 'J', 'T', 'dT'):
        values[f'norm_{term}'] = float(e.normalized[term])
    values['worker'] = namespace_name(worker)
    return values


# -- reading ----------------------------------------------------------------------------
def build_record(trajectory, torque_limits, q, qd, q_des, qd_des, command, status):
    """
    Return the RolloutRecord of K samples rebuilt from what went over the wire.

    This is DESIGN.md's one definition, shared by the bag reader and the live
    evaluator: q, qd from ``joint_states`` at t_k, the desired point from
    ``desired_joint_states``, desired acceleration and jerk from the core plan,
    and tau_k = the ``joint_commands`` effort stamped t_k saturated with the
    plant's limits (``min(max(tau, -limit), limit)``, as the plant does).

    Parameters
    ----------
    trajectory : SampledTrajectory
        The core plan of the task (N+1 samples, K <= N+1 used).
    torque_limits : sequence of float
        The plant's limits per joint.
    q, qd, q_des, qd_des, command : array_like
        Shape (K, 2), in joint order.
    status : str
        The plant's status: completed, diverged, or anything else (failed, aborted).

    """
    q = np.asarray(q, dtype=float)
    count = q.shape[0]
    limits = np.asarray(torque_limits, dtype=float)
    tau = np.minimum(np.maximum(np.asarray(command, dtype=float), -limits), limits)
    core_status = status if status in (COMPLETED, DIVERGED) else FAILED
    return RolloutRecord(
        t=trajectory.t[:count], q=q, qd=np.asarray(qd, dtype=float), tau=tau,
        q_des=np.asarray(q_des, dtype=float), qd_des=np.asarray(qd_des, dtype=float),
        qdd_des=trajectory.acceleration[:count], jerk_des=trajectory.jerk[:count],
        dt=trajectory.dt, status=core_status, n_planned=trajectory.n_samples,
        reason='' if core_status != FAILED else str(status))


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
        if layout is not None and layout != LAYOUT:
            raise BagError(f'{path}: unknown layout version {layout!r} (this mjopd reads '
                           f'{LAYOUT})')
        settings = [json.loads(m.data) for _, m in self._decoded([SETTINGS_TOPIC])] \
            if SETTINGS_TOPIC in self.topics else []
        if not settings:
            raise BagError(f'{path}: no {SETTINGS_TOPIC} message')
        self.settings = settings[0]
        if not isinstance(self.settings, dict):
            raise BagError(f'{path}: {SETTINGS_TOPIC} is not a JSON object')
        layout = self.settings.get('layout')
        if layout != LAYOUT:
            raise BagError(f'{path}: unknown layout version {layout!r} (this mjopd reads '
                           f'{LAYOUT})')
        try:
            self.task = task_from_settings(self.settings)
        except (ValueError, TypeError) as error:
            raise BagError(f'{path}: {SETTINGS_TOPIC}: bad task settings: {error}') from None

    # -- raw access ------------------------------------------------------------------
    def messages(self, topics=None, start=None, stop=None):
        """
        Yield ``(topic, msgtype, timestamp, data)`` in timestamp order.

        Parameters
        ----------
        topics : iterable of str or None
            Topics to read (None: every topic).
        start, stop : int or None
            Timestamp range [start, stop).

        """
        reader = self._reader
        wanted = None if topics is None else set(topics)
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        try:
            for connection, timestamp, data in reader.messages(connections, start, stop):
                yield connection.topic, connection.msgtype, timestamp, data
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
        for entry in self._statuses(ROLLOUTS_TOPIC):
            kp = (entry.get('kp_joint1'), entry.get('kp_joint2'))
            kd = (entry.get('kd_joint1'), entry.get('kd_joint2'))
            entry['namespace'] = namespace_name(entry.get('namespace', ''))
            entry['kp'] = kp
            entry['kd'] = kd
            entry['gains'] = {name: {'p': kp[j], 'd': kd[j]}
                              for j, name in enumerate(JOINT_NAMES)}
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
        if not names or names == joints:
            return values
        if sorted(names) != sorted(joints):
            raise BagError(f'{self.path}: rollout {entry["label"]!r}: {topic} names joints '
                           f'{names}, the run has {joints}')
        return [values[names.index(joint)] for joint in joints]

    def _rebuild_one(self, entry, data, dt_ns):
        label = entry['label']
        start = entry['start_ns']
        count = entry['samples']
        namespace = entry['namespace']
        stamps = [start + k * dt_ns for k in range(count)]
        streams = ('joint_states', 'desired_joint_states', 'joint_commands')
        present = {name: sum(1 for s in stamps if s in data[name]) for name in streams}
        if count < 1 or not any(present.values()):
            return  # Its streams were not recorded.
        where = f'{self.path}: rollout {label!r} (start {start} ns)'
        for name in streams:
            if present[name] < count:
                raise BagError(f'{where}: {stream_topic(namespace, name)} has '
                               f'{present[name]} of its {count} samples')
        trajectory = self.task.trajectory
        if count > trajectory.n_samples:
            raise BagError(f'{where}: {count} samples, but the recorded task plans '
                           f'{trajectory.n_samples}')
        joints = self._joint_order()
        q = np.empty((count, 2))
        qd = np.empty((count, 2))
        q_des = np.empty((count, 2))
        qd_des = np.empty((count, 2))
        command = np.empty((count, 2))
        states = data['joint_states']
        desired = data['desired_joint_states']
        commands = data['joint_commands']
        topic = {name: stream_topic(namespace, name) for name in streams}
        for k, s in enumerate(stamps):
            m = states[s]
            q[k] = self._ordered(entry, topic['joint_states'], m.name, m.position, joints)
            qd[k] = self._ordered(entry, topic['joint_states'], m.name, m.velocity, joints)
            m = desired[s]
            q_des[k] = self._ordered(entry, topic['desired_joint_states'], m.name,
                                     m.position, joints)
            qd_des[k] = self._ordered(entry, topic['desired_joint_states'], m.name,
                                      m.velocity, joints)
            m = commands[s]
            command[k] = self._ordered(entry, topic['joint_commands'], m.name, m.effort,
                                       joints)
        gap = float(np.max(np.abs(q_des - trajectory.position[:count])))
        if not gap <= 1e-9:
            raise BagError(f'{where}: desired_joint_states differ from the plan of the '
                           f'recorded task by {gap:.3g} rad')
        status = entry.get('status')
        if status == COMPLETED and count != trajectory.n_samples:
            raise BagError(f'{where}: status completed with {count} of '
                           f'{trajectory.n_samples} samples')
        record = build_record(trajectory, self.task.robot.torque_limits, q, qd, q_des, qd_des,
                              command, status)
        entry['record'] = record
        tau = record.tau
        entry['executed'] = self._check_executed(data['executed_trajectory'].get(start),
                                                 q, qd, tau, joints)

    @staticmethod
    def _check_executed(msg, q, qd, tau, joints):
        """Compare the plant's executed_trajectory with the rebuilt record."""
        if msg is None:
            return 'absent'
        points = msg.points
        if len(points) != q.shape[0]:
            return f'mismatch: {len(points)} executed points, {q.shape[0]} samples rebuilt'
        names = list(msg.joint_names)
        order = [names.index(j) for j in joints] if sorted(names) == sorted(joints) \
            else list(range(len(joints)))
        for field, rebuilt in (('positions', q), ('velocities', qd), ('effort', tau)):
            try:
                executed = np.array([getattr(p, field)[order] for p in points], dtype=float)
            except (IndexError, ValueError):
                return f'mismatch: executed {field} do not have {len(joints)} values'
            if not np.array_equal(executed, rebuilt):
                worst = float(np.max(np.abs(executed - rebuilt)))
                return f'mismatch: executed {field} differ by up to {worst:.3g}'
        return 'match'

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


# -- recovery ---------------------------------------------------------------------------
MCAP_MAGIC = b'\x89MCAP0\r\n'


def _write_metadata(path, file_name, topics, start, end, custom):
    """
    Write ``metadata.yaml`` (version 9, MCAP) the way rosbags' Writer does.

    Parameters
    ----------
    path : Path
        The bag directory.
    file_name : str
        The storage file.
    topics : list of dict
        ``name``, ``type``, ``serialization_format``, ``qos`` (rosbags Qos list), ``count``.
    start, end : int
        First and last timestamp.
    custom : dict or None
        ``custom_data``.

    """
    import yaml

    count = sum(t['count'] for t in topics)
    start = start if count else 2**63 - 1
    duration = max(0, end - start) if count else 0
    info = {
        'version': BAG_VERSION,
        'storage_identifier': 'mcap',
        'relative_file_paths': [file_name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t['name'], 'type': t['type'],
                                'serialization_format': t['serialization_format'],
                                'offered_qos_profiles': dump_qos_v9(t['qos']),
                                'type_description_hash': typestore().hash_rihs01(t['type'])
                                if t['type'] in typestore().types else ''},
             'message_count': t['count']}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': custom or None,
        'ros_distro': 'rosbags',
    }
    target = path / 'metadata.yaml'
    tmp = path / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info},
                                  default_flow_style=False, sort_keys=False), 'utf-8')
    os.replace(tmp, target)


def _read_string(body, pos):
    (size,) = struct.unpack_from('<I', body, pos)
    pos += 4
    if pos + size > len(body):
        raise ValueError('string runs past its record')
    return bytes(body[pos:pos + size]), pos + size


def _records(body):
    """Yield ``(opcode, record body)`` of a run of MCAP records; ValueError if cut."""
    pos = 0
    size = len(body)
    while pos < size:
        if pos + 9 > size:
            raise ValueError('record header cut')
        op = body[pos]
        (length,) = struct.unpack_from('<Q', body, pos + 1)
        end = pos + 9 + length
        if end > size:
            raise ValueError('record cut')
        yield op, body[pos + 9:end]
        pos = end


def _parse_content(records, schemas, channels):
    """Return the messages ``(channel id, log time, data)`` of inner records."""
    messages = []
    for op, rec in records:
        if op == 0x03:
            (sid,) = struct.unpack_from('<H', rec, 0)
            name, pos = _read_string(rec, 2)
            encoding, pos = _read_string(rec, pos)
            data, pos = _read_string(rec, pos)
            schemas[sid] = (name.decode(), encoding.decode(), data.decode())
        elif op == 0x04:
            cid, sid = struct.unpack_from('<HH', rec, 0)
            topic, pos = _read_string(rec, 4)
            encoding, pos = _read_string(rec, pos)
            metadata, pos = _read_string(rec, pos)
            channels[cid] = (sid, topic.decode(), encoding.decode(), metadata)
        elif op == 0x05:
            if len(rec) < 22:
                raise ValueError('message record too short')
            cid, _, log_time, _ = struct.unpack_from('<HIQQ', rec, 0)
            if cid not in channels:
                raise ValueError(f'message on unknown channel {cid}')
            messages.append((cid, log_time, bytes(rec[22:])))
    return messages


def _scan_mcap(mcap):
    """
    Yield ``(schemas, channels, messages)`` per complete chunk of an MCAP file.

    Stops at the first cut or damaged record; the schemas and channels dicts
    grow as the file defines them.
    """
    with open(mcap, 'rb') as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(8) != MCAP_MAGIC:
            return
        schemas = {}
        channels = {}
        while True:
            head = f.read(9)
            if len(head) < 9:
                return
            op = head[0]
            (length,) = struct.unpack_from('<Q', head, 1)
            if op in (0x02, 0x0F) or f.tell() + length > size:
                return  # The data section ends here, or the record is cut.
            body = f.read(length)
            if len(body) < length:
                return
            try:
                if op == 0x06:
                    _, _, raw_size, crc = struct.unpack_from('<QQQI', body, 0)
                    compression, p = _read_string(body, 28)
                    (compressed_size,) = struct.unpack_from('<Q', body, p)
                    p += 8
                    if p + compressed_size > len(body):
                        raise ValueError('chunk data cut')
                    raw = storage_mcap.decompress(body[p:p + compressed_size],
                                                  compression.decode(), raw_size, crc)
                    new_schemas = dict(schemas)
                    new_channels = dict(channels)
                    messages = _parse_content(_records(raw), new_schemas, new_channels)
                    schemas, channels = new_schemas, new_channels
                    yield schemas, channels, messages
                elif op in (0x03, 0x04, 0x05):
                    messages = _parse_content([(op, body)], schemas, channels)
                    if messages:
                        yield schemas, channels, messages
            except (ValueError, struct.error, ReaderError, UnicodeDecodeError):
                return


def recover(path):
    """
    Make an interrupted recording readable: rebuild ``metadata.yaml`` (and the MCAP summary).

    A bag whose MCAP file is complete (it has its summary and footer) only
    gets a new ``metadata.yaml`` from that summary. A file cut short (a
    recorder killed with SIGKILL) is scanned chunk by chunk; every complete
    chunk is rewritten into a new, indexed MCAP file with rosbags' writer,
    the cut file is kept as ``<name>.mcap.orig``, and ``metadata.yaml`` is
    written for the new file.

    Parameters
    ----------
    path : str or Path
        The bag directory.

    Returns
    -------
    dict
        ``action`` ('none', 'metadata' or 'rewritten'), ``messages``, ``chunks``.

    Raises
    ------
    BagError
        If there is nothing to recover from.

    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f'{path}: no such bag directory')
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap file to recover from, found {len(files)}')
    mcap = files[0]
    if (path / 'metadata.yaml').exists():
        try:
            BagReader(path).close()
            return {'action': 'none', 'messages': None, 'chunks': None}
        except BagError:
            pass  # Rebuild below.
    storage = storage_mcap.McapReader(mcap)
    try:
        storage.open()
    except (ReaderError, struct.error, ValueError, IndexError):
        storage = None
    if storage is not None:
        try:
            topics = [{'name': c.topic, 'type': c.msgtype,
                       'serialization_format': c.ext.serialization_format,
                       'qos': c.ext.offered_qos_profiles, 'count': c.msgcount}
                      for c in storage.connections]
            meta = storage.metadata
            count = meta.message_count
            chunks = len(storage.chunks)
            ours = any(t['name'] in RUN_TOPICS for t in topics)
            _write_metadata(path, mcap.name, topics, meta.start_time,
                            meta.end_time - 1 if count else 0,
                            {'mjopd_layout': LAYOUT} if ours else None)
        finally:
            storage.close()
        return {'action': 'metadata', 'messages': count, 'chunks': chunks}
    return _rewrite(path, mcap)


def _rewrite(path, mcap):
    """Rewrite the complete chunks of a cut MCAP file into a new bag file; see recover."""
    from rosbags.rosbag2.storage_mcap import get_qos

    work = path.parent / f'.{path.name}.recovering'
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    target = work / path.name
    writer = Writer(target, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    connections = {}
    chunks = 0
    try:
        for schemas, channels, messages in _scan_mcap(mcap):
            chunks += 1
            for cid, timestamp, data in messages:
                connection = connections.get(cid)
                if connection is None:
                    sid, topic, encoding, metadata = channels[cid]
                    if sid not in schemas:
                        raise BagError(f'{path}: channel {topic} has no schema in '
                                       f'{mcap.name}')
                    msgtype, _, msgdef = schemas[sid]
                    if msgtype not in typestore().types:
                        raise BagError(f'{path}: cannot recover {topic}: unknown type '
                                       f'{msgtype}')
                    connection = writer.add_connection(
                        topic, msgtype, msgdef=msgdef, rihs01=typestore().hash_rihs01(msgtype),
                        serialization_format=encoding,
                        offered_qos_profiles=get_qos(metadata))
                    connections[cid] = connection
                writer.write(connection, timestamp, data)
        if not connections:
            raise BagError(f'{path}: {mcap.name} holds no complete chunk to recover')
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(work, ignore_errors=True)
        raise
    ours = any(c.topic in RUN_TOPICS for c in connections.values())
    topics = [{'name': c.topic, 'type': c.msgtype,
               'serialization_format': c.ext.serialization_format,
               'qos': c.ext.offered_qos_profiles, 'count': writer.counts[c.id]}
              for c in writer.connections]
    os.replace(mcap, mcap.with_name(f'{mcap.name}.orig'))
    os.replace(target / f'{path.name}.mcap', mcap)
    shutil.rmtree(work)
    _write_metadata(path, mcap.name, topics, writer.min_timestamp, writer.max_timestamp,
                    {'mjopd_layout': LAYOUT} if ours else None)
    return {'action': 'rewritten', 'messages': sum(t['count'] for t in topics),
            'chunks': chunks}

"""
Message codec of a bag: the rosbags typestore, CDR (de)serialization, KeyValue text, JSON.

Messages are rosbags messages, dicts (:func:`from_dict`) or rclpy messages
(serialized with ``rclpy.serialization`` when given one; rclpy is not imported
otherwise).
"""

import dataclasses
from functools import lru_cache
import math
import struct

from mjopd_ros.bag.layout import FLOAT64_ARRAY, STATUS, STRING
from mjopd_ros.core.paper import JOINT_NAMES
import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import get_typestore, Stores

_INT_KEYS = frozenset(('generation', 'index', 'evaluations', 'start_ns', 'end_ns', 'samples',
                       'plant', 'seed'))
_BOOL_KEYS = frozenset(('diverged',))
_TEXT_KEYS = frozenset(('joint', 'status', 'worker', 'label', 'namespace', 'reason'))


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


def number(key, values):
    """
    Return the float a Float64MultiArray stores for ``key`` of a record dict.

    ``joint_index`` is 1, 2, ... for ``values['joint']`` (0 for the reference or
    none), booleans are 1.0 or 0.0, and a missing or non-numeric value is NaN.
    """
    if key == 'joint_index':
        joint = values.get('joint') or ''
        return float(JOINT_NAMES.index(joint) + 1) if joint in JOINT_NAMES else 0.0
    value = values.get(key)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (bool, int, float)):
        return float(value)
    return math.nan


def numbers_message(keys, values):
    """
    Return CDR bytes of a std_msgs/Float64MultiArray of ``values`` (see :func:`number`).

    ``layout.dim[i].label`` names ``data[i]`` (each dim has size 1 and stride 1:
    the dims label fields, they are not axes of a matrix).
    """
    return serialize(FLOAT64_ARRAY, {
        'layout': {'dim': [{'label': k, 'size': 1, 'stride': 1} for k in keys],
                   'data_offset': 0},
        'data': [number(k, values) for k in keys]})


def numbers_values(msg):
    """Return ``{label: value}`` of a Float64MultiArray written by :func:`numbers_message`."""
    data = [float(v) for v in msg.data]
    labels = [d.label for d in msg.layout.dim]
    if len(labels) != len(data):
        raise ValueError(f'{len(labels)} dim labels for {len(data)} values')
    return dict(zip(labels, data))

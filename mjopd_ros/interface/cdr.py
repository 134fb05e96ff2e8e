"""
CDR (XCDR1, little endian) encoding of the per-step and per-rollout messages, without rclpy.

The hot path of the node graph publishes and takes serialized messages: these
functions produce the very bytes rclpy's ``serialize_message`` gives for the
same ``sensor_msgs/JointState`` and ``trajectory_msgs/JointTrajectory`` (except
the alignment padding, which rmw leaves uninitialized and we zero), so every
other subscriber still receives standard messages. Alignment is relative to
the CDR body, after the 4-byte encapsulation header.
"""

import struct

from mjopd_ros.interface.names import NS_PER_S
import numpy as np

HEADER = b'\x00\x01\x00\x00'
"""Encapsulation header of little-endian plain CDR."""

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class CdrError(ValueError):
    """Serialized bytes that are not the expected message."""


def _pad(size, align):
    return -size % align


class _Writer:
    """Append CDR fields to a list of byte strings (offsets relative to the body)."""

    def __init__(self):
        self.parts = [HEADER]
        self.size = 0

    def raw(self, data):
        self.parts.append(data)
        self.size += len(data)

    def align(self, align):
        pad = _pad(self.size, align)
        if pad:
            self.raw(b'\x00' * pad)

    def u32(self, value):
        self.align(4)
        self.raw(_U32.pack(value))

    def stamp(self, ns):
        self.align(4)
        self.raw(_STAMP.pack(ns // NS_PER_S, ns % NS_PER_S))

    def string(self, text):
        data = text.encode() + b'\x00'
        self.u32(len(data))
        self.raw(data)

    def strings(self, texts):
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def doubles(self, values):
        self.u32(len(values))
        if len(values):
            self.align(8)
            self.raw(struct.pack(f'<{len(values)}d', *values))

    def data(self):
        return b''.join(self.parts)


def _header(writer, stamp_ns, frame_id=''):
    writer.stamp(stamp_ns)
    writer.string(frame_id)


class JointStateTemplate:
    """
    Serialized JointState with fixed names and sizes; stamps and values patched in place.

    Parameters
    ----------
    names : sequence of str
        Joint names.
    position, velocity, effort : bool
        Which of the three arrays hold one value per joint (the others are empty).

    """

    def __init__(self, names, *, position=True, velocity=True, effort=True):
        n = len(names)
        writer = _Writer()
        _header(writer, 0)
        writer.strings(list(names))
        self.offsets = {}
        for field, present in (('position', position), ('velocity', velocity),
                               ('effort', effort)):
            writer.u32(n if present else 0)
            if present and n:
                writer.align(8)
                self.offsets[field] = 4 + writer.size
                writer.raw(b'\x00' * (8 * n))
        self.buffer = bytes(writer.data())
        fields = ('position', 'velocity', 'effort')
        self.n = n
        self._present = tuple(i for i, field in enumerate(fields) if field in self.offsets)
        # One struct for the whole message: the constant bytes between the stamp and the
        # values (frame_id, names, counts, padding) are 's' fields, ``chunks`` (the last one
        # after the values); a reader skips them ('x') and checks them by comparison.
        chunks = []
        packing = ['<4siI']
        reading = ['<iI']
        cursor = 12
        for index in self._present:
            offset = self.offsets[fields[index]]
            chunks.append((cursor, self.buffer[cursor:offset]))
            packing.append(f'{offset - cursor}s{n}d')
            reading.append(f'{offset - cursor}x{n}d')
            cursor = offset + 8 * n
        chunks.append((cursor, self.buffer[cursor:]))
        packing.append(f'{len(self.buffer) - cursor}s')
        self._chunks = tuple(chunk for _, chunk in chunks)
        self._checks = tuple((start, start + len(chunk), chunk) for start, chunk in chunks
                             if chunk)
        self._packer = struct.Struct(''.join(packing))
        self.pack_values = _values_packer(self._packer, self._chunks)
        self._reader = struct.Struct(''.join(reading))
        self.size = len(self.buffer)

    def pack(self, stamp_ns, position=None, velocity=None, effort=None):
        """Return the message bytes with this stamp and the values of its present fields."""
        given = (position, velocity, effort)
        # Floats, not numpy scalars, to struct: faster.
        return self.pack_values(stamp_ns, *[
            given[index].tolist() if type(given[index]) is np.ndarray else given[index]
            for index in self._present])

    def matches(self, data):
        """Return True if ``data`` has exactly this layout (names, frame, counts)."""
        if len(data) != self.size or data[:4] != HEADER:
            return False
        for start, end, chunk in self._checks:
            if data[start:end] != chunk:
                return False
        return True

    def read(self, data):
        """
        Return ``(stamp_ns, values)`` of bytes in this layout, or None for another layout.

        ``values`` is one tuple of the present fields' values, in the order position,
        velocity, effort.
        """
        if not self.matches(data):
            return None
        values = self._reader.unpack_from(data, 4)
        return values[0] * NS_PER_S + values[1], values[2:]


def _values_packer(packer, chunks):
    """
    Return ``pack_values(stamp_ns, *fields)`` of a layout with ``len(chunks) - 1`` fields.

    ``pack_values`` takes one sequence of floats per present field (position, velocity,
    effort, in this order) and returns the message bytes: one call of ``packer``, its
    arguments unpacked in place (the fastest way to give them here).
    """
    high = NS_PER_S
    if len(chunks) == 4:
        c0, c1, c2, c3 = chunks

        def pack_values(stamp_ns, a, b, c):
            return packer.pack(HEADER, stamp_ns // high, stamp_ns % high, c0, *a, c1, *b,
                               c2, *c, c3)
    elif len(chunks) == 3:
        c0, c1, c2 = chunks

        def pack_values(stamp_ns, a, b):
            return packer.pack(HEADER, stamp_ns // high, stamp_ns % high, c0, *a, c1, *b, c2)
    elif len(chunks) == 2:
        c0, c1 = chunks

        def pack_values(stamp_ns, a):
            return packer.pack(HEADER, stamp_ns // high, stamp_ns % high, c0, *a, c1)
    else:
        (c0,) = chunks

        def pack_values(stamp_ns):
            return packer.pack(HEADER, stamp_ns // high, stamp_ns % high, c0)
    return pack_values


def header_stamp(data):
    """Return the header stamp (ns) of a serialized message that starts with a Header."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * NS_PER_S + nanosec


_CLOCK = struct.Struct('<4siI')


def clock(time_ns):
    """Return the serialized rosgraph_msgs/Clock of ``time_ns``."""
    return _CLOCK.pack(HEADER, time_ns // NS_PER_S, time_ns % NS_PER_S)


def joint_state(stamp_ns, names, position=(), velocity=(), effort=(), frame_id=''):
    """Return the serialized sensor_msgs/JointState."""
    writer = _Writer()
    _header(writer, stamp_ns, frame_id)
    writer.strings(list(names))
    writer.doubles(position)
    writer.doubles(velocity)
    writer.doubles(effort)
    return writer.data()


def joint_trajectory(stamp_ns, names, dt_ns, positions, velocities, accelerations=None,
                     effort=None, frame_id=''):
    """
    Return a serialized trajectory_msgs/JointTrajectory of evenly spaced points.

    Point k has ``time_from_start`` = k * dt_ns and the rows k of the given
    (samples, joints) float arrays; ``accelerations`` and ``effort`` are empty
    when None.
    """
    writer = _Writer()
    _header(writer, stamp_ns, frame_id)
    writer.strings(list(names))
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    samples, n = positions.shape
    fields = [positions, np.ascontiguousarray(velocities, dtype=np.float64)]
    fields.append(None if accelerations is None
                  else np.ascontiguousarray(accelerations, dtype=np.float64))
    fields.append(None if effort is None else np.ascontiguousarray(effort, dtype=np.float64))
    writer.u32(samples)
    counts = [0 if field is None else n for field in fields]
    base = writer.size  # body offset of point 0
    if samples == 0:
        return writer.data()
    # A point's layout depends only on its start (body offset) modulo 8, 0 or 4: place
    # every point, then write each field of all points at once with numpy.
    layouts = {phase: _point_layout(phase, counts) for phase in (0, 4)}
    starts, pos = _point_starts(base, samples, layouts)
    raw = np.zeros(pos - base, dtype=np.uint8)
    phase0 = (starts % 8) == 0
    local = starts - base
    for index, field in enumerate(fields):
        count_at = local + np.where(phase0, layouts[0][1][index][0], layouts[4][1][index][0])
        raw[count_at[:, None] + np.arange(4)] = np.frombuffer(_U32.pack(counts[index]),
                                                              dtype=np.uint8)
        if counts[index]:
            values_at = local + np.where(phase0, layouts[0][1][index][1],
                                         layouts[4][1][index][1])
            raw[values_at[:, None] + np.arange(8 * n)] = \
                field.astype('<f8', copy=False).view(np.uint8).reshape(samples, 8 * n)
    offsets = np.arange(samples, dtype=np.int64) * dt_ns
    time_at = local + np.where(phase0, layouts[0][2], layouts[4][2])
    pair = np.empty((samples, 2), dtype='<u4')
    pair[:, 0] = (offsets // NS_PER_S).astype('<i4').view('<u4')
    pair[:, 1] = offsets % NS_PER_S
    raw[time_at[:, None] + np.arange(8)] = pair.view(np.uint8).reshape(samples, 8)
    writer.raw(raw.tobytes())
    return writer.data()


class _Reader:
    """Read CDR fields from bytes (offsets relative to the body)."""

    def __init__(self, data):
        if len(data) < 4 or data[:2] != HEADER[:2]:
            raise CdrError('not little-endian plain CDR')
        self.data = data
        self.pos = 4

    def align(self, align):
        self.pos += _pad(self.pos - 4, align)

    def u32(self):
        self.align(4)
        value, = _U32.unpack_from(self.data, self.pos)
        self.pos += 4
        return value

    def stamp(self):
        self.align(4)
        sec, nanosec = _STAMP.unpack_from(self.data, self.pos)
        self.pos += 8
        return sec * NS_PER_S + nanosec

    def string(self):
        size = self.u32()
        if size < 1 or self.pos + size > len(self.data):
            raise CdrError('bad string')
        text = self.data[self.pos:self.pos + size - 1].decode()
        self.pos += size
        return text

    def strings(self):
        return [self.string() for _ in range(self.u32())]

    def doubles_at(self):
        """Return (count, body offset of the first value) and skip the doubles."""
        count = self.u32()
        if count:
            self.align(8)
        where = self.pos
        self.pos += 8 * count
        if self.pos > len(self.data):
            raise CdrError('truncated sequence')
        return count, where


_FIELDS = ('positions', 'velocities', 'accelerations', 'effort')


def _point_starts(base, count, layouts):
    """
    Return (body offsets of ``count`` points from ``base``, body offset after the last).

    A point at phase p (its offset modulo 8: 0 or 4) has the size of
    ``layouts[p]``, so the phases repeat after point 1 with a period of 1 or 2.
    """
    sizes = {phase: layouts[phase][0] for phase in (0, 4)}
    phases = [base % 8]
    for _ in range(min(count, 3) - 1):
        phases.append((phases[-1] + sizes[phases[-1]]) % 8)
    size = np.empty(count, dtype=np.int64)
    if count:
        size[0] = sizes[phases[0]]
    if count > 1:
        size[1::2] = sizes[phases[1]]
        if count > 2:
            size[2::2] = sizes[phases[2]]
    ends = base + np.cumsum(size)
    starts = np.empty(count, dtype=np.int64)
    if count:
        starts[0] = base
        starts[1:] = ends[:-1]
    return starts, int(ends[-1]) if count else base


def _point_layout(phase, counts):
    """Return (size, [(count offset, values offset)], time offset) of a point at a phase."""
    size = phase
    fields = []
    for count in counts:
        size += _pad(size, 4)
        where = size
        size += 4
        if count:
            size += _pad(size, 8)
        fields.append((where - phase, size - phase))
        size += 8 * count
    size += _pad(size, 4)
    return size + 8 - phase, fields, size - phase


def _decode(data):
    """Return (stamp, names, count, {field: (width, body offsets)}, times) of a trajectory."""
    try:
        reader = _Reader(data)
        stamp = reader.stamp()
        reader.string()
        names = reader.strings()
        count = reader.u32()
        first = reader.pos
        counts = [reader.doubles_at()[0] for _ in _FIELDS] if count else [0] * 4
    except (struct.error, UnicodeDecodeError) as error:
        raise CdrError(f'bad JointTrajectory: {error}') from None
    layouts = {phase: _point_layout(phase, counts) for phase in (0, 4)}
    # Every point with point 0's counts: the layout repeats.
    starts, pos = _point_starts(first - 4, count, layouts)
    phases = starts % 8
    starts += 4
    pos += 4
    if pos > len(data):
        raise CdrError(f'bad JointTrajectory: {count} points need {pos} bytes, '
                       f'got {len(data)}')
    raw = np.frombuffer(data, dtype=np.uint8)
    fields = {}
    for index, name in enumerate(_FIELDS):
        count_at = starts + np.where(phases == 0, layouts[0][1][index][0],
                                     layouts[4][1][index][0])
        found = raw[count_at[:, None] + np.arange(4)].view('<u4').ravel()
        if count and not np.all(found == counts[index]):
            raise CdrError(f'bad JointTrajectory: the points differ in their {name} count')
        values_at = starts + np.where(phases == 0, layouts[0][1][index][1],
                                      layouts[4][1][index][1])
        fields[name] = (counts[index], values_at)
    time_at = starts + np.where(phases == 0, layouts[0][2], layouts[4][2])
    pair = raw[time_at[:, None] + np.arange(8)].view('<i4').reshape(count, 2).astype(np.int64)
    times = pair[:, 0] * NS_PER_S + (pair[:, 1] & 0xFFFFFFFF)
    return stamp, names, count, fields, times, raw


def trajectory_summary(data):
    """
    Return (stamp_ns, joint names, points, last time_from_start ns) of a JointTrajectory.

    Raises
    ------
    CdrError
        If the bytes do not hold a JointTrajectory whose points all have the
        sizes of point 0.

    """
    stamp, names, count, _, times, _ = _decode(data)
    return stamp, names, count, int(times[-1]) if count else 0


def trajectory_arrays(data, fields=_FIELDS):
    """
    Decode a JointTrajectory into (stamp_ns, names, {field: array}, time_from_start ns).

    Each array has one row per point; points whose sizes differ from point 0's
    raise CdrError.
    """
    stamp, names, count, where, times, raw = _decode(data)
    arrays = {}
    for name in fields:
        n, offsets = where[name]
        if n == 0 or count == 0:
            arrays[name] = np.empty((count, n))
            continue
        index = offsets[:, None] + np.arange(8 * n)[None, :]
        arrays[name] = raw[index].view('<f8').reshape(count, n).copy()
    return stamp, names, arrays, times

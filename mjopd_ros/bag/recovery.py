"""Recovery of an interrupted recording (no ``metadata.yaml``, MCAP cut after a chunk)."""

import os
from pathlib import Path
import shutil
import struct

from mjopd_ros.bag.codec import typestore
from mjopd_ros.bag.layout import BAG_VERSION, BagError, LAYOUT, ROS_DISTRO, RUN_TOPICS
from mjopd_ros.bag.reader import BagReader
from rosbags.rosbag2 import ReaderError, StoragePlugin, Writer
from rosbags.rosbag2 import storage_mcap
from rosbags.rosbag2.metadata import dump_qos_v9

MCAP_MAGIC = b'\x89MCAP0\r\n'


def _write_metadata(path, file_name, topics, start, end, custom):
    """
    Write ``metadata.yaml`` (version 9, MCAP) the way :class:`BagRecorder` does.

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
        'ros_distro': ROS_DISTRO,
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

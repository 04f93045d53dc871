"""
Rewrite a killed recording (a truncated ``NAME.mcap.part``) as a complete MCAP file.

``recover(src, dst=None)`` reads ``src`` front to back with mcap's
``NonSeekingReader``, up to the last record that is whole (the recorder ends a
chunk at every flush, so that is everything up to its last flush), and writes
its schemas, channels, messages (same log and publish times, same sequence
numbers) and metadata records to ``dst`` with a summary, chunk and message
indexes and a Statistics record, so rosbags, rerun, ros2 bag and the mcap
seeking reader open it. A complete ``src`` is copied the same way.

``dst`` defaults to ``src`` without ``.part`` (``run.mcap.part`` ->
``run.mcap``), else ``NAME.recovered.mcap``; an existing ``dst`` is not
overwritten unless ``overwrite=True``. The result is written as
``dst + '.recovering'`` and renamed when complete. A metadata record
``drivetrain_sim.recovery`` says where it came from and where the source ended.

Returns ``{'messages': N, 'topics': {topic: N}, 'metadata': [record names],
'dst': path, 'complete': bool, 'end': text}``: ``complete`` says whether
``src`` was a finished file; ``end`` is ``'footer'`` or why reading stopped
(the truncated end: ``'EndOfFile'``, ...). Channels that had no message
before the cut are not carried over (in the file they live inside the chunk
of their first message). Raises ValueError when ``src`` is not MCAP at all,
FileExistsError for an existing ``dst``, OSError for I/O errors.
"""

import errno
import os

from mcap.exceptions import InvalidMagic
from mcap.reader import NonSeekingReader
from mcap.records import Footer, Header, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, LIBRARY_IDENTIFIER, Writer

#: Metadata record the recovered file gets.
RECOVERY_METADATA = 'drivetrain_sim.recovery'

_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}


def default_destination(src):
    """Return where recover() writes by default (see the module docstring)."""
    src = os.fspath(src)
    if src.endswith('.mcap.part'):
        return src[:-len('.part')]
    if src.endswith('.mcap'):
        return src[:-len('.mcap')] + '.recovered.mcap'
    return src + '.recovered.mcap'


def _reason(error):
    text = str(error)
    return type(error).__name__ + (f': {text}' if text else '')


def _header_and_metadata(src):
    """Return (Header, [Metadata], complete) from a pass that skips chunk contents."""
    header, metadata, complete = None, [], False
    with open(src, 'rb') as file:
        records = StreamReader(file, emit_chunks=True).records
        try:
            for record in records:
                if isinstance(record, Header):
                    header = record
                elif isinstance(record, Metadata):
                    metadata.append(record)
                elif isinstance(record, Footer):
                    complete = True
        except InvalidMagic as error:
            raise ValueError(f'{src}: not an MCAP file ({error})') from None
        except Exception:  # noqa: B902 - the truncated end, whatever it cut
            pass
    if header is None:
        raise ValueError(f'{src}: no MCAP header (empty or cut before its first record)')
    return header, metadata, complete


def _messages(src):
    """Yield (schema, channel, message) up to the last whole record; return the end reason."""
    with open(src, 'rb') as file:
        iterator = NonSeekingReader(file).iter_messages(log_time_order=False)
        while True:
            try:
                item = next(iterator)
            except StopIteration:
                return 'footer'
            except Exception as error:  # noqa: B902 - the truncated end
                return _reason(error)
            yield item


def readable_messages(src):
    """Return how many messages of ``src`` are whole: what recover() would write."""
    count = 0
    for _ in _messages(src):
        count += 1
    return count


def _copy(src, stream, header, metadata, compression, chunk_size):
    """Write the readable records of ``src`` to ``stream``; return (writer, count, topics, end)."""
    topics, schema_ids, channel_ids = {}, {}, {}
    count = 0
    writer = Writer(stream, chunk_size=chunk_size, compression=_COMPRESSION[compression])
    writer.start(profile=header.profile,
                 library=f'{header.library}; recovered by drivetrain_sim, {LIBRARY_IDENTIFIER}')
    for record in metadata:
        writer.add_metadata(record.name, dict(record.metadata))
    messages = _messages(src)
    while True:
        try:
            schema, channel, message = next(messages)
        except StopIteration as stop:
            end = stop.value
            break
        if channel.id not in channel_ids:
            schema_id = 0
            if schema is not None:
                if schema.id not in schema_ids:
                    schema_ids[schema.id] = writer.register_schema(
                        schema.name, schema.encoding, schema.data)
                schema_id = schema_ids[schema.id]
            channel_ids[channel.id] = writer.register_channel(
                channel.topic, channel.message_encoding, schema_id, dict(channel.metadata))
            topics.setdefault(channel.topic, 0)
        writer.add_message(channel_ids[channel.id], message.log_time, message.data,
                           message.publish_time, sequence=message.sequence)
        topics[channel.topic] += 1
        count += 1
    return writer, count, topics, end


def recover(src, dst=None, overwrite=False, compression='zstd', chunk_size=1024 * 1024):
    """
    Write the readable part of ``src`` to a complete MCAP file ``dst``.

    See the module docstring for defaults, the result dict and errors.
    """
    src = os.fspath(src)
    dst = default_destination(src) if dst is None else os.fspath(dst)
    if os.path.abspath(dst) == os.path.abspath(src):
        raise ValueError(f'{src}: recover into another file, not onto itself')
    if not overwrite and os.path.lexists(dst):
        raise FileExistsError(errno.EEXIST, 'File exists', dst)
    if compression not in _COMPRESSION:
        raise ValueError(f'compression {compression!r}: use one of zstd, lz4, none')
    header, metadata, complete = _header_and_metadata(src)
    temporary = dst + '.recovering'
    try:
        with open(temporary, 'wb') as stream:
            writer, count, topics, end = _copy(src, stream, header, metadata, compression,
                                               chunk_size)
            writer.add_metadata(RECOVERY_METADATA, {
                'source': src, 'messages': str(count), 'end': end,
                'source_complete': 'true' if complete else 'false'})
            writer.finish()
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, dst)
    except BaseException:
        if os.path.lexists(temporary):
            os.remove(temporary)
        raise
    return {'messages': count, 'topics': topics,
            'metadata': [record.name for record in metadata], 'dst': dst,
            'complete': complete, 'end': end}

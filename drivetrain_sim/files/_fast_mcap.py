"""
The mcap package's Writer with a message path that keeps up with 1 kHz × 6 topics.

mcap.writer.Writer builds a Message record object per message and writes it
field by field (6.2 µs a message, measured here): a whole drive at 1 kHz on
six topics spends 37 ms of every simulated second there, and a fast-mode
node's recorder thread more than its loop. FastWriter keeps everything of
Writer (header, schemas, channels, metadata, chunk compression, chunk and
message indexes, statistics, summary, footer: the file is Writer's) but
replaces the chunk builder: a message is one struct.pack into a bytearray
and two list appends (about 1 µs), and add_block() writes n rows of several
channels' messages (a drive's 1-kHz outputs) with numpy, interleaved row by
row in log-time order as a node would have written them.

It relies on two internals of mcap 1.6.0 (pinned in requirements.txt): the
Writer's private chunk builder and statistics attributes, and the calls it
makes on its chunk builder (add_schema, add_channel, count, end, reset,
num_messages, message_start_time, message_end_time, message_indices);
test/files/test_output_encoding.py reads the files back with mcap's reader, rosbags and
`rerun mcap check`. No ROS imports.
"""

import struct
import threading

import mcap.writer as _mcap_writer
import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.writer import Writer

#: zstd level of the chunks. mcap's Writer calls zstandard.compress (level 3, a new
#: context a chunk); level 1 with a kept context a thread compresses a drive's chunks
#: in 2.2 ms a MiB against 3.7 (measured here), for files about 4 % larger: at 1 kHz
#: the chunks' compression is most of what a recorder thread does.
ZSTD_LEVEL = 1


class _Zstd:
    """What mcap.writer calls as `zstandard.compress`: ZSTD_LEVEL, a compressor a thread."""

    _local = threading.local()
    module = None           # the zstandard package

    @classmethod
    def compress(cls, data):
        """Return data compressed as one zstd frame (what zstandard.compress returns)."""
        compressor = getattr(cls._local, 'compressor', None)
        if compressor is None:
            compressor = cls._local.compressor = cls.module.ZstdCompressor(level=ZSTD_LEVEL)
        return compressor.compress(data)


if hasattr(getattr(_mcap_writer, 'zstandard', None), 'ZstdCompressor'):
    # Every mcap Writer of the process: the files are the same format, read by any reader.
    _Zstd.module = _mcap_writer.zstandard
    _mcap_writer.zstandard = _Zstd

#: opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_HEAD_DTYPE = np.dtype([('opcode', 'u1'), ('length', '<u8'), ('channel', '<u2'),
                        ('sequence', '<u4'), ('log_time', '<u8'), ('publish_time', '<u8')])
assert _HEAD_DTYPE.itemsize == _MESSAGE_HEAD.size == 31


class _Index:
    """The MessageIndex of one channel in one chunk: (log time, offset) pairs."""

    def __init__(self, channel_id):
        self.channel_id = channel_id
        self.times = []
        self.offsets = []
        self.blocks = []             # (times array, offsets array) of add_block
        self.count = 0               # messages added one at a time

    def write(self, stream):
        pairs = [np.column_stack([np.asarray(self.times, np.uint64),
                                  np.asarray(self.offsets, np.uint64)])]
        pairs += [np.column_stack([t, o]) for t, o in self.blocks]
        data = np.concatenate(pairs).astype('<u8')
        # Readers want the entries of a channel in the order the chunk holds them.
        data = data[np.argsort(data[:, 1], kind='stable')]
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(data.size * 8)
        stream.write(data.tobytes())
        stream.finish_record()


class _ChunkBuilder:
    """What Writer asks of its chunk builder, over one bytearray."""

    def __init__(self, statistics):
        self._statistics = statistics
        self._buffer = bytearray()
        self.message_indices = {}
        self.num_messages = 0
        self.message_start_time = 0
        self.message_end_time = 0
        self._counts = {}

    @property
    def count(self):
        return len(self._buffer)

    def add_schema(self, schema):
        self._record(schema)

    def add_channel(self, channel):
        self._record(channel)

    def _record(self, record):
        builder = RecordBuilder()
        record.write(builder)
        self._buffer += builder.end()

    def add_message(self, message):
        """Writer's own path (not used by FastWriter): one mcap Message record."""
        self.message(message.channel_id, message.log_time, message.data, message.publish_time,
                     message.sequence)

    def message(self, channel_id, log_time, data, publish_time, sequence):
        index = self.message_indices.get(channel_id)
        if index is None:
            index = self.message_indices[channel_id] = _Index(channel_id)
        buffer = self._buffer
        index.times.append(log_time)
        index.offsets.append(len(buffer))
        buffer += _MESSAGE_HEAD.pack(5, 22 + len(data), channel_id, sequence, log_time,
                                     publish_time)
        buffer += data
        # _note(), inlined: this runs for every message.
        if self.num_messages:
            if log_time > self.message_end_time:
                self.message_end_time = log_time
            elif log_time < self.message_start_time:
                self.message_start_time = log_time
        else:
            self.message_start_time = self.message_end_time = log_time
        self.num_messages += 1
        index.count += 1

    def block(self, channel_ids, log_times, publish_times, datas, sequences):
        """Rows of messages: row r holds channel_ids[i]'s datas[i][r] for each i."""
        rows = len(log_times)
        parts, widths = [], []
        for i, (channel_id, data) in enumerate(zip(channel_ids, datas)):
            head = np.empty(rows, dtype=_HEAD_DTYPE)
            head['opcode'] = 5
            head['length'] = 22 + data.shape[1]
            head['channel'] = channel_id
            head['sequence'] = sequences[:, i]
            head['log_time'] = log_times
            head['publish_time'] = publish_times
            parts += [head.view(np.uint8).reshape(rows, 31), data]
            widths.append(31 + data.shape[1])
        start = len(self._buffer)
        width = sum(widths)
        self._buffer += np.concatenate(parts, axis=1).tobytes()
        at = start
        for channel_id, w in zip(channel_ids, widths):
            index = self.message_indices.get(channel_id)
            if index is None:
                index = self.message_indices[channel_id] = _Index(channel_id)
            index.blocks.append((np.asarray(log_times, np.uint64),
                                 at + width * np.arange(rows, dtype=np.uint64)))
            at += w
            self._note(channel_id, rows, int(np.min(log_times)), int(np.max(log_times)))

    def _note(self, channel_id, count, first, last):
        if self.num_messages == 0:
            self.message_start_time, self.message_end_time = first, last
        else:
            self.message_start_time = min(self.message_start_time, first)
            self.message_end_time = max(self.message_end_time, last)
        self.num_messages += count
        self._counts[channel_id] = self._counts.get(channel_id, 0) + count

    def end(self):
        """Return the chunk's records; fold its counts into the file's statistics."""
        stats = self._statistics
        for index in self.message_indices.values():
            self._counts[index.channel_id] = self._counts.get(index.channel_id, 0) + index.count
            index.count = 0
        if self.num_messages:
            if stats.message_count == 0:
                stats.message_start_time = self.message_start_time
            else:
                stats.message_start_time = min(stats.message_start_time,
                                               self.message_start_time)
            stats.message_end_time = max(stats.message_end_time, self.message_end_time)
            stats.message_count += self.num_messages
            for channel_id, count in self._counts.items():
                stats.channel_message_counts[channel_id] += count
        data = bytes(self._buffer)
        self._buffer.clear()
        return data

    def reset(self):
        self.message_indices = {}
        self.num_messages = 0
        self.message_start_time = 0
        self.message_end_time = 0
        self._counts = {}
        self._buffer.clear()


class FastWriter(Writer):
    """mcap.writer.Writer (chunked) with add_message at ~1 µs and add_block for rows."""

    def __init__(self, output, chunk_size=1024 * 1024, **kwargs):
        """Open as Writer does (use_chunking is always on), with the fast chunk builder."""
        kwargs['use_chunking'] = True
        super().__init__(output, chunk_size=chunk_size, **kwargs)
        self._builder = _ChunkBuilder(self._Writer__statistics)
        self._Writer__chunk_builder = self._builder
        self._limit = int(chunk_size)

    def add_message(self, channel_id, log_time, data, publish_time, sequence=0):
        """Add one message to the chunk in progress (see Writer.add_message)."""
        self._builder.message(channel_id, log_time, data, publish_time, sequence)
        if len(self._builder._buffer) > self._limit:
            self._Writer__finalize_chunk()

    def add_block(self, channel_ids, log_times, publish_times, datas, sequences):
        """
        Add rows of messages, row by row in the file.

        Row r has datas[i][r] (a row of a (rows, size_i) uint8 array) on
        channel_ids[i] at log_times[r], publish_times[r], with sequences[r, i].
        Chunks stay near chunk_size: the rows are cut where a chunk fills.
        """
        log_times = np.asarray(log_times, dtype=np.uint64)
        publish_times = np.asarray(publish_times, dtype=np.uint64)
        sequences = np.asarray(sequences, dtype=np.uint32).reshape(len(log_times), -1)
        width = sum(31 + d.shape[1] for d in datas)
        rows_per_chunk = max(1, self._limit // width)
        start = 0
        while start < len(log_times):
            room = max(1, (self._limit - len(self._builder._buffer)) // width)
            stop = min(len(log_times), start + min(room, rows_per_chunk))
            self._builder.block(channel_ids, log_times[start:stop],
                                publish_times[start:stop], [d[start:stop] for d in datas],
                                sequences[start:stop])
            if len(self._builder._buffer) >= self._limit:
                self._Writer__finalize_chunk()
            start = stop

"""
Record a run to MCAP as rosbag2 writes it, from a real-time loop, on a thread of its own.

Use::

    rec = Recorder(path, parameters={'absorber.inertia': 0.005, ...},
                   flush_period=1.0, queue_size=20000, compression='zstd')
    rec.add_topic('/ns/drivetrain/joint_states', 'sensor_msgs/msg/JointState', qos=OUTPUT_QOS)
    rec.write('/ns/drivetrain/joint_states', msg, log_time_ns)   # from the loop
    rec.parameter_change({'absorber.inertia': 0.006}, time_ns)
    rec.status()   # {'state': 'recording', 'path': ..., 'written': N, 'dropped': N, ...}
    rec.close()    # drains the queue, finishes the file, NAME.mcap.part -> NAME.mcap

The caller's side
-----------------
- ``write(topic, msg, log_time_ns=None, publish_time_ns=None)`` is O(1): it
  appends to a bounded queue and returns True; it never blocks and never
  raises. It returns False and counts a drop when the queue is full, the
  topic was never added, or the recorder is not recording (after an error or
  close). ``msg`` is a ROS message object (serialized later, on the writer
  thread, with ``rclpy.serialization.serialize_message``: do not modify it
  after handing it over) or CDR ``bytes`` (written as they are).
  ``log_time_ns`` defaults to ``time.time_ns()``; ``publish_time_ns`` to
  ``log_time_ns``. Several threads may call write() (input callbacks and the
  loop); the bound then holds to within one message per thread.
- ``add_topic(topic, type_name, qos=None)`` declares a channel (before or
  while recording). ``type_name`` is ``pkg/msg/Type``; ``qos`` is an
  ``rclpy.qos.QoSProfile``, a list of them, or None. Raises ValueError when
  the type has no installed ``.msg`` (a setup error, never from the loop).
- ``parameter_change(changes, time_ns)`` records ``{name: value}`` as one
  ``rcl_interfaces/msg/ParameterEvent`` (``changed_parameters``, ``stamp`` =
  ``time_ns``, ``node`` = the ``node_name`` given) on
  ``NODE_NAME/parameter_changes`` (``/rig1/drivetrain_sim/parameter_changes``
  under a namespace; ``/drivetrain_sim/parameter_changes`` without one).
  These bypass the queue bound (they are rare and the file must say what
  was simulated), but not an error state.
- ``status()`` returns a dict: ``state`` ('recording', 'error' or 'closed'),
  ``path`` (the final NAME.mcap), ``file`` (where the bytes are now: the
  ``.part`` while recording), ``written`` (messages handed to the MCAP
  writer; after an error, those the file holds: what ``recover`` reads
  back from it), ``flushed`` (messages
  safely in the file: readable after a SIGKILL), ``dropped``, ``queue``
  (waiting now), ``error`` (None, or text naming the path and the OS error).
- ``close(timeout=None)`` drains the queue, writes the summary and renames
  NAME.mcap.part to NAME.mcap; it returns ``status()``. It is idempotent; a
  ``with Recorder(...) as rec:`` block closes on exit. Call it once the loop
  no longer writes (a write() racing close() may be counted as dropped).

The file
--------
What rosbag2's MCAP storage plugin writes: profile ``ros2``; one schema per
message type, named ``pkg/msg/Type``, encoding ``ros2msg``, data = the full
definition with dependencies (msg_definitions.message_definition); message
encoding ``cdr``; channel metadata ``offered_qos_profiles`` (rosbag2's YAML of
the QoS given, ``""`` without one) and ``topic_type_hash`` (RIHS01, from the
installed type description); a Statistics record and the summary indexes;
chunks of ``chunk_size`` bytes (default 1 MiB) compressed with zstd (or
``'lz4'``, ``'none'``); per-channel sequence numbers 1, 2, ... Each message is
its exact CDR bytes: ``serialize_message`` returns the RMW's size estimate,
which after an empty sequence runs up to 16 bytes past the message (whatever
was in memory there; DDS never sends it, strict readers such as rosbags
refuse it), so the writer cuts it where the message ends (cdr_length).
Besides, for drivetrain_sim's own tools:

- a metadata record ``drivetrain_sim.parameters`` at the start, values
  ``{name: json.dumps(value)}``: the parameters the run started with;
- the topic ``NODE_NAME/parameter_changes`` (see above);
- a metadata record ``drivetrain_sim.recording`` at a clean close:
  ``written`` and ``dropped`` (JSON numbers).

``read_parameters(path)`` returns both: ``(initial dict, [(time_ns, changes), ...])``.

Durability
----------
Every ``flush_period`` seconds (default 1 s) the writer thread ends the open
chunk (``mcap.writer.Writer.flush``, public in mcap 1.6) and flushes the file
to the OS, so after a SIGKILL everything up to the last flush is readable
with ``mcap.reader.NonSeekingReader`` and ``recover.recover`` rewrites it as a
complete file. ``fsync=True`` also fsyncs at each flush (power loss); close
always fsyncs before the rename.

Paths
-----
- ``path=None``: ``default_path()``, i.e. ``$ROS_HOME/drivetrain_sim/run-YYYYmmdd-HHMMSS.mcap``
  (``$ROS_HOME`` defaults to ``~/.ros``), local time, the directory created; a
  name taken (two nodes started in the same second) gets ``-1``, ``-2``, ...
- An explicit path ending in ``.mcap`` is written as ``path + '.part'``; the
  directory is created. An existing NAME.mcap or NAME.mcap.part is not
  overwritten (state 'error', ``File exists``) unless ``overwrite=True``.
- An existing non-regular file (``/dev/full``, a FIFO) is written in place,
  with no ``.part`` and no rename.

Errors
------
Nothing here raises into the caller once constructed, and the constructor
does not raise for an OS error either: a path that cannot be created or
written (a missing directory that cannot be created, a path under a regular
file, a read-only file system, a full disk) puts the recorder in state
'error', ``status()['error']`` = ``'<path>: <OS error text> [<ERRNO>]'``, and
every later write() is dropped and counted. Messages already queued when the
error happens, and those written but not in the file (lost with it: the
failed file is read back to count what it holds), are counted as dropped
too: written + dropped always equals the number of messages offered
(write() calls plus parameter changes), and after an error ``written`` is
what the file holds. The ``.part`` is left in place
for ``recover``. A message the writer cannot serialize (the wrong object)
is dropped and counted; the recording goes on.
"""

import collections
import datetime
import errno
import json
import os
import stat
import threading
import time

import numpy as np
from mcap.writer import CompressionType, LIBRARY_IDENTIFIER
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events, QoSProfile
from rclpy.serialization import serialize_message

from ..core import parameters as P
from ..core.errors import os_error_line
from ..files.cdr import cdr_length
from ..files.recording import PARAMETERS_METADATA, read_records, RECORDING_METADATA, \
    start_values
from ..files._fast_mcap import FastWriter
from ..files.msg_definitions import DefinitionNotFoundError, message_definition, topic_type_hash

#: Topic of the timestamped parameter changes (rcl_interfaces/msg/ParameterEvent).
PARAMETER_TOPIC = '/drivetrain_sim/parameter_changes'


def parameter_topic(node_name=''):
    """Return the parameter-change topic of a node's recording: under its own name."""
    name = str(node_name or '')
    return name.rstrip('/') + '/parameter_changes' if name.startswith('/') else PARAMETER_TOPIC


PARAMETER_TYPE = 'rcl_interfaces/msg/ParameterEvent'

RECORDING, ERROR, CLOSED = 'recording', 'error', 'closed'

COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               'none': CompressionType.NONE, '': CompressionType.NONE,
               None: CompressionType.NONE}

#: rmw's infinite duration {sec, nsec}: what an RMW reports for an unset (0) duration.
_INFINITE_DURATION = (9223372036, 854775807)
#: Longest the writer thread sleeps when the queue is empty, s.
_POLL = 0.02
#: Items the writer handles before it lets other threads have the GIL.
_BATCH = 32
#: Rows of a block gathered before they go to the file (see Recorder._hold_block).
_BLOCK_ROWS = 1024


def ros_home():
    """Return ``$ROS_HOME``, or ``~/.ros`` when it is not set (as ROS 2 does)."""
    return os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')


def default_path(directory=None, now=None):
    """
    Return a new run file name: ``DIRECTORY/run-YYYYmmdd-HHMMSS.mcap`` (local time).

    ``directory`` defaults to ``$ROS_HOME/drivetrain_sim`` (``~/.ros/drivetrain_sim``)
    and is created; raises OSError when it cannot be.
    """
    directory = os.path.join(ros_home(), 'drivetrain_sim') if directory is None else directory
    _make_directory(directory)
    now = datetime.datetime.now() if now is None else now
    return os.path.join(str(directory), now.strftime('run-%Y%m%d-%H%M%S') + '.mcap')


def _duration_yaml(name, duration):
    nanoseconds = duration.nanoseconds
    sec, nsec = (_INFINITE_DURATION if nanoseconds == 0
                 else (nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000))
    return [f'  {name}:', f'    sec: {sec}', f'    nsec: {nsec}']


def qos_yaml(qos):
    """
    Return ``offered_qos_profiles`` as rosbag2 (Jazzy and later) writes it.

    A YAML sequence of profiles with the policies as words (``keep_last``,
    ``reliable``, ...), durations as ``{sec, nsec}`` (an unset duration as the
    RMW's infinite one, as an endpoint reports it); ``""`` for None.
    """
    if qos is None:
        return ''
    profiles = [qos] if isinstance(qos, QoSProfile) else list(qos)
    lines = []
    for profile in profiles:
        lines += [f'- history: {profile.history.short_key}',
                  f'  depth: {profile.depth}',
                  f'  reliability: {profile.reliability.short_key}',
                  f'  durability: {profile.durability.short_key}']
        lines += _duration_yaml('deadline', profile.deadline)
        lines += _duration_yaml('lifespan', profile.lifespan)
        lines.append(f'  liveliness: {profile.liveliness.short_key}')
        lines += _duration_yaml('liveliness_lease_duration', profile.liveliness_lease_duration)
        lines.append('  avoid_ros_namespace_conventions: '
                     f'{str(bool(profile.avoid_ros_namespace_conventions)).lower()}')
    return '\n'.join(lines)


def _plain(value):
    """Return a value as plain Python (numpy scalars and arrays, tuples -> lists)."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def parameter_json(value):
    """Return the JSON text a parameter value is stored as in the metadata record."""
    return json.dumps(_plain(value), default=str)


def parameter_msg(name, value):
    """Return an rcl_interfaces/msg/Parameter for a Python value (str() if unsupported)."""
    value = _plain(value)
    if isinstance(value, (bytes, bytearray)):
        value = [bytes([b]) for b in value]
    try:
        return Parameter(name, value=value).to_parameter_msg()
    except (TypeError, ValueError):
        return Parameter(name, value=str(value)).to_parameter_msg()


def parameter_event(changes, time_ns, node=''):
    """Return an rcl_interfaces/msg/ParameterEvent carrying ``changes`` as changed_parameters."""
    event = ParameterEvent()
    event.stamp.sec = int(time_ns) // 1_000_000_000
    event.stamp.nanosec = int(time_ns) % 1_000_000_000
    event.node = node
    event.changed_parameters = [parameter_msg(n, v) for n, v in changes.items()]
    return event


def _make_directory(directory):
    """Create a directory and its parents; an OSError names the path that failed."""
    try:
        os.makedirs(directory, exist_ok=True)
    except FileExistsError:
        # A regular file where a directory should be: say so, not 'File exists'.
        head = directory
        while head and not os.path.lexists(head):
            head = os.path.dirname(head)
        raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), head) from None
    except OSError as error:
        if error.filename is None:
            error.filename = directory
        raise


class Recorder:
    """
    An MCAP recording of one run, written on the recorder's own thread.

    ``path``: NAME.mcap (None: default_path()); ``parameters``: the run's
    ``{name: value}`` for the metadata record; ``flush_period``: seconds
    between flushes; ``queue_size``: messages waiting at most before write()
    drops; ``compression``: 'zstd', 'lz4' or 'none'; ``chunk_size``: bytes per
    chunk at most; ``node_name``: the ``node`` of the ParameterEvents;
    ``fsync``: fsync at each flush too; ``overwrite``: replace an existing
    NAME.mcap; ``blocking``: write() waits for room instead of dropping (for
    offline writers, which can outrun the disk; never in a real-time loop).
    See the module docstring for the whole API and the file.
    """

    def __init__(self, path=None, parameters=None, flush_period=1.0, queue_size=20000,
                 compression='zstd', chunk_size=1024 * 1024, node_name='', fsync=False,
                 overwrite=False, blocking=False):
        self._blocking = bool(blocking)
        self._flush_period = float(flush_period)
        self._queue_size = int(queue_size)
        self._node_name = node_name
        self._fsync = fsync
        self._queue = collections.deque()
        self._wake = threading.Event()
        self._drop_lock = threading.Lock()
        self._topics = {}              # topic -> type, as the caller sees it
        self._channels = {}            # topic -> [channel id, sequence, cdr_length], writer only
        self._schemas = {}             # type -> schema id, writer thread only
        self._state = RECORDING
        self._accepting = True         # write() takes messages: recording and not closing
        self._error = None
        self._closing = False
        self._dropped_caller = 0       # counted under _drop_lock (any caller thread)
        self._dropped_writer = 0       # counted by the writer thread only
        self._written = 0
        self._flushed = 0
        self._stream = None
        self._writer = None
        self._thread = None
        self._in_place = False
        self._keep_part = False        # close(partial=True): finished, left as .part
        self._held = None              # (topics, [log times], [datas]): writer thread only
        self._blocks_in = self._block_messages_in = 0     # write_block's caller only
        self._blocks_out = self._block_messages_out = 0   # the writer thread only
        self.path = None if path is None else os.fspath(path)
        self.part_path = None
        self._file = None              # the file the bytes go to, once it is open
        if compression not in COMPRESSION:
            raise ValueError(f'compression {compression!r}: use one of zstd, lz4, none')
        try:
            self._open(path, overwrite)
            self._writer = FastWriter(self._stream, chunk_size=int(chunk_size),
                                      compression=COMPRESSION[compression])
            self._writer.start(profile='ros2', library=f'drivetrain_sim; {LIBRARY_IDENTIFIER}')
            self._writer.add_metadata(PARAMETERS_METADATA, {
                str(name): parameter_json(value) for name, value in (parameters or {}).items()})
            self._stream.flush()     # a full disk or a dead device says so now
        except OSError as error:
            self._fail(error, self._file or self.path)
        self.parameter_topic = parameter_topic(node_name)
        self.add_topic(self.parameter_topic, PARAMETER_TYPE, qos=qos_profile_parameter_events)
        self._thread = threading.Thread(target=self._run, name='drivetrain_sim recorder',
                                        daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ caller side

    def add_topic(self, topic, type_name, qos=None):
        """
        Declare a channel: ``topic`` of ROS type ``type_name`` (``pkg/msg/Type``).

        Raises ValueError when the type has no installed definition. Adding
        the same topic again with the same type does nothing.
        """
        known = self._topics.get(topic)
        if known is not None:
            if known != type_name:
                raise ValueError(f'{topic} is already recorded as {known}, not {type_name}')
            return
        try:
            definition = message_definition(type_name)
        except (DefinitionNotFoundError, ValueError) as error:
            raise ValueError(f'cannot record {topic}: {error}') from None
        metadata = {'offered_qos_profiles': qos_yaml(qos),
                    'topic_type_hash': topic_type_hash(type_name)}
        self._topics[topic] = type_name
        if self._accepting:
            self._queue.append((None, 'topic', (topic, type_name, definition, metadata,
                                                cdr_length(type_name))))
            self._wake.set()

    def _room(self, topics):
        """Wait for room if blocking; tell whether these topics may be queued now."""
        while self._blocking and self._accepting and self._waiting() >= self._queue_size:
            self._wake.set()
            time.sleep(0.0005)
        return (self._accepting and all(t in self._topics for t in topics)
                and self._waiting() < self._queue_size)

    def write(self, topic, msg, log_time_ns=None, publish_time_ns=None):
        """Queue one message; O(1), never blocks, never raises; False if dropped."""
        try:
            if not self._room((topic,)):
                self._count_drop()
                return False
            if log_time_ns is None:
                log_time_ns = time.time_ns()
            self._queue.append((topic, msg, log_time_ns,
                                log_time_ns if publish_time_ns is None else publish_time_ns))
            return True
        except Exception:  # noqa: B902 - the caller's loop must go on, whatever came in
            self._count_drop()
            return False

    def parameter_change(self, changes, time_ns=None):
        """Record ``{name: value}`` changed at ``time_ns`` (default now); False if dropped."""
        try:
            if not self._accepting:
                self._count_drop()
                return False
            time_ns = time.time_ns() if time_ns is None else int(time_ns)
            self._queue.append((None, 'parameters', (dict(changes), time_ns)))
            return True
        except Exception:  # noqa: B902
            self._count_drop()
            return False

    def write_block(self, topics, log_times_ns, datas):
        """
        Queue rows of messages: row r has datas[i][r] on topics[i] at log_times_ns[r].

        datas: (rows, size) uint8 arrays of CDR messages (cdr_encode.Layout.
        encode_many), a drive's outputs at once: written with one numpy pass
        (FastWriter.add_block). Counts and drops are per message, as write()'s.
        False if dropped (all of it).
        """
        rows = len(log_times_ns)
        try:
            if not self._room(topics):
                self._count_drop(rows * len(topics))
                return False
            self._queue.append((None, 'block', (list(topics), log_times_ns, list(datas))))
            self._blocks_in += 1
            self._block_messages_in += rows * len(topics)
            self._wake.set()
            return True
        except Exception:  # noqa: B902 - the caller's loop must go on, whatever came in
            self._count_drop(rows * len(topics))
            return False

    def status(self):
        """Return the recorder's state and counters (see the module docstring)."""
        return {'state': self._state, 'path': self.path,
                'file': self.path if self._state == CLOSED and not self._keep_part
                else self._file,
                'written': self._written, 'flushed': self._flushed,
                'dropped': self._dropped_caller + self._dropped_writer,
                'queue': self._waiting(), 'error': self._error}

    def close(self, timeout=None, partial=False):
        """
        Drain the queue, finish the file and rename it to its final name.

        Waits at most ``timeout`` seconds (None: as long as it takes) for the
        writer thread; returns status(). Safe to call more than once.
        ``partial``: the run was cut short (Ctrl-C): the file is finished
        (a complete MCAP) but keeps its ``.part`` name, so that a short run
        never stands under the name of a whole one.
        """
        if partial and not self._in_place:
            self._keep_part = True
        self._accepting = False
        self._closing = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                if self._state == RECORDING:
                    self._error = (f'{self._file}: close timed out after {timeout} s; '
                                   'the file stays as it is')
                    self._state = ERROR
            else:
                self._discard_queue()   # whatever came in after the writer stopped
        return self.status()

    def __enter__(self):
        """Return the recorder itself."""
        return self

    def __exit__(self, *exc):
        """Close the recorder."""
        self.close()

    # ------------------------------------------------------------------ internals

    def _waiting(self):
        """
        Messages in the queue: a block counts its rows × topics, not one.

        Each block counter is written by one side only (write_block's caller,
        the writer thread), so no lock is needed for an exact difference.
        """
        blocks = self._blocks_in - self._blocks_out
        messages = self._block_messages_in - self._block_messages_out
        return len(self._queue) - blocks + messages

    def _count_drop(self, count=1):
        with self._drop_lock:
            self._dropped_caller += count

    def _fail(self, error, path):
        self._accepting = False
        if self._state == ERROR:
            return
        self._error = os_error_line(error, path)
        if self._stream is not None:
            try:
                self._stream.close()
            except OSError:
                pass
        # What the file holds is what `recover` gets back from it: the chunks the mcap
        # writer finished by itself (chunk_size) count as well as the flushed ones. The
        # rest was lost with the failed file: count it dropped.
        kept = self._readable_messages()
        kept = self._flushed if kept is None else min(kept, self._written)
        self._dropped_writer += self._written - kept
        self._written = self._flushed = kept
        self._state = ERROR

    def _readable_messages(self):
        """Messages readable in the failed file (as recover reads it), None if unknown."""
        if self._in_place or not self._file or self._writer is None:
            return None
        from ..files.recover import readable_messages
        try:
            return readable_messages(self._file)
        except (OSError, ValueError):
            return None

    def _open(self, path, overwrite):
        if path is None:
            self._open_default()
            return
        self.path = os.fspath(path)
        try:
            mode = os.stat(self.path).st_mode
        except (FileNotFoundError, NotADirectoryError):
            mode = None
        if mode is not None and stat.S_ISDIR(mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), self.path)
        if mode is not None and not stat.S_ISREG(mode):
            self._in_place = True           # /dev/full, a FIFO: no .part, no rename
            self._stream = open(self.path, 'wb')
            self._file = self.path
            return
        self.part_path = self.path + '.part'
        parent = os.path.dirname(os.path.abspath(self.path))
        _make_directory(parent)
        if not overwrite and os.path.lexists(self.path):
            raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), self.path)
        self._stream = open(self.part_path, 'wb' if overwrite else 'xb')
        self._file = self.part_path

    def _open_default(self):
        base = default_path()
        stem = base[:-len('.mcap')]
        for attempt in range(1000):
            self.path = base if attempt == 0 else f'{stem}-{attempt}.mcap'
            self.part_path = self.path + '.part'
            if os.path.lexists(self.path):
                continue
            try:
                self._stream = open(self.part_path, 'xb')
                self._file = self.part_path
                return
            except FileExistsError:
                continue
        raise FileExistsError(errno.EEXIST, 'no free run file name', base)

    def _run(self):
        try:
            self._loop()
        except OSError as error:
            self._fail(error, self._file or self.path)
        except Exception as error:  # noqa: B902 - a bug must not pass silently either
            self._accepting = False
            self._error = f'{self._file or self.path}: recorder failed: {error!r}'
            self._state = ERROR
        finally:
            self._discard_queue()

    def _loop(self):
        next_flush = time.monotonic() + self._flush_period
        queue = self._queue
        pending = False        # written since the last flush
        while self._state == RECORDING:
            handled = 0
            while queue and handled < _BATCH:
                item = queue.popleft()
                self._count_out(item)
                handled += 1
                try:
                    if item[0] is None and item[1] == 'block':
                        self._hold_block(*item[2])
                    else:
                        self._write_held()        # what came first goes first
                        if item[0] is None:
                            self._control(item[1], item[2])
                        else:
                            self._message(*item)
                except OSError:
                    self._dropped_writer += _messages_in(item)   # the ones in hand are lost too
                    raise
                pending = True
                if self._state != RECORDING:
                    return
            now = time.monotonic()
            if now >= next_flush:
                if pending:
                    self._flush()
                    pending = False
                next_flush = now + self._flush_period
            if handled == _BATCH:
                time.sleep(0)  # let the real-time loop have the GIL between batches
                continue
            if self._closing and not queue:
                self._finish()
                return
            if not queue:
                self._wake.wait(min(_POLL, max(0.0, next_flush - now)))
                self._wake.clear()

    def _message(self, topic, msg, log_time_ns, publish_time_ns):
        channel = self._channels.get(topic)
        try:
            if isinstance(msg, (bytes, bytearray, memoryview)):
                data = bytes(msg)
            else:
                data = serialize_message(msg)
                if channel is not None and channel[2] is not None:
                    end = channel[2](data)
                    if end < len(data):
                        data = data[:end]     # the RMW's size estimate ran past the end
            log_time_ns = int(log_time_ns)
            publish_time_ns = int(publish_time_ns)
        except Exception:  # noqa: B902 - a bad message is dropped, the recording goes on
            self._dropped_writer += 1
            return
        if channel is None:
            self._dropped_writer += 1
            return
        channel[1] += 1
        self._writer.add_message(channel[0], log_time_ns, data, publish_time_ns,
                                 sequence=channel[1])
        self._written += 1

    def _control(self, kind, payload):
        if kind == 'topic':
            topic, type_name, definition, metadata, length = payload
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    name=type_name, encoding='ros2msg', data=definition.encode('utf-8'))
                self._schemas[type_name] = schema_id
            channel_id = self._writer.register_channel(
                topic=topic, message_encoding='cdr', schema_id=schema_id, metadata=metadata)
            self._channels[topic] = [channel_id, 0, length]
        elif kind == 'parameters':
            changes, time_ns = payload
            try:
                event = parameter_event(changes, time_ns, self._node_name)
            except Exception:  # noqa: B902
                self._dropped_writer += 1
                return
            self._message(self.parameter_topic, event, time_ns, time_ns)

    def _hold_block(self, topics, log_times, datas):
        """
        Keep a block to write with the next ones of the same topics.

        A fast-mode node hands over 10 rows at a time, where numpy's fixed
        cost a call would be 23 µs a row (measured), so rows are gathered up
        to _BLOCK_ROWS (or until anything else comes, or a flush) and go to
        the file in one add_block.
        """
        held = self._held
        if held is not None and held[0] != topics:
            self._write_held()
            held = None
        if held is None:
            self._held = held = (topics, [], [])
        held[1].append(np.asarray(log_times))
        held[2].append(datas)
        if sum(len(t) for t in held[1]) >= _BLOCK_ROWS:
            self._write_held()

    def _write_held(self):
        held, self._held = self._held, None
        if held is None:
            return
        topics, times, datas = held
        log_times = np.concatenate(times)
        columns = [np.concatenate([d[i] for d in datas]) for i in range(len(topics))]
        rows = len(log_times)
        channels = [self._channels.get(t) for t in topics]
        if any(c is None for c in channels):
            self._dropped_writer += rows * len(topics)
            return
        sequences = np.empty((rows, len(channels)), dtype=np.uint32)
        for i, channel in enumerate(channels):
            sequences[:, i] = channel[1] + 1 + np.arange(rows)
            channel[1] += rows
        try:
            self._writer.add_block([c[0] for c in channels], log_times, log_times, columns,
                                   sequences)
        except OSError:
            self._dropped_writer += rows * len(topics)
            raise
        self._written += rows * len(topics)

    def _flush(self):
        self._write_held()
        self._writer.flush()
        if self._fsync:
            self._sync()
        self._flushed = self._written

    def _sync(self):
        try:
            os.fsync(self._stream.fileno())
        except OSError as error:
            if error.errno not in (errno.EINVAL, errno.EROFS, errno.ENOTSUP):
                raise

    def _finish(self):
        self._write_held()
        self._writer.add_metadata(RECORDING_METADATA, {
            'written': json.dumps(self._written),
            'dropped': json.dumps(self._dropped_caller + self._dropped_writer)})
        self._writer.finish()
        self._stream.flush()
        self._sync()
        self._stream.close()
        self._flushed = self._written
        if not self._in_place and not self._keep_part:
            os.replace(self.part_path, self.path)
        self._state = CLOSED

    def _count_out(self, item):
        if item[0] is None and item[1] == 'block':
            self._blocks_out += 1
            self._block_messages_out += _messages_in(item)

    def _discard_queue(self):
        held, self._held = self._held, None
        if held is not None:
            self._dropped_writer += sum(len(t) for t in held[1]) * len(held[0])
        while self._queue:
            item = self._queue.popleft()
            self._count_out(item)
            self._dropped_writer += _messages_in(item)


def _messages_in(item):
    """Messages a queue item stands for: 1, a block's rows × topics, 0 for a new topic."""
    if item[0] is not None or item[1] == 'parameters':
        return 1
    if item[1] == 'block':
        return len(item[2][1]) * len(item[2][0])
    return 0


def _is_parameter_topic(topic):
    return topic.endswith('/parameter_changes')


def read_parameters(path):
    """
    Return what a recording says was simulated: ``(initial, changes)``.

    ``initial`` is the ``{name: value}`` dict the run started with (the
    ``drivetrain_sim.parameters`` metadata record); ``changes`` is
    ``[(time_ns, {name: value}), ...]`` in time order, from the
    ``.../parameter_changes`` topic (any namespace); a ``run.*`` entry there
    (``run.epoch_ns``, set at a realtime node's first output) updates ``initial``.
    Works on a complete file and on a truncated ``.part`` (up to its last complete
    chunk).
    """
    from rclpy.parameter import parameter_value_to_python
    from rclpy.serialization import deserialize_message
    metadata, messages = read_records(os.fspath(path), _is_parameter_topic)
    initial = start_values(metadata)
    changes = []
    for _, _, message in messages:
        event = deserialize_message(message.data, ParameterEvent)
        values = {}
        for parameter in list(event.new_parameters) + list(event.changed_parameters):
            value = parameter_value_to_python(parameter.value)
            values[parameter.name] = list(value) if hasattr(value, 'typecode') else value
        for parameter in event.deleted_parameters:
            values[parameter.name] = None
        changes.append((message.log_time, P.upgrade(values)))
    changes.sort(key=lambda change: change[0])
    # What describes the run (run.*: a realtime node's epoch, set at its first output) is
    # the run's, not a change of a parameter: it goes to `initial`, the latest winning.
    kept = []
    for time_ns, values in changes:
        initial.update({k: v for k, v in values.items() if k.startswith('run.')})
        values = {k: v for k, v in values.items() if not k.startswith('run.')}
        if values:
            kept.append((time_ns, values))
    return initial, kept

"""
Read a run's topics from an MCAP file into numpy arrays, without ROS.

Decoding is rosbags' (AnyReader: the file's own ros2msg schemas, CDR), so a
recording of this node, ``drivetrain-sim simulate`` or any rosbag2 MCAP with
the same topic names can be read with no ROS installation. Topics are
matched by their suffix, under any namespace (see TOPICS).

Times are seconds from the run's first drivetrain/joint_states header stamp
(simulation time). Float64 topics have no header: their times are their
log times mapped onto the stamp clock through the joint_states messages'
(log time, stamp) pairs, so where a recorder writes log_time = stamp (as
this package's does) they are exact, and otherwise (a wall-clock recorder)
they are as good as the recorder's latency.
"""

from dataclasses import dataclass, field, fields
import json
import errno
import os
from pathlib import Path

import numpy as np

#: Metadata record with the parameters the run started with.
PARAMETERS_METADATA = 'drivetrain_sim.parameters'
#: Metadata record written at a clean close.
RECORDING_METADATA = 'drivetrain_sim.recording'

JOINT_STATES = 'drivetrain/joint_states'
SHAFT_TORQUE = 'drivetrain/shaft_torque'
ABSORBER_TORQUE = 'drivetrain/absorber_torque'
ABSORBER_STATE = 'drivetrain/absorber_state'
VEHICLE_SPEED = 'drivetrain/vehicle_speed'
ENGINE_TORQUE = 'engine/torque'
ENGINE_THROTTLE = 'engine/throttle'
STATE = 'drivetrain/state'
#: The topic suffixes read, with their message types.
TOPICS = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    SHAFT_TORQUE: 'std_msgs/msg/Float64',
    ABSORBER_TORQUE: 'std_msgs/msg/Float64',
    ABSORBER_STATE: 'sensor_msgs/msg/JointState',
    VEHICLE_SPEED: 'std_msgs/msg/Float64',
    ENGINE_TORQUE: 'std_msgs/msg/Float64',
    ENGINE_THROTTLE: 'std_msgs/msg/Float64',
    STATE: 'drivetrain_sim_interfaces/msg/DrivetrainState',
}
JOINTS = ('engine', 'vehicle', 'absorber')


@dataclass(frozen=True)
class Series:
    """Samples of one quantity: time (s from the run's start) and value arrays."""

    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    value: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self):
        """Return the number of samples."""
        return int(self.value.size)


@dataclass(frozen=True)
class Run:
    """
    One run's quantities, each a Series; the names are visualization's sample keys.

    From drivetrain/joint_states: engine_angle, vehicle_angle, absorber_angle
    (rad), engine_speed, vehicle_speed (φ2', the propeller shaft),
    absorber_speed (rad/s), engine_torque (effort of `engine`). shaft_torque
    and absorber_torque come from their own topics (or, without them, from
    the efforts of `vehicle` and `absorber`); absorber_twist and
    absorber_twist_rate from drivetrain/absorber_state (or the angles);
    vehicle_speed_mps from drivetrain/vehicle_speed; torque_input and
    throttle from engine/torque and engine/throttle; mean_torque (Mg in
    effect, N·m), input_age (s, NaN before any input) and input_source
    (DrivetrainState's SOURCE_* number) from drivetrain/state, where the
    recording has it.
    """

    path: str
    namespace: str
    start_ns: int
    topics: dict
    engine_angle: Series = field(default_factory=Series)
    vehicle_angle: Series = field(default_factory=Series)
    absorber_angle: Series = field(default_factory=Series)
    engine_speed: Series = field(default_factory=Series)
    vehicle_speed: Series = field(default_factory=Series)
    absorber_speed: Series = field(default_factory=Series)
    engine_torque: Series = field(default_factory=Series)
    shaft_torque: Series = field(default_factory=Series)
    absorber_torque: Series = field(default_factory=Series)
    absorber_twist: Series = field(default_factory=Series)
    absorber_twist_rate: Series = field(default_factory=Series)
    vehicle_speed_mps: Series = field(default_factory=Series)
    torque_input: Series = field(default_factory=Series)
    throttle: Series = field(default_factory=Series)
    mean_torque: Series = field(default_factory=Series)
    input_age: Series = field(default_factory=Series)
    input_source: Series = field(default_factory=Series)

    def series(self):
        """Return {name: Series} of the quantities that have samples."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.type is Series and len(getattr(self, f.name))}

    @property
    def duration(self):
        """Seconds from the first to the last joint_states sample (0 without any)."""
        t = self.engine_angle.time
        return float(t[-1] - t[0]) if t.size else 0.0


def _normalize(namespace):
    namespace = (namespace or '').strip('/')
    return '/' + namespace + '/' if namespace else '/'


def split_topic(topic):
    """Return (namespace prefix such as '/car/', suffix) of one of our topics, or None."""
    name = '/' + topic.lstrip('/')
    for suffix in TOPICS:
        if name.endswith('/' + suffix):
            return name[:len(name) - len(suffix)], suffix
    return None


def check_recording(path):
    """
    Refuse, in one line, what is not a complete MCAP file (errors.UserError).

    A directory (a rosbag2 bag) names its .mcap files; a file cut off at the
    end (a killed recorder, a full disk) points to `drivetrain-sim recover`.
    """
    from ..core.errors import bag_hint, UserError
    path = Path(path)
    if path.is_dir():
        raise UserError(f'{path}: is a directory (a rosbag2 bag?)'
                        f'{bag_hint(path) or ": give an .mcap file"}')
    part = Path(f'{path}.part')
    if not path.exists() and part.is_file():
        # A recorder killed (SIGKILL, power) before it closed leaves only this.
        raise UserError(f'{path}: no such file, but {part} is beside it (a recording cut '
                        f'off or still being written): `drivetrain-sim recover {part}` '
                        f'writes what it holds into {path}')
    if not path.exists():
        raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), str(path))
    if str(path).endswith('.mcap.part'):
        raise UserError(f'{path}: a recording still being written or cut off: '
                        f'`drivetrain-sim recover {path}` writes what it holds into a '
                        'complete file')
    from mcap.writer import MCAP0_MAGIC
    with open(path, 'rb') as file:
        head = file.read(len(MCAP0_MAGIC))
    if head != MCAP0_MAGIC:
        raise UserError(f'{path}: not an MCAP file (it does not start with the MCAP magic)')
    if not is_complete(path):
        raise UserError(f'{path}: the MCAP file is cut off (no footer: a killed recorder '
                        f'or a full disk?): `drivetrain-sim recover {path} --out FIXED.mcap` '
                        'writes what it holds into a complete file')


def _open(path):
    from rosbags.highlevel import AnyReader
    check_recording(path)
    path = Path(path)
    if path.suffix != '.mcap':
        raise ValueError(f'{path}: not an .mcap file (a recording still being written is '
                         '*.mcap.part: recover it first)')
    return AnyReader([path])


def namespaces(path):
    """Return the sorted namespace prefixes holding drivetrain/joint_states, '/' for none."""
    with _open(path) as reader:
        found = {split_topic(c.topic) for c in reader.connections}
    return sorted(p[0] for p in found if p and p[1] == JOINT_STATES)


def _pick_namespace(prefixes, namespace, path):
    if namespace is not None:
        wanted = _normalize(namespace)
        if wanted not in prefixes:
            raise ValueError(f'{path}: no drivetrain topics under namespace {wanted!r}; '
                             f'found {sorted(prefixes) or "none"}')
        return wanted
    with_joints = sorted(p for p, s in prefixes.items() if JOINT_STATES in s)
    candidates = with_joints or sorted(prefixes)
    if not candidates:
        raise ValueError(f'{path}: none of the topics {", ".join(TOPICS)} (under any '
                         'namespace) is in the file')
    if len(candidates) > 1:
        raise ValueError(f'{path}: runs under several namespaces {candidates}: '
                         'say which one (namespace=...)')
    return candidates[0]


def read_run(path, namespace=None):
    """
    Read the run under `namespace` (None: the only one there is) from an MCAP file.

    Returns a Run. Raises FileNotFoundError, or ValueError when the file has
    none of our topics, several candidate namespaces and none is chosen, or a
    message of an unexpected type.
    """
    from rosbags.highlevel import AnyReaderError
    try:
        with _open(path) as reader:
            return _read(reader, str(path), namespace)
    except AnyReaderError as error:
        raise ValueError(f'{path}: cannot be read: {error}') from None


def _read(reader, path, namespace):
    prefixes = {}
    for connection in reader.connections:
        split = split_topic(connection.topic)
        if split:
            prefixes.setdefault(split[0], {})[split[1]] = connection
    prefix = _pick_namespace(prefixes, namespace, path)
    chosen = prefixes[prefix]
    for suffix, connection in chosen.items():
        if connection.msgtype != TOPICS[suffix]:
            raise ValueError(f'{path}: {connection.topic} is {connection.msgtype}, '
                             f'expected {TOPICS[suffix]}')
    by_id = {id(c): s for s, c in chosen.items()}
    stamps, log_times, joints = [], [], []
    twist, states = [], []
    scalars = {s: ([], []) for s in TOPICS if TOPICS[s] == 'std_msgs/msg/Float64'}
    counts = {}
    connections = [c for c in reader.connections if id(c) in by_id]
    for connection, log_time, raw in reader.messages(connections=connections):
        suffix = by_id[id(connection)]
        counts[connection.topic] = counts.get(connection.topic, 0) + 1
        msg = reader.deserialize(raw, connection.msgtype)
        if suffix == JOINT_STATES:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            stamps.append(stamp)
            log_times.append(log_time)
            joints.append(_joint_row(msg))
        elif suffix == ABSORBER_STATE:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            twist.append((stamp, *_first_joint(msg, 'absorber_twist')))
        elif suffix == STATE:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            states.append((stamp, float(msg.input_source), float(msg.mean_torque),
                           float(msg.input_age)))
        else:
            scalars[suffix][0].append(log_time)
            scalars[suffix][1].append(float(msg.data))
    return _assemble(path, prefix, counts, np.array(stamps, dtype=np.int64),
                     np.array(log_times, dtype=np.int64), joints, twist, scalars, states)


def _joint_row(msg):
    """Return the 9 values (position, velocity, effort of engine, vehicle, absorber)."""
    names = list(msg.name)
    row = []
    for attribute in ('position', 'velocity', 'effort'):
        values = np.asarray(getattr(msg, attribute), dtype=float)
        for joint in JOINTS:
            k = names.index(joint) if joint in names else -1
            row.append(float(values[k]) if 0 <= k < values.size else np.nan)
    return row


def _first_joint(msg, name):
    names = list(msg.name)
    k = names.index(name) if name in names else 0
    out = []
    for attribute in ('position', 'velocity', 'effort'):
        values = np.asarray(getattr(msg, attribute), dtype=float)
        out.append(float(values[k]) if k < values.size else np.nan)
    return out


def log_to_stamp(log_times, stamps):
    """
    Return f(log_time ns) -> stamp ns, from the joint_states pairs (identity without any).

    Piecewise linear through the pairs (duplicates averaged), extended at the
    ends with the first and last offsets.
    """
    if stamps.size == 0:
        return lambda x: np.asarray(x, dtype=np.int64)
    order = np.argsort(log_times, kind='stable')
    keys, start = np.unique(log_times[order], return_index=True)
    sums = np.add.reduceat(stamps[order].astype(float) - log_times[order][0], start)
    counts = np.diff(np.append(start, order.size))
    means = sums / counts + log_times[order][0]
    offset_first, offset_last = means[0] - keys[0], means[-1] - keys[-1]

    def convert(x):
        x = np.asarray(x, dtype=np.int64)
        if keys.size == 1:
            return x + np.int64(round(offset_first))
        base = keys[0]
        y = np.interp((x - base).astype(float), (keys - base).astype(float), means - base)
        y = y + base
        y = np.where(x < keys[0], x + offset_first, y)
        y = np.where(x > keys[-1], x + offset_last, y)
        return np.rint(y).astype(np.int64)
    return convert


def _assemble(path, prefix, counts, stamps, log_times, joints, twist, scalars, states=()):
    convert = log_to_stamp(log_times, stamps)
    if stamps.size:
        start = int(stamps.min())
    else:
        firsts = [convert(np.array(v[0][:1], dtype=np.int64)) for v in scalars.values() if v[0]]
        start = int(min(f[0] for f in firsts)) if firsts else 0

    def seconds(ns):
        return (np.asarray(ns, dtype=np.int64) - start) / 1e9

    quantities = {}
    if stamps.size:
        order = np.argsort(stamps, kind='stable')
        table = np.array(joints, dtype=float)[order]
        t = seconds(stamps[order])
        names = ('engine_angle', 'vehicle_angle', 'absorber_angle', 'engine_speed',
                 'vehicle_speed', 'absorber_speed', 'engine_torque', 'shaft_torque',
                 'absorber_torque')
        for column, name in enumerate(names):
            quantities[name] = Series(t, table[:, column])
        quantities['absorber_twist'] = Series(t, table[:, 2] - table[:, 0])
    if twist:
        rows = np.array(twist, dtype=float)
        ns = np.array([row[0] for row in twist], dtype=np.int64)
        order = np.argsort(ns, kind='stable')
        t = seconds(ns[order])
        quantities['absorber_twist'] = Series(t, rows[order, 1])
        quantities['absorber_twist_rate'] = Series(t, rows[order, 2])
        if 'absorber_torque' not in quantities:
            quantities['absorber_torque'] = Series(t, rows[order, 3])
    if states:
        rows = np.array([row[1:] for row in states], dtype=float)
        ns = np.array([row[0] for row in states], dtype=np.int64)
        order = np.argsort(ns, kind='stable')
        t = seconds(ns[order])
        for column, name in enumerate(('input_source', 'mean_torque', 'input_age')):
            quantities[name] = Series(t, rows[order, column])
    names = {SHAFT_TORQUE: 'shaft_torque', ABSORBER_TORQUE: 'absorber_torque',
             VEHICLE_SPEED: 'vehicle_speed_mps', ENGINE_TORQUE: 'torque_input',
             ENGINE_THROTTLE: 'throttle'}
    for suffix, (times, values) in scalars.items():
        if times:
            ns = convert(np.array(times, dtype=np.int64))
            order = np.argsort(ns, kind='stable')
            quantities[names[suffix]] = Series(seconds(ns[order]),
                                               np.array(values, dtype=float)[order])
    return Run(path=path, namespace=prefix.rstrip('/') or '/', start_ns=start,
               topics=counts, **quantities)


def is_complete(path):
    """Return True when an MCAP file ends with its footer's magic (was finished)."""
    from mcap.writer import MCAP0_MAGIC
    with open(path, 'rb') as file:
        file.seek(0, os.SEEK_END)
        if file.tell() < 2 * len(MCAP0_MAGIC):
            return False
        file.seek(-len(MCAP0_MAGIC), os.SEEK_END)
        return file.read() == MCAP0_MAGIC


def topic_counts(path):
    """Return {topic: messages} of every topic of a complete MCAP file (its statistics)."""
    from mcap.reader import make_reader
    with open(path, 'rb') as file:
        summary = make_reader(file).get_summary()
    if summary is None or summary.statistics is None:
        return None
    counts = summary.statistics.channel_message_counts
    topics = {}
    for channel_id, channel in summary.channels.items():
        topics[channel.topic] = topics.get(channel.topic, 0) + counts.get(channel_id, 0)
    return topics


def read_records(path, wanted):
    """Return the metadata records and the (schema, channel, message)s whose topic is wanted."""
    from mcap.reader import make_reader, NonSeekingReader
    if is_complete(path):
        with open(path, 'rb') as file:
            reader = make_reader(file)
            summary = reader.get_summary()
            topics = sorted({c.topic for c in summary.channels.values() if wanted(c.topic)}) \
                if summary is not None else None
            if topics == []:
                return list(reader.iter_metadata()), []
            return (list(reader.iter_metadata()),
                    [m for m in reader.iter_messages(topics=topics, log_time_order=True)
                     if wanted(m[1].topic)])
    # No summary (a .part after a kill): front to back, up to the last complete record.
    metadata, messages = [], []
    with open(path, 'rb') as file:
        try:
            for record in NonSeekingReader(file).iter_metadata():
                metadata.append(record)
        except Exception:  # noqa: B902 - the truncated end, whatever it cut
            pass
    with open(path, 'rb') as file:
        try:
            for item in NonSeekingReader(file).iter_messages(log_time_order=False):
                if wanted(item[1].topic):
                    messages.append(item)
        except Exception:  # noqa: B902
            pass
    return metadata, messages


def start_values(metadata):
    """Return {name: value} of the PARAMETERS_METADATA records among read_records' metadata."""
    values = {}
    for record in metadata:
        if record.name == PARAMETERS_METADATA:
            values.update({name: json.loads(text) for name, text in record.metadata.items()})
    from ..core.parameters import upgrade
    return upgrade(values)

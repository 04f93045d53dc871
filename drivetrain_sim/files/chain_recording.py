"""
Read a recording of a described drivetrain (model.description) into arrays, by name.

Such a recording (`drivetrain-sim simulate` of a scenario naming model.file)
carries drivetrain/joint_states with every inertia by name (angle, speed,
external torque) and drivetrain/spring_torques with every spring by its
element's name (twist, twist rate, torque), one message each a tick, and the
input topics (engine/throttle, engine/torque): one a tick from simulate, as
they arrived from the node (stamped with the tick before: they drive the
next), and the driver's driver/clutch (Float64) and driver/gear (Int32) where
the node took them (a chain with a clutch or a gearbox), as they arrived;
drivetrain/state (DrivetrainState, docs/interface.md) where the recording
has it: the vehicle speed and the input in effect of each tick.
Decoding is rosbags' (the file's own schemas), as files.recording does: no
ROS. No ROS imports.
"""

from dataclasses import dataclass, field

import numpy as np

from .recording import _open, start_values, read_records
from ..core.errors import UserError
from ..core.driver_inputs import CLUTCH, GEAR
from ..core.inputs import THROTTLE, TORQUE

JOINT_STATES = 'drivetrain/joint_states'
SPRING_TORQUES = 'drivetrain/spring_torques'
STATE = 'drivetrain/state'
#: The fields of drivetrain/state a ChainRun keeps a column of, by tick.
STATE_FIELDS = ('engine_torque', 'load_torque', 'vehicle_speed', 'input_source',
                'mean_torque', 'throttle', 'input_age')
_NS = 1_000_000_000


@dataclass(frozen=True)
class ChainRun:
    """The ticks of a described drivetrain's recording; rows are ticks, columns by name."""

    path: str
    namespace: str          # '' or '/car'
    parameters: dict        # what the run started with (model.description among them)
    stamps: np.ndarray      # header stamps, ns (int64)
    names: tuple            # inertias, engine to road
    angles: np.ndarray      # rad
    speeds: np.ndarray      # rad/s
    efforts: np.ndarray     # external torque on each inertia, N·m
    spring_names: tuple
    twists: np.ndarray      # rad
    twist_rates: np.ndarray  # rad/s
    torques: np.ndarray     # N·m
    input_topic: str        # inputs.THROTTLE or inputs.TORQUE (throttle when both)
    inputs: np.ndarray      # the input_topic's value each tick ran on (NaN before any)
    received: dict          # {topic: (stamps ns int64, values)} of every input topic
    driver: dict = field(default_factory=dict)  # the same of driver/clutch, driver/gear
    #: {STATE_FIELDS name: a value a tick} from drivetrain/state ({} without it; NaN at a
    #: tick it has no message of): N·m, m/s, the SOURCE_* number, the pedal, s.
    state: dict = field(default_factory=dict)

    @property
    def time(self):
        """Return the simulation time of each tick, s (stamp less run.epoch_ns)."""
        epoch = int(self.parameters.get('run.epoch_ns', 0) or 0)
        return (self.stamps - epoch) / 1e9


def is_described(path):
    """Return True when the recording at path ran a described drivetrain (model.description)."""
    try:
        values = start_values(read_records(str(path), lambda topic: False)[0])
    except Exception:  # noqa: B902 - a bad file is for the tool's own reader to describe
        return False
    return bool(values.get('model.description'))


def _rows(reader, connection):
    """Return (stamps, names, position, velocity, effort) of a JointState topic."""
    stamps, rows, names = [], [], None
    for _, _, raw in reader.messages(connections=[connection]):
        msg = reader.deserialize(raw, connection.msgtype)
        if names is None:
            names = tuple(msg.name)
        elif tuple(msg.name) != names:
            raise UserError(f'{connection.topic}: the joint names change between messages '
                            f'({list(names)} then {list(msg.name)})')
        stamps.append(msg.header.stamp.sec * _NS + msg.header.stamp.nanosec)
        rows.append(np.concatenate([msg.position, msg.velocity, msg.effort]))
    n = len(names or ())
    block = np.array(rows, dtype=float).reshape(len(rows), 3 * n)
    return (np.array(stamps, dtype=np.int64), names or (),
            block[:, :n], block[:, n:2 * n], block[:, 2 * n:])


def read_chain(path, namespace=None) -> ChainRun:
    """Read a described drivetrain's recording; UserError in one line when it is not one."""
    path = str(path)
    parameters = start_values(read_records(path, lambda topic: False)[0])
    if not parameters.get('model.description'):
        raise UserError(f"{path}: a recording of the paper's three-mass car, not of a "
                        'described drivetrain (no model.description among its parameters)')
    with _open(path) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        joint_topics = sorted(t for t in by_topic if t.endswith('/' + JOINT_STATES))
        if namespace is not None:
            wanted = '/' + namespace.strip('/') + '/' if namespace.strip('/') else '/'
            joint_topics = [t for t in joint_topics if t == wanted + JOINT_STATES]
        if len(joint_topics) != 1:
            raise UserError(f'{path}: {len(joint_topics)} {JOINT_STATES} topics '
                            f'({joint_topics}); say which namespace (--namespace)')
        ns = joint_topics[0][:-len('/' + JOINT_STATES)]
        needed = [f'{ns}/{SPRING_TORQUES}']
        inputs = [f'{ns}/{topic}' for topic in (THROTTLE, TORQUE) if f'{ns}/{topic}' in by_topic]
        missing = [t for t in needed if t not in by_topic]
        if not inputs:
            missing.append(f'{ns}/{THROTTLE}')
        if missing:
            raise UserError(f'{path}: no {", ".join(missing)} in the recording of a '
                            'described drivetrain')
        stamps, names, angles, speeds, efforts = _rows(reader, by_topic[joint_topics[0]])
        spring_stamps, spring_names, twists, rates, torques = _rows(reader,
                                                                    by_topic[needed[0]])
        received = {topic[len(ns) + 1:]: _scalars(reader, by_topic[topic]) for topic in inputs}
        driver = {topic: _scalars(reader, by_topic[f'{ns}/{topic}']) for topic in (CLUTCH, GEAR)
                  if f'{ns}/{topic}' in by_topic}
        state = (_state(reader, by_topic[f'{ns}/{STATE}'], stamps)
                 if f'{ns}/{STATE}' in by_topic else {})
    if not np.array_equal(stamps, spring_stamps):
        raise UserError(f'{path}: joint_states ({stamps.size}) and spring_torques '
                        f'({spring_stamps.size}) are not one message each a tick')
    topic = inputs[0][len(ns) + 1:]
    return ChainRun(path=path, namespace=ns, parameters=parameters, stamps=stamps,
                    names=names, angles=angles, speeds=speeds, efforts=efforts,
                    spring_names=spring_names, twists=twists, twist_rates=rates,
                    torques=torques, input_topic=topic,
                    inputs=_held(stamps, *received[topic]), received=received,
                    driver=driver, state=state)


def _state(reader, connection, stamps):
    """Return {field: a value a tick} of drivetrain/state, matched to the ticks by stamp."""
    rows = {}
    for _, _, raw in reader.messages(connections=[connection]):
        msg = reader.deserialize(raw, connection.msgtype)
        rows[msg.header.stamp.sec * _NS + msg.header.stamp.nanosec] = [
            float(getattr(msg, name)) for name in STATE_FIELDS]
    if not rows:
        return {}
    block = np.array([rows.get(int(t), [np.nan] * len(STATE_FIELDS)) for t in stamps],
                     dtype=float).reshape(len(stamps), len(STATE_FIELDS))
    return {name: block[:, k] for k, name in enumerate(STATE_FIELDS)}


def _scalars(reader, connection):
    """
    Return (log times ns, values) of a Float64 or Int32 topic: this package logs at the stamp.

    An Int32's values stay whole numbers (int64), a Float64's are floats.
    """
    times, values = [], []
    for _, log_time, raw in reader.messages(connections=[connection]):
        times.append(log_time)
        values.append(reader.deserialize(raw, connection.msgtype).data)
    whole = connection.msgtype == 'std_msgs/msg/Int32'
    return np.array(times, dtype=np.int64), np.array(values, dtype=np.int64 if whole else float)


def _held(stamps, times, values):
    """
    Return the value each tick ran on: one a tick as it is, else the last stamped before it.

    A recording of simulate holds its input of each tick (stamped with it);
    the node's, each input as it arrived, stamped with the tick before, so
    it drives the ticks after its stamp.
    """
    if np.array_equal(times, stamps):
        return values
    k = np.searchsorted(times, stamps, side='left') - 1
    return np.where(k >= 0, values[np.maximum(k, 0)], np.nan)

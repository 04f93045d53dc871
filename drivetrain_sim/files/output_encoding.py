"""
The node's outputs as CDR bytes: one cycle (the node) or a whole drive (offline).

The same messages as ros.messages builds (joint conventions there), encoded
through cdr_encode's fixed layouts instead of the Python message classes:
the node publishes the bytes (rclpy's publish takes them as they are) and
records them; offline writers encode a drive's columns in one numpy pass.
test/files/test_output_encoding.py compares them with rclpy's serialize_message of
ros.messages. No ROS imports.
"""

import math

import numpy as np

from ..core.inputs import PARAMETER, STALE, THROTTLE, TORQUE
from .cdr_encode import clock_layout, concatenate, drivetrain_state_layout, float64_layout, \
    joint_state_layout

#: drivetrain/joint_states joints, in order.
JOINTS = ('engine', 'vehicle', 'absorber')
#: drivetrain/absorber_state's joint.
ABSORBER_JOINT = 'absorber_twist'

#: Output topics (relative) in the order they are published, with their types.
OUTPUT_TOPICS = (('drivetrain/joint_states', 'sensor_msgs/msg/JointState'),
                 ('drivetrain/shaft_torque', 'std_msgs/msg/Float64'),
                 ('drivetrain/absorber_torque', 'std_msgs/msg/Float64'),
                 ('drivetrain/absorber_state', 'sensor_msgs/msg/JointState'),
                 ('drivetrain/vehicle_speed', 'std_msgs/msg/Float64'))

#: drivetrain/state: one DrivetrainState a cycle, stamped as that cycle's joint_states.
STATE_TOPIC = ('drivetrain/state', 'drivetrain_sim_interfaces/msg/DrivetrainState')
STATE_TYPE = STATE_TOPIC[1]
#: The paper's couplings in drivetrain/state: the shaft C (J1-J2), the absorber Cn (J1-Jn).
COUPLINGS = ('shaft', 'absorber')
#: DrivetrainState.input_source of each torque source (core.inputs).
SOURCES = {PARAMETER: 0, TORQUE: 1, THROTTLE: 2, STALE: 3}

_JOINTS = joint_state_layout(JOINTS)
_ABSORBER = joint_state_layout((ABSORBER_JOINT,))
_FLOAT64 = float64_layout()
_CLOCK = clock_layout()
_pack_joints = _JOINTS.packer()
_pack_absorber = _ABSORBER.packer()
_pack_float64 = _FLOAT64.packer()
_pack_clock = _CLOCK.packer()
_NS = 1_000_000_000


def float64(value):
    """Return a std_msgs/Float64's bytes."""
    return _pack_float64(float(value))


def clock(stamp_ns):
    """Return a rosgraph_msgs/Clock's bytes at stamp_ns (integer nanoseconds)."""
    sec, nanosec = divmod(int(stamp_ns), _NS)
    return _pack_clock(sec, nanosec)


def cycle(out, stamp_ns, vehicle_speed):
    """
    Return the five output messages of one cycle's Outputs, in OUTPUT_TOPICS order.

    vehicle_speed: m/s (the node's drivetrain/vehicle_speed).
    """
    sec, nanosec = divmod(int(stamp_ns), _NS)
    e, v, a = out.engine_angle, out.vehicle_angle, out.absorber_angle
    de, dv, da = out.engine_speed, out.vehicle_speed, out.absorber_speed
    shaft, absorber = out.shaft_torque, out.absorber_torque
    return (_pack_joints(sec, nanosec, e, v, a, de, dv, da, out.engine_torque, shaft, absorber),
            _pack_float64(shaft), _pack_float64(absorber),
            _pack_absorber(sec, nanosec, a - e, da - de, absorber),
            _pack_float64(vehicle_speed))


class Rows:
    """
    A cycle's messages as one row of bytes: optionally /clock, then the five outputs.

    encode(out, stamps_ns, vehicle_speed) fills n rows in one numpy pass and
    returns them as (n, size) uint8; parts[i] is message i's (start, end)
    in a row (OUTPUT_TOPICS order, after /clock if with_clock).
    """

    def __init__(self, with_clock):
        """Lay out the row (with /clock first when the node owns time)."""
        layouts = [_JOINTS, _FLOAT64, _FLOAT64, _ABSORBER, _FLOAT64]
        prefixes = ['j_', 's_', 'a_', 't_', 'v_']
        if with_clock:
            layouts, prefixes = [_CLOCK] + layouts, ['c_'] + prefixes
        self.layout = concatenate(layouts, prefixes)
        self.parts = self.layout.parts
        self.with_clock = with_clock

    def encode(self, out, stamps_ns, vehicle_speed):
        """Return the rows of n cycles' Outputs (arrays), stamps and vehicle speeds (m/s)."""
        sec, nanosec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), _NS)
        columns = {
            'j_sec': sec, 'j_nanosec': nanosec,
            'j_position': np.column_stack([out.engine_angle, out.vehicle_angle,
                                           out.absorber_angle]),
            'j_velocity': np.column_stack([out.engine_speed, out.vehicle_speed,
                                           out.absorber_speed]),
            'j_effort': np.column_stack([out.engine_torque, out.shaft_torque,
                                         out.absorber_torque]),
            's_data': out.shaft_torque, 'a_data': out.absorber_torque,
            't_sec': sec, 't_nanosec': nanosec,
            't_position': out.absorber_angle - out.engine_angle,
            't_velocity': out.absorber_speed - out.engine_speed,
            't_effort': out.absorber_torque, 'v_data': vehicle_speed}
        if self.with_clock:
            columns['c_sec'], columns['c_nanosec'] = sec, nanosec
        return self.layout.encode_many(len(sec), **columns)


def float64_many(values):
    """Return std_msgs/Float64 messages of the values, an (n, 12) uint8 array."""
    values = np.asarray(values, dtype=float)
    return _FLOAT64.encode_many(len(values), data=values)


class StateEncoder:
    """
    drivetrain/state messages (DrivetrainState) of a model's inertias and couplings.

    encode(n, stamps_ns, angles, speeds, twists, twist_rates, torques, engine_torque,
    load_torque, vehicle_speed, inputs) returns an (n, size) uint8 array;
    angles, speeds: (n, inertias); twists, twist_rates, torques: (n, couplings);
    the rest (n,) or scalars; inputs an InputsInEffect, of one cycle (the same
    for all n) or of many (InputsInEffect.many).
    """

    def __init__(self, inertia_names=JOINTS, coupling_names=COUPLINGS):
        """Lay out the message of these names (fixed for a run)."""
        self.layout = drivetrain_state_layout(tuple(inertia_names), tuple(coupling_names))
        self.inertias, self.couplings = len(inertia_names), len(coupling_names)
        # One message (a realtime or lockstep cycle): one struct.pack, a few µs; the
        # numpy path costs ~0.4 ms for a single row of this layout's many fields.
        self._pack = self.layout.packer()

    def encode(self, stamps_ns, angles, speeds, twists, twist_rates, torques, engine_torque,
               load_torque, vehicle_speed, inputs):
        """Return the messages of n cycles as an (n, size) uint8 array."""
        stamps_ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        if len(stamps_ns) == 1 and np.ndim(inputs.source) == 0:
            return self._one(int(stamps_ns[0]), angles, speeds, twists, twist_rates, torques,
                             engine_torque, load_torque, vehicle_speed, inputs)
        sec, nanosec = np.divmod(stamps_ns, _NS)
        n = len(sec)
        columns = {'sec': sec, 'nanosec': nanosec, 'engine_torque': engine_torque,
                   'load_torque': load_torque, 'vehicle_speed': vehicle_speed,
                   'input_source': inputs.source, 'mean_torque': inputs.mean_torque,
                   'throttle': inputs.throttle, 'input_age': inputs.age}
        for name, value, width in (('inertia_angles', angles, self.inertias),
                                   ('inertia_speeds', speeds, self.inertias),
                                   ('coupling_twists', twists, self.couplings),
                                   ('coupling_twist_rates', twist_rates, self.couplings),
                                   ('coupling_torques', torques, self.couplings)):
            if width:
                value = np.asarray(value, dtype=float).reshape(n, width)
                columns[name] = value[:, 0] if width == 1 else value
        return self.layout.encode_many(n, **columns)

    def _one(self, stamp_ns, angles, speeds, twists, twist_rates, torques, engine_torque,
             load_torque, vehicle_speed, inputs):
        """Return one message as a (1, size) uint8 array, packed in the layout's field order."""
        sec, nanosec = divmod(stamp_ns, _NS)
        numbers = [sec, nanosec]
        for value, width in ((angles, self.inertias), (speeds, self.inertias),
                             (twists, self.couplings), (twist_rates, self.couplings),
                             (torques, self.couplings)):
            if width:
                numbers.extend(float(x) for x in np.asarray(value, dtype=float).reshape(-1))
        numbers += [float(np.asarray(x).reshape(-1)[0]) for x in (engine_torque, load_torque,
                                                                  vehicle_speed)]
        numbers += [int(inputs.source), inputs.mean_torque, inputs.throttle, inputs.age]
        return np.frombuffer(self._pack(*numbers), dtype=np.uint8).reshape(1, -1)

    def paper_cycle(self, out, stamp_ns, vehicle_speed, inputs):
        """Return one cycle's message bytes from the paper car's Outputs of scalars (fast)."""
        sec, nanosec = divmod(int(stamp_ns), _NS)
        e, v, a = out.engine_angle, out.vehicle_angle, out.absorber_angle
        de, dv, da = out.engine_speed, out.vehicle_speed, out.absorber_speed
        return self._pack(sec, nanosec, e, v, a, de, dv, da, e - v, e - a, de - dv, de - da,
                          out.shaft_torque, out.absorber_torque, out.engine_torque,
                          out.load_torque, vehicle_speed, inputs.source, inputs.mean_torque,
                          inputs.throttle, inputs.age)

    def paper(self, out, stamps_ns, vehicle_speed, inputs):
        """Return the messages of the paper car's Outputs (arrays of n cycles)."""
        e, v, a = (np.atleast_1d(x) for x in (out.engine_angle, out.vehicle_angle,
                                              out.absorber_angle))
        de, dv, da = (np.atleast_1d(x) for x in (out.engine_speed, out.vehicle_speed,
                                                 out.absorber_speed))
        return self.encode(stamps_ns, np.column_stack([e, v, a]), np.column_stack([de, dv, da]),
                           np.column_stack([e - v, e - a]), np.column_stack([de - dv, de - da]),
                           np.column_stack([np.atleast_1d(out.shaft_torque),
                                            np.atleast_1d(out.absorber_torque)]),
                           out.engine_torque, out.load_torque, vehicle_speed, inputs)


class InputsInEffect:
    """
    What drivetrain/state says of the inputs: source, mean torque, throttle, age.

    source: a core.inputs source (TORQUE, THROTTLE, PARAMETER, STALE);
    mean_torque N·m; throttle 0..1 or None (NaN in the message); age s or None.
    """

    def __init__(self, source, mean_torque, throttle=None, age=None):
        """Keep the values as the message carries them."""
        self.source = SOURCES[source]
        self.mean_torque = float(mean_torque)
        self.throttle = math.nan if throttle is None else float(throttle)
        self.age = math.nan if age is None else float(age)

    @classmethod
    def many(cls, sources, mean_torque, throttle, ages):
        """Return the inputs of many cycles: arrays (n,), NaN for a throttle or age of none."""
        effect = cls.__new__(cls)
        effect.source = np.array([SOURCES[s] for s in sources], dtype=np.uint8)
        effect.mean_torque = np.asarray(mean_torque, dtype=float)
        effect.throttle = np.asarray(throttle, dtype=float)
        effect.age = np.asarray(ages, dtype=float)
        return effect

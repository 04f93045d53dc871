"""
Our CDR encoders against rclpy's serialize_message, and FastWriter's files against readers.

The encoders (cdr_encode, output_encoding) must give rclpy's bytes: every
byte but the alignment padding, which rclpy leaves uninitialised (the
reference is the bytes rclpy would put on the wire, read back by rclpy's
deserialize_message too). FastWriter's files must read back, message for
message, with mcap's own reader, rosbags and `rerun mcap check`.
"""

import math
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drivetrain_sim.files import output_encoding as E
from drivetrain_sim.ros import messages as M
from drivetrain_sim.files.cdr_encode import joint_state_layout
from drivetrain_sim.files._fast_mcap import FastWriter
from drivetrain_sim.ros.recorder import Recorder
from drivetrain_sim.core.runtime import Runtime

RERUN = Path(sys.executable).with_name('rerun')
NAMES = [f'{n}/{t.split("/")[-1]}' for n, t in E.OUTPUT_TOPICS]


def masked_equal(ours, theirs, layout):
    """Every byte equal but the padding; the lengths equal."""
    assert len(ours) == len(theirs) == layout.size
    keep = np.ones(layout.size, dtype=bool)
    for start, end in layout.padding:
        keep[start:end] = False
    a, b = np.frombuffer(ours, np.uint8), np.frombuffer(theirs, np.uint8)
    return bool(np.all(a[keep] == b[keep])) and not np.any(a[~keep])


def run_outputs(cycles=300):
    """Run a real drive (the built-in car, a throttle step); return its runtime and Outputs."""
    runtime = Runtime()
    runtime.offer('engine/throttle', 0.7, 0.0)
    out, cycle = runtime.cycles(cycles, 0.0)
    assert not cycle.fault
    return runtime, out


@pytest.mark.parametrize('stamp_ns', [0, 999_999_999, 1_797_411_598_501_634_802, 12_000_000])
def test_a_cycle_encodes_as_rclpy_serializes(stamp_ns):
    """The five outputs of a cycle: rclpy's bytes (ros_messages' messages), but the padding."""
    runtime, out = run_outputs(20)
    row = {name: float(getattr(out, name)[-1]) for name in out.__dataclass_fields__}
    one = type(out)(**row)
    speed = runtime.vehicle_speed(one.vehicle_speed)
    stamp = M.stamp(stamp_ns)
    theirs = [serialize_message(M.joint_states(one, stamp)),
              serialize_message(M.float64(one.shaft_torque)),
              serialize_message(M.float64(one.absorber_torque)),
              serialize_message(M.absorber_state(one, stamp)),
              serialize_message(M.float64(speed))]
    ours = E.cycle(one, stamp_ns, speed)
    layouts = [E._JOINTS, E._FLOAT64, E._FLOAT64, E._ABSORBER, E._FLOAT64]
    for mine, ref, layout in zip(ours, theirs, layouts):
        assert masked_equal(mine, ref, layout)
    # rclpy reads ours back to the same values.
    back = deserialize_message(ours[0], JointState)
    assert list(back.name) == list(E.JOINTS)
    assert list(back.position) == [one.engine_angle, one.vehicle_angle, one.absorber_angle]
    assert back.header.stamp.sec * 10**9 + back.header.stamp.nanosec == stamp_ns
    assert deserialize_message(ours[4], Float64).data == speed
    clock = serialize_message(Clock(clock=stamp))
    assert E.clock(stamp_ns) == clock


def test_many_cycles_encode_as_one_at_a_time():
    """Rows (a drive in one numpy pass): every row the bytes of clock() and cycle()."""
    runtime, out = run_outputs()
    stamps = 5_000_000_000 + np.arange(len(out.time)) * 1_000_000
    speeds = runtime.vehicle_speed(out.vehicle_speed)
    rows = E.Rows(with_clock=True)
    encoded = rows.encode(out, stamps, speeds)
    names = list(out.__dataclass_fields__)
    for r in range(len(stamps)):
        one = type(out)(**{name: float(getattr(out, name)[r]) for name in names})
        expected = (E.clock(stamps[r]),) + E.cycle(one, stamps[r], float(speeds[r]))
        for (start, end), data in zip(rows.parts, expected):
            assert bytes(encoded[r, start:end]) == data


def test_a_layout_with_other_names_matches_rclpy():
    """The layout rule, not only our joints: names of every length, an odd frame_id."""
    names = ['a', 'bc', 'defg', 'hijklmnop', '']
    layout = joint_state_layout(names, frame_id='base')
    msg = JointState()
    msg.header.stamp = Time(sec=7, nanosec=123)
    msg.header.frame_id = 'base'
    msg.name = names
    values = [[1.5 * i + j for i in range(5)] for j in range(3)]
    msg.position, msg.velocity, msg.effort = values
    ours = layout.encode(sec=7, nanosec=123, position=values[0], velocity=values[1],
                         effort=values[2])
    assert masked_equal(ours, serialize_message(msg), layout)


def read_mcap(path):
    """(topic, log_time, data) of every message, by mcap's reader in log-time order."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        rows = [(c.topic, m.log_time, m.data, m.sequence)
                for _, c, m in reader.iter_messages(log_time_order=True)]
    return summary, rows


def test_fast_writer_files_read_back_everywhere(tmp_path):
    """Messages one at a time and in row blocks, chunks cut mid-block: every reader agrees."""
    path = tmp_path / 'fast.mcap'
    floats = E.float64_many(np.arange(5000, dtype=float))
    with open(path, 'wb') as stream:
        writer = FastWriter(stream, chunk_size=16 * 1024)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data')
        a = writer.register_channel('/a', 'cdr', schema)
        b = writer.register_channel('/b', 'cdr', schema)
        for k in range(1000):
            writer.add_message(a, k * 1000, bytes(floats[k]), k * 1000, sequence=k + 1)
        times = 1_000_000 + np.arange(4000, dtype=np.uint64) * 1000
        writer.add_block([a, b], times, times, [floats[1000:], floats[1000:][::-1].copy()],
                         np.column_stack([np.arange(1001, 5001), np.arange(1, 4001)]))
        writer.finish()
    summary, rows = read_mcap(path)
    assert summary.statistics.message_count == 9000
    assert dict(summary.statistics.channel_message_counts) == {a: 5000, b: 4000}
    assert len(summary.chunk_indexes) > 10
    on_a = [np.frombuffer(d[4:], '<f8')[0] for t, _, d, _ in rows if t == '/a']
    assert on_a == list(np.arange(5000, dtype=float))
    assert [s for t, _, _, s in rows if t == '/a'] == list(range(1, 5001))
    on_b = [np.frombuffer(d[4:], '<f8')[0] for t, _, d, _ in rows if t == '/b']
    assert on_b == list(np.arange(4999, 999, -1, dtype=float))
    assert [lt for _, lt, _, _ in rows] == sorted(lt for _, lt, _, _ in rows)
    check = subprocess.run(['timeout', '60', str(RERUN), 'mcap', 'check', str(path)],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr


def test_a_recorded_block_reads_back_with_rosbags(tmp_path):
    """Recorder.write_block of a drive's rows: rosbags decodes every message to its values."""
    runtime, out = run_outputs(2500)
    stamps = np.arange(1, len(out.time) + 1) * 1_000_000
    speeds = runtime.vehicle_speed(out.vehicle_speed)
    rows = E.Rows(with_clock=False)
    encoded = rows.encode(out, stamps, speeds)
    path = tmp_path / 'block.mcap'
    rec = Recorder(path, blocking=True)
    topics = [f'/ns/{n}' for n, _ in E.OUTPUT_TOPICS]
    for topic, (_, type_name) in zip(topics, E.OUTPUT_TOPICS):
        rec.add_topic(topic, type_name)
    for start in range(0, len(stamps), 10):          # as a fast-mode node hands them over
        rec.write_block(topics, stamps[start:start + 10],
                        [encoded[start:start + 10, a:b] for a, b in rows.parts])
    status = rec.close()
    assert status['written'] == 5 * len(stamps) and status['dropped'] == 0
    with AnyReader([path]) as reader:
        by_topic = {}
        for connection, t, raw in reader.messages(connections=reader.connections):
            by_topic.setdefault(connection.topic, []).append(
                (t, reader.deserialize(raw, connection.msgtype)))
    joints = by_topic['/ns/drivetrain/joint_states']
    assert [t for t, _ in joints] == list(stamps)
    assert np.array_equal([m.position[0] for _, m in joints], out.engine_angle)
    assert np.array_equal([m.effort[1] for _, m in joints], out.shaft_torque)
    speed = by_topic['/ns/drivetrain/vehicle_speed']
    assert np.array_equal([m.data for _, m in speed], speeds)
    assert not math.isnan(speed[-1][1].data)


def test_a_concatenated_layout_keeps_each_part_s_padding_at_its_place():
    """Float64 then JointState side by side: padding and parts shifted by the first's size."""
    from drivetrain_sim.files import cdr_encode as C
    first = C.float64_layout()
    second = C.joint_state_layout(['engine', 'vehicle', 'absorber'])
    both = C.concatenate([first, second], ['a.', 'b.'])
    size = first.size
    assert both.parts == [(0, size), (size, size + second.size)]
    assert both.padding == first.padding + [(size + a, size + b) for a, b in second.padding]
    assert second.padding, 'the JointState layout has padding to check'
    assert both.template == first.template + second.template


def _state_reference(names, couplings, stamp_ns, row, inputs):
    """Build a DrivetrainState with the message class (rclpy's bytes are the reference)."""
    from drivetrain_sim_interfaces.msg import DrivetrainState
    msg = DrivetrainState(inertia_names=list(names), coupling_names=list(couplings))
    msg.header.stamp = M.stamp(stamp_ns)
    for field, value in row.items():
        setattr(msg, field, value)
    msg.input_source, msg.mean_torque = inputs.source, inputs.mean_torque
    msg.throttle, msg.input_age = inputs.throttle, inputs.age
    return msg


@pytest.mark.parametrize('stamp_ns', [0, 999_999_999, 1_797_411_598_501_634_802])
@pytest.mark.parametrize('source', ['engine/throttle', 'parameter'])
def test_the_state_message_encodes_as_rclpy_serializes(stamp_ns, source):
    """drivetrain/state of the paper car: rclpy's bytes but the padding; values as defined."""
    from drivetrain_sim_interfaces.msg import DrivetrainState
    runtime, out = run_outputs(20)
    speeds = runtime.vehicle_speed(out.vehicle_speed)
    inputs = E.InputsInEffect(source, runtime.sim.mean_torque,
                              0.7 if source == 'engine/throttle' else None,
                              0.02 if source == 'engine/throttle' else None)
    encoder = E.StateEncoder()
    stamps = stamp_ns + np.arange(len(out.time), dtype=np.int64) * 1_000_000
    rows = encoder.paper(out, stamps, speeds, inputs)
    for r in (0, len(out.time) - 1):
        e, v, a = out.engine_angle[r], out.vehicle_angle[r], out.absorber_angle[r]
        de, dv, da = out.engine_speed[r], out.vehicle_speed[r], out.absorber_speed[r]
        ref = _state_reference(
            E.JOINTS, E.COUPLINGS, int(stamps[r]),
            {'inertia_angles': [e, v, a], 'inertia_speeds': [de, dv, da],
             'coupling_twists': [e - v, e - a], 'coupling_twist_rates': [de - dv, de - da],
             'coupling_torques': [out.shaft_torque[r], out.absorber_torque[r]],
             'engine_torque': out.engine_torque[r], 'load_torque': out.load_torque[r],
             'vehicle_speed': speeds[r]}, inputs)
        assert masked_equal(rows[r].tobytes(), serialize_message(ref), encoder.layout)
        back = deserialize_message(rows[r].tobytes(), DrivetrainState)
        assert back.input_source == (DrivetrainState.SOURCE_THROTTLE if source ==
                                     'engine/throttle' else DrivetrainState.SOURCE_PARAMETER)
        assert math.isnan(back.input_age) == (source == 'parameter')
    # The couplings' torques are the paper's: M = C (φ1 − φ2) + d (φ1' − φ2'), the same
    # for the absorber with Cn, dn (eq. 1), from twist and rate as the message has them.
    values = runtime.values
    back = deserialize_message(rows[-1].tobytes(), DrivetrainState)
    stiff = [values['shaft.stiffness'], values['absorber.stiffness']]
    damp = [values['shaft.damping'], values['absorber.damping']]
    for k in range(2):
        assert back.coupling_torques[k] == pytest.approx(
            stiff[k] * back.coupling_twists[k] + damp[k] * back.coupling_twist_rates[k],
            rel=1e-9, abs=1e-9)


@pytest.mark.parametrize('inertias,couplings', [(5, 4), (2, 1), (1, 0)])
def test_any_number_of_inertias_and_couplings_encodes_as_rclpy(inertias, couplings):
    """A described chain's state: names of any length (odd ones move the alignment)."""
    rng = np.random.default_rng(inertias)
    names = [f'j{k}' + 'x' * k for k in range(inertias)]
    springs = [f'spring_{k}' for k in range(couplings)]
    encoder = E.StateEncoder(names, springs)
    n = 3
    data = {f: rng.normal(size=(n, inertias)) for f in ('inertia_angles', 'inertia_speeds')}
    data.update({f: rng.normal(size=(n, couplings)) for f in (
        'coupling_twists', 'coupling_twist_rates', 'coupling_torques')})
    scalars = {f: rng.normal(size=n)
               for f in ('engine_torque', 'load_torque', 'vehicle_speed')}
    inputs = E.InputsInEffect('engine/torque', 120.0, None, 0.25)
    rows = encoder.encode(np.arange(n) * 7 + 5, data['inertia_angles'],
                          data['inertia_speeds'], data['coupling_twists'],
                          data['coupling_twist_rates'], data['coupling_torques'],
                          scalars['engine_torque'], scalars['load_torque'],
                          scalars['vehicle_speed'], inputs)
    for r in range(n):
        row = {f: list(v[r]) for f, v in data.items()}
        row.update({f: float(v[r]) for f, v in scalars.items()})
        ref = _state_reference(names, springs, r * 7 + 5, row, inputs)
        assert masked_equal(rows[r].tobytes(), serialize_message(ref), encoder.layout)
    # One row alone (a cycle of the node) goes through the packer: the same bytes.
    one = encoder.encode([5], *(data[f][:1] for f in (
        'inertia_angles', 'inertia_speeds', 'coupling_twists', 'coupling_twist_rates',
        'coupling_torques')), *(scalars[f][:1] for f in (
            'engine_torque', 'load_torque', 'vehicle_speed')), inputs)
    assert one.tobytes() == rows[0].tobytes()


def test_the_state_of_one_cycle_packs_as_the_batch_encodes():
    """The node's single-cycle paths (paper_cycle, a chain's one row) give the batch's bytes."""
    runtime, out = run_outputs(5)
    speeds = runtime.vehicle_speed(out.vehicle_speed)
    inputs = E.InputsInEffect('engine/throttle', 97.5, 0.7, 0.003)
    encoder = E.StateEncoder()
    stamps = 5 * 10**9 + np.arange(5, dtype=np.int64) * 1_000_000
    batch = encoder.paper(out, stamps, speeds, inputs)
    for r in range(5):
        one = type(out)(**{name: float(getattr(out, name)[r]) for name in
                           out.__dataclass_fields__})
        assert encoder.paper_cycle(one, int(stamps[r]), float(speeds[r]), inputs) == \
            batch[r].tobytes()
        rows = type(out)(**{name: getattr(out, name)[r:r + 1] for name in
                            out.__dataclass_fields__})
        assert encoder.paper(rows, stamps[r:r + 1], speeds[r:r + 1], inputs).tobytes() == \
            batch[r].tobytes()

"""
`drivetrain-sim simulate` of a described drivetrain, end to end through the real commands.

A scenario naming config/drivetrain_rwd.yaml runs to MCAP; the file is read
back with mcap's reader and rclpy's deserialize_message (not our encoder):
every inertia by name in drivetrain/joint_states, every spring in
drivetrain/spring_torques, the last tick equal to the same drive stepped
here in Python (ChainSimulator, compiled=False), and `analyze --config
REC.mcap` gives what `analyze --set model.file=…` gives, with no other file.
The paper's car as a description keeps its shaft_torque/absorber_torque topics.
"""

import json
import subprocess
import sys

from mcap.reader import make_reader
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drivetrain_sim.core import parameters as P
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.loads import ThrottleTorque
from drivetrain_sim.files import description

SCENARIO = '''duration: 2.0
interpolation: linear
parameters:
  model: {{file: {model}}}
  load: {{final_drive_ratio: 1.0, wheel_radius: 0.31}}
  initial: {{speed: 100.0}}
points:
  - {{time: 0.0, throttle: 0.3}}
  - {{time: 2.0, throttle: 0.9}}
'''


def _run(*args):
    return subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', *args],
                          capture_output=True, text=True, timeout=180)


def _messages(path):
    out = {}
    with open(path, 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            out.setdefault(channel.topic, []).append(message.data)
    return out


def test_a_described_chain_runs_to_mcap_and_analyzes_from_the_recording(tmp_path):
    scenario = tmp_path / 'rwd.yaml'
    scenario.write_text(SCENARIO.format(model='config/drivetrain_rwd.yaml'))
    rec = tmp_path / 'rwd.mcap'
    done = _run('simulate', str(scenario), '--out', str(rec), '--set',
                'propshaft.stiffness=9000', '--json')
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result['ticks'] == 2000 and result['recorder']['dropped'] == 0
    topics = _messages(rec)
    joints = [deserialize_message(m, JointState) for m in topics['/drivetrain/joint_states']]
    springs = [deserialize_message(m, JointState)
               for m in topics['/drivetrain/spring_torques']]
    assert len(joints) == len(springs) == 2000
    assert list(joints[0].name) == ['engine', 'flywheel', 'gearbox_in', 'gearbox_out', 'pinion',
                                    'differential', 'wheel_left', 'wheel_right', 'vehicle']
    assert 'propshaft' in springs[0].name and 'tyre_right' in springs[0].name
    # The same drive, stepped here in Python: one throttle a 1-ms tick, held.
    d = description.load('config/drivetrain_rwd.yaml').with_values(
        {'propshaft.stiffness': 9000.0})
    values = dict(P.defaults(), **{'load.final_drive_ratio': 1.0, 'load.wheel_radius': 0.31})
    engine_map = P.engine_map(values)
    sim = ChainSimulator(d, step=5e-4, load=P.road_load(values), compiled=False)
    sim.set_engine(ThrottleTorque(0.3, engine_map))
    sim.steady_start(100.0)
    pedal = np.interp(1e-3 * np.arange(2000), [0.0, 2.0], [0.3, 0.9])
    out, _ = sim.drive(2, pedal[:1000], np.zeros(1000), engine_map)
    tick = joints[999]
    assert np.allclose(tick.position, out.angles[-1], rtol=1e-9, atol=1e-9)
    assert np.allclose(tick.velocity, out.speeds[-1], rtol=1e-9, atol=1e-9)
    assert np.allclose(springs[999].effort, out.torques[-1], rtol=1e-7, atol=1e-7)
    # drivetrain/state: the same numbers by name, the scenario's throttle in effect.
    from drivetrain_sim_interfaces.msg import DrivetrainState
    states = [deserialize_message(m, DrivetrainState) for m in topics['/drivetrain/state']]
    assert len(states) == 2000 and list(states[999].inertia_names) == list(joints[0].name)
    assert list(states[999].inertia_angles) == list(tick.position)
    assert list(states[999].coupling_torques) == list(springs[999].effort)
    assert states[999].input_source == DrivetrainState.SOURCE_THROTTLE
    assert states[999].throttle == pytest.approx(pedal[999], abs=1e-12)
    assert states[999].input_age == pytest.approx(1e-3, abs=1e-12)
    assert states[999].vehicle_speed == pytest.approx(tick.velocity[-1] * 0.31, rel=1e-12)
    # analyze from the recording alone: the description and the override travel with it.
    from_rec = _run('analyze', '--config', str(rec), '--json')
    from_file = _run('analyze', '--set', 'model.file=config/drivetrain_rwd.yaml', '--set',
                     'propshaft.stiffness=9000', '--json')
    assert from_rec.returncode == 0, from_rec.stderr
    a, b = json.loads(from_rec.stdout), json.loads(from_file.stdout)
    assert a['modes'] == b['modes'] and a['campbell']['crossings'] == b['campbell']['crossings']
    # info says what the file is and prints no three-mass peaks for it.
    info = _run('info', str(rec))
    assert info.returncode == 0, info.stderr
    assert 'a described drivetrain' in info.stdout and 'peaks:' not in info.stdout


def test_the_paper_car_as_a_description_keeps_its_three_mass_topics(tmp_path):
    scenario = tmp_path / 'paper.yaml'
    scenario.write_text(SCENARIO.format(model='config/drivetrain_paper.yaml'))
    rec = tmp_path / 'paper.mcap'
    done = _run('simulate', str(scenario), '--out', str(rec))
    assert done.returncode == 0, done.stderr
    topics = _messages(rec)
    shaft = [deserialize_message(m, Float64).data for m in topics['/drivetrain/shaft_torque']]
    springs = [deserialize_message(m, JointState) for m in topics['/drivetrain/spring_torques']]
    assert len(shaft) == 2000 and list(springs[0].name) == ['shaft', 'absorber']
    assert [s.effort[0] for s in springs] == shaft
    assert '/drivetrain/absorber_torque' in topics


def _joint_states(path, topic):
    return [deserialize_message(m, JointState) for m in _messages(path)[topic]]


def test_a_described_recording_reruns_from_itself_bit_for_bit(tmp_path):
    # The scenario names its model.file by a path that is gone at the re-run.
    model = tmp_path / 'car.yaml'
    model.write_text(open('config/drivetrain_rwd.yaml', encoding='utf-8').read())
    scenario = tmp_path / 'rwd.yaml'
    scenario.write_text(SCENARIO.format(model=model).replace('duration: 2.0', 'duration: 0.5'))
    rec = tmp_path / 'rwd.mcap'
    assert _run('simulate', str(scenario), '--out', str(rec)).returncode == 0
    model.unlink()
    again = _run('simulate', str(rec), '--out', str(tmp_path / 'again.mcap'), '--json')
    assert again.returncode == 0, again.stderr
    result = json.loads(again.stdout)
    assert result['divergence']['identical'] is True
    assert result['difference_to_recording'] == {'angle': 0.0, 'speed': 0.0, 'torque': 0.0}
    # Read back independently: every message's bytes of both files are the same.
    ours, theirs = _messages(tmp_path / 'again.mcap'), _messages(rec)
    for topic in ('/drivetrain/joint_states', '/drivetrain/spring_torques', '/engine/throttle'):
        assert len(ours[topic]) == 500 and ours[topic] == theirs[topic]
    # An override departs: the report names the first tick and element rclpy sees differ.
    stiffer = _run('simulate', str(rec), '--out', str(tmp_path / 'stiff.mcap'), '--set',
                   'propshaft.stiffness=9000', '--json')
    assert stiffer.returncode == 0, stiffer.stderr
    parted = json.loads(stiffer.stdout)['divergence']
    a = _joint_states(tmp_path / 'stiff.mcap', '/drivetrain/joint_states')
    b = _joint_states(rec, '/drivetrain/joint_states')
    first = next(k for k in range(500) if list(a[k].position) != list(b[k].position)
                 or list(a[k].velocity) != list(b[k].velocity))
    assert parted['identical'] is False and 'propshaft.stiffness' in parted['reason']
    assert parted['time'] == a[first].header.stamp.nanosec / 1e9
    assert parted['output'].split('.')[0] in a[0].name
    # What the recorded ticks fix is refused in one line.
    for setting in ('timing.step=0.001', 'model.file=config/drivetrain_paper.yaml'):
        refused = _run('simulate', str(rec), '--out', str(tmp_path / 'x.mcap'), '--set', setting)
        assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
        assert setting.split('=')[0] in refused.stderr and not (tmp_path / 'x.mcap').exists()


def test_export_of_a_described_recording_has_every_inertia_and_spring_by_name(tmp_path):
    import csv
    import pyarrow.parquet as pq
    scenario = tmp_path / 'rwd.yaml'
    scenario.write_text(SCENARIO.format(model='config/drivetrain_rwd.yaml')
                        .replace('duration: 2.0', 'duration: 0.3'))
    rec = tmp_path / 'rwd.mcap'
    assert _run('simulate', str(scenario), '--out', str(rec)).returncode == 0
    done = _run('export', str(rec), '--csv', str(tmp_path / 'x.csv'), '--parquet',
                str(tmp_path / 'x.parquet'))
    assert done.returncode == 0, done.stderr
    joints = _joint_states(rec, '/drivetrain/joint_states')
    springs = _joint_states(rec, '/drivetrain/spring_torques')
    throttle = [deserialize_message(m, Float64).data for m in _messages(rec)['/engine/throttle']]
    with open(tmp_path / 'x.csv', newline='', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    table = pq.read_table(tmp_path / 'x.parquet')
    assert len(rows) == table.num_rows == 300
    expected = ['time_s']
    for name in joints[0].name:
        expected += [f'{name}_angle_rad', f'{name}_speed_rad_s', f'{name}_external_torque_nm']
    for name in springs[0].name:
        expected += [f'{name}_twist_rad', f'{name}_twist_rate_rad_s', f'{name}_torque_nm']
    # simulate writes drivetrain/state: its vehicle speed and inputs in effect follow.
    expected += ['throttle_input', 'vehicle_speed_m_s', 'mean_torque_nm', 'throttle_in_effect',
                 'input_source', 'input_age_s']
    assert list(rows[0]) == table.column_names == expected
    assert table.schema.metadata[b'unit.propshaft_torque_nm'] == b'N*m'
    for k in (0, 137, 299):
        row = rows[k]
        assert float(row['time_s']) == k * 1e-3 or abs(float(row['time_s']) - k * 1e-3) < 1e-15
        for j, name in enumerate(joints[k].name):
            assert float(row[f'{name}_angle_rad']) == joints[k].position[j]
            assert float(row[f'{name}_speed_rad_s']) == joints[k].velocity[j]
            assert float(row[f'{name}_external_torque_nm']) == joints[k].effort[j]
        for j, name in enumerate(springs[k].name):
            assert float(row[f'{name}_torque_nm']) == springs[k].effort[j]
            assert table.column(f'{name}_twist_rad')[k].as_py() == springs[k].position[j]
        assert float(row['throttle_input']) == throttle[k]


def test_view_of_a_described_recording_shows_every_inertia_and_spring_by_name(tmp_path):
    import os
    from pathlib import Path
    import pyarrow as pa
    from rerun.chunk import RrdReader
    scenario = tmp_path / 'rwd.yaml'
    scenario.write_text(SCENARIO.format(model='config/drivetrain_rwd.yaml')
                        .replace('duration: 2.0', 'duration: 0.2'))
    rec = tmp_path / 'rwd.mcap'
    assert _run('simulate', str(scenario), '--out', str(rec)).returncode == 0
    done = _run('view', str(rec), '--save', str(tmp_path / 'x.rrd'))
    assert done.returncode == 0, done.stderr
    rerun = str(Path(sys.executable).with_name('rerun'))
    verified = subprocess.run([rerun, 'rrd', 'verify', str(tmp_path / 'x.rrd')],
                              capture_output=True, text=True, timeout=60,
                              env={**os.environ, 'RERUN_ANALYTICS': 'off'})
    assert verified.returncode == 0, verified.stderr
    series = {}
    for chunk in RrdReader(str(tmp_path / 'x.rrd')).store().stream():
        batch = chunk.to_record_batch()
        if chunk.is_static or 'Scalars:scalars' not in batch.schema.names:
            continue
        t = batch.column('sim_time').cast(pa.int64()).to_numpy()
        v = [row[0] for row in batch.column('Scalars:scalars').to_pylist()]
        series.setdefault(chunk.entity_path, {}).update(zip(t.tolist(), v))
    joints = _joint_states(rec, '/drivetrain/joint_states')
    springs = _joint_states(rec, '/drivetrain/spring_torques')
    for k in (0, 99, 199):
        stamp = joints[k].header.stamp.sec * 10 ** 9 + joints[k].header.stamp.nanosec
        for j, name in enumerate(joints[k].name):
            assert series[f'/chain/speed/{name}'][stamp] == joints[k].velocity[j]
            assert series[f'/chain/angle/{name}'][stamp] == joints[k].position[j]
        for j, name in enumerate(springs[k].name):
            assert series[f'/chain/torque/{name}'][stamp] == springs[k].effort[j]
            assert series[f'/chain/twist/{name}'][stamp] == springs[k].position[j]
    assert all(len(series[f'/chain/speed/{n}']) == 200 for n in joints[0].name)
    # The machine: a disc an inertia, its mark from the disc's centre, 30 frames a second.
    from drivetrain_sim.core.elements.assembly import assemble
    from drivetrain_sim.viz.chain_schematic import machine
    frames = {}
    for chunk in RrdReader(str(tmp_path / 'x.rrd')).store().stream():
        if chunk.entity_path == '/schematic/marks' and not chunk.is_static:
            batch = chunk.to_record_batch()
            frames.update(zip(batch.column('sim_time').cast(pa.int64()).to_numpy().tolist(),
                              batch.column('LineStrips2D:strips').to_pylist()))
    discs = machine(assemble(description.load('config/drivetrain_rwd.yaml'))).discs
    assert len(discs) == 9 and 5 <= len(frames) <= 7, sorted(frames)
    for strips in frames.values():       # rerun keeps float32: 1e-6 of the picture
        marks = np.array(strips)
        assert np.allclose(marks[:, 0], [d[1] for d in discs], rtol=0, atol=1e-5)
        lengths = np.linalg.norm(marks[:, 1] - marks[:, 0], axis=1)
        assert np.allclose(lengths, [d[2] for d in discs], rtol=0, atol=1e-5)


def test_a_described_recording_with_a_parameter_change_reruns_it_from_the_tick_after(tmp_path):
    # The same ticks written again by the recorder, with a live change of propshaft.stiffness.
    from drivetrain_sim.ros.recorder import read_parameters, Recorder
    scenario = tmp_path / 'rwd.yaml'
    scenario.write_text(SCENARIO.format(model='config/drivetrain_rwd.yaml')
                        .replace('duration: 2.0', 'duration: 0.1'))
    rec = tmp_path / 'rwd.mcap'
    assert _run('simulate', str(scenario), '--out', str(rec)).returncode == 0
    initial, _ = read_parameters(rec)
    changed = tmp_path / 'changed.mcap'
    recorder = Recorder(str(changed), parameters=initial, node_name='/drivetrain_sim',
                        overwrite=True, blocking=True)
    topics = _messages(rec)
    types = {'/drivetrain/joint_states': 'sensor_msgs/msg/JointState',
             '/drivetrain/spring_torques': 'sensor_msgs/msg/JointState',
             '/engine/throttle': 'std_msgs/msg/Float64'}
    for topic in types:
        recorder.add_topic(topic, types[topic])
    stamps = np.arange(1, 101, dtype=np.int64) * 1_000_000
    recorder.write_block(list(types), stamps,
                         [np.array([np.frombuffer(m, np.uint8) for m in topics[t]])
                          for t in types])
    recorder.parameter_change({'propshaft.stiffness': 9000.0}, 50_000_000)
    assert recorder.close()['state'] == 'closed'
    assert len(read_parameters(changed)[1]) == 1
    done = _run('simulate', str(changed), '--out', str(tmp_path / 'x.mcap'), '--json')
    assert done.returncode == 0, done.stderr
    parted = json.loads(done.stdout)['divergence']
    # The ticks were made without the change: the re-run parts at the first tick after it.
    assert parted['identical'] is False and abs(parted['time'] - 0.051) < 1e-12, parted
    changes = read_parameters(tmp_path / 'x.mcap')[1]
    assert changes == [(50_000_000, {'propshaft.stiffness': 9000.0})]
    # The same drive in Python, the stiffness changed after the 50th tick.
    values = dict(P.defaults(), **{'load.final_drive_ratio': 1.0, 'load.wheel_radius': 0.31})
    engine_map = P.engine_map(values)
    d = description.load('config/drivetrain_rwd.yaml')
    sim = ChainSimulator(d, step=5e-4, load=P.road_load(values), compiled=False)
    sim.set_engine(ThrottleTorque(0.3, engine_map))
    sim.steady_start(100.0)
    pedal = np.interp(1e-3 * np.arange(100), [0.0, 2.0], [0.3, 0.9])
    sim.drive(2, pedal[:50], np.zeros(50), engine_map)
    sim.set_description(d.with_values({'propshaft.stiffness': 9000.0}))
    out, _ = sim.drive(2, pedal[50:], np.zeros(50), engine_map)
    joints = _joint_states(tmp_path / 'x.mcap', '/drivetrain/joint_states')
    assert len(joints) == 100
    assert np.allclose(joints[-1].position, out.angles[-1], rtol=1e-9, atol=1e-9)
    assert np.allclose(joints[-1].velocity, out.speeds[-1], rtol=1e-9, atol=1e-9)


def test_info_tells_element_parameters_from_the_paper_cars_of_the_same_name(tmp_path):
    """The RWD car's inertias engine and vehicle name engine.inertia and vehicle.inertia."""
    scenario = tmp_path / 'rwd.yaml'
    scenario.write_text(SCENARIO.format(model='config/drivetrain_rwd.yaml')
                        .replace('duration: 2.0', 'duration: 0.05'))
    rec = tmp_path / 'rwd.mcap'
    done = _run('simulate', str(scenario), '--out', str(rec), '--set',
                'propshaft.stiffness=9000', '--set', 'vehicle.inertia=150')
    assert done.returncode == 0, done.stderr
    info = _run('info', str(rec))
    assert info.returncode == 0, info.stderr
    lines = info.stdout.splitlines()
    elements = lines.index("  element parameters that differ from the description's values "
                           '(2 of 48):')
    assert lines[elements + 1:elements + 3] == [
        "    propshaft.stiffness = 9000.0  (the description's 12000.0)",
        "    vehicle.inertia = 150.0  (the description's 139.0)"]
    # Not among the node's parameters with the paper car's default (15.5 kg·m²).
    assert not any('(default 15.5)' in line for line in lines), info.stdout
    (which,) = [line for line in lines if line.startswith('  which is which:')]
    assert 'engine.inertia, vehicle.inertia here are element parameters' in which
    as_json = json.loads(_run('info', str(rec), '--json').stdout)
    assert as_json['shadowed'] == ['engine.inertia', 'vehicle.inertia']
    assert as_json['element_non_default']['vehicle.inertia'] == [150.0, 139.0]
    assert 'vehicle.inertia' not in as_json['parameters']
    assert len(as_json['elements']) == 48


STEADY = '''duration: 3.0
parameters:
  model: {file: config/drivetrain_rwd.yaml}
  load: {model: constant, torque: 530.4}
  initial: {speed: 150.0}
points:
  - {time: 0.0, torque: 100.0}
'''


def test_the_order_map_of_a_chain_reads_the_forced_response_of_each_order(tmp_path):
    """
    A steady drive of the RWD car at 150 rad/s: each order's torque into the vehicle.

    Mg = 100 N·m against a load of 100 · 1.36 · 3.9 N·m: the speed holds. The
    reference is the linear steady response (core.chain_analysis.forced_response)
    to each order's amplitude of the table (amplitude + per_mean_torque · Mg)
    through Assembly.load_springs(): within 3 % (the Hann frames' estimate).
    The dual-mass flywheel isolates the firing order 2 so well that order 1
    leads at the tyres. `view` draws the map and the Campbell diagram.
    """
    from rerun.chunk import RrdReader
    from drivetrain_sim.core.chain_analysis import forced_response
    from drivetrain_sim.core.elements.assembly import assemble
    from drivetrain_sim.files.chain_recording import read_chain
    from drivetrain_sim.viz import chain_view
    scenario = tmp_path / 'steady.yaml'
    scenario.write_text(STEADY)
    rec = tmp_path / 'steady.mcap'
    assert _run('simulate', str(scenario), '--out', str(rec)).returncode == 0
    run = read_chain(rec)
    orders = chain_view.orders_of(run)
    a = assemble(description.load('config/drivetrain_rwd.yaml'))
    speed = float(np.mean(np.abs(run.speeds[run.time > 0.5, 0])))
    assert abs(speed - 150.0) < 5.0
    for order, amplitude in ((1.0, 0.03 * 100), (2.0, 20 + 1.1 * 100), (4.0, 5 + 0.35 * 100)):
        response = forced_response(a, [order * speed]).torques[0] @ a.load_springs()
        expected = abs(response) * amplitude
        got = float(np.nanmax(orders.amplitude[np.argmin(np.abs(orders.orders - order))]))
        assert abs(got - expected) <= 0.03 * expected, (order, got, expected)
    assert orders.dominant_order == 1.0
    done = _run('view', str(rec), '--save', str(tmp_path / 'x.rrd'))
    assert done.returncode == 0, done.stderr
    paths = {chunk.entity_path for chunk in RrdReader(str(tmp_path / 'x.rrd')).store().stream()}
    assert {'/order/map/image', '/order/campbell/image', '/order/map/axes'} <= paths


def test_a_recording_with_a_pendulum_absorber_reruns_bit_for_bit_and_departs_on_a_change(
        tmp_path):
    """The RWD car with its pendulum: the re-run is the recording; pendulum.order moves it."""
    scenario = tmp_path / 'pendulum.yaml'
    scenario.write_text(SCENARIO.format(model='config/drivetrain_rwd_pendulum.yaml')
                        .replace('duration: 2.0', 'duration: 0.5'))
    rec = tmp_path / 'pendulum.mcap'
    assert _run('simulate', str(scenario), '--out', str(rec)).returncode == 0
    again = _run('simulate', str(rec), '--out', str(tmp_path / 'again.mcap'), '--json')
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)['divergence']['identical'] is True
    ours, theirs = _messages(tmp_path / 'again.mcap'), _messages(rec)
    assert len(ours['/drivetrain/joint_states']) == 500
    assert ours['/drivetrain/joint_states'] == theirs['/drivetrain/joint_states']
    detuned = _run('simulate', str(rec), '--out', str(tmp_path / 'detuned.mcap'), '--set',
                   'pendulum.order=3.0', '--json')
    assert detuned.returncode == 0, detuned.stderr
    parted = json.loads(detuned.stdout)['divergence']
    assert parted['identical'] is False and 'pendulum.order' in parted['reason']

"""
The node running a described drivetrain (model.file), through a real node on loopback.

The shipped rear-wheel-drive car: fast mode to MCAP, read back with rosbags
(not our encoder) against the same drive stepped here in Python
(ChainSimulator, compiled=False) to 1e-9; `info` and `analyze --config
REC.mcap` on that recording with no other file; in lockstep a throttle input
and a live propshaft.stiffness change against the same offline drive with
the change at the same tick; a bad description refused at start in one line.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from rclpy.parameter import Parameter

from drivetrain_sim.core import parameters as P
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.loads import ConstantTorque, ThrottleTorque
from drivetrain_sim.core.runtime import Runtime
from drivetrain_sim.files import description
from ros_harness import Harness, node_process, to_ns
from testkit import communicate, read_back

RWD = 'config/drivetrain_rwd.yaml'
MS = 1_000_000
NAMES = ['engine', 'flywheel', 'gearbox_in', 'gearbox_out', 'pinion', 'differential',
         'wheel_left', 'wheel_right', 'vehicle']

pytestmark = pytest.mark.usefixtures('ros')


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', *args],
                          capture_output=True, text=True, timeout=180)


def _offline(values=None):
    """Return the RWD car's ChainSimulator in Python, steady at the node's initial speed."""
    v = dict(P.defaults(), **(values or {}))
    sim = ChainSimulator(description.load(RWD), step=v['timing.step'], load=P.road_load(v),
                         compiled=False)
    sim.set_engine(ConstantTorque(v['engine.mean_torque']))
    sim.steady_start(v['initial.speed'])
    return sim, v


def test_fast_mode_chain_runs_to_mcap_and_info_and_analyze_read_it(tmp_path):
    rec = tmp_path / 'rwd.mcap'
    h = Harness(f'/chain_fast_{os.getpid()}', [
        Parameter('model.file', value=RWD), Parameter('timing.mode', value='fast'),
        Parameter('timing.duration', value=0.2), Parameter('load.model', value='road'),
        Parameter('recording.enabled', value=True),
        Parameter('recording.path', value=str(rec))])
    try:
        h.wait_for(h.stop_event.is_set, 60.0, 'timing.duration reached')
    finally:
        h.close()
    data = read_back(rec)
    joints = [m for _, m in data[f'{h.ns}/drivetrain/joint_states']]
    springs = [m for _, m in data[f'{h.ns}/drivetrain/spring_torques']]
    shaft = [m.data for _, m in data[f'{h.ns}/drivetrain/shaft_torque']]
    assert len(joints) == len(springs) == len(shaft) == 200 == h.node._published
    assert list(joints[0].name) == NAMES
    assert f'{h.ns}/drivetrain/absorber_torque' not in data     # the RWD car has none
    # The same 200 periods of 2 steps, at engine.mean_torque, stepped here in Python.
    sim, v = _offline({'load.model': 'road'})
    sim.set_load(P.road_load(v))
    out, _ = sim.drive(2, np.full(200, np.nan), np.full(200, v['engine.mean_torque']), None)
    got = np.array([m.position for m in joints])
    assert np.max(np.abs(got - out.angles)) <= 1e-9 * np.max(np.abs(out.angles))
    got = np.array([m.velocity for m in joints])
    assert np.max(np.abs(got - out.speeds)) <= 1e-9 * np.max(np.abs(out.speeds))
    torques = np.array([m.effort for m in springs])
    peak = np.max(np.abs(out.torques))
    assert np.max(np.abs(torques - out.torques)) <= 1e-9 * peak
    # shaft_torque: the two tyres' torques into the vehicle inertia.
    tyres = out.torque('tyre_left') + out.torque('tyre_right')
    assert np.max(np.abs(np.array(shaft) - tyres)) <= 1e-9 * peak
    assert [to_ns(m.header.stamp) for m in joints[:2]] == [MS, 2 * MS]
    # drivetrain/state: every inertia and every spring by name, the same numbers.
    states = [m for _, m in data[f'{h.ns}/drivetrain/state']]
    assert len(states) == 200 and list(states[0].inertia_names) == NAMES
    assert list(states[0].coupling_names) == list(springs[0].name)
    assert [list(m.inertia_angles) for m in states] == [list(m.position) for m in joints]
    assert [list(m.coupling_torques) for m in states] == [list(m.effort) for m in springs]
    assert [list(m.coupling_twist_rates) for m in states] == [list(m.velocity)
                                                              for m in springs]
    assert [to_ns(m.header.stamp) for m in states] == [to_ns(m.header.stamp) for m in joints]
    # The recording alone: analyze gives what the description file gives, info names it.
    from_rec = _cli('analyze', '--config', str(rec), '--json')
    from_file = _cli('analyze', '--set', f'model.file={RWD}', '--json')
    assert from_rec.returncode == 0, from_rec.stderr
    a, b = json.loads(from_rec.stdout), json.loads(from_file.stdout)
    assert a['modes'] == b['modes'] and a['campbell']['crossings'] == b['campbell']['crossings']
    info = _cli('info', str(rec))
    assert info.returncode == 0, info.stderr
    assert 'a described drivetrain' in info.stdout and 'peaks:' not in info.stdout


def test_lockstep_throttle_and_a_live_stiffness_move_the_chain_as_offline(tmp_path):
    h = Harness(f'/chain_lock_{os.getpid()}', [
        Parameter('model.file', value=RWD), Parameter('use_sim_time', value=True),
        Parameter('input_timeout', value=10.0)])
    try:
        assert h.get_parameter('propshaft.stiffness') == 12000.0
        assert h.describe('propshaft.stiffness').floating_point_range
        h.wait_connected()
        h.tick(0)
        for k in range(1, 101):
            if k == 20:
                h.publish('engine/throttle', 0.5)
                h.wait_inputs(1)
            if k == 50:
                (result,) = h.set_parameters(propshaft__stiffness=6000.0)
                assert result.successful, result.reason
            h.tick(k * MS)
        (refused,) = h.set_parameters(propshaft__stifness=1.0)
        assert not refused.successful and 'propshaft.stiffness' in refused.reason
        got = {to_ns(m.header.stamp): m for m in h.joints}
    finally:
        h.close()
    sim, v = _offline()
    engine_map = P.engine_map(v)
    rows = []
    for k in range(1, 101):
        if k == 20:         # taken before /clock 20 ms: that period runs on it
            sim.set_engine(ThrottleTorque(0.5, engine_map))
        if k == 50:         # set before /clock 50 ms: the next cycle runs with it
            sim.set_description(sim.description.with_values({'propshaft.stiffness': 6000.0}))
        rows.append(sim.advance(2))
    for k in (19, 20, 21, 50, 51, 100):
        o, m = rows[k - 1], got[k * MS]
        assert list(m.name) == NAMES
        assert np.allclose(m.position, o.angles, rtol=1e-9, atol=1e-9), k
        assert np.allclose(m.velocity, o.speeds, rtol=1e-9, atol=1e-9), k
    # The stiffness change is in the motion: the unchanged car differs at the end.
    same, _ = _offline()
    same.set_engine(ThrottleTorque(0.5, engine_map))
    same.advance(38)
    same.set_engine(ThrottleTorque(0.5, engine_map))
    assert not np.allclose(same.advance(162).angles, rows[-1].angles, rtol=1e-6, atol=1e-9)


def test_a_bad_description_is_refused_at_start_in_one_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('inertias: [{name: engine, inertia: 0.1}, {name: vehicle, inertia: 10.0}]\n'
                   'couplings:\n'
                   '  - {name: shaft, between: [engine, vehicle], stifness: 100.0}\n')
    proc = node_process(f'/chain_bad_{os.getpid()}', f'model.file:={bad}')
    _, err = communicate(proc, timeout=60)
    assert proc.returncode == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'shaft' in lines[0] and 'stiffness' in lines[0], err


def test_the_paper_car_described_keeps_the_three_mass_topics_of_the_default_node():
    """
    model.file = the paper's car: its topics are the built-in car's (its own 6×6 Simulator).

    The reference is core.runtime.Runtime, the paper car's own path, run here
    cycle by cycle with the same absorber.stiffness change at the same tick.
    """
    h = Harness(f'/chain_paper_{os.getpid()}', [
        Parameter('model.file', value='config/drivetrain_paper.yaml'),
        Parameter('use_sim_time', value=True)])
    try:
        h.wait_connected()
        h.tick(0)
        for k in range(1, 61):
            if k == 30:
                (result,) = h.set_parameters(absorber__stiffness=150.0)
                assert result.successful, result.reason
            h.tick(k * MS)
        h.wait_for(lambda: len(h.absorber_state) >= 61, 5.0, 'the absorber states')
        shaft = {to_ns(m.header.stamp): m for m in h.joints}
        torques, absorber = [m.data for m in h.shaft], [m.data for m in h.absorber]
        states = list(h.absorber_state)
    finally:
        h.close()
    rt = Runtime()
    ref = []
    for k in range(61):
        if k == 30:
            rt.apply({'absorber.stiffness': 150.0})
        ref.append(rt.advance(0 if k == 0 else 2, 0.0).outputs)
    peak = max(abs(o.shaft_torque) for o in ref)
    assert len(torques) == len(absorber) == 61
    unchanged = Runtime()
    unchanged.advance(120, 0.0)
    assert abs(unchanged.advance(0, 0.0).outputs.absorber_torque - absorber[-1]) > 1e-3 * peak
    for k, o in enumerate(ref):
        assert abs(torques[k] - o.shaft_torque) <= 1e-9 * peak, k
        assert abs(absorber[k] - o.absorber_torque) <= 1e-9 * peak, k
        assert list(shaft[k * MS].name) == ['engine', 'vehicle', 'absorber']
        assert np.allclose(shaft[k * MS].velocity,
                           [o.engine_speed, o.vehicle_speed, o.absorber_speed],
                           rtol=1e-9, atol=1e-9), k
        assert states[k].position[0] == pytest.approx(o.absorber_angle - o.engine_angle,
                                                      abs=1e-9)

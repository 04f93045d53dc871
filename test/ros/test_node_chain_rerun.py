"""
The node running a described drivetrain, streamed to rerun: every inertia and spring by name.

A lockstep run of the shipped rear-wheel-drive car saved to an .rrd is
verified by `rerun rrd verify` and read back with rerun's own reader: each
inertia's speed and each spring's torque equals what the node published on
drivetrain/joint_states and drivetrain/spring_torques at the same stamp,
and the throttle input shows from the cycle it drove.
"""

import os

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from drivetrain_sim.core.inputs import THROTTLE
from drivetrain_sim.files import description
from drivetrain_sim.core.elements.assembly import assemble
from ros_harness import DEEP_BEST_EFFORT, Harness, to_ns
from rerun_kit import read_rrd, verify

RWD = 'config/drivetrain_rwd.yaml'
MS = 1_000_000

pytestmark = pytest.mark.usefixtures('ros')


@pytest.mark.filterwarnings('ignore:RRD file has no footer')
def test_a_chain_saved_live_verifies_and_holds_every_element_as_published(tmp_path):
    path = tmp_path / 'chain.rrd'
    h = Harness(f'/chain_rerun_{os.getpid()}', [
        Parameter('model.file', value=RWD), Parameter('use_sim_time', value=True),
        Parameter('input_timeout', value=10.0), Parameter('rerun.mode', value='save'),
        Parameter('rerun.path', value=str(path))])
    springs = []
    h.probe.create_subscription(JointState, 'drivetrain/spring_torques', springs.append,
                                DEEP_BEST_EFFORT)
    try:
        h.wait_connected()
        h.tick(0)
        joints = {}
        for k in range(1, 201):
            if k == 100:
                h.publish(THROTTLE, 0.7)
                h.wait_inputs(1)
            m = h.tick(k * MS)
            joints[to_ns(m.header.stamp)] = m
        h.wait_for(lambda: len(springs) >= 201, 5.0, 'the spring torques')
        status = h.node.viewer.status()
    finally:
        h.close()
    assert status['samples_added'] == 201 and status['errors'] == 0, status
    check = verify(path)
    assert check.returncode == 0, check.stdout + check.stderr
    temporal, static = read_rrd(path)
    a = assemble(description.load(RWD))
    assert len(a.names) == 9 and len(a.spring_names) == 7
    for k, name in enumerate(a.names):
        times, values = temporal[f'/chain/speed/{name}']
        got = dict(zip(times.tolist(), values.tolist()))
        assert all(got[t] == m.velocity[k] for t, m in joints.items()), name
        assert f'/chain/angle/{name}' in temporal and f'/chain/speed/{name}' in static
    by_stamp = {to_ns(m.header.stamp): m for m in springs}
    for k, name in enumerate(a.spring_names):
        times, values = temporal[f'/chain/torque/{name}']
        got = dict(zip(times.tolist(), values.tolist()))
        assert set(by_stamp) <= set(got), name
        assert all(got[t] == m.effort[k] for t, m in by_stamp.items()), name
    times, throttle = temporal['/input/throttle']
    # Taken before /clock 100 ms: the cycle ending at 100 ms ran on it, the one before not.
    assert throttle[times == 100 * MS][0] == 0.7 and throttle[times == 99 * MS][0] == 0.0
    times, kmh = temporal['/speed/vehicle_kmh']
    assert np.all(np.isfinite(kmh)) and kmh.size == 201
    assert '/torque/shaft' not in temporal          # the paper car's paths are not logged
    # The chain's machine: a mark a disc a frame (30 a simulated second, the first
    # once the fit window and the scale are there: none within this 0.2 s).
    assert {'/schematic/discs', '/schematic/labels', '/schematic/links'} <= static


@pytest.mark.filterwarnings('ignore:RRD file has no footer')
def test_a_chain_in_fast_mode_streams_its_machine_live(tmp_path):
    """1 s in fast mode: the schematic's frames stream, a mark a disc, 30 a simulated second."""
    import pyarrow as pa
    from rerun.chunk import RrdReader
    from drivetrain_sim.viz.chain_schematic import machine
    path = tmp_path / 'fast.rrd'
    h = Harness(f'/chain_rerun_fast_{os.getpid()}', [
        Parameter('model.file', value=RWD), Parameter('timing.mode', value='fast'),
        Parameter('timing.duration', value=1.0), Parameter('rerun.mode', value='save'),
        Parameter('rerun.path', value=str(path))])
    try:
        h.wait_for(h.stop_event.is_set, 60.0, 'timing.duration reached')
    finally:
        h.close()
    assert verify(path).returncode == 0
    frames = {}
    for chunk in RrdReader(str(path)).store().stream():
        if chunk.entity_path == '/schematic/marks' and not chunk.is_static:
            batch = chunk.to_record_batch()
            frames.update(zip(batch.column('sim_time').cast(pa.int64()).to_numpy().tolist(),
                              batch.column('LineStrips2D:strips').to_pylist()))
    discs = machine(assemble(description.load(RWD))).discs
    # A frame needs the 0.25-s fit window centred on it: 0.125 s .. 0.875 s, 30 a second.
    times = np.array(sorted(frames)) / 1e9
    assert 21 <= times.size <= 24 and np.allclose(np.diff(times), 1 / 30, atol=1.5e-3), times
    assert abs(times[0] - 0.125) <= 2e-3 and 0.875 - 1 / 30 <= times[-1] <= 0.875, times
    for strips in frames.values():
        assert np.allclose(np.array(strips)[:, 0], [d[1] for d in discs], rtol=0, atol=1e-5)

"""The node's own recording: read back by rosbags and rerun, re-simulated offline, on bad paths."""

import itertools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter

from drivetrain_sim.core.inputs import THROTTLE, TORQUE
from drivetrain_sim.ros.recorder import read_parameters
from drivetrain_sim.ros.simulate import simulate
from ros_harness import Harness, params_from_file, to_ns
from testkit import PAPER_CONFIG as CONFIG, read_back

RERUN = Path(sys.executable).parent / 'rerun'
MS = 1_000_000
_names = itertools.count()


pytestmark = pytest.mark.usefixtures('ros')


def recording_node(path, *extra, paper=True, lockstep=True):
    """Return a Harness whose node records to path."""
    params = (params_from_file(CONFIG) if paper else []) + [
        Parameter('recording.enabled', value=True),
        Parameter('recording.path', value=str(path))] + list(extra)
    if lockstep:
        params.append(Parameter('use_sim_time', value=True))
    return Harness(f'/rec_test_{os.getpid()}_{next(_names)}', params)


def lockstep_drive(h, ticks=200):
    """Tick the node through `ticks` ms with a few inputs (one refused) and one change."""
    h.wait_connected()
    h.tick(0)
    schedule = {20: (TORQUE, 260.0), 60: (TORQUE, math.nan), 90: (THROTTLE, 0.5)}
    for k in range(1, ticks + 1):
        if k in schedule:
            before = h.node.runtime.inputs.received + h.node.runtime.inputs.refused
            h.publish(*schedule[k])
            h.wait_for(lambda: h.node.runtime.inputs.received + h.node.runtime.inputs.refused
                       > before, 5.0, 'the input')
        if k == 100:
            (result,) = h.set_parameters(absorber__inertia=0.0055)
            assert result.successful
        h.tick(k * MS)


def test_lockstep_recording_holds_everything_and_resimulates_bit_for_bit(tmp_path):
    """Counts equal what was published, values decode equal, and simulate reproduces them."""
    path = tmp_path / 'lockstep.mcap'
    h = recording_node(path)
    try:
        lockstep_drive(h)
        h.wait_for(lambda: len(h.shaft) >= 201, 5.0, 'all outputs at the probe')
        received = [m.data for m in h.shaft]
        received_joints = [(to_ns(m.header.stamp), tuple(m.position)) for m in h.joints]
    finally:
        h.close()
    assert not Path(str(path) + '.part').exists()
    data = read_back(path)
    ns = h.ns
    # published count == recorded count, on every output topic
    assert len(data[f'{ns}/drivetrain/joint_states']) == 201 == h.node._published
    for topic in ('shaft_torque', 'absorber_torque', 'vehicle_speed', 'absorber_state'):
        assert len(data[f'{ns}/drivetrain/{topic}']) == 201, topic
    assert [m.data for _, m in data[f'{ns}/drivetrain/shaft_torque']] == received
    assert [(to_ns(m.header.stamp), tuple(m.position))
            for _, m in data[f'{ns}/drivetrain/joint_states']] == received_joints
    torques = [m.data for _, m in data[f'{ns}/engine/torque']]
    assert torques[0] == 260.0 and math.isnan(torques[1]) and len(torques) == 2
    assert [m.data for _, m in data[f'{ns}/engine/throttle']] == [0.5]
    assert len(data['/clock']) == 201
    initial, changes = read_parameters(path)
    assert initial['absorber.inertia'] == 0.005 and initial['run.mode'] == 'external'
    assert changes == [(99 * MS, {'absorber.inertia': 0.0055})]
    check = subprocess.run(['timeout', '60', str(RERUN), 'mcap', 'check', str(path)],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    same = simulate(str(path), out=str(tmp_path / 'again.mcap'))
    assert same['ticks'] == 201 and same['inputs_refused'] == 1
    assert all(v == 0.0 for v in same['difference_to_recording'].values()), same
    other = simulate(str(path), out=str(tmp_path / 'other.mcap'),
                     assignments=['absorber.inertia=0.007'])
    assert other['difference_to_recording']['shaft_torque'] > 1.0
    again = read_back(tmp_path / 'again.mcap')
    assert again[f'{ns}/drivetrain/shaft_torque'][5][1].data == received[5]
    # drivetrain/state: the node's, and simulate's of the same drive, agree.
    live = [m for _, m in data[f'{ns}/drivetrain/state']]
    offline = [m for _, m in again[f'{ns}/drivetrain/state']]
    assert len(live) == len(offline) == 201
    assert [to_ns(m.header.stamp) for m in live] == [to_ns(m.header.stamp) for m in offline]
    assert [list(m.inertia_angles) for m in live] == [list(m.inertia_angles) for m in offline]
    assert [m.input_source for m in live] == [m.input_source for m in offline]
    assert {m.input_source for m in live} == {0, 1, 2}       # parameter, torque, throttle
    for a, b in zip(live, offline):
        assert (math.isnan(a.input_age) and math.isnan(b.input_age)) or \
            a.input_age == pytest.approx(b.input_age, abs=1e-9)
        # A throttle's Mg: the node's from the period's last step, simulate's from the
        # map at the tick's speed; a constant Mg is the same number.
        assert a.mean_torque == pytest.approx(b.mean_torque, rel=0 if a.input_source < 2
                                              else 1e-3)
    # What info, export and view read of it (files.recording, not rosbags' messages).
    from drivetrain_sim.files.recording import read_run
    from drivetrain_sim.files.run_info import inputs_in_effect
    from drivetrain_sim.files.run_table import table
    run = read_run(path)
    assert list(run.input_source.value) == [float(m.input_source) for m in live]
    sources = inputs_in_effect(run)['input_sources']
    assert sources == {name: sum(m.input_source == code for m in live) for code, name in
                       ((0, 'parameter'), (1, 'engine/torque'), (2, 'engine/throttle'))}
    columns = table(run).columns
    assert list(columns['mean_torque_nm']) == [m.mean_torque for m in live]
    assert np.array_equal(columns['input_age_s'], [m.input_age for m in live], equal_nan=True)


@pytest.mark.parametrize('path, words', [
    ('/dev/full', 'No space left on device'),
    (str(Path(__file__)) + '/inside_a_file.mcap', 'Not a directory'),
])
def test_unwritable_path_is_reported_and_the_simulation_goes_on(path, words):
    """/dev/full or a path under a file: ERROR naming path and OS error; outputs go on."""
    h = recording_node(path, lockstep=False)
    try:
        h.wait_for(lambda: len(h.joints) > 1500, 20.0, 'outputs despite the failed recording')
        h.wait_for(lambda: (h.diagnostic('drivetrain_sim: recorder') or (0,))[0] == 2, 5.0,
                   'recorder ERROR in /diagnostics')
        level, message, values = h.diagnostic('drivetrain_sim: recorder')
        assert words in message and path.split('/')[-1] in message
        assert values['state'] == 'error'
        stamps = [to_ns(m.header.stamp) for m in h.joints[-500:]]
        assert np.all(np.diff(stamps) == MS)
    finally:
        h.close()


def test_replay_drives_a_fresh_node_like_the_recorded_one(tmp_path):
    """Replaying a lockstep recording's inputs and /clock into a new node gives its outputs."""
    first = tmp_path / 'first.mcap'
    h = recording_node(first)
    try:
        lockstep_drive(h, ticks=150)
    finally:
        h.close()
    second = tmp_path / 'second.mcap'
    h2 = recording_node(second)
    try:
        h2.wait_connected()
        env = dict(os.environ)
        cli = Path(sys.executable).parent / 'drivetrain-sim'
        done = subprocess.run([str(cli), 'replay', str(first), '--clock', '--namespace',
                               h2.ns], capture_output=True, text=True, timeout=120, env=env)
        assert done.returncode == 0, done.stderr
        assert '2 torque, 1 throttle, 151 clock' in done.stdout
        h2.wait_for(lambda: len(h2.joints) >= 151, 10.0, 'the replayed outputs')
    finally:
        h2.close()
    a = [m.data for _, m in read_back(first)[f'{h.ns}/drivetrain/shaft_torque']]
    b = [m.data for _, m in read_back(second)[f'{h2.ns}/drivetrain/shaft_torque']]
    # The parameter change is a service call, not an input: replay does not repeat it,
    # so the runs agree exactly up to it (tick 100) and differ after.
    assert b[:100] == a[:100]
    assert a[120] != b[120]


def test_fast_mode_recording_drops_nothing(tmp_path):
    """Fast mode outruns the disk: the recorder holds the loop back, every sample is kept."""
    path = tmp_path / 'fast.mcap'
    h = recording_node(path, Parameter('timing.mode', value='fast'),
                       Parameter('timing.duration', value=3.0), lockstep=False)
    try:
        h.wait_for(h.stop_event.is_set, 120.0, 'the fast run to end')
    finally:
        h.close()
    data = read_back(path)
    stamps = [to_ns(m.header.stamp) for _, m in data[f'{h.ns}/drivetrain/joint_states']]
    assert len(stamps) == 3000 == h.node._published
    assert np.all(np.diff(stamps) == MS)
    assert len(data['/clock']) == 3000
    assert h.node.recorder.status()['dropped'] == 0

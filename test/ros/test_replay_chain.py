"""
`drivetrain-sim replay` and `simulate` of a described drivetrain's node recording (loopback).

A lockstep recording of the shipped rear-wheel-drive car (a torque, a
throttle, a live propshaft.stiffness change) is replayed with --clock into a
fresh node running the same description: with --parameters the fresh node's
own recording holds every inertia and spring bit for bit as the first, and
the change stamped where the first has it; without, the runs agree exactly up
to the change and part after it, and the CLI says the change was left out.
A node that runs another drivetrain than the recording is refused in one line.
`simulate REC` re-runs the same recording offline by the node's rule, its
live change included, bit for bit.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter

from drivetrain_sim.core.inputs import THROTTLE, TORQUE
from drivetrain_sim.files.chain_recording import read_chain
from drivetrain_sim.ros.recorder import read_parameters
from ros_harness import Harness

RWD = 'config/drivetrain_rwd.yaml'
CLI = Path(sys.executable).parent / 'drivetrain-sim'
MS = 1_000_000
TICKS = 150
CHANGE_TICK = 100

pytestmark = pytest.mark.usefixtures('ros')


def chain_node(name, path, model=RWD):
    """Return a Harness whose lockstep node runs `model` and records to path."""
    return Harness(f'/{name}_{os.getpid()}', [
        Parameter('model.file', value=model), Parameter('use_sim_time', value=True),
        Parameter('input_timeout', value=10.0), Parameter('recording.enabled', value=True),
        Parameter('recording.path', value=str(path))])


@pytest.fixture(scope='module')
def source(tmp_path_factory):
    """Record TICKS ms of the RWD car in lockstep: two inputs and one live change."""
    path = tmp_path_factory.mktemp('chain_replay') / 'source.mcap'
    h = chain_node('chain_source', path)
    try:
        h.wait_connected()
        h.tick(0)
        for k in range(1, TICKS + 1):
            if k in (20, 70):
                h.publish(*((TORQUE, 180.0) if k == 20 else (THROTTLE, 0.6)))
                h.wait_inputs(1 if k == 20 else 2)
            if k == CHANGE_TICK:
                (result,) = h.set_parameters(propshaft__stiffness=6000.0)
                assert result.successful, result.reason
            h.tick(k * MS)
    finally:
        h.close()
    return path


def replay_into(path, h, *more):
    """Run `drivetrain-sim replay path --clock` into h's namespace; return the process."""
    h.wait_connected()
    return subprocess.run([str(CLI), 'replay', str(path), '--clock', '--namespace', h.ns,
                           *more], capture_output=True, text=True, timeout=180,
                          env=dict(os.environ))


def test_replay_with_parameters_gives_the_recorded_chain_bit_for_bit(source, tmp_path):
    again = tmp_path / 'again.mcap'
    h = chain_node('chain_again', again)
    try:
        done = replay_into(source, h, '--parameters')
        assert done.returncode == 0, done.stderr
        assert f'1 torque, 1 throttle, {TICKS + 1} clock, 1 parameter changes' in done.stdout
        assert 'not replayed' not in done.stderr
        h.wait_for(lambda: len(h.joints) >= TICKS + 1, 10.0, 'the replayed outputs')
    finally:
        h.close()
    a, b = read_chain(source), read_chain(again)
    assert b.names == a.names and b.spring_names == a.spring_names and len(a.names) == 9
    assert np.array_equal(b.stamps, a.stamps) and a.stamps.size == TICKS + 1
    for field in ('angles', 'speeds', 'efforts', 'twists', 'torques'):
        assert np.array_equal(getattr(b, field), getattr(a, field)), field
    change = [(CHANGE_TICK - 1) * MS, {'propshaft.stiffness': 6000.0}]
    assert [list(c) for c in read_parameters(source)[1]] == [change]
    assert [list(c) for c in read_parameters(again)[1]] == [change]


def test_replay_without_parameters_parts_at_the_change_and_says_so(source, tmp_path):
    again = tmp_path / 'unchanged.mcap'
    h = chain_node('chain_unchanged', again)
    try:
        done = replay_into(source, h)
        assert done.returncode == 0, done.stderr
        assert f'1 torque, 1 throttle, {TICKS + 1} clock' in done.stdout
        assert '1 recorded parameter changes were not replayed' in done.stderr
        h.wait_for(lambda: len(h.joints) >= TICKS + 1, 10.0, 'the replayed outputs')
    finally:
        h.close()
    a, b = read_chain(source), read_chain(again)
    # Up to the tick the change acted on, every inertia agrees exactly; after it the
    # propshaft's twist tells the stiffer (unchanged) car from the recorded one.
    assert np.array_equal(b.angles[:CHANGE_TICK], a.angles[:CHANGE_TICK])
    assert np.array_equal(b.torques[:CHANGE_TICK], a.torques[:CHANGE_TICK])
    k = a.spring_names.index('propshaft')
    assert abs(a.twists[-1, k] - b.twists[-1, k]) > 0.1 * abs(b.twists[-1, k])
    assert read_parameters(again)[1] == []


def test_replay_into_a_node_of_another_drivetrain_is_refused_in_one_line(source, tmp_path):
    h = chain_node('chain_other', tmp_path / 'other.mcap', model='config/drivetrain_paper.yaml')
    try:
        done = replay_into(source, h)
    finally:
        h.close()
    assert done.returncode == 1, done.stdout + done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in done.stderr, done.stderr
    assert 'another drivetrain' in lines[0] and 'nothing was replayed' in lines[0], lines[0]
    assert done.stdout == ''


def resimulate(path, out, *more):
    """Run `drivetrain-sim simulate REC --json`; return its result."""
    done = subprocess.run([str(CLI), 'simulate', str(path), '--out', str(out), '--json',
                           *more], capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_a_node_recording_of_a_chain_reruns_with_its_live_change_bit_for_bit(
        source, tmp_path):
    """
    `simulate REC` of the lockstep node's recording: the node's rule, the change included.

    Every inertia and spring bit for bit, and the re-run's own file holds the
    change at the recorded stamp. With --set of the changed parameter at its
    start value the recorded change is skipped: the runs part at the first
    tick after it, and the report names the override.
    """
    again = tmp_path / 'again.mcap'
    result = resimulate(source, again)
    assert result['divergence']['identical'] is True, result['divergence']
    assert result['difference_to_recording'] == {'angle': 0.0, 'speed': 0.0, 'torque': 0.0}
    assert result['ticks'] == TICKS + 1 and result['inputs_refused'] == 0
    a, b = read_chain(source), read_chain(again)
    assert np.array_equal(b.stamps, a.stamps)
    for field in ('angles', 'speeds', 'twists', 'torques'):
        assert np.array_equal(getattr(b, field), getattr(a, field)), field
    assert read_parameters(again)[1] == read_parameters(source)[1]
    # The re-run's file re-runs by the same rule, to the same numbers.
    twice = resimulate(again, tmp_path / 'twice.mcap')
    assert twice['divergence']['identical'] is True, twice['divergence']
    kept = resimulate(source, tmp_path / 'kept.mcap', '--set', 'propshaft.stiffness=12000')
    parted = kept['divergence']
    assert parted['identical'] is False and 'propshaft.stiffness' in parted['reason']
    assert parted['time'] == pytest.approx(CHANGE_TICK * 1e-3, abs=1e-12), parted

"""
The launch car's driver inputs through a real lockstep node, and its recording re-run.

A lockstep node runs config/drivetrain_rwd_launch.yaml with a short
input_timeout: a throttle, driver/clutch engagements, four refusals (a
clutch outside [0, 1], NaN, a gear out of range, a gear change with the
clutch engaged), the clutch falling back to clutch.engagement when its
input goes stale, a gear change with the clutch released, and live changes
of clutch.capacity and propshaft.lash; a change of gearbox.gear to neutral
(which leaves the gearbox's output connected to nothing) is refused in one
line. Checked: each refusal is one WARN line on /rosout and is in the
recording; `drivetrain-sim simulate REC` re-runs the recording by the
node's rule (its clutch and gear inputs as received, its live changes at
their stamps) bit for bit; with --set of a changed quantity at its start
value the re-run departs at the first tick after that change (so the
change took effect in the node). `replay REC --clock --parameters` into a
fresh node gives its recording bit for bit. The pendulum car's lockstep
recording with a live pendulum.damping change re-runs bit for bit the same way.
"""

import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, Int32

from drivetrain_sim.core.inputs import THROTTLE
from drivetrain_sim.files.chain_recording import read_chain
from ros_harness import Harness
from testkit import read_back

LAUNCH = 'config/drivetrain_rwd_launch.yaml'
PENDULUM = 'config/drivetrain_rwd_pendulum.yaml'
CLI = Path(sys.executable).parent / 'drivetrain-sim'
MS = 1_000_000
TICKS = 200
TIMEOUT = 0.05              # input_timeout, s: 50 ticks
CAPACITY_TICK, LASH_TICK = 60, 80
#: The refusals, each published before tick 20, and what its WARN line names.
REFUSED = ((Float64, 'driver/clutch', 2.0, 'driver/clutch = 2.0 is not allowed'),
           (Float64, 'driver/clutch', math.nan, 'driver/clutch = nan is not allowed'),
           (Int32, 'driver/gear', 9, 'driver/gear = 9 is not allowed'),
           (Int32, 'driver/gear', 2, 'driver/gear 1 to 2 refused: the clutch is engaged'))

pytestmark = pytest.mark.usefixtures('ros')


def lockstep(name, model, path, *more):
    """Return a Harness whose lockstep node runs `model` and records to path."""
    return Harness(f'/{name}_{os.getpid()}', [
        Parameter('model.file', value=model), Parameter('use_sim_time', value=True),
        Parameter('input_timeout', value=TIMEOUT), Parameter('recording.enabled', value=True),
        Parameter('recording.path', value=str(path)), *more])


@pytest.fixture(scope='module')
def launch(tmp_path_factory):
    """Record the launch car in lockstep; return (path, engagements a tick, warnings, refusal)."""
    path = tmp_path_factory.mktemp('driver_rerun') / 'launch.mcap'
    h = lockstep('launch_rerun', LAUNCH, path)
    warnings = []
    h.probe.create_subscription(
        Log, '/rosout', lambda m: warnings.append(m.msg) if m.level == 30 else None, 100)
    pubs = {'driver/clutch': h.probe.create_publisher(Float64, 'driver/clutch', 10),
            'driver/gear': h.probe.create_publisher(Int32, 'driver/gear', 10)}
    driver, chain = h.node.runtime.driver, h.node.runtime.chain
    engagements, gears = [], []

    def send(topic, value, done, what):
        kind = Int32 if topic == 'driver/gear' else Float64
        pubs[topic].publish(kind(data=value))
        h.wait_for(done, 10.0, what)

    try:
        h.wait_connected()
        h.wait_for(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()),
                   10.0, 'driver topics connected')
        h.tick(0)
        for k in range(1, TICKS + 1):
            if k == 5:
                h.publish(THROTTLE, 0.3)
                h.wait_inputs(1)
            elif k == 10:
                send('driver/clutch', 0.4, lambda: driver.engagement == 0.4, 'clutch 0.4')
            elif k == 20:
                for n, (_, topic, value, _) in enumerate(REFUSED, 1):
                    # Apart by more than the WARN's 1 s throttle: a line each.
                    time.sleep(1.05)
                    send(topic, value, lambda n=n: driver.refused >= n, f'refusal {n}')
            elif k == 40:
                send('driver/clutch', 0.7, lambda: driver.engagement == 0.7, 'clutch 0.7')
            elif k == CAPACITY_TICK:
                (result,) = h.set_parameters(clutch__capacity=200.0)
                assert result.successful, result.reason
            elif k == LASH_TICK:
                (result,) = h.set_parameters(propshaft__lash=0.008)
                assert result.successful, result.reason
            elif k == 100:
                send('driver/clutch', 0.0, lambda: driver.engagement == 0.0, 'clutch 0')
            elif k == 110:
                send('driver/gear', 2, lambda: driver.gear == 2, 'second gear')
            elif k == 120:
                send('driver/clutch', 1.0, lambda: driver.engagement == 1.0, 'clutch 1')
            elif k == 150:
                (neutral,) = h.set_parameters(gearbox__gear=0)
            h.tick(k * MS)
            engagements.append(chain.description.element('clutch').engagement)
            gears.append(chain.description.element('gearbox').gear)
        h.wait_for(lambda: len(warnings) >= len(REFUSED), 10.0, 'the WARN lines')
    finally:
        h.close()
    return path, engagements, gears, warnings, neutral


def test_clutch_falls_back_to_its_parameter_when_stale(launch):
    """Each tick's engagement: the latest fresh driver/clutch, else clutch.engagement (0)."""
    _, engagements, gears, _, _ = launch
    # Tick k (k ms) runs on the inputs offered at (k - 1) ms; fresh while k − offer ≤ 50 ms.
    expected = {k: 0.0 for k in range(1, TICKS + 1)}
    for start, value in ((10, 0.4), (40, 0.7), (100, 0.0), (120, 1.0)):
        for k in range(start, start + 50):
            expected[k] = value
    # Away from the ±1 tick where the age meets the timeout in rounding, every tick.
    edges = {start + d for start in (10, 40, 100, 120) for d in (49, 50)}
    got = {k: e for k, e in zip(range(1, TICKS + 1), engagements)}
    assert {k: v for k, v in got.items() if k not in edges} == \
        {k: v for k, v in expected.items() if k not in edges}
    # The gear: first until the change with the clutch released, then second.
    assert gears == [1] * 109 + [2] * (TICKS - 109)


def test_each_refusal_is_one_warn_line_and_is_recorded(launch):
    path, _, _, warnings, neutral = launch
    refused = [w for w in warnings if w.startswith('refused driver/')]
    assert len(refused) == len(REFUSED), warnings
    for line, (_, topic, _, says) in zip(refused, REFUSED):
        assert '\n' not in line and says in line, line
    assert 'release it (driver/clutch 0)' in refused[3]
    assert 'from 0 (pedal down) to 1 (pedal up)' in refused[0]
    data = read_back(path)
    ns = next(t for t in data if t.endswith('/driver/clutch')).rsplit('/driver/', 1)[0]
    clutches = [m.data for _, m in data[f'{ns}/driver/clutch']]
    assert clutches[:1] + clutches[3:] == [0.4, 0.7, 0.0, 1.0]
    assert clutches[1] == 2.0 and math.isnan(clutches[2])
    assert [m.data for _, m in data[f'{ns}/driver/gear']] == [9, 2, 2]
    # A change that takes the structure apart is refused in one line, and not recorded.
    assert not neutral.successful and '\n' not in neutral.reason
    assert 'gearbox.gear' in neutral.reason and 'driver/gear' in neutral.reason, neutral.reason


def resimulate(path, out, *more):
    """Run `drivetrain-sim simulate REC --json`; return its result."""
    done = subprocess.run([str(CLI), 'simulate', str(path), '--out', str(out), '--json',
                           *more], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _same(a, b):
    assert np.array_equal(b.stamps, a.stamps)
    for field in ('angles', 'speeds', 'twists', 'torques'):
        assert np.array_equal(getattr(b, field), getattr(a, field)), field


def test_the_launch_recording_reruns_bit_for_bit_with_its_driver_inputs(launch, tmp_path):
    path = launch[0]
    again = tmp_path / 'again.mcap'
    result = resimulate(path, again)
    assert result['divergence']['identical'] is True, result['divergence']
    assert result['ticks'] == TICKS + 1 and result['inputs_refused'] == len(REFUSED)
    a, b = read_chain(path), read_chain(again)
    _same(a, b)
    # The re-run's file holds the driver inputs as they were taken, with their types.
    data = read_back(again)
    gears = [m.data for _, m in data[f'{a.namespace}/driver/gear']]
    assert gears == [9, 2, 2] and all(isinstance(g, int) for g in gears)
    clutches = [m.data for _, m in data[f'{a.namespace}/driver/clutch']]
    assert clutches[:2] + clutches[3:] == [0.4, 2.0, 0.7, 0.0, 1.0] and math.isnan(clutches[2])


@pytest.mark.parametrize('name, start, tick', [('clutch.capacity', 280.0, CAPACITY_TICK),
                                               ('propshaft.lash', 0.004, LASH_TICK)])
def test_a_rerun_without_a_live_change_departs_at_it(launch, tmp_path, name, start, tick):
    kept = resimulate(launch[0], tmp_path / 'kept.mcap', '--set', f'{name}={start}')
    parted = kept['divergence']
    assert parted['identical'] is False and name in parted['reason']
    assert parted['time'] == pytest.approx(tick * 1e-3, abs=1e-12), parted


def test_replay_into_a_fresh_node_gives_the_launch_recording_bit_for_bit(launch, tmp_path):
    """`replay REC --clock --parameters`: the driver topics go out too, refused ones included."""
    again = tmp_path / 'replayed.mcap'
    h = lockstep('launch_replayed', LAUNCH, again)
    try:
        h.wait_connected()
        done = subprocess.run([str(CLI), 'replay', str(launch[0]), '--clock', '--parameters',
                               '--namespace', h.ns], capture_output=True, text=True,
                              timeout=300, env=dict(os.environ))
        assert done.returncode == 0, done.stderr
        assert '6 clutch, 3 gear' in done.stdout and '2 parameter changes' in done.stdout
        h.wait_for(lambda: len(h.joints) >= TICKS + 1, 10.0, 'the replayed outputs')
        assert h.node.runtime.driver.refused == len(REFUSED)
    finally:
        h.close()
    _same(read_chain(launch[0]), read_chain(again))


def test_the_pendulum_recording_reruns_bit_for_bit(tmp_path):
    path = tmp_path / 'pendulum.mcap'
    h = lockstep('pendulum_rerun', PENDULUM, path)
    try:
        h.wait_connected()
        h.tick(0)
        for k in range(1, 121):
            if k == 10:
                h.publish(THROTTLE, 0.5)
                h.wait_inputs(1)
            if k == 60:
                (result,) = h.set_parameters(pendulum__damping=0.02)
                assert result.successful, result.reason
            h.tick(k * MS)
    finally:
        h.close()
    result = resimulate(path, tmp_path / 'again.mcap')
    assert result['divergence']['identical'] is True, result['divergence']
    _same(read_chain(path), read_chain(tmp_path / 'again.mcap'))
    kept = resimulate(path, tmp_path / 'kept.mcap', '--set', 'pendulum.damping=0.002')
    assert kept['divergence']['identical'] is False
    assert kept['divergence']['time'] == pytest.approx(0.060, abs=1e-12)

"""
`drivetrain-sim demo` (the launch from standstill) through its two real nodes on loopback.

A short mode (the launch's first 4 s: idle, the clutch let in, first gear)
runs the real command; each node's recording is read back with mcap's
reader and rclpy's deserializer, independently of the demo's own summary:
the engine speed of every tick of the ramp never below the run's
engine.stall_speed nor negative, the clutch slipping then stuck, and the
slip energy the demo prints (the node's own count) against the work of the
Coulomb clutch rebuilt from the recorded pedal and slip speed.
"""

import glob
import os
import subprocess
import sys

from mcap.reader import make_reader
import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drivetrain_sim.files import description

CAPACITY = 280.0      # the launch car's clutch.capacity, N·m (kinetic, μ = 1)
#: Slip energy, rebuilt at the recording's 1 kHz against the node's own count at its
#: 0.5-ms step: the pedal's held value and the rectangle rule differ by a few %.
ENERGY_TOLERANCE = 0.05


def _read(path):
    """Return the ramp's (times s, engine speed, slip speed, pedal), stall speed, summary."""
    joints, throttle, clutch, params = [], [], [], None
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        for record in reader.iter_metadata():
            if record.name == 'drivetrain_sim.parameters':
                params = dict(record.metadata)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.topic.endswith('/drivetrain/joint_states'):
                m = deserialize_message(message.data, JointState)
                joints.append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                               list(m.name), list(m.velocity)))
            elif channel.topic.endswith('/engine/throttle'):
                throttle.append(message.log_time)
            elif channel.topic.endswith('/driver/clutch'):
                clutch.append((message.log_time, deserialize_message(message.data,
                                                                     Float64).data))
    return joints, throttle, clutch, params


def test_the_launch_demo_keeps_the_engine_above_its_stall_speed(tmp_path):
    out = subprocess.run(
        [sys.executable, '-m', 'drivetrain_sim.cli.main', 'demo', '--duration', '4',
         '--no-view', '--directory', str(tmp_path)],
        capture_output=True, text=True, timeout=240, env=dict(os.environ))
    assert out.returncode == 0, out.stderr[-2000:]
    assert 'stayed above its stall speed in both' in out.stdout, out.stdout
    car = description.load('config/drivetrain_rwd_launch.yaml')
    clutch = car.element('clutch')
    assert clutch.capacity == CAPACITY and clutch.engagement == 0.0
    a, b = clutch.between
    for case in ('with_absorber', 'without_absorber'):
        files = glob.glob(str(tmp_path / f'launch-{case}-*.mcap'))
        assert len(files) == 1, files
        joints, throttle, pedal, params = _read(files[0])
        stall = float(params['engine.stall_speed'])
        assert stall == 50.0
        # The demo's window: the ticks stamped within the throttle's samples. In real time
        # the recorder drops rather than hold the loop back, and a node that cannot keep
        # the pace under load simulates less than the demo's wall time: the ticks it kept
        # are what is judged.
        ramp = [(t, n, v) for t, n, v in joints if throttle[0] <= t <= throttle[-1]]
        assert len(ramp) > 500
        names = ramp[0][1]
        engine = np.array([v[names.index('engine')] for _, _, v in ramp])
        assert engine.min() >= stall and engine.min() > 0.0, (case, engine.min())
        # Idling at the start: order 2's 20 N·m at 168 rad/s on the crank's 0.14 kg·m²
        # swings it by about ±1 rad/s, with the dual-mass flywheel's mode on top.
        assert abs(engine[0] - 84.0) < 3.0
        slip = np.array([v[names.index(a)] - v[names.index(b)] for _, _, v in ramp])
        assert slip[0] > 80.0                          # slipping at first
        # The pedal in effect at each tick (as recorded, the latest sample before it).
        times = np.array([t for t, _, _ in ramp])
        pt = np.array([t for t, _ in pedal])
        pv = np.array([v for _, v in pedal])
        k = np.searchsorted(pt, times, side='right') - 1
        e = np.where(k >= 0, pv[np.maximum(k, 0)], 0.0)
        stuck = np.flatnonzero(slip == 0.0)
        if stuck.size:
            # A stick at part engagement may break away on the driveline's swing (a loaded
            # run: stuck at pedal 0.44, slipping again 30 ms later, up to 80 rad/s); with
            # the pedal fully up (280 N·m) it holds.
            again = stuck[0] + np.flatnonzero(slip[stuck[0]:] != 0.0)
            assert np.all(e[again] < 1.0), (case, e[again].max())
        # The pedal comes up from 0.8 s to 3.0 s of the ramp, the clutch sticks for good
        # by about 1.9 s: a node that simulated 3.6 s must show it held to the end.
        if ramp[-1][0] - ramp[0][0] > 3.6e9:
            assert stuck.size >= 200 and np.all(slip[-200:] == 0.0), (case, stuck.size)
        else:
            print(f'\n{case}: the node simulated {(ramp[-1][0] - ramp[0][0]) / 1e9:.2f} s '
                  'of the ramp under load: lock-up not judged (the offline test below does)')
        # The Coulomb clutch's work: e·capacity·|w| over the ticks, e the pedal in effect.
        dt = np.diff(times, append=times[-1] + 10**6) / 1e9
        rebuilt = float(np.sum(e * CAPACITY * np.abs(slip) * dt))
        line = next(x for x in out.stdout.splitlines() if x.startswith(case))
        printed = float(line.split(' kJ')[0].split()[-1]) * 1e3
        slipping = np.abs(slip) > 0.0
        if np.all(dt[slipping] < 1.5e-3):           # every tick of the slip recorded
            assert abs(printed - rebuilt) <= ENERGY_TOLERANCE * rebuilt, \
                (case, printed, rebuilt)
        else:
            print(f'\n{case}: ticks of the slip dropped by the recorder: energy not compared')
        print(f'\n{case}: engine min {engine.min():.1f} rad/s, slip energy printed '
              f'{printed:.0f} J, rebuilt {rebuilt:.0f} J')


def test_the_shipped_run_up_offline_keeps_the_engine_above_its_stall_speed(tmp_path):
    """config/scenario_runup.yaml through `simulate`, with its absorber and without."""
    import json
    from drivetrain_sim.files import scenario
    run = scenario.load('config/scenario_runup.yaml')
    stall = run.parameters['engine.stall_speed']
    assert stall == 50.0 and run.clutch[0] == 0.0 and set(run.gear) == {1}
    for k, model in enumerate(('config/drivetrain_rwd_launch_absorber.yaml',
                               'config/drivetrain_rwd_launch.yaml')):
        done = subprocess.run(
            [sys.executable, '-m', 'drivetrain_sim.cli.main', 'simulate',
             'config/scenario_runup.yaml', '--set', f'model.file={model}',
             '--out', str(tmp_path / f'{k}.mcap'), '--json'],
            capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        summary = json.loads(done.stdout)['summary']
        low, high = summary['engine_speed_range']
        assert low >= stall and high > 400.0, (model, low, high)   # ran up in first
        assert summary['clutch']['first_stuck'] is not None

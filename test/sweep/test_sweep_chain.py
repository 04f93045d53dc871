"""
`drivetrain-sim sweep` of a described drivetrain (model.file in its spec), by the real command.

The axes are element quantities (propshaft.stiffness, dual_mass_flywheel.damping
of config/drivetrain_rwd.yaml, copied beside the spec and named relative to it);
the metrics the chain's own (a named spring's peak |torque|, the engine's lowest
speed). Each row is held to `drivetrain-sim simulate` of the same design, its
MCAP decoded with rclpy; the table read with duckdb. Bad names get one line.
"""

import shutil
import subprocess
import sys

import duckdb
from mcap.reader import make_reader
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

TINY = """duration: 0.4
points:
  - {time: 0.0, throttle: 0.3}
  - {time: 0.4, throttle: 0.9}
"""
SPEC = """parameters:
  model: {file: car.yaml}
  load: {final_drive_ratio: 1.0, wheel_radius: 0.31}
  initial: {speed: 100.0}
axes:
  propshaft.stiffness: [6000.0, 24000.0]
  dual_mass_flywheel.damping: [%s]
drives: [tiny.yaml]
metrics: [%s]
"""


def _cli(*args, cwd):
    return subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', *args],
                          capture_output=True, text=True, timeout=240, cwd=cwd)


@pytest.fixture(scope='module')
def folder(tmp_path_factory):
    """Make a folder with the RWD car as car.yaml, a short drive and the spec."""
    root = tmp_path_factory.mktemp('sweep_chain')
    shutil.copy('config/drivetrain_rwd.yaml', root / 'car.yaml')
    (root / 'tiny.yaml').write_text(TINY)
    (root / 'spec.yaml').write_text(SPEC % ('2.0', 'propshaft.torque_max, engine_speed_min, '
                                                   'half_shaft_left.twist_max'))
    return root


def _peaks(path):
    """Return the rclpy-decoded spring torques and engine speeds of a recording."""
    springs, speeds, names = [], [], None
    with open(path, 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            if channel.topic == '/drivetrain/spring_torques':
                msg = deserialize_message(message.data, JointState)
                names = list(msg.name)
                springs.append((list(msg.effort), list(msg.position)))
            elif channel.topic == '/drivetrain/joint_states':
                speeds.append(deserialize_message(message.data, JointState).velocity[0])
    return names, springs, speeds


def test_element_quantities_are_axes_and_each_row_is_its_simulate(folder):
    done = _cli('sweep', 'spec.yaml', '--out', 'table.parquet', '--serial', cwd=folder)
    assert done.returncode == 0, done.stderr
    con = duckdb.connect()
    result = con.execute(f"SELECT * FROM read_parquet('{folder / 'table.parquet'}') "
                         'ORDER BY design')
    names = [d[0] for d in result.description]
    table = [dict(zip(names, r)) for r in result.fetchall()]
    assert len(table) == 2 and all(r['error'] is None for r in table)
    assert {'propshaft.stiffness', 'dual_mass_flywheel.damping', 'propshaft.torque_max',
            'engine_speed_min', 'half_shaft_left.twist_max'} <= set(names)
    peaks = []
    for row in table:
        out = folder / f"design{row['design']}.mcap"
        ran = _cli('simulate', 'tiny.yaml', '--out', str(out), '--set', 'model.file=car.yaml',
                   '--set', 'load.final_drive_ratio=1.0', '--set', 'load.wheel_radius=0.31',
                   '--set', 'initial.speed=100.0', '--set',
                   f"propshaft.stiffness={row['propshaft.stiffness']}", '--set',
                   'dual_mass_flywheel.damping=2.0', cwd=folder)
        assert ran.returncode == 0, ran.stderr
        springs, torques, speeds = _peaks(out)
        k, h = springs.index('propshaft'), springs.index('half_shaft_left')
        # The same arithmetic (one compiled drive): equal, not close.
        assert row['propshaft.torque_max'] == max(abs(t[0][k]) for t in torques)
        assert row['half_shaft_left.twist_max'] == max(abs(t[1][h]) for t in torques)
        assert row['engine_speed_min'] == min(speeds)
        peaks.append(row['propshaft.torque_max'])
    # The axis is the element's: the stiffer shaft gives another peak.
    assert peaks[0] != peaks[1] and np.isfinite(peaks).all()


@pytest.mark.parametrize('damping, metrics, expected', [
    ('2.0', 'propshaft.torque_maxx', "unknown metric 'propshaft.torque_maxx' (closest: "
                                     "'propshaft.torque_max')"),
    ('-1.0', 'engine_speed_min', 'dual_mass_flywheel.damping = -1.0'),
    ('2.0', 'shaft_torque_max', "unknown metric 'shaft_torque_max'"),
])
def test_bad_chain_specs_are_refused_in_one_line(folder, damping, metrics, expected):
    (folder / 'bad.yaml').write_text(SPEC % (damping, metrics))
    done = _cli('sweep', 'bad.yaml', '--out', 'bad.parquet', '--serial', cwd=folder)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], done.stderr
    assert not (folder / 'bad.parquet').exists()


def test_an_unknown_element_quantity_gets_the_closest(folder):
    (folder / 'typo.yaml').write_text(SPEC.replace('propshaft.stiffness', 'propshaft.stifness')
                                      % ('2.0', 'engine_speed_min'))
    done = _cli('sweep', 'typo.yaml', '--out', 'typo.parquet', '--serial', cwd=folder)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "closest: 'propshaft.stiffness'" in done.stderr


def test_a_recording_of_the_chain_is_a_drive_and_its_own_design_gives_its_peaks(folder):
    ran = _cli('simulate', 'tiny.yaml', '--out', 'rec.mcap', '--set', 'model.file=car.yaml',
               '--set', 'load.final_drive_ratio=1.0', '--set', 'load.wheel_radius=0.31',
               '--set', 'initial.speed=100.0', cwd=folder)
    assert ran.returncode == 0, ran.stderr
    (folder / 'rec_spec.yaml').write_text('parameters: {model: {file: car.yaml}}\n'
                                          'axes: {propshaft.stiffness: [12000.0, 6000.0]}\n'
                                          'drives: [rec.mcap]\n')
    done = _cli('sweep', 'rec_spec.yaml', '--out', 'rec.parquet', '--serial', cwd=folder)
    assert done.returncode == 0, done.stderr
    table = duckdb.connect().execute(
        f"SELECT * FROM read_parquet('{folder / 'rec.parquet'}') ORDER BY design")
    names = [d[0] for d in table.description]
    rows = [dict(zip(names, r)) for r in table.fetchall()]
    springs, torques, _ = _peaks(folder / 'rec.mcap')
    # The default metrics: every spring's peak, and the engine's lowest speed.
    assert [n for n in names if n.endswith('.torque_max')] == [f'{s}.torque_max'
                                                               for s in springs]
    # Design 0 is the recorded propshaft (12000 N*m/rad): the recording's own peaks.
    for k, spring in enumerate(springs):
        assert rows[0][f'{spring}.torque_max'] == max(abs(t[0][k]) for t in torques)
    assert rows[1]['propshaft.torque_max'] != rows[0]['propshaft.torque_max']

"""
The chain readers take drivetrain/state where a described drivetrain's recording has it.

`simulate` of the launch scenario writes drivetrain/state a tick; read_chain
gives its vehicle speed and input in effect a tick (ChainRun.state), checked
against ROS's own deserializer (rclpy.serialization over mcap's reader, not
rosbags, which read_chain uses), and `export` writes them as the paper car's
table does (mean_torque_nm, input_source, input_age_s, vehicle_speed_m_s).
"""

import csv
from pathlib import Path
import subprocess
import sys

from mcap.reader import make_reader
import numpy as np
from rclpy.serialization import deserialize_message

from drivetrain_sim.files.chain_recording import read_chain, STATE_FIELDS

CLI = Path(sys.executable).parent / 'drivetrain-sim'


def cli(*args):
    """Run drivetrain-sim; return its stdout (it must exit 0)."""
    done = subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_read_chain_and_export_give_drivetrain_state_of_each_tick(tmp_path):
    from drivetrain_sim_interfaces.msg import DrivetrainState
    path = tmp_path / 'launch.mcap'
    cli('simulate', 'config/scenario_launch.yaml', '--set', 'timing.duration=1.0',
        '--out', path)
    run = read_chain(path)
    assert set(run.state) == set(STATE_FIELDS)
    with open(path, 'rb') as f:
        states = [deserialize_message(m.data, DrivetrainState) for _, c, m in
                  make_reader(f).iter_messages(topics=['/drivetrain/state'])]
    assert len(states) == run.stamps.size == 1000
    stamps = [s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec for s in states]
    assert stamps == run.stamps.tolist()
    for name in STATE_FIELDS:
        theirs = np.array([float(getattr(s, name)) for s in states])
        assert np.array_equal(run.state[name], theirs, equal_nan=True), name
    # The launch's throttle opens at 0.5 s: Mg in effect leaves the idle then.
    assert run.state['input_source'][0] == DrivetrainState.SOURCE_THROTTLE
    assert np.ptp(run.state['mean_torque']) > 1.0
    out = tmp_path / 'launch.csv'
    cli('export', path, '--csv', out)
    with open(out, newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1000
    for column, name in (('mean_torque_nm', 'mean_torque'), ('input_source', 'input_source'),
                         ('input_age_s', 'input_age'), ('vehicle_speed_m_s', 'vehicle_speed')):
        # Floats as repr: they read back bit for bit.
        got = np.array([float(r[column]) for r in rows])
        assert np.array_equal(got, run.state[name], equal_nan=True), column

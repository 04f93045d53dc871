"""
`drivetrain-sim simulate` of the launch scenario, and the re-run of its own recording.

The recording holds the scenario's clutch (driver/clutch, Float64) and gear
(driver/gear, Int32, as the node takes it) of each tick, read back by
rosbags; `simulate REC` re-runs it with that clutch and gear, bit for bit,
through the change to second gear at 6 s (without them it would part at
the first tick the clutch moves).
"""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np

from drivetrain_sim.files.chain_recording import read_chain
from testkit import read_back

CLI = Path(sys.executable).parent / 'drivetrain-sim'


def simulate(source, out, *more):
    """Run `drivetrain-sim simulate SOURCE --json`; return its result."""
    done = subprocess.run([str(CLI), 'simulate', str(source), '--out', str(out), '--json',
                           *more], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_the_launch_scenario_s_recording_reruns_with_its_clutch_and_gear(tmp_path):
    first = tmp_path / 'launch.mcap'
    simulate('config/scenario_launch.yaml', first, '--set', 'timing.duration=6.5')
    gears = [m.data for _, m in read_back(first)['/driver/gear']]
    assert len(gears) == 6500 and set(gears) == {1, 2} and isinstance(gears[0], int)
    run = read_chain(first)
    assert np.array_equal(run.driver['driver/gear'][1], gears)
    clutch = run.driver['driver/clutch'][1]
    assert clutch.min() == 0.0 and clutch.max() == 1.0
    again = simulate(first, tmp_path / 'again.mcap')
    assert again['divergence']['identical'] is True, again['divergence']
    b = read_chain(tmp_path / 'again.mcap')
    for field in ('angles', 'speeds', 'torques'):
        assert np.array_equal(getattr(b, field), getattr(run, field)), field
    assert np.array_equal(b.driver['driver/gear'][1], gears)

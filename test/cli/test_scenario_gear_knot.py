"""A scenario's gear change where the clutch ramp starts: rounding is not an engaged clutch."""

from pathlib import Path
import subprocess
import sys

import pytest
import yaml

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def _scenario(tmp_path, change, clutch):
    """Write a launch-car scenario that changes gear at `change` s with the pedal `clutch`."""
    tree = {'duration': 1.0, 'interpolation': 'linear',
            'parameters': {'model': {'file': str(CONFIG / 'drivetrain_rwd_launch.yaml')},
                           'engine': {'idle_speed': 84.0, 'stall_speed': 50.0},
                           'initial': {'speed': 84.0},
                           'load': {'model': 'road', 'final_drive_ratio': 1.0,
                                    'wheel_radius': 0.31, 'vehicle_mass': 1450.0}},
            'points': [{'time': 0.0, 'throttle': 0.0, 'clutch': 0.0, 'gear': 1},
                       {'time': 0.2, 'throttle': 0.0, 'clutch': 0.0, 'gear': 1},
                       {'time': change, 'throttle': 0.0, 'clutch': clutch, 'gear': 2},
                       {'time': 0.9, 'throttle': 0.3, 'clutch': 1.0, 'gear': 2}]}
    path = tmp_path / 'gear.yaml'
    path.write_text(yaml.safe_dump(tree))
    return subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'simulate',
                           str(path), '--out', str(tmp_path / 'out.mcap')],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize('change', [0.35, 0.57, 0.7])
def test_a_gear_change_at_a_ramps_first_knot_is_taken(tmp_path, change):
    """0.35 = 35 x 0.01 s is 0.35000000000000003 as a tick: the pedal there is ~1e-16."""
    done = _scenario(tmp_path, change, 0.0)
    assert done.returncode == 0, done.stderr


def test_a_gear_change_with_the_clutch_engaged_is_still_refused(tmp_path):
    """The same change with the pedal at 0.2: one line, exit 2."""
    done = _scenario(tmp_path, 0.35, 0.2)
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'with the clutch engaged' in lines[0], done.stderr

"""analyze of a car with a clutch, gearbox and lash: the operating point it is linearized about."""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import yaml

from drivetrain_sim.files import description as D
from drivetrain_sim.sizing.chain_report import analyze_chain

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def _by_hand(tree):
    """Make the launch car linear by hand: a stuck clutch a 1:1 gear, first gear a gear."""
    for c in tree['couplings']:
        c.pop('lash', None)
        if c.get('kind') == 'clutch':
            for key in ('capacity', 'peak', 'engagement', 'slip_speeds', 'friction'):
                c.pop(key, None)
            c.update(kind='gear', ratio=1.0)
        elif c.get('kind') == 'gearbox':
            ratio = c['ratios'][c['gear'] - 1]
            for key in ('ratios', 'gear'):
                c.pop(key)
            c.update(kind='gear', ratio=ratio)
    return D.parse(tree)


def test_the_launch_car_is_linearized_stuck_in_contact_and_in_its_gear():
    """The modes are those of the same car with the clutch rigid, lash closed, gear fixed."""
    tree = yaml.safe_load((CONFIG / 'drivetrain_rwd_launch.yaml').read_text())
    switching = analyze_chain(D.parse(yaml.safe_load(
        (CONFIG / 'drivetrain_rwd_launch.yaml').read_text())))
    linear = analyze_chain(_by_hand(tree))
    got = [m['frequency_rad_s'] for m in switching.as_json()['modes']]
    want = [m['frequency_rad_s'] for m in linear.as_json()['modes']]
    np.testing.assert_allclose(got, want, rtol=1e-12)

    done = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'analyze', '--set',
                           f'model.file={CONFIG / "drivetrain_rwd_launch.yaml"}', '--json'],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    point = json.loads(done.stdout)['operating_point']
    assert point[:2] == ['clutch: stuck', 'gearbox: gear 1 (ratio 3.6)']
    assert 'propshaft: in contact (lash 0.004 rad taken up)' in point


def test_a_chain_without_switching_elements_has_no_operating_point_line():
    """The RWD car: nothing to hold, so analyze says nothing of it."""
    done = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'analyze', '--set',
                           f'model.file={CONFIG / "drivetrain_rwd.yaml"}'],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert 'linearized about' not in done.stdout

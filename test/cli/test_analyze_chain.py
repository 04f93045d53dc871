"""
`drivetrain-sim analyze` on a described drivetrain (model.file), through the real command.

Its natural frequencies are those of the assembled chain's K·v = ω²·M·v
solved here with scipy.linalg.eigh (an independent solver), its Campbell
crossings are ω_r / k for every order k and mode r in the range, the plots
are written, and a bad description is one line with exit code 2.
"""

import json
import math
import subprocess
import sys

import numpy as np
from scipy.linalg import eigh

from drivetrain_sim.core.elements.assembly import assemble
from drivetrain_sim.files import description

RWD = 'config/drivetrain_rwd.yaml'


def _run(*args):
    return subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', *args],
                          capture_output=True, text=True, timeout=120)


def test_analyze_gives_the_modes_and_campbell_crossings_of_the_rwd_car(tmp_path):
    done = _run('analyze', '--set', f'model.file={RWD}', '--set', 'propshaft.stiffness=9000',
                '--json', '--rpm-range', '600', '6000', '--plot', str(tmp_path))
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    a = assemble(description.load(RWD).with_values({'propshaft.stiffness': 9000.0}))
    omega2 = eigh(a.stiffness, a.mass, eigvals_only=True)
    expected = np.sqrt(omega2[1:])                     # the rigid mode left out
    got = np.array([m['frequency_rad_s'] for m in result['modes']])
    assert np.allclose(got, expected, rtol=1e-9)
    crossings = {(x['order'], x['mode']): x['engine_rpm'] for x in result['campbell']['crossings']}
    want = {(k, r + 1): w / k * 60.0 / (2.0 * math.pi)
            for k in (2.0, 4.0, 6.0, 1.0) for r, w in enumerate(expected)
            if 600.0 <= w / k * 60.0 / (2.0 * math.pi) <= 6000.0}
    assert crossings.keys() == want.keys() and len(want) >= 5
    for key, rpm in want.items():
        assert crossings[key] == np.float64(rpm) or abs(crossings[key] - rpm) <= 1e-9 * rpm
    assert result['inertias'][0] == 'engine' and len(result['inertias']) == 9
    for name in ('campbell.png', 'chain_modes.png'):
        assert (tmp_path / name).stat().st_size > 10000


def test_analyze_text_names_every_inertia_and_the_crossings():
    done = _run('analyze', '--set', 'model.file=config/drivetrain_rwd_6cyl.yaml')
    assert done.returncode == 0, done.stderr
    assert 'Campbell diagram' in done.stdout
    assert 'wheel_left' in done.stdout and '\n      3 ' in done.stdout


def test_a_bad_description_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(open(RWD, encoding='utf-8').read().replace('between: [engine, flywheel]',
                                                              'between: [engine, flywhel]'))
    done = _run('analyze', '--set', f'model.file={bad}')
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "dual_mass_flywheel: unknown inertia 'flywhel'" in lines[0]
    assert 'did you mean flywheel' in lines[0] and 'Traceback' not in done.stderr

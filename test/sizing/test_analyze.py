"""
sizing.analyze: the analysis as an object, without files, against closed forms.

The natural frequencies are the eigenvalues of the three-inertia chain of
eq. (1) built here from its matrices; the speeds follow from the engine order,
the wheel radius and the final drive; and as_json() is what `drivetrain-sim
analyze --json` prints beside the three keys only the command knows.
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from drivetrain_sim.core import parameters as P
from drivetrain_sim.sizing.analyze import analyze

VALUES = {'absorber.inertia': 0.006, 'shaft.damping': 3.0}
ORDER = 3.0
# RoadLoad's defaults: the built-in values name no other wheel radius nor final drive.
WHEEL_RADIUS, FINAL_DRIVE = 0.34, 4.1


@pytest.fixture(scope='module')
def result():
    """Analyze the built-in car with a heavier, damped absorber, in order 3."""
    return analyze(P.drivetrain(VALUES), VALUES, order=ORDER, points=201)


def _elastic(stiffness, inertia):
    """Return the nonzero undamped natural frequencies of M x'' + K x = 0, rad/s."""
    eig = np.linalg.eigvals(np.linalg.solve(np.diag(inertia), stiffness)).real
    return sorted(math.sqrt(v) for v in eig if v > 1e-6 * max(eig))


def test_natural_frequencies_are_those_of_the_chain(result):
    """Without the absorber sqrt(C(1/J1+1/J2)); with it, the 3x3 eigenproblem (rel 1e-9)."""
    p = P.drivetrain(VALUES)
    J1, J2, Jn, C, Cn = (p.engine_inertia, p.vehicle_inertia, p.absorber_inertia,
                         p.shaft_stiffness, p.absorber_stiffness)
    assert result.without_absorber['natural_frequencies_rad_s'] == pytest.approx(
        [math.sqrt(C * (1 / J1 + 1 / J2))], rel=1e-9)
    # The absorber's spring Cn ties Jn to the flywheel J1.
    K = np.array([[C + Cn, -C, -Cn], [-C, C, 0.0], [-Cn, 0.0, Cn]])
    assert result.with_absorber['natural_frequencies_rad_s'] == pytest.approx(
        _elastic(K, [J1, J2, Jn]), rel=1e-9)
    assert result.with_absorber['antiresonance']['frequency_rad_s'] == pytest.approx(
        math.sqrt(Cn / Jn), rel=1e-12)


def test_speeds_follow_the_order_the_wheel_and_the_final_drive(result):
    """Engine rpm = w/K * 60/(2 pi); km/h = engine speed * r / i * 3.6 (direct gear)."""
    for key in ('with_absorber', 'without_absorber'):
        for m in getattr(result, key)['modes']:
            engine = m['frequency_rad_s'] / ORDER
            assert m['engine_rpm'] == pytest.approx(engine * 60 / (2 * math.pi), rel=1e-12)
            assert m['vehicle_speed_km_h'] == pytest.approx(
                engine * WHEEL_RADIUS / FINAL_DRIVE * 3.6, rel=1e-12)


def test_as_json_is_what_the_command_prints(result, tmp_path):
    """`analyze --json` = command, config, ignored_parameters and then as_json(), in order."""
    assignments = [a for name, value in VALUES.items() for a in ('--set', f'{name}={value}')]
    full = analyze(P.drivetrain(VALUES), VALUES, order=ORDER)
    out = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli', 'analyze', '--json',
                          '--order', str(ORDER), *assignments], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path, env=dict(os.environ, MPLBACKEND='Agg'))
    assert out.returncode == 0, out.stderr
    printed = json.loads(out.stdout)
    assert list(printed)[:3] == ['command', 'config', 'ignored_parameters']
    assert printed.pop('command') == 'analyze' and printed.pop('config') is None
    assert printed.pop('ignored_parameters') == []
    assert list(printed) == list(full.as_json())
    assert printed == json.loads(json.dumps(full.as_json(), allow_nan=False))

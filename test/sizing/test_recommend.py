"""
sizing.recommend: the three recommendations as an object, without files.

(a) and (b) against their closed forms (Jn = Cn/w^2; Den Hartog's
f = 1/(1+mu), zeta = sqrt(3 mu / (8 (1+mu)^3)), Cn = Jn (f wp)^2), the
progress it reports, and as_json() against what `drivetrain-sim tune --json`
prints beside the three keys only the command knows.
"""

import json
import math
import os
import subprocess
import sys

import pytest

from drivetrain_sim.core import parameters as P
from drivetrain_sim.sizing.recommend import progress_units, recommend

VALUES = {'absorber.inertia': 0.006}


class _Recorded:
    """A progress that keeps what it was told."""

    def __init__(self):
        self.done = []

    def update(self, done=None, label=None):
        self.done.append(done)


@pytest.fixture(scope='module')
def recorded():
    """Recommend for the built-in car with a 6 g*m^2 budget; return it and its progress."""
    progress = _Recorded()
    return recommend(P.drivetrain(VALUES), VALUES, progress=progress), progress


def test_closed_forms(recorded):
    """(a): Jn = Cn/w^2 at the target; (b): Den Hartog's tuning and damping ratios."""
    result, _ = recorded
    target = result.target['frequency_rad_s']
    a = result.recommendations['paper_criterion']
    assert a['stiffness'] == P.drivetrain(VALUES).absorber_stiffness
    assert a['inertia'] == pytest.approx(a['stiffness'] / target ** 2, rel=1e-12)
    b = result.recommendations['den_hartog']
    mu = b['mass_ratio']
    assert mu == pytest.approx(b['inertia'] / b['effective_inertia'], rel=1e-12)
    assert b['tuning_ratio'] == pytest.approx(1 / (1 + mu), rel=1e-12)
    assert b['damping_ratio'] == pytest.approx(math.sqrt(3 * mu / (8 * (1 + mu) ** 3)),
                                               rel=1e-12)
    assert b['stiffness'] == pytest.approx(
        b['inertia'] * (b['tuning_ratio'] * b['primary_frequency_rad_s']) ** 2, rel=1e-9)
    assert b['inertia'] == pytest.approx(VALUES['absorber.inertia'], rel=1e-12)


def test_progress_ends_at_its_units(recorded):
    """The progress only moves forward and ends at progress_units(), what the bar expects."""
    _, progress = recorded
    done = [d for d in progress.done if d is not None]
    assert done == sorted(done)
    assert done[-1] == progress_units(False) == 8


def test_both_targets_are_refused():
    """A target frequency and a speed band at once: refused before anything runs."""
    with pytest.raises(ValueError, match='not both'):
        recommend(P.drivetrain({}), {}, frequency=200.0, speed_band=(20.0, 40.0))


def test_as_json_is_what_the_command_prints(recorded, tmp_path):
    """`tune --json` = command, config, ignored_parameters and then as_json(), no runup."""
    result, _ = recorded
    out = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli', 'tune', '--json',
                          '--set', 'absorber.inertia=0.006'], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path, env=dict(os.environ, MPLBACKEND='Agg'))
    assert out.returncode == 0, out.stderr
    printed = json.loads(out.stdout)
    assert [printed.pop(k) for k in ('command', 'config', 'ignored_parameters')] == \
        ['tune', None, []]
    assert 'runup' not in printed and result.runup is None
    assert list(printed) == list(result.as_json())
    assert printed == json.loads(json.dumps(result.as_json(), allow_nan=False))

"""
`drivetrain-sim analyze` and `drivetrain-sim tune` through the console, on the paper's GAZ.

Each command runs as a subprocess; the JSON is checked for its keys and
its numbers against closed forms computed here from config/gaz_paper.yaml
itself (read with yaml, not with the package).
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml
from testkit import PAPER_CONFIG as CONFIG

# RoadLoad's defaults (the paper's file names no wheel radius nor final drive).
WHEEL_RADIUS, FINAL_DRIVE = 0.34, 4.1


def _run(*args, check=True):
    env = dict(os.environ, MPLBACKEND='Agg')
    out = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', *args],
                         capture_output=True, text=True, timeout=120, env=env)
    if check:
        assert out.returncode == 0, out.stderr
    return out


@pytest.fixture(scope='module')
def gaz():
    """Read the paper's values straight from the YAML file."""
    with open(CONFIG, encoding='utf-8') as stream:
        p = yaml.safe_load(stream)['/**']['ros__parameters']
    return {'J1': p['engine']['inertia'], 'J2': p['vehicle']['inertia'],
            'C': p['shaft']['stiffness'], 'Cn': p['absorber']['stiffness'],
            'Jn': p['absorber']['inertia'], 'MB': p['excitation']['amplitude']}


def _three_mass_frequencies(j1, j2, jn, c, cn):
    """Elastic roots of det(K − ω²M)/(−ω²) = a·ω⁴ − b·ω² + q (closed form)."""
    a = j1 * j2 * jn
    b = cn * j2 * (j1 + jn) + c * jn * (j1 + j2)
    q = c * cn * (j1 + j2 + jn)
    root = math.sqrt(b * b - 4 * a * q)
    return sorted(math.sqrt(x) for x in ((b - root) / (2 * a), (b + root) / (2 * a)))


def _strict(text):
    """Parse JSON, refusing NaN and Infinity (not JSON, though Python writes them)."""
    def refuse(constant):
        raise ValueError(f'{constant} in the JSON output')
    return json.loads(text, parse_constant=refuse)


def _km_h(w, order=2.0):
    return w / order * WHEEL_RADIUS / FINAL_DRIVE * 3.6


@pytest.fixture(scope='module')
def analysis():
    """Run analyze --json on the paper's file."""
    return _strict(_run('analyze', '--config', str(CONFIG), '--json').stdout)


@pytest.fixture(scope='module')
def tuning():
    """Run tune --json --runup on the paper's file (a quick run-up: 2000 rpm/s)."""
    return _strict(_run('tune', '--config', str(CONFIG), '--json', '--runup',
                        '--runup-rate', '2000').stdout)


def test_analyze_natural_frequencies_are_the_closed_forms(analysis, gaz):
    """Non-zero undamped frequencies, ascending, with and without the absorber (1e-9)."""
    g = gaz
    without = analysis['without_absorber']['natural_frequencies_rad_s']
    with_ = analysis['with_absorber']['natural_frequencies_rad_s']
    assert without == pytest.approx([math.sqrt(g['C'] * (1 / g['J1'] + 1 / g['J2']))],
                                    rel=1e-9)
    assert with_ == pytest.approx(_three_mass_frequencies(g['J1'], g['J2'], g['Jn'], g['C'],
                                                          g['Cn']), rel=1e-9)
    assert with_ == sorted(with_) and all(w > 0 for w in with_)


def test_analyze_speeds_where_order_2_excites_each_mode(analysis):
    """Engine speed ω/2, vehicle speed (ω/2)·r/i0 with RoadLoad's r and i0."""
    assert analysis['speed_scale']['order'] == 2.0
    for key in ('with_absorber', 'without_absorber'):
        for mode in analysis[key]['modes']:
            w = mode['frequency_rad_s']
            assert mode['engine_rpm'] == pytest.approx(w / 2 * 60 / (2 * math.pi), rel=1e-12)
            assert mode['vehicle_speed_km_h'] == pytest.approx(_km_h(w), rel=1e-12)
            assert set(mode['shape']) == ({'engine', 'vehicle', 'absorber'}
                                          if key == 'with_absorber' else {'engine', 'vehicle'})


def test_analyze_response_curves(analysis, gaz):
    """The curves' axes agree; the undamped with-absorber curve vanishes at √(Cn/Jn)."""
    fr = analysis['frequency_response']
    w = np.array(fr['frequency_rad_s'])
    assert np.all(np.diff(w) > 0)
    np.testing.assert_allclose(fr['vehicle_speed_km_h'], _km_h(w), rtol=1e-12)
    for key in ('with_absorber', 'without_absorber'):
        assert len(fr[key]['undamped']) == len(fr[key]['damped']) == w.size
    # The damped curve is bounded, and its peak without absorber sits at the mode.
    damped = np.array(fr['without_absorber']['damped'])
    assert np.all(np.isfinite(damped))
    peak = analysis['without_absorber']['damped_response_peaks'][0]
    wn = analysis['without_absorber']['natural_frequencies_rad_s'][0]
    assert peak['frequency_rad_s'] == pytest.approx(wn, rel=1e-3)
    # ζ = 0.02 on a two-mass chain: peak 1/(2ζ) of the static torque ≈ 1 (within 1 %).
    assert peak['shaft_torque_per_nm'] == pytest.approx(1 / (2 * 0.02), rel=0.01)
    anti = analysis['with_absorber']['antiresonance']['frequency_rad_s']
    assert anti == pytest.approx(math.sqrt(gaz['Cn'] / gaz['Jn']), rel=1e-12)
    near = np.argmin(np.abs(w - anti))
    undamped = np.array(fr['with_absorber']['undamped'], dtype=float)
    assert undamped[near] < 0.05 * np.nanmedian(undamped)
    assert 'no damping' in analysis['damping']['note']


def test_tune_recommendations_are_the_closed_forms(tuning, gaz):
    """(a) Jn = Cn/ω², (b) Den Hartog with μ = Jn/(J1(1 + J1/J2)); each has the three keys."""
    g = gaz
    w = math.sqrt(g['C'] * (1 / g['J1'] + 1 / g['J2']))
    assert tuning['target']['frequency_rad_s'] == pytest.approx(w, rel=1e-9)
    recs = tuning['recommendations']
    assert set(recs) == {'paper_criterion', 'den_hartog', 'optimised'}
    for r in recs.values():
        assert {'stiffness', 'inertia', 'damping', 'why', 'twist_amplitude_rad',
                'peak_shaft_torque_amplitude_nm'} <= set(r)
    a = recs['paper_criterion']
    assert (a['stiffness'], a['damping']) == (g['Cn'], 0.0)
    assert a['inertia'] == pytest.approx(g['Cn'] / w ** 2, rel=1e-12)
    mu = g['Jn'] / (g['J1'] * (1 + g['J1'] / g['J2']))
    b = recs['den_hartog']
    assert b['mass_ratio'] == pytest.approx(mu, rel=1e-12)
    assert b['inertia'] == g['Jn']
    assert b['stiffness'] == pytest.approx(g['Jn'] * (w / (1 + mu)) ** 2, rel=1e-12)
    assert b['damping'] == pytest.approx(
        2 * math.sqrt(3 * mu / (8 * (1 + mu) ** 3)) * g['Jn'] * w, rel=1e-12)


def test_tune_before_and_after(tuning, gaz):
    """(c) beats both closed forms over the band, and everything beats no absorber."""
    before = tuning['before']['without_absorber']['peak_shaft_torque_amplitude_nm']
    recs = tuning['recommendations']
    c = recs['optimised']['peak_shaft_torque_amplitude_nm']
    assert c <= recs['den_hartog']['peak_shaft_torque_amplitude_nm']
    assert c <= recs['paper_criterion']['peak_shaft_torque_amplitude_nm']
    assert c < 0.2 * before
    # Without absorber, 2 % shaft damping: peak ≈ MB/(2ζ) (within 1 %).
    assert before == pytest.approx(gaz['MB'] / (2 * 0.02), rel=0.01)
    # The twist the spring must survive is MB times the per-N·m figure, with its speed.
    r = recs['optimised']
    assert r['twist_amplitude_rad'] > r['twist_amplitude_at_target_rad'] > 0
    assert r['twist_at']['vehicle_speed_km_h'] == pytest.approx(
        _km_h(r['twist_at']['frequency_rad_s']), rel=1e-12)
    assert r['inertia'] <= gaz['Jn'] * (1 + 1e-12) and r['within_mass_budget']


def test_tune_runup(tuning):
    """Three run-ups; the tuned absorber has the smallest dynamic factor, all above 1."""
    cases = tuning['runup']['cases']
    assert set(cases) == {'without_absorber', 'configured_absorber', 'optimised'}
    for c in cases.values():
        assert c['dynamic_factor'] == pytest.approx(
            c['peak_shaft_torque_nm'] / c['steady_shaft_torque_nm'], rel=1e-12)
        assert c['dynamic_factor'] > 1.0
    assert cases['optimised']['dynamic_factor'] < cases['without_absorber']['dynamic_factor']
    assert cases['optimised']['dynamic_factor'] < cases['configured_absorber']['dynamic_factor']
    assert cases['optimised']['stiffness'] == tuning['recommendations']['optimised']['stiffness']


def test_tune_speed_band_and_limits(gaz):
    """--speed-band sets the band in km/h; --max-twist bounds (c); an impossible one fails."""
    out = _strict(_run('tune', '--config', str(CONFIG), '--json', '--speed-band', '20', '50',
                       '--max-twist', '0.2').stdout)
    assert out['band']['vehicle_speed_km_h'] == pytest.approx([20.0, 50.0], rel=1e-12)
    assert out['band']['frequency_rad_s'][0] == pytest.approx(
        20 / 3.6 * FINAL_DRIVE / WHEEL_RADIUS * 2, rel=1e-12)
    c = out['recommendations']['optimised']
    assert c['twist_amplitude_rad'] <= 0.2 and c['within_twist_limit']
    bad = _run('tune', '--config', str(CONFIG), '--max-twist', '0.001', check=False)
    assert bad.returncode == 2 and 'twist' in bad.stderr
    both = _run('tune', '--config', str(CONFIG), '--frequency', '190', '--speed-band', '1', '2',
                check=False)
    assert both.returncode == 2


def test_text_and_plots(tmp_path):
    """The text names the three methods; --plot writes non-empty PNG files."""
    out = _run('tune', '--config', str(CONFIG), '--plot', str(tmp_path / 'tune'))
    for name in ("(a) paper's criterion", '(b) Den Hartog', '(c) optimised', 'twist'):
        assert name in out.stdout
    out = _run('analyze', '--config', str(CONFIG), '--plot', str(tmp_path / 'analyze'))
    assert 'Natural frequencies' in out.stdout
    for path in (tmp_path / 'tune' / 'tuning_response.png',
                 tmp_path / 'analyze' / 'response.png', tmp_path / 'analyze' / 'modes.png'):
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

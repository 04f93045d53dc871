"""`drivetrain-sim paper`: what the paper states against the program and the exact solution."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from drivetrain_sim.sizing.paper import exact_metrics, PAPER_STATED, PROGRAM
from drivetrain_sim.sizing.rkfixed import rkfixed


@pytest.fixture(scope='module')
def result():
    """Run the console script and parse the JSON it prints."""
    out = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'paper', '--json'],
                         check=True, capture_output=True, text=True, timeout=120)
    return json.loads(out.stdout)


def test_json_has_the_documented_shape(result):
    """with/without absorber × rkfixed/exact/steady_state, and the paper's stated values."""
    m_keys = {'phi1_peak', 'phi2_peak', 'phin_peak', 'shaft_torque_max', 'shaft_torque_min',
              'dynamic_factor'}
    s_keys = {'phi1_amplitude', 'phi2_amplitude', 'phin_amplitude', 'shaft_torque_amplitude',
              'dynamic_factor'}
    for case in ('with_absorber', 'without_absorber'):
        assert set(result[case]['rkfixed']) == m_keys
        assert set(result[case]['exact']) == m_keys
        assert set(result[case]['steady_state']) == s_keys
    assert result['paper'] == PAPER_STATED


def test_program_as_printed_reproduces_the_figure6_amplitudes(result):
    """RK4 at 200 steps gives the paper's φ1 ≈ 0.1 and φn ≈ 0.5 rad (within 6 %)."""
    rk = result['with_absorber']['rkfixed']
    assert rk['phi1_peak'] == pytest.approx(0.1, rel=0.06)
    assert rk['phin_peak'] == pytest.approx(0.5, rel=0.06)
    # The printed φ2 = 2.5 rad is 2.5e-4 rad: a lost exponent (within 10 %).
    assert rk['phi2_peak'] == pytest.approx(2.5e-4, rel=0.1)


def test_paper_dynamic_factor_is_the_steady_state_one(result):
    """K_y = 1.05 is (p + steady amplitude)/p; the first second's peak is far higher."""
    assert result['with_absorber']['steady_state']['dynamic_factor'] == pytest.approx(
        1.05, abs=0.015)
    assert result['with_absorber']['exact']['dynamic_factor'] > 1.5
    # Without the absorber the steady factor near resonance is about 30.
    assert result['without_absorber']['steady_state']['dynamic_factor'] > 25


def test_exact_peaks_equal_a_much_finer_rk4(result):
    """The exact column agrees with RK4 at 100 000 steps, sampled at the same 0.1-ms grid."""
    u = rkfixed(np.zeros(6), 0.0, 1.0, 100_000, _program(True))
    fine = u[::10]
    ex = result['with_absorber']['exact']
    assert ex['phi1_peak'] == pytest.approx(np.max(np.abs(fine[:, 1])), rel=1e-7)
    assert ex['phin_peak'] == pytest.approx(np.max(np.abs(fine[:, 5])), rel=1e-7)
    shaft = PROGRAM['c'] * (fine[:, 1] - fine[:, 3]) + PROGRAM['p']
    assert ex['shaft_torque_max'] == pytest.approx(shaft.max(), rel=1e-7)
    assert exact_metrics(True).shaft_torque_min == pytest.approx(shaft.min(), rel=1e-7)


def _program(with_absorber):
    from drivetrain_sim.sizing.paper import figure4_derivative
    return figure4_derivative(with_absorber)


def test_table_and_figures(tmp_path):
    """The text table names each stated result; --plot writes Figures 5 and 6 as PNG."""
    out = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'paper',
                          '--plot', str(tmp_path)],
                         check=True, capture_output=True, text=True, timeout=120)
    for name in ('K_y', 'phi1', 'phin', 'phi2', 'Cn', 'Jn', 'resonance'):
        assert name in out.stdout
    for name in ('figure5.png', 'figure6.png'):
        path = tmp_path / name
        with open(path, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'
        assert os.path.getsize(path) > 20_000

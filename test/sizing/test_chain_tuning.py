"""
Tuning an absorber of a described drivetrain (sizing.chain_tuning), and `tune` on one.

The recommended stiffness and damping are checked against a brute-force
grid around them (the worst spring torque over the band, evaluated by the
chain's steady response): none of the grid does better by more than the
optimizer's tolerance, and the recommendation beats both the described
absorber and none. Bad names are one line with did-you-mean.
"""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from drivetrain_sim.core.elements.absorber import SpringAbsorber
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description
from drivetrain_sim.sizing.chain_tuning import _worst, tune_chain


@pytest.fixture(scope='module')
def rwd_with_absorber():
    d = description.load('config/drivetrain_rwd.yaml')
    return dataclasses.replace(d, absorbers=(
        SpringAbsorber('absorber', on='engine', stiffness=200.0, inertia=0.01, damping=0.05),))


def test_the_recommendation_is_the_minimum_of_a_grid_around_it(rwd_with_absorber):
    t = tune_chain(rwd_with_absorber, 2.0, (600.0, 1500.0), spring='propshaft')
    speeds = np.linspace(600.0, 1500.0, 300) * 2.0 * np.pi / 60.0
    grid = [_worst(rwd_with_absorber, 'absorber', 'propshaft', 2.0, speeds, t.stiffness * f,
                   t.damping * g)
            for f in np.linspace(0.85, 1.15, 13) for g in np.linspace(0.5, 2.0, 13)]
    assert min(grid) >= t.worst_after * (1.0 - 1e-6)
    assert t.worst_after < t.worst_before < t.worst_without * 1.01
    assert t.worst_after < 0.8 * t.worst_without


def test_bad_names_are_refused_with_did_you_mean(rwd_with_absorber):
    with pytest.raises(ParameterError, match="unknown spring 'propshft' .*did you mean propshaft"):
        tune_chain(rwd_with_absorber, 2.0, (600.0, 1500.0), spring='propshft')
    with pytest.raises(ParameterError, match="unknown absorber 'absorbr'"):
        tune_chain(rwd_with_absorber, 2.0, (600.0, 1500.0), absorber='absorbr')
    with pytest.raises(ParameterError, match='no absorber to tune'):
        tune_chain(description.load('config/drivetrain_rwd.yaml'), 2.0, (600.0, 1500.0))


def test_tune_on_a_described_drivetrain_through_the_command(tmp_path, rwd_with_absorber):
    text = open('config/drivetrain_rwd.yaml', encoding='utf-8').read().replace(
        'excitation:\n', 'absorbers:\n  - {name: absorber, on: engine, stiffness: 200.0, '
        'inertia: 0.01, damping: 0.05}\nexcitation:\n', 1)
    path = tmp_path / 'rwd_absorber.yaml'
    path.write_text(text, encoding='utf-8')
    done = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'tune', '--set',
                           f'model.file={path}', '--spring', 'propshaft', '--rpm-band', '600',
                           '1500', '--json'], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    direct = tune_chain(rwd_with_absorber, 2.0, (600.0, 1500.0), spring='propshaft')
    assert result['recommended']['absorber.stiffness'] == pytest.approx(direct.stiffness,
                                                                        rel=1e-9)
    refused = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'tune', '--set',
                              f'model.file={path}', '--runup'], capture_output=True, text=True,
                             timeout=120)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1

"""
Sizing a pendulum absorber (sizing.chain_tuning.tune_pendulum) against the nonlinear stepper.

The sizing is linear (the torque it must cancel at a held host over its
reaction per rad of swing) with the circular path's softening in its order;
the check is the full nonlinear model: at the band's most demanding speed,
held steady (the vehicle 1e6 kg·m²), the stepped swing reaches the design
swing to 15 % (measured: 0.373 rad for 0.4) and stays within the travel;
at twice the speed it swings less than a quarter of it.
"""

import numpy as np
import pytest

from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description
from drivetrain_sim.sizing.chain_tuning import tune_pendulum

RPM = 60.0 / (2.0 * np.pi)


@pytest.fixture(scope='module')
def car():
    return description.load('config/drivetrain_rwd_pendulum.yaml')


def _swing(d, tuning, rpm):
    d = d.with_values({'pendulum.mass': tuning.mass, 'pendulum.order': tuning.tuned_order,
                       'vehicle.inertia': 1e6})
    sim = ChainSimulator(d, step=5e-4)
    sim.set_mean_torque(200.0)
    sim.steady_start(rpm / RPM)
    return np.max(np.abs(sim.run(6000, 2).swing('pendulum')[1500:]))


def test_the_sized_pendulum_swings_as_designed(car):
    tuning = tune_pendulum(car, 2.0, (1000.0, 6000.0), mean_torque=200.0)
    assert tuning.spring == 'input_shaft'
    assert tuning.amplitude == pytest.approx(20.0 + 1.1 * 200.0)
    assert tuning.tuned_order == pytest.approx(2.0 / (1.0 - 0.4 ** 2 / 16.0))
    assert tuning.worst_after < 0.5 * tuning.worst_without
    swing = _swing(car, tuning, tuning.needed_rpm)
    assert swing == pytest.approx(tuning.swing, rel=0.15)
    assert _swing(car, tuning, 2.0 * tuning.needed_rpm) < 0.25 * tuning.swing


def test_a_bad_pendulum_sizing_is_one_line(car):
    with pytest.raises(ParameterError, match="unknown pendulum absorber 'pendulm'"):
        tune_pendulum(car, 2.0, (1000.0, 6000.0), absorber='pendulm')
    with pytest.raises(ParameterError, match=r'--swing 2: a swing in \(0, 0.8\]'):
        tune_pendulum(car, 2.0, (1000.0, 6000.0), swing=2.0)

"""Parameters, validation and the corrected derived quantities of the paper."""

import math

import numpy as np
import pytest

from drivetrain_sim.core.model import (
    Drivetrain, ParameterError, STANDARD_GRAVITY, matrices, shaft_stiffness, state_matrix,
    vehicle_inertia)


def test_vehicle_inertia_matches_hand_calculation():
    """J2 = (n·Jk + Q·D²/(4g))/i², worked by hand for a GAZ-like car."""
    # Jk = 1.2, n = 4, Q = 14715 N (1500 kg), D = 0.66 m, i = 4.1:
    # Q·D²/(4g) = 14715·0.4356/39.2266 = 163.4050;  + 4.8 = 168.2050;  / 16.81 = 10.00625
    j2 = vehicle_inertia(1.2, 4, 14715.0, 0.66, 4.1)
    assert j2 == pytest.approx(10.00625, abs=5e-5)


def test_vehicle_inertia_is_the_kinetic_energy_reduction():
    """½·J2·ω_shaft² equals the vehicle's translational plus the wheels' kinetic energy."""
    jk, n, mass, diameter, i = 0.9, 2, 1200.0, 0.62, 3.7
    v = 13.0
    wheel_speed = v / (diameter / 2)
    shaft_speed = i * wheel_speed
    energy = 0.5 * mass * v ** 2 + 0.5 * n * jk * wheel_speed ** 2
    j2 = vehicle_inertia(jk, n, mass * STANDARD_GRAVITY, diameter, i)
    assert 0.5 * j2 * shaft_speed ** 2 == pytest.approx(energy, rel=1e-12)


def test_shaft_stiffness_matches_hand_calculation():
    """C = 2·C1·C2/(2·C2 + i²·C1), worked by hand."""
    # C1 = 5000, C2 = 20000, i = 4: 2·5000·20000 / (40000 + 16·5000) = 2e8 / 120000 = 1666.67
    assert shaft_stiffness(5000.0, 20000.0, 4.0) == pytest.approx(1666.6667, abs=1e-4)


def test_shaft_stiffness_is_series_of_propeller_and_reduced_axles():
    """Twist under a shaft torque T: T/C1 at the shaft plus i·(i·T/2)/C2 through the axles."""
    c1, c2, i, torque = 3200.0, 9000.0, 3.9, 150.0
    twist = torque / c1 + i * (i * torque / 2.0) / c2
    assert shaft_stiffness(c1, c2, i) == pytest.approx(torque / twist, rel=1e-12)


@pytest.mark.parametrize('field, value, allowed', [
    ('engine_inertia', -0.03, '> 0'),
    ('engine_inertia', 0.0, '> 0'),
    ('vehicle_inertia', math.nan, '> 0'),
    ('absorber_inertia', math.inf, '> 0'),
    ('shaft_stiffness', 0.0, '> 0'),
    ('absorber_stiffness', -200.0, '> 0'),
    ('shaft_damping', -1.0, '>= 0'),
    ('absorber_damping', math.nan, '>= 0'),
    ('excitation_amplitude', -5.0, '>= 0'),
    ('mean_torque', math.inf, 'finite'),
])
def test_validation_names_parameter_value_and_range(field, value, allowed):
    """A bad value is refused with its name, its value and the allowed range."""
    with pytest.raises(ParameterError) as error:
        Drivetrain(**{field: value})
    message = str(error.value)
    assert field in message and repr(value) in message and allowed in message


def test_validation_refuses_non_numbers_and_unknown_fields():
    """A string inertia, a numeric flag and an unknown name are all refused."""
    with pytest.raises(ParameterError, match='engine_inertia'):
        Drivetrain(engine_inertia='0.03')
    with pytest.raises(ParameterError, match='true or false'):
        Drivetrain(absorber_enabled=1)
    with pytest.raises(ParameterError, match='unknown'):
        Drivetrain().with_changes(absorber_mass=1.0)


def test_matrices_follow_eq1_with_cn_in_the_absorber_term():
    """K couples J1 to Jn through Cn (erratum 1), not through C; matrices are symmetric."""
    p = Drivetrain(shaft_damping=2.0, absorber_damping=0.5)
    mass, damp, stiff = matrices(p)
    assert stiff[0, 2] == -p.absorber_stiffness and stiff[0, 1] == -p.shaft_stiffness
    assert stiff[0, 0] == p.shaft_stiffness + p.absorber_stiffness
    assert damp[0, 0] == 2.5
    for matrix in (mass, damp, stiff):
        np.testing.assert_array_equal(matrix, matrix.T)
    # A rigid rotation stores no elastic energy and feels no damping.
    np.testing.assert_allclose(stiff @ np.ones(3), 0.0, atol=1e-12)


def test_state_matrix_reproduces_figure4_program():
    """A·y equals the paper's G(t, y) with the excitation removed, for any y."""
    m, c, k, r, q = 0.03, 1160.0, 200.0, 0.005, 15.5
    a, _ = state_matrix(Drivetrain())
    y = np.random.default_rng(1).normal(size=6)
    g = [y[1], -c / m * y[0] + c / m * y[2] - k / m * y[0] + k / m * y[4], y[3],
         c / q * y[0] - c / q * y[2], y[5], k / r * y[0] - k / r * y[4]]
    np.testing.assert_allclose(a @ y, g, rtol=1e-13)


def test_absorber_frequency_is_the_tuning_of_section_2():
    """ω = √(Cn/Jn) = √(200/0.005) = 200 rad/s for the program's absorber."""
    assert Drivetrain().absorber_frequency == pytest.approx(200.0, rel=1e-15)


def test_the_defaults_are_the_figure_4_programs_data():
    """m, q, r, c, k, A, w, p of the paper's program (docs/model.md), undamped, order 0."""
    p = Drivetrain()
    assert (p.engine_inertia, p.vehicle_inertia, p.absorber_inertia) == (0.03, 15.5, 0.005)
    assert (p.shaft_stiffness, p.absorber_stiffness) == (1160.0, 200.0)
    assert (p.excitation_amplitude, p.excitation_frequency, p.mean_torque) == (50.0, 196.0, 200.0)
    assert (p.shaft_damping, p.absorber_damping, p.excitation_order) == (0.0, 0.0, 0.0)
    assert p.absorber_enabled is True

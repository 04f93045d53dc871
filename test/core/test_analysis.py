"""Modes and forced response against closed forms and against the time-domain stepper."""

import numpy as np
import pytest

from drivetrain_sim.core.analysis import damped_modes, forced_response, undamped_modes
from drivetrain_sim.core.model import Drivetrain
from drivetrain_sim.core.simulator import Simulator

PAPER = Drivetrain(mean_torque=0.0)


def test_two_mass_frequency_and_mode_shape_closed_form():
    """Without absorber: ω² = C·(1/J1 + 1/J2), shape φ2/φ1 = −J1/J2, plus the rigid mode."""
    p = PAPER.with_changes(absorber_enabled=False)
    modes = undamped_modes(p)
    j1, j2, c = p.engine_inertia, p.vehicle_inertia, p.shaft_stiffness
    assert modes.frequencies[0] == 0.0
    assert modes.elastic_frequencies == pytest.approx([np.sqrt(c * (1 / j1 + 1 / j2))],
                                                      rel=1e-13)
    shape = modes.shapes[:, 1]
    assert shape[1] / shape[0] == pytest.approx(-j1 / j2, rel=1e-12)
    np.testing.assert_allclose(modes.shapes[:, 0], [1.0, 1.0], rtol=1e-12)


def test_three_mass_frequencies_solve_the_characteristic_equation():
    """Each elastic ω makes det(K − ω²M) vanish, and there are exactly two of them."""
    modes = undamped_modes(PAPER)
    j1, j2, jn = PAPER.engine_inertia, PAPER.vehicle_inertia, PAPER.absorber_inertia
    c, cn = PAPER.shaft_stiffness, PAPER.absorber_stiffness
    # Free-free chain: ω²·[J1·J2·Jn·ω⁴ − (…)·ω² + C·Cn·(J1+J2+Jn)] = 0, expanded by hand.
    a = j1 * j2 * jn
    b = c * jn * (j1 + j2) + cn * j2 * (j1 + jn)
    cc = c * cn * (j1 + j2 + jn)
    roots = np.sort(np.sqrt(np.roots([a, -b, cc]).real))
    np.testing.assert_allclose(modes.elastic_frequencies, roots, rtol=1e-12)


def test_damped_two_mass_eigenvalue_closed_form():
    """λ = −ζωn ± iωn√(1−ζ²) with ωn² = C/J*, 2ζωn = d/J*, J* = J1·J2/(J1+J2)."""
    p = PAPER.with_changes(absorber_enabled=False, shaft_damping=0.9)
    j_star = p.engine_inertia * p.vehicle_inertia / (p.engine_inertia + p.vehicle_inertia)
    wn = np.sqrt(p.shaft_stiffness / j_star)
    zeta = p.shaft_damping / j_star / (2 * wn)
    (mode,) = damped_modes(p)
    assert mode.natural_frequency == pytest.approx(wn, rel=1e-12)
    assert mode.damping_ratio == pytest.approx(zeta, rel=1e-10)
    assert mode.damped_frequency == pytest.approx(wn * np.sqrt(1 - zeta ** 2), rel=1e-12)


def test_antiresonance_at_the_absorber_frequency():
    """At ω = √(Cn/Jn) the steady φ1 amplitude is zero: the absorber takes the whole MB."""
    for cn, jn in ((200.0, 0.005), (350.0, 0.004), (90.0, 0.01)):
        p = PAPER.with_changes(absorber_stiffness=cn, absorber_inertia=jn)
        r = forced_response(p, p.absorber_frequency)
        off = forced_response(p.with_changes(absorber_enabled=False), p.absorber_frequency)
        assert abs(r.phi1) < 1e-12 * abs(off.phi1)
        # The spring then balances the excitation: |Cn·(φ1 − φn)| = MB.
        assert abs(r.absorber_torque) == pytest.approx(p.excitation_amplitude, rel=1e-9)


def test_forced_response_equals_late_time_domain_motion():
    """With damping, the stepper's motion after the transient is Re(X·e^{iωt})."""
    p = PAPER.with_changes(shaft_damping=1.5, absorber_damping=0.05, excitation_frequency=180.0)
    r = forced_response(p, 180.0)
    sim = Simulator(p, step=1e-4)
    sim.run(200_000)    # 20 s: the slowest elastic mode has decayed by > e^-40
    out = sim.run(2000)
    expected = np.real(r.shaft_torque * np.exp(1j * 180.0 * out.time))
    np.testing.assert_allclose(out.shaft_torque, expected, atol=1e-6 * abs(r.shaft_torque))
    twist = np.real((r.phi1 - r.phin) * np.exp(1j * 180.0 * out.time))
    np.testing.assert_allclose(out.engine_angle - out.absorber_angle, twist,
                               atol=1e-6 * abs(r.phi1 - r.phin))


def test_forced_response_is_vectorized_over_frequency():
    """An array of ω gives the same numbers as one ω at a time."""
    omegas = np.linspace(50.0, 400.0, 37)
    many = forced_response(PAPER, omegas)
    for k in (0, 17, 36):
        one = forced_response(PAPER, omegas[k])
        assert many.shaft_torque[k] == pytest.approx(one.shaft_torque, rel=1e-14)
    with pytest.raises(ValueError, match='> 0'):
        forced_response(PAPER, [0.0, 10.0])

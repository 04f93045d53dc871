"""The exact stepper against independent references: modal solution, energy, a fine ODE solver."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh

from drivetrain_sim.core.model import Drivetrain, matrices
from drivetrain_sim.core.simulator import ConstantTorque, Simulator

PAPER = Drivetrain(mean_torque=0.0)


def modal_solution(params, times):
    """
    Undamped response to MB·cos(ωt) on J1 from rest, summed over modes (no stepping).

    Mass-normalized modes v_r of K·v = ω_r²·M·v decouple eq. (1): each modal
    coordinate obeys q'' + ω_r²·q = f_r·cos(ωt), q(0) = q'(0) = 0, whose solution
    is f_r·(cos ωt − cos ω_r t)/(ω_r² − ω²), and f_r·(1 − cos ωt)/ω² for the rigid mode.
    """
    mass, _, stiff = matrices(params)
    omega2, v = eigh(stiff, mass)
    force = np.zeros(len(omega2))
    force[0] = params.excitation_amplitude
    w = params.excitation_frequency
    f = v.T @ force
    t = np.asarray(times)[:, None]
    q = np.where(np.abs(omega2) < 1e-8,
                 f * (1.0 - np.cos(w * t)) / w ** 2,
                 f * (np.cos(w * t) - np.cos(np.sqrt(np.abs(omega2)) * t))
                 / (np.abs(omega2) - w ** 2))
    return q @ v.T


@pytest.mark.parametrize('with_absorber', [True, False])
@pytest.mark.parametrize('step', [1e-5, 1e-4, 1e-3, 1e-2])
def test_exact_stepper_matches_modal_solution(step, with_absorber):
    """Any step from 1e-5 s to 1e-2 s: angles within 1e-9 rad of the modal solution over 1 s."""
    params = PAPER.with_changes(absorber_enabled=with_absorber)
    sim = Simulator(params, step=step)
    out = sim.run(round(1.0 / step))
    reference = modal_solution(params, out.time)
    assert out.time[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.max(np.abs(out.engine_angle - reference[:, 0])) < 1e-9
    assert np.max(np.abs(out.vehicle_angle - reference[:, 1])) < 1e-9
    if with_absorber:
        assert np.max(np.abs(out.absorber_angle - reference[:, 2])) < 1e-9
    else:
        # Taken off, the absorber rides on the flywheel and carries no torque.
        assert np.max(np.abs(out.absorber_angle - out.engine_angle)) < 1e-9
        assert np.all(out.absorber_torque == 0.0)


def energy(params, out):
    """Kinetic plus potential energy, J (eq. (1)'s T + Π, with Π's Cn term of erratum 2)."""
    return (0.5 * params.engine_inertia * out.engine_speed ** 2
            + 0.5 * params.vehicle_inertia * out.vehicle_speed ** 2
            + 0.5 * params.absorber_inertia * out.absorber_speed ** 2
            + 0.5 * params.shaft_stiffness * (out.engine_angle - out.vehicle_angle) ** 2
            + 0.5 * params.absorber_stiffness * (out.engine_angle - out.absorber_angle) ** 2)


def test_undamped_free_system_conserves_energy():
    """With no excitation and no load, T + Π stays constant to 1e-10 over 10 s of 0.1-ms steps."""
    params = PAPER.with_changes(excitation_amplitude=0.0)
    sim = Simulator(params, step=1e-4)
    sim.set_state([0.01, 5.0, -0.02, 3.0, 0.3, -40.0])
    start = energy(params, sim.outputs())
    out = sim.run(100_000, every=10)
    assert np.max(np.abs(energy(params, out) - start)) < 1e-10 * start


def test_damped_free_system_loses_energy_at_the_dissipation_rate():
    """dE/dt = −d·(φ1'−φ2')² − dn·(φ1'−φn')², checked by integrating the dissipation."""
    params = PAPER.with_changes(excitation_amplitude=0.0, shaft_damping=0.4, absorber_damping=0.02)
    sim = Simulator(params, step=1e-5)
    sim.set_state([0.01, 5.0, -0.02, 3.0, 0.3, -40.0])
    start = energy(params, sim.outputs())
    out = sim.run(50_000)
    power = (params.shaft_damping * (out.engine_speed - out.vehicle_speed) ** 2
             + params.absorber_damping * (out.engine_speed - out.absorber_speed) ** 2)
    dissipated = np.sum(power) * sim.h   # rectangle rule; the step is small
    loss = start - energy(params, out)[-1]
    assert loss > 0.1 * start    # the rigid-body part of the energy cannot dissipate
    assert loss == pytest.approx(dissipated, rel=2e-3)


def test_free_running_start_is_the_deviation_solution_plus_the_mean_torque():
    """Mg = Mc = 200 at 196 rad/s: shaft torque is p plus the paper's deviation solution."""
    dev = Simulator(PAPER, step=1e-4).run(10_000)
    loaded = Simulator(PAPER.with_changes(mean_torque=200.0), step=1e-4,
                       load=ConstantTorque(200.0))
    loaded.steady_start(196.0)
    out = loaded.run(10_000)
    amplitude = np.max(np.abs(dev.shaft_torque))
    np.testing.assert_allclose(out.shaft_torque, dev.shaft_torque + 200.0,
                               atol=1e-9 * amplitude)
    np.testing.assert_allclose(out.vehicle_speed, dev.vehicle_speed + 196.0, atol=1e-9)


def test_vectorized_run_equals_step_by_step():
    """run() in blocks of matrix powers and step() in a loop give the same states."""
    a = Simulator(PAPER, step=1e-4)
    b = Simulator(PAPER, step=1e-4)
    out = a.run(3000)
    for _ in range(3000):
        b.step()
    np.testing.assert_allclose(out.engine_angle[-1], b.y[0], atol=1e-13)
    np.testing.assert_allclose(a.z, b.z, atol=1e-12)
    assert a.time == b.time == pytest.approx(0.3, abs=1e-15)


def test_live_absorber_change_keeps_state_and_acts_from_next_step():
    """Changing Cn and Jn mid-run: no jump in angles or speeds, then the new system's motion."""
    sim = Simulator(PAPER, step=1e-4)
    sim.run(2500)
    before = sim.y
    new = PAPER.with_changes(absorber_stiffness=260.0, absorber_inertia=0.0065)
    sim.set_params(new)
    np.testing.assert_array_equal(sim.y, before)
    fresh = Simulator(new, step=1e-4)
    fresh.set_state(before, phase=sim.phase, time=sim.time)
    a, b = sim.run(2000), fresh.run(2000)
    np.testing.assert_allclose(a.shaft_torque, b.shaft_torque, rtol=0, atol=1e-9)
    old = Simulator(PAPER, step=1e-4)
    old.run(2500)
    assert np.max(np.abs(old.run(2000).shaft_torque - a.shaft_torque)) > 1.0


def test_enabling_the_absorber_starts_it_untwisted():
    """Off, then on mid-run: the absorber starts aligned with the flywheel, motion continuous."""
    sim = Simulator(PAPER.with_changes(absorber_enabled=False), step=1e-4)
    sim.run(1000)
    y = sim.y
    sim.set_params(PAPER)
    assert sim.y[4] == y[0] and sim.y[5] == y[1]
    out = sim.run(2000)
    assert np.max(np.abs(out.absorber_torque)) > 1.0


def nonlinear_reference(params, y0, duration, load_slope=0.0):
    """Engine-order excitation with the phase as a state, φe' = order·φ1', by DOP853."""
    mass, damp, stiff = matrices(params)

    def rhs(t, x):
        q, v, phase = x[:3], x[3:6], x[6]
        force = np.array([params.mean_torque + params.excitation_amplitude * np.cos(phase),
                          -load_slope * v[1], 0.0])
        acc = np.linalg.solve(mass, force - damp @ v - stiff @ q)
        return np.concatenate([v, acc, [params.excitation_order * v[0]]])
    x0 = np.array([y0[0], y0[2], y0[4], y0[1], y0[3], y0[5], 0.0])
    sol = solve_ivp(rhs, (0.0, duration), x0, method='DOP853', rtol=1e-12, atol=1e-12)
    return sol.y[:, -1]


def test_engine_order_excitation_converges_to_the_nonlinear_solution():
    """ωe = 2·φ1', phase locked to 2·φ1: exponential Gauss collocation, error falls as h⁴."""
    params = PAPER.with_changes(excitation_order=2.0, shaft_damping=0.5, mean_torque=3.0)
    y0 = [0.0, 98.0, 0.0, 98.0, 0.0, 98.0]
    ref = nonlinear_reference(params, y0, 0.5)
    errors = []
    for step in (1e-3, 5e-4, 2.5e-4):
        sim = Simulator(params, step=step)
        sim.set_state(y0)
        sim.run(round(0.5 / step))
        errors.append(abs(sim.y[0] - sim.y[2] - (ref[0] - ref[1])))
    assert errors[-1] < 1e-7 * 0.05    # twist amplitude is ~0.05 rad
    # Fourth order: 16x a halving (12..20 allows for the next term).
    assert 12.0 < errors[0] / errors[1] < 20.0 and 12.0 < errors[1] / errors[2] < 20.0


def test_speed_dependent_load_converges_to_the_ode_solution():
    """A viscous load on J2, taken at the Gauss points: fourth order to DOP853."""
    class ViscousLoad:
        depends_on_speed = True

        def torque(self, speed):
            return 40.0 * speed

    params = PAPER.with_changes(mean_torque=150.0, excitation_amplitude=0.0)
    y0 = [0.0, 50.0, 0.0, 50.0, 0.0, 50.0]
    still = params.with_changes(excitation_order=1e-12)
    ref = nonlinear_reference(still, y0, 0.5, load_slope=40.0)
    errors = []
    for step in (5e-3, 2.5e-3):
        sim = Simulator(params, step=step, load=ViscousLoad())
        sim.set_state(y0)
        sim.run(round(0.5 / step))
        errors.append(abs(sim.y[3] - ref[4]))
    assert errors[-1] < 1e-9 * abs(ref[4])
    assert 12.0 < errors[0] / errors[1] < 20.0

"""
The run-up through the resonance against an independent integration and closed forms.

The reference integrates eq. (1) with the engine-order excitation as
written, φe' = k·φ1' (phase as a state), with scipy's DOP853 at tight
tolerances: it shares nothing with the Simulator but the initial state.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drivetrain_sim.sizing.frequency_response import response, shaft_damping_for_ratio
from drivetrain_sim.core.model import Drivetrain
from drivetrain_sim.sizing.runup import initial_state, run_up, RunupSpec, sampled_peak


def _chain(**changes):
    base = Drivetrain()
    return base.with_changes(shaft_damping=shaft_damping_for_ratio(base, 0.02), **changes)


def _reference(params, spec, times):
    """Shaft torque of eq. (1) with φe' = k·φ1', DOP853 (rtol 1e-10), at the given times."""
    y0, load = initial_state(params, spec)
    j1, j2, jn = params.engine_inertia, params.vehicle_inertia, params.absorber_inertia
    c, d = params.shaft_stiffness, params.shaft_damping
    cn, dn = params.absorber_stiffness, params.absorber_damping
    on = params.absorber_enabled

    def f(t, y):
        shaft = c * (y[0] - y[2]) + d * (y[1] - y[3])
        spring = cn * (y[0] - y[4]) + dn * (y[1] - y[5]) if on else 0.0
        engine = spec.mean_torque + spec.amplitude * math.cos(y[6])
        a1 = (engine - shaft - spring) / j1
        return [y[1], a1, y[3], (shaft - load) / j2, y[5], spring / jn if on else a1,
                spec.order * y[1]]
    sol = solve_ivp(f, (0.0, times[-1]), np.append(y0, 0.0), method='DOP853', rtol=1e-10,
                    atol=1e-10, t_eval=times, max_step=2e-3)
    assert sol.success
    return c * (sol.y[0] - sol.y[2]) + d * (sol.y[1] - sol.y[3])


def _spec(**changes):
    values = dict(start_speed=70.0, end_speed=130.0, rate=60.0, mean_torque=200.0,
                  amplitude=50.0, order=2.0)
    values.update(changes)
    return RunupSpec(**values)


@pytest.mark.parametrize('changes', [
    pytest.param(dict(absorber_enabled=False), id='no-absorber'),
    pytest.param(dict(), id='paper-absorber'),
    pytest.param(dict(absorber_stiffness=139.3, absorber_damping=0.3925), id='tuned')])
def test_runup_follows_an_independent_integration(changes):
    """The shaft torque of the whole run agrees with DOP853 within 0.2 % of its swing."""
    params = _chain(**changes)
    spec = _spec()
    result = run_up(params, spec)
    times = result.trace['time_s']
    ours = result.trace['shaft_torque_nm']
    theirs = _reference(params.with_changes(excitation_order=2.0, mean_torque=200.0), spec,
                        times)
    swing = result.peak_vibratory_torque
    # Tolerance: 0.2 % of the vibration's peak. The exact stepper holds ωe within a
    # step (0.5 ms, 0.1–0.2 rad of phase) and rounds it to 0.25 rad/s; the phase is
    # re-locked every step so that error does not accumulate (measured <= 0.05 %; the
    # plain Simulator, whose phase drifts, is 2–4 % off here).
    assert np.max(np.abs(ours - theirs)) <= 2e-3 * swing
    k, peak = sampled_peak(theirs)
    assert result.peak_shaft_torque == pytest.approx(peak, abs=2e-3 * swing)
    # The plotted envelope brackets every sample, and reaches the sampled extremes.
    top, bottom = (result.trace[f'envelope_{k}_shaft_torque_nm'] for k in ('max', 'min'))
    assert top.max() >= ours.max() and bottom.min() <= ours.min()
    assert top.max() <= result.peak_shaft_torque


def test_without_excitation_the_chain_accelerates_rigidly():
    """MB = 0: engine speed start + α·t, shaft torque Tload + J2·α, no vibration (1e-9)."""
    params = _chain()
    spec = _spec(amplitude=0.0)
    result = run_up(params, spec)
    t = result.trace['time_s']
    total = params.engine_inertia + params.vehicle_inertia + params.absorber_inertia
    load = 200.0 - spec.rate * total
    assert result.load_torque == pytest.approx(load, rel=1e-12)
    assert result.steady_shaft_torque == pytest.approx(load + 15.5 * spec.rate, rel=1e-12)
    np.testing.assert_allclose(result.trace['engine_speed_rad_s'], 70.0 + spec.rate * t,
                               rtol=1e-9)
    np.testing.assert_allclose(result.trace['shaft_torque_nm'], result.steady_shaft_torque,
                               rtol=1e-9)
    assert result.peak_twist <= 1e-9


def test_a_slow_runup_reaches_the_steady_peak():
    """Swept slowly, a well-damped chain's peak is the steady resonance peak (within 2 %)."""
    base = Drivetrain(absorber_enabled=False)
    params = base.with_changes(shaft_damping=shaft_damping_for_ratio(base, 0.1))
    w = np.geomspace(150.0, 250.0, 4001)
    steady = 50.0 * np.abs(response(params, w).shaft_torque).max()
    # Half-power band 2ζωn ≈ 39 rad/s of excitation is crossed in ~1 s, while the
    # vibration settles in 1/(ζωn) ≈ 0.05 s: quasi-steady. The sweep still stays
    # slightly below the steady peak, by 0.5 % here (measured).
    result = run_up(params, RunupSpec(start_speed=80.0, end_speed=120.0, rate=20.0,
                                      mean_torque=200.0, amplitude=50.0, order=2.0))
    assert result.peak_vibratory_torque == pytest.approx(steady, rel=0.02)
    assert result.peak_vibratory_torque <= steady * 1.001
    # The dynamic factor is max torque / steady torque Tload + J2·α (≈ Mg here).
    assert result.dynamic_factor == pytest.approx(
        result.peak_shaft_torque / result.steady_shaft_torque, rel=1e-12)


def test_sampled_peak_interpolates_a_sinusoid():
    """A cosine sampled at 0.2 rad: the parabola puts the peak within 2e-4 of 1."""
    x = 0.2 * np.arange(40) + 0.07
    k, peak = sampled_peak(np.cos(x - 3.0))
    assert abs(peak - 1.0) < 2e-4
    assert np.cos(x - 3.0).max() < 1.0 - 1e-3


def test_runup_spec_refuses_a_run_down():
    """Start above end, or a zero rate, is refused with a message naming it."""
    with pytest.raises(ValueError, match='start < end'):
        _spec(start_speed=140.0)
    with pytest.raises(ValueError, match='rate'):
        _spec(rate=0.0)

"""Property-based tests of the core: random valid drivetrains, inputs and starts (hypothesis)."""

from hypothesis import given, settings, strategies as st
import numpy as np
from scipy.integrate import simpson, solve_ivp

from drivetrain_sim.core.model import Drivetrain, matrices
from drivetrain_sim.core.simulator import ConstantTorque, Simulator

STEP = 1e-4
QUADRATURE_STEP = 1e-5


def drivetrains():
    """Draw valid drivetrains whose fastest mode the 0.1-ms step resolves (ω·h < 0.5)."""
    return st.builds(
        Drivetrain,
        engine_inertia=st.floats(0.01, 1.0),
        vehicle_inertia=st.floats(1.0, 100.0),
        shaft_stiffness=st.floats(100.0, 1e4),
        shaft_damping=st.floats(0.0, 5.0),
        absorber_stiffness=st.floats(10.0, 2000.0),
        absorber_inertia=st.floats(2e-3, 0.05),
        absorber_damping=st.floats(0.0, 2.0),
        absorber_enabled=st.booleans(),
        excitation_amplitude=st.floats(0.0, 200.0),
        excitation_frequency=st.floats(10.0, 1000.0),
        mean_torque=st.floats(-300.0, 300.0))


def starts():
    """Draw initial states (φ1, φ1', φ2, φ2', φn, φn')."""
    angle, speed = st.floats(-0.5, 0.5), st.floats(-300.0, 300.0)
    return st.tuples(angle, speed, angle, speed, angle, speed)


def simulate(params, y0, load, seconds, step=STEP):
    """Run the exact stepper; return the Outputs at every step, the start prepended."""
    sim = Simulator(params, step=step, load=ConstantTorque(load))
    y0 = np.array(y0)
    if not params.absorber_enabled:
        y0[4:6] = y0[0:2]
    sim.set_state(y0)
    start = sim.outputs()
    out = sim.run(round(seconds / step))
    join = {k: np.concatenate([np.atleast_1d(getattr(start, k)), getattr(out, k)])
            for k in out.__dataclass_fields__}
    return type(out)(**join), sim


def energy(p, o):
    """Kinetic plus potential energy of eq. (1), J (the absorber's only when it is on)."""
    e = (0.5 * p.engine_inertia * o.engine_speed ** 2
         + 0.5 * p.vehicle_inertia * o.vehicle_speed ** 2
         + 0.5 * p.shaft_stiffness * (o.engine_angle - o.vehicle_angle) ** 2)
    if p.absorber_enabled:
        e = e + (0.5 * p.absorber_inertia * o.absorber_speed ** 2
                 + 0.5 * p.absorber_stiffness * (o.engine_angle - o.absorber_angle) ** 2)
    return e


@settings(max_examples=30, deadline=None)
@given(drivetrains(), starts(), st.floats(-300.0, 300.0))
def test_state_stays_finite_and_energy_balances(params, y0, load):
    """Work in = ΔE + dissipated over 0.2 s, to 1e-8 of the energy that flowed."""
    # Sampled every 10 µs: the quadrature below must resolve the fastest decay too
    # (an absorber with dn/Jn = 1000 1/s decays in a millisecond).
    o, sim = simulate(params, y0, load, 0.2, step=QUADRATURE_STEP)
    assert sim.is_finite()
    power_in = o.engine_torque * o.engine_speed - o.load_torque * o.vehicle_speed
    dissipation = params.shaft_damping * (o.engine_speed - o.vehicle_speed) ** 2
    if params.absorber_enabled:
        dissipation = dissipation + params.absorber_damping * (
            o.engine_speed - o.absorber_speed) ** 2
    work = simpson(power_in, x=o.time)
    dissipated = simpson(dissipation, x=o.time)
    e = energy(params, o)
    flowed = np.sum(np.abs(power_in)) * QUADRATURE_STEP + dissipated + np.max(e)
    # The states are exact; the error is Simpson's rule, ~(λh)⁴/180 of each term. At
    # h = 10 µs the worst of 300 random cases (and of the case that broke 0.1-ms
    # samples: dn/Jn = 1000 1/s) was 2e-10 of what flowed.
    assert abs(e[-1] - e[0] - (work - dissipated)) <= 1e-8 * flowed + 1e-12


def reference(params, y0, load, seconds):
    """DOP853 at rtol 1e-11 on the second-order form of eq. (1)."""
    mass, damp, stiff = matrices(params)
    n = mass.shape[0]

    def rhs(t, x):
        q, v = x[:n], x[n:]
        force = np.zeros(n)
        force[0] = params.mean_torque + params.excitation_amplitude * np.cos(
            params.excitation_frequency * t)
        force[1] = -load
        return np.concatenate([v, np.linalg.solve(mass, force - damp @ v - stiff @ q)])
    idx = [0, 2, 4][:n]
    x0 = np.concatenate([np.array(y0)[idx], np.array(y0)[[i + 1 for i in idx]]])
    sol = solve_ivp(rhs, (0.0, seconds), x0, method='DOP853', rtol=1e-11, atol=1e-11)
    return sol.y[:, -1], idx


@settings(max_examples=20, deadline=None)
@given(drivetrains(), starts(), st.floats(-300.0, 300.0))
def test_exact_stepper_agrees_with_a_fine_reference(params, y0, load):
    """After 0.05 s the angles agree with DOP853 (rtol 1e-11) to 1e-7 rad."""
    o, sim = simulate(params, y0, load, 0.05)
    ref, idx = reference(params, y0, load, 0.05)
    angles = sim.y[idx]
    assert np.max(np.abs(angles - ref[:len(idx)])) < 1e-7

"""
Every output of the simulator against a value computed another way, in both output paths.

The Simulator gives its outputs through two functions: `outputs()` over a
block of states (run, drive: what offline drives and recordings get) and
`Simulator.outputs()` of the present state (advance: what the node publishes
each cycle). Each torque is held here to the motion it causes, eq. (1) read as
three balances of angular momentum, with the accelerations taken by central
differences of the speeds (no formula of the code is reused):

    Jn φn'' = absorber torque
    J2 φ2'' = shaft torque − load torque
    J1 φ1'' = engine torque − shaft torque − absorber torque

so a torque of the wrong sign or a missing damping term fails by the size of
the torque itself. The load and engine torques are held to the road-load law
and the full-load table written out here by hand, the car rolling backwards
and standing still included, and the map's ends.
"""

import functools
import math

import numpy as np
import pytest

from drivetrain_sim.core.loads import EngineMap, RoadLoad, ThrottleTorque
from drivetrain_sim.core.model import Drivetrain, STANDARD_GRAVITY
from drivetrain_sim.core.simulator import ConstantTorque, Simulator

#: Damped on both springs, so the damping terms of each torque count too.
DAMPED = Drivetrain(shaft_damping=0.8, absorber_damping=0.05, mean_torque=120.0)
STEP = 1e-5


def accelerations(speeds, step):
    """Central differences of a sampled speed (interior samples), rad/s²."""
    speeds = np.asarray(speeds)
    return (speeds[2:] - speeds[:-2]) / (2.0 * step)


def per_cycle(sim, steps):
    """Return the Outputs of the present state after each step (the node's path), as arrays."""
    rows = [sim.advance(1) for _ in range(steps)]
    return {name: np.array([getattr(r, name) for r in rows])
            for name in ('engine_speed', 'vehicle_speed', 'absorber_speed', 'shaft_torque',
                         'absorber_torque', 'engine_torque', 'load_torque', 'time')}


def bulk(sim, steps):
    """Return the Outputs of a block of states (run: the offline path), as arrays."""
    out = sim.run(steps, every=1)
    return {name: np.asarray(getattr(out, name))
            for name in ('engine_speed', 'vehicle_speed', 'absorber_speed', 'shaft_torque',
                         'absorber_torque', 'engine_torque', 'load_torque', 'time')}


def assert_momentum_balances(params, out, step):
    """Check the three balances of eq. (1), each to 1e-5 of the torque's own amplitude."""
    inner = slice(1, -1)
    absorber = params.absorber_inertia * accelerations(out['absorber_speed'], step)
    vehicle = params.vehicle_inertia * accelerations(out['vehicle_speed'], step)
    engine = params.engine_inertia * accelerations(out['engine_speed'], step)
    torque = out['absorber_torque'][inner]
    assert np.max(np.abs(torque)) > 1.0          # a torque worth checking
    np.testing.assert_allclose(torque, absorber, rtol=0, atol=1e-5 * np.max(np.abs(torque)))
    net = out['shaft_torque'][inner] - out['load_torque'][inner]
    np.testing.assert_allclose(net, vehicle, rtol=0, atol=1e-5 * np.max(np.abs(net)) + 1e-6)
    net = (out['engine_torque'][inner] - out['shaft_torque'][inner]
           - out['absorber_torque'][inner])
    np.testing.assert_allclose(net, engine, rtol=0, atol=1e-5 * np.max(np.abs(net)))


@pytest.mark.parametrize('path', [per_cycle, bulk])
def test_torques_are_the_momentum_balances_of_the_linear_chain(path):
    """Fixed ωe, constant load (exact stepper): each torque is what accelerates its inertia."""
    sim = Simulator(DAMPED, step=STEP, load=ConstantTorque(40.0))
    sim.set_state([0.05, 150.0, 0.0, 150.0, -0.02, 149.0], phase=0.4)
    out = path(sim, 2000)
    assert_momentum_balances(DAMPED, out, STEP)
    # Te = Mg + MB·cos(φe), φe = ωe·t + 0.4 (the phase set at t = 0).
    phase = DAMPED.excitation_frequency * out['time'] + 0.4
    np.testing.assert_allclose(out['engine_torque'],
                               120.0 + 50.0 * np.cos(phase), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(out['load_torque'], 40.0)


@pytest.mark.parametrize('compiled', [True, False])
@pytest.mark.parametrize('path', [per_cycle, bulk])
def test_torques_are_the_momentum_balances_with_engine_order_and_road_load(path, compiled):
    """Engine order, road load, throttle map (kernel or Python): the same three balances."""
    from drivetrain_sim.core import kernel
    if compiled and not kernel.available():
        pytest.skip(kernel.status())
    params = DAMPED.with_changes(excitation_order=2.0)
    sim = Simulator(params, step=STEP, load=RoadLoad(), compiled=compiled)
    sim.set_engine(ThrottleTorque(0.7, EngineMap()))
    sim.set_state([0.05, 150.0, 0.0, 150.0, -0.02, 149.0])
    out = path(sim, 1500 if compiled else 300)
    assert sim.compiled == compiled
    assert_momentum_balances(params, out, STEP)


def road_load_by_hand(shaft_speed, mass=1420.0, f=0.015, cda=0.9, rho=1.2, r=0.34,
                      i0=4.1, grade=0.0):
    """T = [m·g·(f·cos α·tanh(v/0.5) + sin α) + ½·ρ·CdA·v·|v|]·r/i0, v = φ2'·r/i0."""
    v = np.asarray(shaft_speed) * r / i0
    weight = mass * STANDARD_GRAVITY
    force = (weight * (f * math.cos(grade) * np.tanh(v / 0.5) + math.sin(grade))
             + 0.5 * rho * cda * v * np.abs(v))
    return force * r / i0


def test_road_load_by_hand_forwards_backwards_and_at_standstill():
    """RoadLoad.torque against the law written out: drag opposes motion both ways."""
    load = RoadLoad(grade=0.03)
    for speed in (-400.0, -60.0, -1.0, 0.0, 1e-3, 1.0, 60.0, 400.0):
        assert load.torque(speed) == pytest.approx(
            float(road_load_by_hand(speed, grade=0.03)), rel=1e-13, abs=1e-12)
    flat = RoadLoad()
    # Odd in speed on the flat: backwards the drag and rolling push the other way.
    assert flat.torque(-300.0) == pytest.approx(-flat.torque(300.0), rel=1e-14)
    assert flat.torque(0.0) == 0.0


@pytest.mark.parametrize('compiled', [True, False])
def test_the_load_torque_of_a_car_rolling_backwards_is_the_road_load_law(compiled):
    """Reversed motion through the stepper (the kernel's drag is v·|v|, not v²)."""
    from drivetrain_sim.core import kernel
    if compiled and not kernel.available():
        pytest.skip(kernel.status())
    params = Drivetrain(excitation_order=2.0, mean_torque=0.0, excitation_amplitude=0.0)
    sim = Simulator(params, step=1e-4, load=RoadLoad(), compiled=compiled)
    sim.set_state([0.0, -300.0, 0.0, -300.0, 0.0, -300.0])
    out = sim.run(200, every=10)
    assert sim.compiled == compiled
    assert np.all(out.vehicle_speed < -200.0)
    np.testing.assert_allclose(out.load_torque, road_load_by_hand(out.vehicle_speed),
                               rtol=1e-12)
    # Rolling backwards, the road pushes forwards: the car slows down.
    assert np.all(out.load_torque < -40.0) and np.all(np.diff(out.vehicle_speed) > 0)


@pytest.mark.parametrize('compiled', [True, False])
@pytest.mark.parametrize('speed', [-700.0, -100.0, 0.0, 30.0, 250.0, 700.0])
def test_engine_torque_is_the_throttle_times_the_table(speed, compiled):
    """Mg = u·T_full(|φ1'| in rpm), np.interp's rule, held at the ends (and backwards)."""
    from drivetrain_sim.core import kernel
    if compiled and not kernel.available():
        pytest.skip(kernel.status())
    engine_map = EngineMap()
    params = Drivetrain(excitation_order=1.0, excitation_amplitude=0.0, mean_torque=0.0)
    sim = Simulator(params, step=1e-4, load=ConstantTorque(0.0), compiled=compiled)
    sim.set_engine(ThrottleTorque(0.6, engine_map))
    sim.set_state([0.0, speed, 0.0, speed, 0.0, speed])
    out = sim.run(20, every=1)
    rpm = np.abs(out.engine_speed) * 60.0 / (2.0 * math.pi)
    expected = 0.6 * np.interp(rpm, engine_map.speeds_rpm, engine_map.torques)
    np.testing.assert_allclose(out.engine_torque, expected, rtol=1e-12, atol=1e-12)
    if abs(speed) >= 700.0:             # 6685 rpm: beyond the table, its last torque
        np.testing.assert_allclose(out.engine_torque, 0.6 * 150.0, rtol=1e-12)
    if abs(speed) <= 30.0:              # below 600 rpm: its first
        np.testing.assert_allclose(out.engine_torque, 0.6 * 110.0, rtol=1e-12)


def test_vehicle_speed_in_metres_per_second_is_the_shaft_speed_through_the_final_drive():
    """Vehicle speed v = φ2'·r/i0: 100 rad/s at 0.34 m and 4.1 is 8.2927 m/s."""
    assert RoadLoad().vehicle_speed(100.0) == pytest.approx(100.0 * 0.34 / 4.1, rel=1e-15)
    assert RoadLoad().shaft_speed(100.0 * 0.34 / 4.1) == pytest.approx(100.0, rel=1e-15)


@pytest.mark.parametrize('compiled', [True, False])
def test_the_outputs_of_a_state_just_set_hold_its_load_and_engine_torque(compiled):
    """set_state: load and Mg at the new speeds at once (before any step), by hand."""
    from drivetrain_sim.core import kernel
    if compiled and not kernel.available():
        pytest.skip(kernel.status())
    sim = Simulator(Drivetrain(excitation_order=2.0, excitation_amplitude=0.0), step=1e-4,
                    load=RoadLoad(), compiled=compiled)
    sim.set_engine(ThrottleTorque(0.5, EngineMap()))
    sim.set_state([0.0, 250.0, 0.0, 120.0, 0.3, 240.0])
    out = sim.outputs()
    assert out.load_torque == pytest.approx(float(road_load_by_hand(120.0)), rel=1e-13)
    rpm = 250.0 * 60.0 / (2.0 * math.pi)
    assert out.engine_torque == pytest.approx(
        0.5 * float(np.interp(rpm, EngineMap().speeds_rpm, EngineMap().torques)), rel=1e-13)


@pytest.mark.parametrize('compiled', [True, False])
def test_the_times_of_a_run_are_its_step_counts_times_the_step(compiled):
    """A run after earlier steps from a set start time, every 3rd step: t0 + h·(n0 + 3k)."""
    from drivetrain_sim.core import kernel
    if compiled and not kernel.available():
        pytest.skip(kernel.status())
    sim = Simulator(Drivetrain(excitation_order=2.0), step=2e-4, load=RoadLoad(),
                    compiled=compiled)
    sim.set_state([0.0, 100.0, 0.0, 100.0, 0.0, 100.0], time=1.25)
    sim.advance(7)
    out = sim.run(30, every=3)
    assert sim.compiled == compiled
    np.testing.assert_allclose(out.time, 1.25 + 2e-4 * (7 + 3 * np.arange(1, 11)),
                               rtol=0, atol=1e-15)
    assert sim.time == pytest.approx(1.25 + 2e-4 * 37, abs=1e-15)


@pytest.mark.parametrize('compiled', [True, False])
def test_a_bulk_drive_reports_every_third_cycle_at_its_end(compiled):
    """drive(every=3): the outputs of cycles 3, 6, 9, … equal those of a drive cycle by cycle."""
    from drivetrain_sim.core import kernel
    if compiled and not kernel.available():
        pytest.skip(kernel.status())
    params = Drivetrain(excitation_order=2.0)
    throttle = np.linspace(0.2, 0.9, 12)
    bulk = Simulator(params, step=1e-4, load=RoadLoad(), compiled=compiled)
    bulk.set_state([0.0, 150.0, 0.0, 150.0, 0.0, 150.0])
    out, done = bulk.drive(5, throttle, np.zeros(12), EngineMap(), every=3)
    loop = Simulator(params, step=1e-4, load=RoadLoad(), compiled=compiled)
    loop.set_state([0.0, 150.0, 0.0, 150.0, 0.0, 150.0])
    ends = []
    for c in range(12):
        loop.set_engine(ThrottleTorque(float(throttle[c]), EngineMap()))
        ends.append(loop.advance(5))
    assert done == 12 and len(out.time) == 4
    np.testing.assert_allclose(out.time, 1e-4 * 5 * np.array([3, 6, 9, 12]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.shaft_torque, [ends[c].shaft_torque for c in (2, 5, 8, 11)],
                               rtol=1e-12)


Y0 = (0.02, 120.0, 0.0, 120.0, -0.01, 121.0)


@functools.cache
def fixed_frequency_reference():
    """DOP853 of eq. (1): Te = 150 + 50·cos(196·t + 0.3), the road load on J2, 0.3 s."""
    from scipy.integrate import solve_ivp
    from drivetrain_sim.core.model import matrices
    mass, damp, stiff = matrices(DAMPED)

    def rhs(t, x):
        q, v = x[:3], x[3:]
        force = np.array([150.0 + 50.0 * math.cos(196.0 * t + 0.3),
                          -float(road_load_by_hand(v[1])), 0.0])
        return np.concatenate([v, np.linalg.solve(mass, force - damp @ v - stiff @ q)])
    x0 = [Y0[0], Y0[2], Y0[4], Y0[1], Y0[3], Y0[5]]
    return solve_ivp(rhs, (0.0, 0.3), x0, method='DOP853', rtol=1e-12, atol=1e-12).y[:, -1]


@pytest.mark.parametrize('compiled', [True, False])
def test_a_fixed_excitation_frequency_with_a_road_load_is_the_ode_solution(compiled):
    """ωe fixed (order 0) but a speed-dependent load: collocation against DOP853 of eq. (1)."""
    from drivetrain_sim.core import kernel
    if compiled and not kernel.available():
        pytest.skip(kernel.status())
    ref = fixed_frequency_reference()
    sim = Simulator(DAMPED.with_changes(mean_torque=150.0), step=1e-4, load=RoadLoad(),
                    compiled=compiled)
    sim.set_state(list(Y0), phase=0.3)
    sim.run(3000, every=100)
    assert sim.compiled == compiled
    assert abs((sim.y[0] - sim.y[2]) - (ref[0] - ref[1])) < 1e-7 * 0.2   # twist ~0.2 rad
    assert abs((sim.y[0] - sim.y[4]) - (ref[0] - ref[2])) < 1e-7 * 0.2
    assert abs(sim.y[3] - ref[4]) < 1e-8 * abs(ref[4])


@pytest.mark.parametrize('speed, governor', [(100.0, 0.0), (80.0, 0.0), (78.0, 0.25),
                                             (75.0, 5.0 / 8.0), (72.0, 1.0),
                                             (10.0, 1.0), (-5.0, 1.0)])
def test_the_idle_governor_opens_the_throttle_linearly_below_idle(speed, governor):
    """Idle 80 rad/s, band 8 rad/s: g = clamp((80 − φ1')/8, 0, 1), Mg = max(u, g)·T_full."""
    from drivetrain_sim.core.loads import IdleGovernor
    engine_map = EngineMap()
    idle = IdleGovernor(engine_map, 80.0)
    assert idle.governor(speed) == pytest.approx(governor, abs=1e-12)
    full = float(np.interp(abs(speed) * 60.0 / (2.0 * math.pi), engine_map.speeds_rpm,
                           engine_map.torques))
    assert idle.full_load_torque(speed) == pytest.approx(full, rel=1e-13)
    for pedal in (0.0, 0.3, 1.0):
        assert idle.mean_torque(pedal, speed) == pytest.approx(max(pedal, governor) * full,
                                                               rel=1e-12)


@pytest.mark.parametrize('speeds, torques, says', [
    ((600.0,), (110.0,), 'at least 2 points'),
    ((600.0, 1000.0), (110.0,), 'equally long'),
    (((600.0, 1000.0),), ((110.0, 150.0),), 'two equally long lists'),
    ((600.0, 600.0), (110.0, 150.0), 'strictly increasing'),
    ((600.0, float('nan')), (110.0, 150.0), 'finite'),
    ((600.0, 1000.0), (110.0, -1.0), '>= 0')])
def test_a_bad_full_load_table_is_refused_saying_what_is_allowed(speeds, torques, says):
    """Each way an engine table can be wrong: one line naming it."""
    from drivetrain_sim.core.model import ParameterError
    with pytest.raises(ParameterError, match=says):
        EngineMap(speeds_rpm=speeds, torques=torques)


def test_the_steady_start_at_rest_is_the_twist_of_the_mean_torque():
    """steady_start(): at rest, the shaft and absorber twisted by Mg/C, t = 0, φe = 0."""
    sim = Simulator(Drivetrain(mean_torque=232.0), step=1e-4)
    sim.run(10)
    sim.steady_start()
    twist = 232.0 / 1160.0
    np.testing.assert_array_equal(sim.y, [twist, 0.0, 0.0, 0.0, twist, 0.0])
    out = sim.outputs()
    assert (out.time, sim.phase) == (0.0, 0.0)
    assert out.shaft_torque == pytest.approx(232.0, rel=1e-15) and out.absorber_torque == 0.0


def test_the_default_engine_table_by_hand_between_its_points():
    """ZMZ-24D-like: 130 N·m at 800 rpm (110 → 150 over 600–1000), 186 at its 2400-rpm peak."""
    table = EngineMap()
    rad_s = 2.0 * math.pi / 60.0
    assert table.full_load_torque(800.0 * rad_s) == pytest.approx(130.0, rel=1e-12)
    assert table.full_load_torque(2400.0 * rad_s) == pytest.approx(186.0, rel=1e-12)
    assert table.full_load_torque(3950.0 * rad_s) == pytest.approx(164.0, rel=1e-12)


@pytest.mark.parametrize('grade', [math.pi / 2, -1.6, 2.0, 3.0])
def test_a_grade_of_a_right_angle_or_more_is_refused(grade):
    """A road steeper than vertical is no road: (−π/2, π/2) only, said in one line."""
    from drivetrain_sim.core.model import ParameterError
    with pytest.raises(ParameterError, match=r'must be in \(-pi/2, pi/2\)'):
        RoadLoad(grade=grade)
    RoadLoad(grade=1.5)

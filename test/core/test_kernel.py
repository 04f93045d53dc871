"""
The compiled step kernel against the pure-Python reference path it replaces.

Both paths implement the same step (docs/kernel.md); the Python one is the
reference. Random drivetrains, drives and parameter changes must give the
same states to 1e-12 of each quantity's scale, and the kernel must keep the
guards of the Python path: non-finite states, a disabled absorber, time
from the step count.

The two round differently (numpy's matrix product sums in another order
than the kernel's loop), and a rounding of an angle is eps·|φ|: as a drive
goes on and the angles grow, so does the difference, always at that floor
(measured on the built-in run-up: 2.6e-13 of the angles after 20 s, and
3e-10 of the peak shaft torque, the twist being a difference of two angles
of 1500 rad). The drives here are 0.2 s long, where 1e-12 holds for every
state; the compiled paths among themselves are compared bit for bit.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.loads import EngineMap, RoadLoad, ThrottleTorque
from drivetrain_sim.core.model import Drivetrain
from drivetrain_sim.core.runtime import Runtime
from drivetrain_sim.core.simulator import ConstantTorque, Simulator

pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())

#: Agreement asked of the two paths, relative to each quantity's scale over the run.
RELATIVE = 1e-12


def random_case(rng):
    """Draw a random valid drivetrain (damped or not, absorber on or off, order 0..3)."""
    order = float(rng.choice([0.0, 1.0, 2.0, 3.0]))
    params = Drivetrain(
        engine_inertia=rng.uniform(0.02, 0.3), vehicle_inertia=rng.uniform(2.0, 40.0),
        shaft_stiffness=rng.uniform(300.0, 3000.0), shaft_damping=rng.uniform(0.0, 2.0),
        absorber_stiffness=rng.uniform(50.0, 400.0), absorber_inertia=rng.uniform(1e-3, 2e-2),
        absorber_damping=rng.choice([0.0, rng.uniform(0.0, 0.5)]),
        absorber_enabled=bool(rng.random() < 0.8),
        excitation_amplitude=rng.uniform(0.0, 80.0),
        excitation_frequency=rng.uniform(50.0, 400.0), excitation_order=order,
        mean_torque=rng.uniform(-50.0, 200.0))
    load = (RoadLoad(mass=rng.uniform(800.0, 2500.0), grade=rng.uniform(-0.1, 0.1))
            if rng.random() < 0.7 else ConstantTorque(rng.uniform(0.0, 150.0)))
    engine_map = EngineMap(speeds_rpm=(500.0, 1500.0, 3000.0, 5000.0),
                           torques=tuple(rng.uniform(80.0, 250.0, 4)))
    return params, load, engine_map


def scale(values):
    """Each column's largest magnitude (at least 1e-300, so an all-zero column passes)."""
    return np.maximum(np.max(np.abs(values), axis=0), 1e-300)


def assert_same(a, b, order=0.0):
    """
    States of the two paths agree to RELATIVE of each state's scale.

    With an engine order the oscillator (cos φe, sin φe) is a function of
    order·φ1, so its scale is that of the phase it is computed from.
    """
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    bound = RELATIVE * scale(np.vstack([a, b]))
    if a.shape[1] == 10:
        bound[6:8] = RELATIVE * max(1.0, order * scale(np.vstack([a, b]))[0])
    np.testing.assert_array_less(np.max(np.abs(a - b), axis=0), bound + 1e-300)


@pytest.mark.parametrize('seed', range(12))
def test_kernel_equals_the_python_path_on_random_drives(seed):
    """Throttle and torque cycles, a parameter change, a new load, a reset: the same states."""
    rng = np.random.default_rng(seed)
    params, load, engine_map = random_case(rng)
    sims = [Simulator(params, step=1e-4, load=load, compiled=c) for c in (True, False)]
    speed = rng.uniform(20.0, 300.0)
    rows = [[], []]
    for sim in sims:
        sim.set_state([0.01, speed, 0.0, speed, 0.005, speed], phase=0.3, time=1.5)
    changed = params.with_changes(absorber_stiffness=params.absorber_stiffness * 1.1,
                                  absorber_enabled=not params.absorber_enabled)
    plan = []
    for c in range(120):
        action = rng.random()
        plan.append(('throttle', rng.uniform(0.0, 1.0)) if action < 0.6
                    else ('torque', rng.uniform(-20.0, 200.0)))
    for i, sim in enumerate(sims):
        for c, (kind, value) in enumerate(plan):
            if kind == 'throttle':
                sim.set_engine(ThrottleTorque(value, engine_map))
            else:
                sim.set_mean_torque(value)
            if c == 40:
                sim.set_params(changed)
            if c == 80:
                sim.set_load(ConstantTorque(30.0) if load.depends_on_speed else RoadLoad())
            out = sim.run(10, every=5) if c % 2 else sim.advance(10)
            rows[i].append(np.array(sim.z))
            assert sim.compiled == (i == 0)
            del out
    assert_same(np.array(rows[0]), np.array(rows[1]), params.excitation_order)
    assert sims[0].time == sims[1].time == pytest.approx(1.5 + 120 * 10 * 1e-4, abs=1e-12)


@pytest.mark.parametrize('seed', range(4))
def test_bulk_drive_equals_the_cycle_by_cycle_python_path(seed):
    """Simulator.drive (one kernel call for the whole drive) against per-cycle Python steps."""
    rng = np.random.default_rng(100 + seed)
    params, load, engine_map = random_case(rng)
    cycles = 200
    throttle = rng.uniform(0.0, 1.0, cycles)
    torque = rng.uniform(0.0, 150.0, cycles)
    throttle[rng.random(cycles) < 0.3] = np.nan       # those cycles hold a torque
    results = []
    for compiled in (True, False):
        sim = Simulator(params, step=1e-4, load=load, compiled=compiled)
        sim.set_state([0.0, 150.0, 0.0, 150.0, 0.0, 150.0])
        out, done = sim.drive(10, throttle, torque, engine_map, every=2)
        assert done == cycles
        results.append((np.column_stack([out.engine_angle, out.engine_speed,
                                         out.vehicle_angle, out.vehicle_speed,
                                         out.absorber_angle, out.absorber_speed,
                                         out.engine_torque, out.load_torque]), out.time, sim))
    assert_same(results[0][0], results[1][0])
    # A torque from a twist is the difference of two angles: its rounding is the angles'.
    twist = [r[0][:, 0] - r[0][:, 2] for r in results]
    assert np.max(np.abs(twist[0] - twist[1])) <= RELATIVE * scale(results[1][0])[0]
    np.testing.assert_array_equal(results[0][1], results[1][1])
    # The engine in force afterwards is the last cycle's, as Runtime leaves it.
    for _, _, sim in results:
        last = sim.engine
        assert (isinstance(last, ThrottleTorque) and last.throttle == throttle[-1]) \
            if not np.isnan(throttle[-1]) else last.value == torque[-1]


def test_runtime_cycles_through_the_kernel_equal_the_python_path():
    """The node's built-in car (engine order, road load, throttle map) cycle by cycle."""
    runs = []
    for compiled in ('compiled', 'python'):
        runtime = Runtime()
        if compiled == 'python':
            runtime.sim._kernel = None
        states = []
        for k in range(200):
            t = k * runtime.period
            runtime.offer('engine/throttle', 0.3 + 0.5 * t / 60.0, t)
            if k == 100:
                runtime.apply({'absorber.inertia': 0.006, 'shaft.damping': 1.0})
            runtime.cycle(t)
            states.append(np.array(runtime.sim.z))
        assert runtime.sim.compiled == (compiled == 'compiled')
        runs.append(np.array(states))
    assert_same(runs[0], runs[1], order=2.0)


def test_a_non_finite_state_stops_the_bulk_drive_and_shows_as_nan():
    """A NaN state: the cycle ends non-finite, the drive stops there, both paths alike."""
    params, load, engine_map = random_case(np.random.default_rng(5))
    params = params.with_changes(excitation_order=2.0)
    for compiled in (True, False):
        sim = Simulator(params, step=1e-4, load=load, compiled=compiled)
        sim.set_state([0.0, 100.0, 0.0, 100.0, 0.0, 100.0])
        sim.advance(10)
        sim.z[1] = np.nan
        out, done = sim.drive(10, np.full(50, 0.5), np.zeros(50), engine_map)
        assert done == 1 and not sim.is_finite()
        assert np.isnan(out.shaft_torque).all() and len(out.time) == 1


def test_disabled_absorber_is_held_to_the_flywheel_by_the_kernel():
    """With the absorber off, φn and φn' follow φ1 and φ1' after every step."""
    params = Drivetrain(excitation_order=2.0, absorber_enabled=False, mean_torque=50.0)
    sim = Simulator(params, step=1e-4, load=RoadLoad(), compiled=True)
    sim.set_state([0.0, 100.0, 0.0, 100.0, 0.3, 90.0])
    out = sim.run(500, every=1)
    np.testing.assert_array_equal(out.absorber_angle, out.engine_angle)
    np.testing.assert_array_equal(out.absorber_speed, out.engine_speed)


def test_kernel_knows_only_its_torque_models():
    """Another speed-dependent load steps in Python (the kernel would not know its law)."""
    class Viscous:
        depends_on_speed = True

        def torque(self, speed):
            return 2.0 * speed
    sim = Simulator(Drivetrain(excitation_order=2.0), load=Viscous(), compiled=True)
    assert not sim.compiled
    sim.set_load(RoadLoad())
    assert sim.compiled


def test_without_the_kernel_the_project_runs_and_says_so():
    """DRIVETRAIN_SIM_KERNEL=python: the status says Python, and a run-up still runs."""
    code = ('from drivetrain_sim.core import kernel\n'
            'from drivetrain_sim.core.runtime import Runtime\n'
            'r = Runtime(); r.offer("engine/throttle", 0.5, 0.0)\n'
            'print(kernel.status()); print(r.cycle(0.0).outputs.engine_speed > 0,'
            ' r.sim.compiled)')
    env = dict(os.environ, DRIVETRAIN_SIM_KERNEL='python')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    status, result = done.stdout.strip().splitlines()
    assert 'steps in Python' in status and 'DRIVETRAIN_SIM_KERNEL=python' in status
    assert result == 'True False'


def test_cycle_by_cycle_and_bulk_kernel_runs_are_the_same_bits():
    """The node's per-cycle calls and an offline drive in one call: bit for bit equal."""
    runtime = Runtime()
    cycles = 300
    throttle = 0.3 + 0.5 * np.arange(cycles) * runtime.period / 60.0
    per_cycle = []
    for c in range(cycles):
        runtime.sim.set_engine(ThrottleTorque(float(throttle[c]), runtime.components.engine_map))
        runtime.sim.advance(runtime.cycle_steps)
        per_cycle.append(np.array(runtime.sim.z))
    bulk = Runtime()
    out, done = bulk.sim.drive(bulk.cycle_steps, throttle, np.zeros(cycles),
                               bulk.components.engine_map)
    assert done == cycles
    np.testing.assert_array_equal(np.array(per_cycle)[:, 0], out.engine_angle)
    np.testing.assert_array_equal(runtime.sim.z, bulk.sim.z)
    assert runtime.sim.time == bulk.sim.time


@pytest.mark.parametrize('changes', [
    {'excitation.order': 0.0, 'load.model': 'constant', 'load.torque': 150.0},
    {'excitation.order': 0.0},
    {}])
def test_a_drive_in_bulk_is_the_drive_cycle_by_cycle(changes):
    """
    Simulator.drive gives the bits of a cycle-by-cycle drive, the paper's case included.

    With a fixed ωe and a constant load, constant-torque cycles step exactly
    (matrix powers), throttle cycles by collocation, in bulk as one by one.
    """
    bulk, loop = Runtime(changes), Runtime(changes)
    torque = np.full(60, 180.0)
    throttle = np.where(np.arange(60) % 20 < 10, np.nan, 0.6)
    out, done = bulk.sim.drive(bulk.cycle_steps, throttle, torque, bulk.components.engine_map)
    assert done == 60
    for c in range(60):
        if np.isnan(throttle[c]):
            loop.sim.set_mean_torque(180.0)
        else:
            loop.sim.set_engine(ThrottleTorque(0.6, loop.components.engine_map))
        one = loop.sim.advance(loop.cycle_steps)
        assert one.shaft_torque == out.shaft_torque[c] and one.time == out.time[c]
    np.testing.assert_array_equal(bulk.sim.z, loop.sim.z)


#: The corners the random cases never reach: (drivetrain changes, load, start speed, throttle).
EDGES = {
    'rolling backwards': ({}, RoadLoad(grade=-0.05), -150.0, 0.4),
    'backwards, no rolling resistance': ({}, RoadLoad(rolling_resistance=0.0), -300.0, 0.0),
    'standstill, pedal up': ({}, RoadLoad(), 0.0, 0.0),
    'standstill, pedal down': ({}, RoadLoad(grade=0.1), 0.0, 1.0),
    'below the map': ({}, RoadLoad(), 20.0, 0.8),
    'beyond the map': ({}, RoadLoad(), 600.0, 0.8),
    'no drag, steep grade': ({}, RoadLoad(drag_area=0.0, grade=1.2), 50.0, 1.0),
    'no absorber': ({'absorber_enabled': False}, RoadLoad(), 100.0, 0.5),
    'no excitation': ({'excitation_amplitude': 0.0}, RoadLoad(), 100.0, 0.5),
    'stiff and heavily damped': ({'shaft_stiffness': 5e4, 'shaft_damping': 50.0,
                                  'absorber_damping': 5.0}, RoadLoad(), 100.0, 0.5),
    'tiny absorber': ({'absorber_inertia': 1e-4, 'absorber_stiffness': 4.0},
                      RoadLoad(), 100.0, 0.5),
    'high order': ({'excitation_order': 8.0}, RoadLoad(), 300.0, 0.5),
}


@pytest.mark.parametrize('name', EDGES)
def test_kernel_equals_the_python_path_at_the_edges(name):
    """Reversed motion, standstill, the map's ends and parameter limits: the same states."""
    changes, load, speed, pedal = EDGES[name]
    params = Drivetrain(excitation_order=2.0, **changes) if 'excitation_order' not in changes \
        else Drivetrain(**changes)
    engine_map = EngineMap()
    runs = []
    for compiled in (True, False):
        sim = Simulator(params, step=1e-4, load=load, compiled=compiled)
        sim.set_state([0.0, speed, 0.0, speed, 0.0, speed])
        out, done = sim.drive(10, np.full(40, pedal), np.zeros(40), engine_map)
        assert done == 40 and sim.compiled == compiled
        runs.append(np.column_stack([out.engine_angle, out.engine_speed, out.vehicle_angle,
                                     out.vehicle_speed, out.absorber_angle, out.absorber_speed,
                                     out.engine_torque, out.load_torque]))
    assert_same(runs[0], runs[1])


def test_the_kernel_reports_a_fault_with_the_cycle_it_stopped_at():
    """Kernel.advance's (cycles done, fault): (all, False) on a clean drive, (1, True) on NaN."""
    params = Drivetrain(excitation_order=2.0)
    sim = Simulator(params, step=1e-4, load=RoadLoad(), compiled=True)
    sim.set_state([0.0, 100.0, 0.0, 100.0, 0.0, 100.0])
    k = sim._kernel
    k.set_engine(ConstantTorque(50.0))
    k.set_load(sim.load)
    ends = np.array([10, 20, 30], dtype=np.int64)
    modes, values = np.zeros(3, dtype=np.int8), np.full(3, 50.0)

    def advance():
        return k.advance(sim.z, sim.step_matrices(), 2.0, params.excitation_amplitude, 0.0,
                         True, 0, ends, None, 0, modes, values)
    assert advance() == (3, False)
    sim.z[3] = np.nan
    assert advance() == (1, True)

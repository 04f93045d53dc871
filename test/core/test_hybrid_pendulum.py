"""
A pendulum absorber stepped with a clutch, backlash and a gearbox (HybridSimulator).

The car of hybrid_reference.py (engine, dual-mass flywheel, clutch, gearbox
in first, propeller shaft with backlash, vehicle) with the pendulum absorber
of config/drivetrain_rwd_pendulum.yaml on its flywheel and four engine
orders, launched from an idling engine (the clutch let in over 1 s), then
running on stuck. The reference: hybrid_reference's DOP853 with events, the
pendulum's Lagrange equations solved with the flywheel's (rtol = atol =
1e-11). The stepper at its shipped 1-ms step:

- the propeller shaft torque at every step within 1e-3 of its peak
  (measured 1.1e-5), the swing within 1e-3 of the peak swing (1.2e-4);
- the reference's energy balance (engine work = stored energy change +
  damping, swing damping included + slip + load work) to 1e-6 of the work
  (3.9e-13); the stepper's, from its own outputs by trapezoids at 1 kHz
  and its slip energy, to 1e-3 of the work (measured 3.2e-6);
- the compiled blocks give the Python steps' numbers to 1e-9 of the peak
  (4.4e-14).

The pendulum's reaction with its sign flipped in pendulum_step.advance
fails the launch, the energy and the compiled tests (checked by hand); its
free torque's sign flipped in the holding torque of a stuck clutch fails the
holding tests (the scalar one against the reference, the blocks' against it).
"""

from dataclasses import replace

import numpy as np
import pytest

import hybrid_reference as R
import test_hybrid as T
from drivetrain_sim.core.elements.excitation import Order
from drivetrain_sim.core.elements.pendulum import PendulumAbsorber
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.loads import ConstantTorque

PENDULUM = R.Pendulum()
ORDERS = ((2.0, 20.0), (4.0, 5.0), (6.0, 2.0), (1.0, 1.0))
Y0 = [0.0, 100.0, 0.0, 100.0, 0.0, 0.0, 0.0, 0.0]


def car():
    """Describe the reference's car with its pendulum on the flywheel and four orders."""
    p = PENDULUM
    return replace(T.car(), absorbers=(PendulumAbsorber(
        'pendulum', on='flywheel', order=p.order, mass=p.mass, length=p.length,
        damping=p.damping, travel=p.travel, stop_stiffness=p.stop_stiffness),),
        orders=tuple(Order(f'o{n:g}', order=n, amplitude=a) for n, a in ORDERS))


def spans():
    """Return the launch: engagement ramped from 0.2 s over 1 s, Mg 40 N·m, 1.6 s."""
    return T.cycles(1.6, lambda t: float(np.clip((t - 0.2) / 1.0, 0.0, 1.0)),
                    lambda t: 40.0)


def stepper(compiled=False, sign=1.0):
    """Return a HybridSimulator of car() at the reference's start."""
    sim = HybridSimulator(car(), step=T.STEP, load=ConstantTorque(T.LOAD), compiled=compiled)
    sim.set_mean_torque(40.0)
    sim.set_state(T.fine_state(Y0))
    return sim


def run_stepper(sim, cycles):
    """Run the cycles a cycle at a time; return the outputs of every step."""
    rows = []
    for _, _, engagement, mean in cycles:
        sim.set_engagement('clutch', engagement)
        sim.set_mean_torque(mean)
        rows.append(sim.run(T.CYCLE))
    return rows


@pytest.fixture(scope='module')
def launch():
    ref = R.Reference(T.LOAD, pendulum=PENDULUM, orders=ORDERS)
    cycles = spans()
    pieces = ref.run(Y0, cycles)
    sim = stepper()
    rows = run_stepper(sim, cycles)
    times = np.concatenate([o.time for o in rows])
    states, modes = ref.sample(pieces, times)
    return ref, pieces, sim, rows, times, states, modes


def concat(rows, name, *args):
    return np.concatenate([getattr(o, name)(*args) for o in rows])


def test_a_pendulum_with_a_clutch_is_simulated_not_refused():
    sim = stepper()
    out = sim.run(5)
    assert out.pendulum_names == ('pendulum',)
    assert out.swings.shape == (5, 1) and out.pendulum_torques.shape == (5, 1)
    assert np.all(np.abs(out.swing('pendulum')) > 0.0)     # it swings from the first step


def test_the_launch_agrees_with_the_reference_to_1e_3_of_the_peak_torque(launch):
    """Every step's shaft torque and swing; the clutch slipped and stuck as the reference's."""
    _, _, _, rows, _, states, modes = launch
    reference = T.shaft_torques(states)
    peak = np.max(np.abs(reference))
    assert peak > 500.0
    error = np.max(np.abs(concat(rows, 'torque', 'propshaft') - reference))
    assert error <= 1e-3 * peak
    swing = states[:, 12]
    assert np.max(np.abs(swing)) > 0.01                      # the pendulum works
    assert np.max(np.abs(concat(rows, 'swing', 'pendulum') - swing)) <= (
        1e-3 * np.max(np.abs(swing)))
    assert modes[0] != 0 and modes[-1] == 0                  # it slipped, then stuck


def test_the_energy_balance_closes(launch):
    """
    Engine work = stored energy change + damping + slip + load work.

    The reference's quadratures to 1e-6 of the engine's work; the
    stepper's outputs at every 1-ms step, by trapezoids, to 1e-3 of it.
    """
    ref, pieces, sim, rows, times, _, _ = launch
    end = pieces[-1][1].y[:, -1]
    start = np.concatenate([pieces[0][1].y[:8, 0], np.zeros(6)])
    work = end[8]
    balance = work - end[9] - (ref.energy(end) - ref.energy(start)) - end[10] - end[11]
    assert abs(balance) <= 1e-6 * abs(work)
    first = sim.outputs_of(np.concatenate([T.fine_state(Y0), [40.0, T.LOAD]]), 0.0)
    out = {k: np.concatenate([[getattr(first, k)], *[getattr(o, k) for o in rows]])
           for k in ('speeds', 'torques', 'twists', 'twist_rates', 'engine_torque',
                     'swings', 'swing_speeds')}
    dt = np.diff(np.concatenate([[0.0], times]))

    def integral(power):
        return float(np.sum(0.5 * (power[1:] + power[:-1]) * dt))

    speeds, torques = out['speeds'], out['torques']
    phi, dphi = out['swings'][:, 0], out['swing_speeds'][:, 0]
    engine = integral(out['engine_torque'] * speeds[:, 0])
    load = integral(T.LOAD * speeds[:, 4])
    shaft = torques[:, 1]
    spring_shaft = np.array([R.lash_spring(t)[0] for t in out['twists'][:, 1]])
    damping = integral(R.D1 * out['twist_rates'][:, 0] ** 2
                       + (shaft - spring_shaft) * out['twist_rates'][:, 1]
                       + PENDULUM.damping * dphi ** 2)
    kinetic = 0.5 * (speeds ** 2 @ np.array([R.JE, R.JF, R.JIN, R.JOUT, R.JV]))
    stored = kinetic + 0.5 * R.K1 * out['twists'][:, 0] ** 2 + np.array(
        [R.lash_spring(t)[1] for t in out['twists'][:, 1]]) + PENDULUM.energy(
        speeds[:, 1], phi, dphi)
    ours = engine - load - (stored[-1] - stored[0]) - damping - sim.slip_energy[0]
    assert abs(ours) <= 1e-3 * abs(work)


def test_the_compiled_blocks_are_the_python_steps():
    """The launch's first 0.8 s by drive() (compiled blocks) and by Python steps."""
    cycles = spans()[:80]
    engagement = np.array([c[2] for c in cycles])
    results = []
    for compiled in (False, True):
        sim = stepper(compiled=compiled)
        out, done = sim.drive(np.full(len(cycles), T.CYCLE), np.full(len(cycles), np.nan),
                              np.full(len(cycles), 40.0), None, clutch=engagement)
        assert done == len(cycles)
        results.append((out, sim.compiled_steps))
    (python, none), (compiled, some) = results
    assert none == 0 and some > 0.5 * len(cycles) * T.CYCLE
    peak = np.max(np.abs(python.torque('propshaft')))
    assert np.max(np.abs(compiled.torque('propshaft') - python.torque('propshaft'))) <= (
        1e-9 * peak)
    assert np.max(np.abs(compiled.swings - python.swings)) <= 1e-9
    assert np.max(np.abs(compiled.pendulum_torques - python.pendulum_torques)) <= 1e-9 * peak


@pytest.mark.parametrize('swing, swing_speed', [(0.0, 0.0), (0.3, 5.0), (-0.6, -20.0)])
def test_the_stuck_clutch_holds_the_pendulum_s_reaction_as_the_reference_does(
        swing, swing_speed):
    """The holding torque with the swing's P on the flywheel, to 1e-9 of the reference's."""
    y = [0.01, 150.0, -0.02, 149.0, 0.0, 149.0 / R.RG, 0.0, 0.0]
    sim = stepper()
    sim.set_engagement('clutch', 1.0)
    sim.set_state(T.fine_state(y), pendulums=[[swing, swing_speed]])
    state, torque = sim.outputs().clutch_state[0], sim.outputs().clutch_torque[0]
    ref = R.Reference(T.LOAD, pendulum=PENDULUM, orders=ORDERS)
    expected = ref.holding(np.concatenate([y, np.zeros(4), [swing, swing_speed]]))
    assert state == 0
    assert torque == pytest.approx(expected, rel=1e-9, abs=1e-9)
    if swing:
        bare = R.Reference(T.LOAD).holding(np.concatenate([y, np.zeros(4)]))
        assert abs(expected - bare) > 1e-3 * abs(bare)    # the pendulum's share is seen


def test_the_compiled_blocks_holding_torque_is_the_stepper_s():
    """The vectorized holding torque the blocks check (with P) equals the one above, row by row."""
    sim = stepper(compiled=True)
    sim.set_engagement('clutch', 1.0)
    y = [0.01, 150.0, -0.02, 149.0, 0.0, 149.0 / R.RG, 0.0, 0.0]
    sim.set_state(T.fine_state(y), pendulums=[[0.3, 5.0]])
    rng = np.random.default_rng(1)
    q_f = sim.z[:-2:2] + 0.01 * rng.standard_normal((6, sim.fine.size))
    v_f = np.tile(sim.z[1:-2:2], (6, 1))
    w = np.column_stack([rng.uniform(-0.7, 0.7, 6), rng.uniform(-30.0, 30.0, 6)])[:, None, :]
    u = np.array([sim._inputs(q, v, sim._key) for q, v in zip(q_f, v_f)])
    many = sim._holding_many(sim._key, 0, q_f, v_f, u, w)
    one = [sim._holding(sim._key, 0, q, v, row, ws) for q, v, row, ws in zip(q_f, v_f, u, w)]
    assert np.allclose(many, one, rtol=1e-12, atol=1e-9)
    assert np.ptp(one) > 1.0                     # the swings make a difference


def test_a_mode_the_kernel_cannot_take_steps_in_python_with_its_pendulum():
    """A clutch slipping on a friction table: those steps in Python, the pendulum with them."""
    d = car()
    clutch = replace(d.element('clutch'), slip_speeds=(0.0, 20.0, 100.0),
                     friction=(1.0, 0.92, 0.85))
    d = replace(d, couplings=tuple(clutch if c.name == 'clutch' else c for c in d.couplings))
    cycles = spans()[:60]
    engagement = np.array([c[2] for c in cycles])
    results = []
    for compiled in (False, True):
        sim = HybridSimulator(d, step=T.STEP, load=ConstantTorque(T.LOAD), compiled=compiled)
        sim.set_mean_torque(40.0)
        sim.set_state(T.fine_state(Y0))
        out, _ = sim.drive(np.full(len(cycles), T.CYCLE), np.full(len(cycles), np.nan),
                           np.full(len(cycles), 40.0), None, clutch=engagement)
        results.append((out, sim.compiled_steps))
    (python, _), (compiled, some) = results
    # Released (engagement 0, 0.2 s) the clutch's torque is 0: compiled; slipping: Python.
    assert 0 < some < 0.5 * len(cycles) * T.CYCLE
    assert np.max(np.abs(python.swings)) > 0.01
    assert np.max(np.abs(compiled.swings - python.swings)) <= 1e-9
    peak = np.max(np.abs(python.torque('propshaft'))) + 1.0
    assert np.max(np.abs(compiled.torque('propshaft') - python.torque('propshaft'))) <= (
        1e-9 * peak)

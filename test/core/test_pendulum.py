"""
The centrifugal pendulum absorber (elements.pendulum, pendulum_step) against references.

- The reference: scipy's DOP853 of the full nonlinear equations written
  here from the kinetic energy of the chain and the point masses (the mass
  matrix with the swing as one more coordinate, solved at every evaluation;
  none of the stepper's substitution), with the work of the engine, of the
  load and of every damper as extra states. Its energy balance closes to
  1e-6 of the engine's work (which holds the equations against the energy).
- The stepper's run-up of the RWD car with the pendulum on its flywheel at
  the 1-ms step: every spring torque and the pendulum's reaction within
  1e-3 of the peak spring torque (measured 1.9e-6 and 7.5e-6), its swing
  within 1e-3 of the peak swing (1.0e-4); its energy balance from its own
  outputs to 1e-4 of the work (measured 4.6e-5: the trapezoidal rule on
  the powers at 1 kHz).
- The small swing on a host turning steadily: at the order √(R/r) (the
  stepper's, counted over many swings, to 1e-4; measured 1e-5 to 2.5e-5,
  the path's softening at 0.01 rad and the host's finite inertia), and the stops keep it
  within travel plus the contact's compression.
"""

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.assembly import Description
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.pendulum import PendulumAbsorber
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.loads import ConstantTorque, RoadLoad
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description

RWD = 'config/drivetrain_rwd_pendulum.yaml'


@pytest.fixture(scope='module')
def rwd():
    return description.load(RWD)


class Reference:
    """Integrate the chain with its pendulums by DOP853, from the energy (module docstring)."""

    def __init__(self, sim, engine, load):
        a = sim.assembly
        self.a, self.engine, self.load = a, engine, load
        self.n, self.p = a.size, len(a.pendulums)
        self.te, self.tl = a.transform[a.engine], a.transform[a.load]
        self.orders = sim.description.orders
        self.offset = sim.crank_offset
        self.hosts = [(e, c, f) for e, c, f in a.pendulums]
        self.x0 = np.concatenate([sim.z[0:-2:2], sim.w[:, 0], sim.z[1:-2:2], sim.w[:, 1],
                                  np.zeros(3)])

    def parts(self, x):
        """Return the mass matrix, the forces, the powers of the engine, load and dampers."""
        n, p, a = self.n, self.p, self.a
        q, phi = x[:n], x[n:n + p]
        v, dphi = x[n + p:2 * n + p], x[2 * n + p:2 * (n + p)]
        theta, omega = self.te @ q, self.te @ v
        mean = self.engine.torque(omega)
        te = mean + sum(o.amplitude_at(omega, mean)
                        * math.cos(o.order * (theta + self.offset) + o.phase)
                        for o in self.orders)
        tl = self.load.torque(self.tl @ v)
        mass = np.zeros((n + p, n + p))
        mass[:n, :n] = a.mass
        force = np.zeros(n + p)
        force[:n] = self.te * te - self.tl * tl - a.stiffness @ q - a.damping @ v
        dissipated = v @ a.damping @ v
        for k, (e, c, f) in enumerate(self.hosts):
            m, r = e.mass, e.length
            big = e.order ** 2 * r
            th, ph, dph = f * v[c], phi[k], dphi[k]
            # T = ½ m |R e_θ + r e_{θ+φ}|'², θ = f·q_c.
            mass[c, c] += f * f * m * (big * big + r * r + 2.0 * big * r * math.cos(ph))
            mass[c, n + k] = mass[n + k, c] = f * m * (r * r + big * r * math.cos(ph))
            mass[n + k, n + k] = m * r * r
            force[c] += f * m * big * r * math.sin(ph) * (2.0 * th * dph + dph * dph)
            over = abs(ph) - e.travel
            stop = math.copysign(e.stop_stiffness * over, ph) if over > 0.0 else 0.0
            force[n + k] = -m * big * r * th * th * math.sin(ph) - e.damping * dph - stop
            dissipated += e.damping * dph * dph
        return mass, force, (te * omega, tl * (self.tl @ v), dissipated)

    def chain_force(self, x):
        """Return the force of the chain alone (engine, load, springs, dampers)."""
        n, p, a = self.n, self.p, self.a
        q, v = x[:n], x[n + p:2 * n + p]
        omega = self.te @ v
        mean = self.engine.torque(omega)
        te = mean + sum(o.amplitude_at(omega, mean) * math.cos(
            o.order * (self.te @ q + self.offset) + o.phase) for o in self.orders)
        return self.te * te - self.tl * self.load.torque(self.tl @ v) - a.stiffness @ q \
            - a.damping @ v

    def rhs(self, _, x):
        """Return x' of (coordinates, swings, their speeds, three works)."""
        m = self.n + self.p
        mass, force, powers = self.parts(x)
        return np.concatenate([x[m:2 * m], np.linalg.solve(mass, force), powers])

    def energy(self, x):
        """Return the kinetic energy of chain and masses, the springs' and the stops' energy, J."""
        n, p, a = self.n, self.p, self.a
        mass, _, _ = self.parts(x)
        v = x[n + p:2 * (n + p)]
        q = x[:n]
        e = 0.5 * v @ mass @ v + 0.5 * q @ a.stiffness @ q
        for k, (el, _, _) in enumerate(self.hosts):
            over = max(abs(x[n + k]) - el.travel, 0.0)
            e += 0.5 * el.stop_stiffness * over * over
        return e

    def run(self, times):
        """Integrate to the sample times; return the solution's y (samples, states)."""
        sol = solve_ivp(self.rhs, (0.0, times[-1]), self.x0, method='DOP853', t_eval=times,
                        rtol=1e-11, atol=1e-11)
        assert sol.success
        return sol.y.T

    def torques(self, y):
        """Return the spring torques and the pendulums' reactions (samples, …)."""
        n, p, a = self.n, self.p, self.a
        q, v = y[:, :n], y[:, n + p:2 * n + p]
        springs = (q @ a.twists.T) * a.spring_stiffness + (v @ a.twists.T) * a.spring_damping
        reactions = np.zeros((len(y), p))
        for i, x in enumerate(y):
            mass, force, _ = self.parts(x)
            acc = np.linalg.solve(mass, force)
            chain = self.chain_force(x)
            for k, (_, c, f) in enumerate(self.hosts):
                # M_c·q_c'' = (the chain's force) + f·P: P is what the pendulums add.
                reactions[i, k] = (a.mass[c, c] * acc[c] - chain[c]) / f
        return springs, reactions


def _run_up(d, step=1e-3):
    """Return a ChainSimulator accelerating from 120 rad/s under 200 N·m against the road load."""
    engine, load = ConstantTorque(200.0), RoadLoad(final_drive_ratio=1.0)
    sim = ChainSimulator(d, step=step, load=load, compiled=False)
    sim.set_engine(engine)
    sim.steady_start(120.0)
    return sim, engine, load


@pytest.fixture(scope='module')
def run_up(rwd):
    """Run the stepper's and the reference's run-up, 1.5 s, every step."""
    sim, engine, load = _run_up(rwd)
    ref = Reference(sim, engine, load)
    ours = sim.run(1500)
    theirs = ref.run(ours.time)
    return ours, ref, theirs


def test_the_run_up_agrees_with_dop853_of_the_full_equations(run_up):
    ours, ref, y = run_up
    springs, reactions = ref.torques(y)
    peak = np.max(np.abs(springs))
    assert np.max(np.abs(ours.torques - springs)) <= 1e-3 * peak
    swing = y[:, ref.n]
    assert np.max(np.abs(swing)) > 0.01            # it swings
    assert np.max(np.abs(ours.swing('pendulum') - swing)) <= 1e-3 * np.max(np.abs(swing))
    assert np.max(np.abs(ours.pendulum_torque('pendulum') - reactions[:, 0])) <= 1e-3 * peak


def test_the_references_energy_balance_closes(run_up):
    _, ref, y = run_up
    work_engine, work_load, dissipated = y[-1, -3:]
    change = ref.energy(y[-1]) - ref.energy(ref.x0)
    assert abs(change - (work_engine - work_load - dissipated)) <= 1e-6 * work_engine


def test_the_steppers_energy_balance_from_its_outputs(rwd):
    """Take the energy from the outputs at every step, the works by the trapezoidal rule."""
    sim, engine, load = _run_up(rwd)
    ref = Reference(sim, engine, load)
    start = ref.energy(ref.x0)
    o = sim.run(1500)
    a = sim.assembly
    p = ref.p
    states = np.concatenate([o.angles[:, list(map(a.names.index, a.coordinates))],
                             o.swings, o.speeds[:, list(map(a.names.index, a.coordinates))],
                             o.swing_speeds, np.zeros((len(o.time), 3))], axis=1)
    # The coordinates are the first inertia of each group: its angle is q (factor 1).
    energies = np.array([ref.energy(x) for x in states])
    omega = o.speed(a.names[a.engine])
    wheels = o.speed(a.names[a.load])
    powers = o.engine_torque * omega - o.load_torque * wheels
    v = states[:, a.size + p:2 * a.size + p]
    powers = powers - np.einsum('ij,jk,ik->i', v, a.damping, v)
    for k, (e, _, _) in enumerate(a.pendulums):
        powers = powers - e.damping * o.swing_speeds[:, k] ** 2
    _, _, (pe, pl, pd) = ref.parts(ref.x0)
    powers = np.concatenate([[pe - pl - pd], powers])
    times = np.concatenate([[0.0], o.time])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (powers[1:] + powers[:-1]) * np.diff(times))])
    engine_work = np.trapezoid(np.concatenate([[pe], o.engine_torque * omega]), times)
    balance = energies - start - work[1:]
    assert np.max(np.abs(balance)) <= 1e-4 * engine_work     # measured: 4.6e-5


def _spinning(order=2.0, swing=0.01, stops=1.0, seconds=2.0):
    """Run a pendulum on a heavy host turning at 200 rad/s, let go at a small swing."""
    d = Description(
        inertias=(Inertia('host', 1e4), Inertia('other', 1.0)),
        couplings=(SpringDamper('shaft', between=('host', 'other'), stiffness=1e3),),
        absorbers=(PendulumAbsorber('pendulum', on='host', order=order, mass=0.5,
                                    length=0.015, travel=stops, stop_stiffness=500.0),))
    sim = ChainSimulator(d, step=1e-3, compiled=False)
    sim.steady_start(200.0)
    sim.set_state(sim.z[:-2], pendulums=[[swing, 0.0]])
    return sim, sim.run(int(round(seconds / 1e-3)))


@pytest.mark.parametrize('order', [1.5, 2.0, 4.0])
def test_the_small_swing_is_at_the_order_sqrt_r_over_l(order):
    """Count upward zero crossings of φ: the swing's frequency over the host's speed."""
    _, o = _spinning(order)
    phi = o.swing('pendulum')
    up = np.flatnonzero((phi[:-1] < 0.0) & (phi[1:] >= 0.0))
    t = o.time[up] + (o.time[up + 1] - o.time[up]) * (-phi[up] / (phi[up + 1] - phi[up]))
    frequency = 2.0 * math.pi * (len(t) - 1) / (t[-1] - t[0])
    speed = np.mean(o.speed('host'))
    assert frequency / speed == pytest.approx(order, rel=1e-4)


def test_the_stops_hold_the_swing():
    """Let it go at 1.5 rad with stops at 0.5: it comes back from the stops, within a bound."""
    _, o = _spinning(swing=1.5, stops=0.5, seconds=0.5)
    phi = o.swing('pendulum')
    assert np.all(np.isfinite(phi))
    assert np.max(np.abs(phi[100:])) < 1.5
    assert np.max(np.abs(phi[100:])) > 0.5          # it reaches them


def test_a_bad_pendulum_is_one_line():
    with pytest.raises(ParameterError, match=r'pendulum\.order = -1.0 is not allowed'):
        PendulumAbsorber('pendulum', on='host', order=-1.0)
    with pytest.raises(Exception, match="pendulum: unknown key 'lenght'.*length"):
        description.parse({'inertias': [{'name': 'a', 'inertia': 1.0}],
                           'absorbers': [{'name': 'pendulum', 'kind': 'pendulum_absorber',
                                          'on': 'a', 'order': 2.0, 'mass': 1.0,
                                          'lenght': 0.02}]})


def test_the_linearized_swing_is_at_the_order_sqrt_r_over_l_to_1e_6():
    """On a host of 1e6 kg·m² the swing's frequency over the host speed is √(R/r)."""
    from drivetrain_sim.core import chain_analysis
    from drivetrain_sim.core.elements.assembly import assemble
    for order in (1.5, 2.0, 4.0, 6.0):
        d = Description(
            inertias=(Inertia('host', 1e6),),
            absorbers=(PendulumAbsorber('pendulum', on='host', order=order, mass=0.5,
                                        length=0.015),))
        a = assemble(d)
        for speed in (50.0, 300.0):
            f = chain_analysis.linear_frequencies(chain_analysis.linearized(a, speed))
            e = a.pendulums[0][0]
            assert f / speed == pytest.approx([math.sqrt(e.pivot_radius / e.length)],
                                              rel=1e-6)
        assert chain_analysis.pendulum_orders(a) == (('pendulum', pytest.approx(order)),)


def test_a_pendulum_on_a_free_rotor_has_the_closed_form_frequency():
    """Two degrees of freedom: ω² = m R r Ω² / (m r² − (m r (R + r))² / (J + m (R + r)²))."""
    from drivetrain_sim.core import chain_analysis
    from drivetrain_sim.core.elements.assembly import assemble
    j, m, r, n, speed = 0.1, 1.0, 0.02, 2.0, 200.0
    big = n * n * r
    d = Description(inertias=(Inertia('host', j),),
                    absorbers=(PendulumAbsorber('pendulum', on='host', order=n, mass=m,
                                                length=r),))
    f = chain_analysis.linear_frequencies(chain_analysis.linearized(assemble(d), speed))
    closed = math.sqrt(m * big * r * speed ** 2
                       / (m * r * r - (m * r * (big + r)) ** 2 / (j + m * (big + r) ** 2)))
    assert f == pytest.approx([closed], rel=1e-9)


def test_the_campbell_diagram_of_the_pendulum_car_has_its_order_line(rwd):
    """The pendulum's line is order 2, and it takes order 2 out of the input shaft."""
    from drivetrain_sim.core import chain_analysis
    from drivetrain_sim.core.elements.assembly import assemble
    a = assemble(rwd)
    c = chain_analysis.campbell(a, np.linspace(50.0, 700.0, 200))
    assert c.absorber_orders == (('pendulum', pytest.approx(2.0)),)
    assert c.frequencies.shape == (200, 7)
    # A mode rides above the order-2 line at every speed (the swing on a host of finite
    # inertia, measured 5 to 12 % above): the line itself is the swing's antiresonance.
    above = c.frequencies / (2.0 * c.speeds[:, None]) - 1.0
    fast = c.speeds >= 100.0          # below, it veers with the chain's own modes
    assert np.all(np.any((above[fast] > 0.0) & (above[fast] < 0.15), axis=1))
    response = chain_analysis.order_response(a, c.speeds, 2.0)
    bare = chain_analysis.forced_response(assemble(description.load(
        'config/drivetrain_rwd.yaml')), 2.0 * c.speeds)
    i = a.spring_names.index('input_shaft')
    # Tuned to the order, the pendulum takes most of it out of the input shaft at every
    # speed (measured: to 0.04..0.24 of it, its damping what is left) ...
    assert np.all(np.abs(response.torques[:, i]) < 0.25 * np.abs(bare.torques[:, i]))
    # ... and all of it without damping: its host is a node at n·Ω exactly.
    undamped = chain_analysis.order_response(
        assemble(rwd.with_values({'pendulum.damping': 0.0})), c.speeds, 2.0)
    assert np.max(np.abs(undamped.torques[:, i])) <= 1e-9 * np.max(np.abs(bare.torques[:, i]))


def test_a_pendulum_at_its_stops_is_reported_once_with_its_numbers(rwd):
    """Let go at 1.2 rad (travel 0.8) in the node's runtime: one warning a window, its swing."""
    from drivetrain_sim.core.chain_runtime import ChainRuntime
    runtime = ChainRuntime(rwd)
    chain = runtime.chain
    assert runtime.plausible().warnings == ()
    chain.set_state(chain.z[:-2], crank_angle=0.0, time=chain.time, pendulums=[[1.2, 0.0]])
    runtime.cycles(50, 0.0)
    warnings = [w for w in runtime.plausible().warnings if 'pendulum' in w]
    assert len(warnings) == 1
    (text,) = warnings
    assert re.match(r'pendulum absorber pendulum at its stops \(swing up to 1\.[01]\d rad, '
                    r'travel ±0\.8 rad\)', text), text
    runtime.reset()
    runtime.cycles(50, 0.0)
    assert not [w for w in runtime.plausible().warnings if 'pendulum' in w]

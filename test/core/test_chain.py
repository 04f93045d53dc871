"""
Described chains (core.elements, chain_simulator, chain_analysis) against independent references.

- The paper's car as a description assembles to model.matrices, bit for bit,
  and steps as the paper's Simulator does (1e-12).
- openTorsion 0.3.2 (its Disk, Shaft and Gear elements, its own assembly
  and gear elimination) gives the natural frequencies, mode shapes and steady
  response of the shipped rear-wheel-drive car to 1e-6. Its gears turn the
  other way (R_p·φ_p + R_c·φ_c = 0), so shapes and responses are compared
  in magnitude.
- scipy's DOP853 of the assembled equations (x' = A·x + B·u(x), written here
  from the Assembly's M, C, K, T) for a run-up of the RWD car with its four
  orders and a road load: 1e-3 of the peak.
- A two-inertia chain's Campbell crossings against the closed form ω_n/k.
"""

import math

import numpy as np
import opentorsion as ot
import pytest
from scipy.integrate import solve_ivp

from drivetrain_sim.core import chain_analysis, model, simulator
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.assembly import assemble, Description, paper
from drivetrain_sim.core.elements.excitation import Order
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.loads import ConstantTorque, RoadLoad
from drivetrain_sim.files import description

RWD = 'config/drivetrain_rwd.yaml'


@pytest.fixture(scope='module')
def rwd():
    return description.load(RWD)


@pytest.mark.parametrize('params', [
    model.Drivetrain(), model.Drivetrain(shaft_damping=0.35, absorber_damping=0.05),
    model.Drivetrain(absorber_enabled=False, shaft_damping=1.0)])
def test_the_paper_car_assembles_to_the_papers_matrices_bit_for_bit(params):
    a = assemble(paper(params))
    for ours, theirs in zip((a.mass, a.damping, a.stiffness), model.matrices(params)):
        assert np.array_equal(ours, theirs)
    if params.absorber_enabled:
        for ours, theirs in zip(a.state_matrix(), model.state_matrix(params)):
            assert np.array_equal(ours, theirs)


def test_the_paper_car_steps_as_the_papers_simulator():
    """Engine order 2, a road load, a throttle-free constant Mg: the same run to 1e-12."""
    p = model.Drivetrain(shaft_damping=0.35, absorber_damping=0.05, excitation_order=2.0,
                         mean_torque=120.0)
    s = simulator.Simulator(p, compiled=False, load=RoadLoad())
    s.steady_start(90.0)
    c = ChainSimulator(paper(p), compiled=False, load=RoadLoad())
    c.set_mean_torque(120.0)
    c.steady_start(90.0)
    o, oc = s.run(4000, 20), c.run(4000, 20)
    peak = np.max(np.abs(o.shaft_torque))
    assert np.max(np.abs(o.shaft_torque - oc.torque('shaft'))) <= 1e-12 * peak
    assert np.max(np.abs(o.absorber_torque - oc.torque('absorber'))) <= 1e-12 * peak
    assert np.max(np.abs(o.engine_speed - oc.speed('engine'))) <= 1e-12 * 90.0


def _opentorsion(d: Description):
    """Write the chain in openTorsion's elements: a Gear pair for each gear, Disks elsewhere."""
    a = assemble(d)
    node = {n: i for i, n in enumerate(a.names)}
    inertia = {e.name: e.inertia for e in d.inertias}
    gears, geared = [], {}
    for c in d.couplings:
        if c.KIND == 'gear':
            first, second = c.between
            parent = geared.get(first) or ot.Gear(node[first], inertia[first], 1.0)
            child = ot.Gear(node[second], inertia[second], c.ratio, parent=parent)
            geared.setdefault(first, parent)
            geared[second] = child
            gears += [g for g in (parent, child) if g not in gears]
    disks = [ot.Disk(node[n], inertia[n]) for n in inertia if n not in geared]
    shafts = [ot.Shaft(node[c.between[0]], node[c.between[1]], k=c.stiffness, c=c.damping)
              for c in d.couplings if c.KIND == 'spring_damper']
    asm = ot.Assembly(shafts, disk_elements=disks, gear_elements=gears)
    return a, asm, asm.T(asm.E())


def test_natural_frequencies_and_mode_shapes_agree_with_opentorsion(rwd):
    a, asm, t = _opentorsion(rwd)
    lam, vec = asm.undamped_modal_analysis()
    order = np.argsort(lam.real)
    omega = np.sqrt(np.clip(lam.real[order], 0.0, None))[1:]         # less the rigid mode
    shapes = (t @ vec[:, order].real).T[1:]
    ours = chain_analysis.modes(a)
    assert len(ours.frequencies) == 6
    assert np.allclose(ours.frequencies, omega, rtol=1e-6, atol=0.0)
    for mine, theirs in zip(ours.shapes, shapes):
        theirs = theirs / theirs[np.argmax(np.abs(theirs))]
        assert np.allclose(np.abs(mine), np.abs(theirs), rtol=0.0, atol=1e-6)


def test_steady_response_agrees_with_opentorsion(rwd):
    a, asm, t = _opentorsion(rwd)
    omegas = np.array([20.0, 35.0, 105.0, 170.0, 800.0, 1500.0])
    force = np.tile((t.T @ np.eye(len(a.names))[0])[:, None], (1, len(omegas)))
    q, _ = asm.ss_response(force.astype(complex), omegas)
    theirs = np.abs(t @ q).T
    ours = np.abs(chain_analysis.forced_response(a, omegas).angles)
    assert np.allclose(ours, theirs, rtol=1e-6, atol=0.0)


def _dop853(sim, seconds, engine, load):
    """Integrate the assembled equations, written out from M, C, K, T, integrated by DOP853."""
    a = sim.assembly
    n = a.size
    minv = 1.0 / np.diag(a.mass)
    te, tl = a.transform[a.engine], a.transform[a.load]
    orders = sim.description.orders
    offset = sim.crank_offset

    def rhs(_, x):
        q, v = x[:n], x[n:]
        theta, omega, speed_l = te @ q, te @ v, tl @ v
        mean = engine.torque(omega)
        torque = mean + sum(o.amplitude_at(omega, mean)
                            * math.cos(o.order * (theta + offset) + o.phase) for o in orders)
        force = te * torque - tl * load.torque(speed_l) - a.stiffness @ q - a.damping @ v
        return np.concatenate([v, minv * force])

    x0 = np.concatenate([sim.z[0:-2:2], sim.z[1:-2:2]])
    times = sim.h * np.arange(1, int(round(seconds / sim.h)) + 1)
    solution = solve_ivp(rhs, (0.0, times[-1]), x0, method='DOP853', t_eval=times,
                         rtol=1e-11, atol=1e-12)
    q, v = solution.y[:n].T, solution.y[n:].T
    return (q @ a.twists.T) * a.spring_stiffness + (v @ a.twists.T) * a.spring_damping


def test_a_run_of_the_rwd_car_agrees_with_dop853(rwd):
    """Four orders, a constant Mg and a road load at wheel speed, 0.6 s at h = 0.5 ms."""
    engine, load = ConstantTorque(150.0), RoadLoad(final_drive_ratio=1.0)
    ours = _started(rwd, engine, load).run(1200).torques
    theirs = _dop853(_started(rwd, engine, load), 0.6, engine, load)
    peak = np.max(np.abs(theirs))
    assert np.max(np.abs(ours - theirs)) <= 1e-3 * peak


def _started(d, engine, load):
    sim = ChainSimulator(d, step=5e-4, load=load, compiled=False)
    sim.set_engine(engine)
    sim.steady_start(150.0)
    return sim


def test_campbell_crossings_of_two_inertias_are_the_closed_form():
    j1, j2, k = 0.2, 3.0, 5000.0
    d = Description(inertias=(Inertia('a', j1), Inertia('b', j2)),
                    couplings=(SpringDamper('s', between=('a', 'b'), stiffness=k),),
                    orders=(Order('o2', order=2.0, amplitude=1.0),
                            Order('o1_5', order=1.5, amplitude=1.0)))
    c = chain_analysis.campbell(assemble(d), np.linspace(10.0, 600.0, 50))
    omega_n = math.sqrt(k * (j1 + j2) / (j1 * j2))
    assert [(kk, m) for kk, m, _ in c.crossings] == [(2.0, 0), (1.5, 0)]
    for kk, _, speed in c.crossings:
        assert speed == pytest.approx(omega_n / kk, rel=1e-12)


def test_a_quantity_changes_while_running_and_the_motion_stays_continuous(rwd):
    """set_description: new matrices from the next step, the state as it was; not new elements."""
    sim = _started(rwd, ConstantTorque(100.0), RoadLoad(final_drive_ratio=1.0))
    sim.run(200)
    before = sim.z.copy()
    stiffer = rwd.with_values({'propshaft.stiffness': 24000.0})
    sim.set_description(stiffer)
    assert np.array_equal(sim.z[:-2], before[:-2])
    assert sim.assembly.stiffness[2, 3] != assemble(rwd).stiffness[2, 3]
    fresh = ChainSimulator(stiffer, step=5e-4, load=RoadLoad(final_drive_ratio=1.0),
                           compiled=False)
    fresh.set_engine(ConstantTorque(100.0))
    fresh.set_state(before[:-2], crank_angle=sim.crank_offset + before[0])
    assert np.allclose(sim.run(50).torques, fresh.run(50).torques, rtol=1e-12, atol=1e-9)
    with pytest.raises(ValueError, match='the elements must stay the same'):
        sim.set_description(Description(inertias=rwd.inertias[:2], couplings=rwd.couplings[:1]))

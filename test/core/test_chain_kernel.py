"""
The compiled chain kernel (_kernel.c advance_chain) against its Python reference (chain_step).

Random chains of 2 to 16 inertias (gears, a branch, absorbers), random
order tables (half orders, an order that is no multiple of 1/2, a speed
table, load dependence), constant or road loads, a throttle through the
engine map: the states of the two paths agree to 1e-12 of each one's scale
over 0.1-s drives (the rounding floor test_kernel.py explains; floor() below
says what a state's scale is where a stiff, light part cancels terms), and a
drive in bulk is the drive cycle by cycle, bit for bit.
"""

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.absorber import SpringAbsorber
from drivetrain_sim.core.elements.assembly import assemble, Description
from drivetrain_sim.core.elements.excitation import Order
from drivetrain_sim.core.elements.gear import IdealGear
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.loads import ConstantTorque, EngineMap, RoadLoad

pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())
RELATIVE = 1e-12


def random_chain(rng, inertias):
    """Draw a serial chain of `inertias` with a gear or two, a branch and absorbers."""
    names = [f'j{i}' for i in range(inertias)]
    elements = [Inertia(n, rng.uniform(0.01, 2.0)) for n in names]
    couplings = []
    for i in range(1, inertias):
        a = names[i - 1] if i < inertias - 1 or inertias < 4 else names[i - 2]   # a branch
        if i in (2, 5) and i < inertias - 1:
            couplings.append(IdealGear(f'g{i}', between=(a, names[i]),
                                       ratio=rng.uniform(0.5, 4.0)))
        else:
            couplings.append(SpringDamper(f's{i}', between=(a, names[i]),
                                          stiffness=rng.uniform(500.0, 20000.0),
                                          damping=rng.uniform(0.0, 3.0),
                                          ratio=rng.choice([1.0, rng.uniform(0.5, 4.0)])))
    absorbers = tuple(SpringAbsorber(f'a{i}', on=names[i], stiffness=rng.uniform(50.0, 500.0),
                                     inertia=rng.uniform(1e-3, 1e-2),
                                     damping=rng.uniform(0.0, 0.2))
                      for i in range(min(2, inertias)) if rng.random() < 0.6)
    orders = (Order('o2', order=2.0, amplitude=rng.uniform(5.0, 60.0), phase=rng.uniform(-3, 3)),
              Order('o1_5', order=1.5, amplitude=rng.uniform(0.0, 10.0),
                    per_mean_torque=rng.uniform(0.0, 0.5)),
              Order('o4', order=4.0, amplitude=rng.uniform(0.0, 10.0),
                    speeds=(50.0, 200.0, 400.0), scale=tuple(rng.uniform(0.2, 1.5, 3))),
              Order('odd', order=2.7, amplitude=rng.uniform(0.0, 3.0)))
    return Description(inertias=tuple(elements), couplings=tuple(couplings),
                       absorbers=absorbers, orders=orders[:rng.integers(1, 5)])


def scale(values):
    return np.maximum(np.max(np.abs(values), axis=0), 1e-300)


def start(d, load, compiled):
    sim = ChainSimulator(d, step=5e-4, load=load, compiled=compiled)
    sim.set_mean_torque(80.0)
    sim.steady_start(120.0)
    return sim


def floor(sim, states):
    """
    Each state's scale for the comparison: the largest sum Σ_j |E_rj·z_j| of its row.

    A step's new state is a sum of products of the one-step map E and the
    state; where a stiff, light part makes its terms large and of opposite
    sign (a twist of 1e-3 rad between angles of 10 rad), the rounding of the
    sum is eps times that sum of magnitudes, not of the result: both paths
    round there, in their own order. Without cancellation it is the state's
    own scale.
    """
    e = np.abs(sim.step_matrices().expm_h)
    n2 = e.shape[0]
    row_sums = np.abs(states[:, :n2]) @ e.T
    return np.maximum(np.max(row_sums, axis=0), scale(states[:, :n2]))


@pytest.mark.parametrize('inertias', [2, 3, 5, 7, 10, 16])
def test_the_kernel_equals_the_python_path_on_random_chains(inertias):
    rng = np.random.default_rng(inertias)
    d = random_chain(rng, inertias)
    assert assemble(d).size >= inertias - 2
    load = RoadLoad(final_drive_ratio=1.0) if inertias % 2 else ConstantTorque(30.0)
    engine_map = EngineMap()
    pedal = rng.uniform(0.0, 1.0, 100)
    runs = []
    for compiled in (False, True):
        sim = start(d, load, compiled)
        states = []
        for c in range(100):
            sim.drive(2, pedal[c:c + 1], np.zeros(1), engine_map)
            states.append(sim.z.copy())
        runs.append(np.array(states))
    n2 = runs[0].shape[1] - 2
    bound = RELATIVE * floor(sim, np.vstack(runs))
    np.testing.assert_array_less(np.max(np.abs(runs[0][:, :n2] - runs[1][:, :n2]), axis=0),
                                 bound + 1e-300)


def test_a_drive_in_bulk_is_the_drive_cycle_by_cycle_bit_for_bit():
    rng = np.random.default_rng(7)
    d = random_chain(rng, 9)
    engine_map = EngineMap()
    pedal = np.where(rng.random(300) < 0.2, np.nan, rng.uniform(0.0, 1.0, 300))
    torque = rng.uniform(0.0, 100.0, 300)
    bulk = start(d, RoadLoad(final_drive_ratio=1.0), True)
    bulk.drive(2, pedal, torque, engine_map)
    cycles = start(d, RoadLoad(final_drive_ratio=1.0), True)
    for c in range(300):
        cycles.drive(2, pedal[c:c + 1], torque[c:c + 1], engine_map)
    assert np.array_equal(bulk.z, cycles.z) and bulk.time == cycles.time


def test_run_and_advance_in_the_kernel_equal_the_python_path():
    d = random_chain(np.random.default_rng(3), 6)
    a, b = start(d, ConstantTorque(10.0), False), start(d, ConstantTorque(10.0), True)
    oa, ob = a.run(400, 4), b.run(400, 4)
    got = np.hstack([oa.angles, oa.speeds, oa.engine_torque[:, None]])
    want = np.hstack([ob.angles, ob.speeds, ob.engine_torque[:, None]])
    np.testing.assert_array_less(np.max(np.abs(got - want), axis=0),
                                 RELATIVE * scale(np.vstack([got, want])) + 1e-300)
    a.advance(7)
    b.advance(7)
    assert np.allclose(a.z, b.z, rtol=1e-12, atol=1e-12 * np.max(np.abs(a.z)))


def test_a_non_finite_state_stops_the_chain_drive_in_both_paths():
    d = random_chain(np.random.default_rng(4), 4)
    for compiled in (True, False):
        sim = start(d, ConstantTorque(0.0), compiled)
        sim.advance(4)
        sim.z[1] = np.nan
        out, done = sim.drive(2, np.full(20, 0.5), np.zeros(20), EngineMap())
        assert done == 1 and not sim.is_finite()
        assert np.isnan(out.torques).all() and len(out.time) == 1

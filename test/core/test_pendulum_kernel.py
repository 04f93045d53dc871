"""
The compiled pendulum path (_kernel.c advance_pendulum_chain) against pendulum_step in Python.

Random chains of 3 to 12 inertias (test_chain_kernel's) with one to three
pendulum absorbers on random hosts (random order, mass, length, damping,
travel), a throttle through the engine map, 400 steps: the chain's states
agree to 1e-11 of their scale (floor() of test_chain_kernel), 1e-9 where a
pendulum let go beyond its stops hits them at 3500 rad/s; the swings to
1e-9 of theirs (SWINGS: a step's difference is rounding, which adds up in
the phase of a nearly undamped swing). A drive in bulk is the drive cycle
by cycle, bit for bit, the swings included.
"""

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.elements.assembly import Description
from drivetrain_sim.core.elements.pendulum import PendulumAbsorber
from drivetrain_sim.core.loads import EngineMap, RoadLoad

from test_chain_kernel import floor, random_chain, start  # noqa: I100

#: The swings' bound after 400 steps: a step's rounding (measured up to 1.6e-12 of
#: the scale) adds up in the phase of an undamped swing, linearly.
SWINGS = 1e-9
pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())


def with_pendulums(rng, inertias):
    """Return a random chain and one to three pendulums on its first inertias."""
    d = random_chain(rng, inertias)
    hosts = [e.name for e in d.inertias[:3]]
    pendulums = tuple(
        PendulumAbsorber(f'p{i}', on=hosts[int(rng.integers(len(hosts)))],
                         order=float(rng.choice([1.5, 2.0, 2.05, 4.0])),
                         mass=rng.uniform(0.2, 2.0), length=rng.uniform(0.01, 0.03),
                         damping=rng.uniform(0.0, 0.01), travel=rng.uniform(0.3, 1.2),
                         stop_stiffness=rng.uniform(100.0, 3000.0))
        for i in range(int(rng.integers(1, 4))))
    return Description(inertias=d.inertias, couplings=d.couplings,
                       absorbers=d.absorbers + pendulums, orders=d.orders)


def both(d, load, release=0.1):
    """Return the Python and the compiled simulator, the first pendulum let go at `release`."""
    sims = []
    for compiled in (False, True):
        sim = start(d, load, compiled)
        w = np.zeros_like(sim.w)
        w[0] = (release, 0.0)
        sim.set_state(sim.z[:-2], pendulums=w)
        sims.append(sim)
    return sims


@pytest.mark.parametrize('inertias, release, relative', [
    (3, 0.1, 1e-11), (5, 0.1, 1e-11), (8, 0.1, 1e-11), (12, 0.1, 1e-11), (3, 1.5, 1e-9),
    (7, 1.5, 1e-9)])
def test_the_kernel_equals_the_python_path_with_pendulums(inertias, release, relative):
    rng = np.random.default_rng(100 + inertias)
    d = with_pendulums(rng, inertias)
    engine_map = EngineMap()
    pedal = rng.uniform(0.0, 1.0, 100)
    runs, swings = [], []
    for sim in both(d, RoadLoad(final_drive_ratio=1.0), release):
        assert sim.compiled == (sim._kernel is not None)
        states, ws = [], []
        for c in range(100):
            sim.drive(4, pedal[c:c + 1], np.zeros(1), engine_map)
            states.append(sim.z.copy())
            ws.append(sim.w.ravel().copy())
        runs.append(np.array(states))
        swings.append(np.array(ws))
    assert np.max(np.abs(swings[0][:, 0])) >= 0.05      # the first one swings
    n2 = runs[0].shape[1] - 2
    bound = relative * floor(sim, np.vstack(runs))
    np.testing.assert_array_less(np.max(np.abs(runs[0][:, :n2] - runs[1][:, :n2]), axis=0),
                                 bound + 1e-300)
    # The swings' scale: the largest swing, and for its speed the largest swing
    # at the swing's frequency (order × host speed) too.
    peak = np.max(np.abs(np.vstack(swings)), axis=0).reshape(-1, 2)
    omega = np.array([e.order * 200.0 for e, _, _ in sim.assembly.pendulums])
    wscale = np.column_stack([peak[:, 0], peak[:, 1] + omega * peak[:, 0]]).ravel()
    np.testing.assert_array_less(np.max(np.abs(swings[0] - swings[1]), axis=0),
                                 SWINGS * wscale)


def test_a_pendulum_drive_in_bulk_is_the_drive_cycle_by_cycle_bit_for_bit():
    rng = np.random.default_rng(11)
    d = with_pendulums(rng, 7)
    engine_map = EngineMap()
    pedal = rng.uniform(0.0, 1.0, 200)
    load = RoadLoad(final_drive_ratio=1.0)
    bulk, cycles = both(d, load, 1.5)[1], both(d, load, 1.5)[1]
    bulk.drive(2, pedal, np.zeros(200), engine_map)
    for c in range(200):
        cycles.drive(2, pedal[c:c + 1], np.zeros(1), engine_map)
    assert np.array_equal(bulk.z, cycles.z) and np.array_equal(bulk.w, cycles.w)

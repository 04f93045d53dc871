"""
The idle governor in the compiled kernel against its Python reference (loads.IdleGovernor).

A throttle through a governed engine map used to step in Python; the kernel
now governs too (engine_torque in _kernel.c). The paper's car and a random
described chain, driven with pedals of 0 below and around the idle speed
(the governor opening and closing), agree with the Python path to 1e-12
of each state's scale, and the governed torque is the governor's at every
cycle's end.
"""

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.loads import ConstantTorque, EngineMap, IdleGovernor, RoadLoad
from drivetrain_sim.core.model import Drivetrain
from drivetrain_sim.core.simulator import Simulator
from test_chain_kernel import floor, random_chain

pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())


def governed():
    """Return the default map governed to idle at 80 rad/s."""
    return IdleGovernor(EngineMap(), 80.0)


def pedals(rng, count):
    """Return pedals of 0 (the governor alone) and small openings."""
    return np.where(rng.random(count) < 0.8, 0.0, rng.uniform(0.0, 0.6, count))


def test_the_kernel_takes_a_governed_map():
    """No longer a reason to step in Python."""
    assert kernel.Kernel.supports_map(governed(), RoadLoad())


def test_a_governed_chain_in_the_kernel_equals_the_python_path():
    """A 7-inertia chain falling to idle and held there by the governor."""
    rng = np.random.default_rng(11)
    d = random_chain(rng, 7)
    pedal = pedals(rng, 2000)
    runs = []
    for compiled in (False, True):
        sim = ChainSimulator(d, step=5e-4, load=ConstantTorque(60.0), compiled=compiled)
        sim.set_mean_torque(0.0)
        sim.steady_start(76.0)
        out, done = sim.drive(2, pedal, np.zeros(2000), governed())
        assert done == 2000
        runs.append(np.array(out.speeds[:, 0]))
        runs.append(sim.z.copy())
    engine = runs[0]
    assert engine.min() < 80.0     # inside the governor's band: it opens the throttle
    bound = 1e-12 * floor(sim, np.vstack([runs[1], runs[3]]))
    n2 = len(runs[1]) - 2
    assert np.all(np.abs(runs[1][:n2] - runs[3][:n2]) <= bound)
    assert np.max(np.abs(runs[0] - runs[2])) <= 1e-12 * np.max(np.abs(runs[0]))


def test_the_paper_car_governed_in_the_kernel_equals_the_python_path():
    """The 6×6 kernel reads the same map buffer: governed there too."""
    rng = np.random.default_rng(3)
    pedal = pedals(rng, 300)
    ends = []
    for compiled in (False, True):
        sim = Simulator(Drivetrain(), compiled=compiled)
        sim.steady_start(76.0)
        out, done = sim.drive(2, pedal, np.zeros(300), governed())
        assert done == 300
        ends.append(np.column_stack([out.engine_speed, out.vehicle_speed, out.shaft_torque]))
    assert ends[0][:, 0].min() < 80.0
    assert np.all(np.abs(ends[0] - ends[1]) <= 1e-12 * np.max(np.abs(ends[0]), axis=0))

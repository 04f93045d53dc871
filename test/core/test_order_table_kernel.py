"""
A steep amplitude table of an engine order: its torque by hand; the Python step is the kernel's.

The step's start inputs read each order's table at the engine's speed; a
wrong argument there (the angle, say) moves only the prediction that seeds
the fixed-point passes, so the states move by some 1e-11 of themselves:
beneath a DOP853 comparison, but not beneath the compiled kernel's (its own
C arithmetic of the same step), which the Python reference meets to 1e-12
(rounding gives some 1e-13 here).
"""

import numpy as np

from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.assembly import Description
from drivetrain_sim.core.elements.excitation import Order
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.spring_damper import SpringDamper


def _steep():
    """Two inertias; order 2 of 100 N·m scaled 0 → 3 over 100 … 200 rad/s."""
    return Description(
        inertias=(Inertia('engine', 0.1), Inertia('vehicle', 2.0)),
        couplings=(SpringDamper('shaft', between=('engine', 'vehicle'), stiffness=5000.0,
                                damping=1.0),),
        orders=(Order('order_2', order=2.0, amplitude=100.0, speeds=(0.0, 100.0, 200.0),
                      scale=(0.0, 0.0, 3.0)),))


def _started(compiled):
    sim = ChainSimulator(_steep(), step=5e-4, compiled=compiled)
    sim.set_mean_torque(50.0)
    sim.steady_start(150.0)
    return sim


def test_the_order_s_torque_is_its_table_at_the_engine_s_speed_by_hand():
    """Te = Mg + 100·s(ω)·cos(2·θc) of the published angle and speed, many rows at once."""
    sim = _started(None)
    start = sim.outputs().angles[0]
    run = sim.run(200, every=10)
    angle, speed = run.angles[:, 0], run.speeds[:, 0]
    scale = np.where(speed <= 100.0, 0.0, 3.0 * (speed - 100.0) / 100.0)
    expected = 50.0 + 100.0 * scale * np.cos(2.0 * (angle - start))
    assert np.min(scale) > 0.5
    assert np.allclose(run.engine_torque, expected, rtol=0.0, atol=1e-12 * 300.0)


def test_a_steep_order_table_steps_alike_in_python_and_in_the_kernel():
    runs = [_started(compiled).run(400).speeds for compiled in (False, True)]
    assert np.ptp(runs[0][:, 0]) > 5.0                    # the order shakes the engine
    assert np.max(np.abs(runs[0] - runs[1])) <= 1e-12 * np.max(np.abs(runs[1]))

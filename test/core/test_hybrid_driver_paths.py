"""
A node's cycle-by-cycle launch and the bulk re-run of it step the same arithmetic.

The node puts the driver's engagement and gear in force through
HybridSimulator.set_description before each cycle's run(); a re-run of its
recording hands drive() the same engagements and gears as a schedule. The two
must agree bit for bit (the re-run's promise), through the clutch coming in,
sticking, and a gear change with the clutch open. The reference for the
numbers themselves is test_hybrid.py's DOP853 with events; this holds the two
paths to each other, the stronger check of the stepping's bookkeeping.
"""

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.loads import EngineMap, IdleGovernor, RoadLoad, ThrottleTorque
from drivetrain_sim.files import description

pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())
STEP = 1e-3
CYCLE = 10
CYCLES = 260


def simulator():
    """Return the shipped launch car idling, clutch open, first gear, on the road."""
    d = description.load('config/drivetrain_rwd_launch.yaml').with_values(
        {'clutch.engagement': 0.0, 'gearbox.gear': 1})
    sim = HybridSimulator(d, step=STEP, load=RoadLoad(final_drive_ratio=1.0,
                                                      wheel_radius=0.31))
    sim.steady_start(84.0)
    return sim


def driver():
    """Return pedal, engagement and gear of each cycle: launch, stick, open, 2nd, close."""
    c = np.arange(CYCLES)
    engagement = np.clip((c - 10) / 80.0, 0.0, 1.0)
    engagement[180:200] = 0.0
    engagement[200:] = np.clip((c[200:] - 200) / 30.0, 0.0, 1.0)
    gear = np.where(c >= 190, 2, 1)
    return np.full(CYCLES, 0.5), engagement, gear


def test_the_node_s_cycles_and_the_bulk_re_run_are_the_same_bit_for_bit():
    """set_description + run() a cycle at a time equals drive() with the schedule."""
    governed = IdleGovernor(EngineMap(), 84.0)
    pedal, engagement, gear = driver()
    bulk_sim = simulator()
    bulk, done = bulk_sim.drive(CYCLE, pedal, np.zeros(CYCLES), governed,
                                clutch=engagement, gear=gear)
    assert done == CYCLES
    node = simulator()
    node.set_engine(ThrottleTorque(0.5, governed))
    speeds, torques, states = [], [], []
    for c in range(CYCLES):
        d = node.description
        wanted = {'clutch.engagement': float(engagement[c]), 'gearbox.gear': int(gear[c])}
        if (d.element('clutch').engagement, d.element('gearbox').gear) != (
                wanted['clutch.engagement'], wanted['gearbox.gear']):
            node.set_description(d.with_values(wanted))
        out = node.run(CYCLE, every=CYCLE)
        speeds.append(out.speeds)
        torques.append(out.clutch_torque)
        states.append(out.clutch_state)
    states = np.concatenate(states)[:, 0]
    assert 0.0 in states and np.any(states != 0.0)       # it slipped and it stuck
    assert np.array_equal(states, bulk.clutch_state[:, 0])
    assert np.array_equal(np.concatenate(speeds), bulk.speeds)
    assert np.array_equal(np.concatenate(torques), bulk.clutch_torque)
    assert np.array_equal(node.z, bulk_sim.z)

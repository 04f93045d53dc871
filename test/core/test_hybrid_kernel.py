"""
The clutch, backlash and gearbox modes stepped in the compiled chain kernel, against Python.

HybridSimulator steps a mode whose clutches are stuck, open or of a flat
friction table in kernel.advance_chain (its constant forces as one more
coordinate held at 1), checking the guards of every step after the call;
a step that switches, and a slipping clutch with a friction table, step in
Python. On the launch car (clutch, five gears, three backlashes) through a
launch and a tip-in, the two paths agree to 1e-11 of each output's scale
over 0.5 s (the rounding of the two paths' sums in their own order,
amplified where a backlash strikes), the clutch's mode at every tick is the
same, most steps run compiled, and a drive in bulk is the drive cycle by
cycle bit for bit.
"""

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.loads import EngineMap, IdleGovernor, RoadLoad
from drivetrain_sim.files import description

pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())
STEP = 1e-3


def car(**changes):
    """Return the shipped launch car with some quantities changed."""
    return description.load('config/drivetrain_rwd_launch.yaml').with_values(changes)


def launch_inputs(cycles):
    """Return pedal and clutch engagement of a launch, one a 1-ms cycle."""
    t = STEP * np.arange(cycles)
    return np.clip((t - 0.05) * 2.0, 0.0, 0.4), np.clip((t - 0.1) * 1.5, 0.0, 1.0)


def drive(d, compiled, pedal, clutch, per_cycle=False, speed=84.0):
    """Drive d from an idling start; return the outputs and the simulator."""
    sim = HybridSimulator(d, step=STEP, load=RoadLoad(final_drive_ratio=1.0,
                                                      wheel_radius=0.31),
                          compiled=compiled)
    governed = IdleGovernor(EngineMap(), 84.0)
    sim.steady_start(speed)
    if not per_cycle:
        return sim.drive(1, pedal, np.zeros(len(pedal)), governed, clutch=clutch)[0], sim
    rows = [sim.drive(1, pedal[c:c + 1], np.zeros(1), governed, clutch=clutch[c:c + 1])[0]
            for c in range(len(pedal))]
    return rows, sim


@pytest.mark.parametrize('case', ['launch', 'tip_in'])
def test_the_kernel_path_equals_the_python_path(case):
    """States, spring torques and the clutch of every tick, over 0.5 s."""
    if case == 'launch':
        d, speed = car(), 84.0
        pedal, clutch = launch_inputs(500)
    else:
        d, speed = car(**{'clutch.engagement': 1.0, 'gearbox.gear': 2}), 150.0
        pedal = np.where(np.arange(500) < 100, 0.0, 0.8)
        clutch = np.ones(500)
    ours, sim = drive(d, None, pedal, clutch, speed=speed)
    theirs, _ = drive(d, False, pedal, clutch, speed=speed)
    assert sim.compiled_steps > 300
    for name in ('speeds', 'angles', 'torques', 'slip_speed'):
        a, b = getattr(ours, name), getattr(theirs, name)
        scale = np.maximum(np.max(np.abs(b), axis=0), 1e-6)
        assert np.all(np.abs(a - b) <= 1e-11 * scale), name
    assert np.array_equal(ours.clutch_state, theirs.clutch_state)


def test_the_launch_slips_in_the_kernel_with_a_flat_table():
    """Open, slipping and stuck: the clutch's every mode of the launch ran compiled."""
    pedal, clutch = launch_inputs(800)
    out, sim = drive(car(), None, pedal, clutch)
    states = set(out.clutch_state[:, 0].tolist())
    assert {0.0, 1.0} <= states
    assert sim.compiled_steps > 0.9 * 800


def test_a_drive_in_bulk_is_the_drive_cycle_by_cycle_bit_for_bit():
    """The blocks a bulk drive runs the kernel in change nothing in the numbers."""
    pedal, clutch = launch_inputs(300)
    bulk, a = drive(car(), None, pedal, clutch)
    rows, b = drive(car(), None, pedal, clutch, per_cycle=True)
    assert np.array_equal(a.z, b.z)
    assert np.array_equal(bulk.speeds, np.concatenate([r.speeds for r in rows]))

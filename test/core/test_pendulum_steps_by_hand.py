"""
The pendulum stepper's bookkeeping (core.pendulum_step), against what must hold.

- Three pendulums swinging in unison on one host are one pendulum of their
  summed mass, damping and stop stiffness (each term of the swing's and the
  host's equations scales with the mass; the swing's own equation does not
  change): the host's motion and the summed torque to 1e-12, in both paths.
  A fourth and fifth, on another host, ride along (the weights are built two
  hosts at a time).
- The sub-steps keep the swing's fastest phase, √(n²·θ'² [+ k_s/(m r²) near
  the stops])·(interval), to SUBSTEP_PHASE a sub-step and take the fewest that do.
"""

import math

import numpy as np
import pytest

from drivetrain_sim.core import pendulum_step
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.assembly import Description
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.pendulum import PendulumAbsorber
from drivetrain_sim.core.elements.spring_damper import SpringDamper

SWING = dict(order=2.0, length=0.02, travel=0.8)


def _chain(pendulums):
    return Description(
        inertias=(Inertia('engine', 0.14), Inertia('flywheel', 0.10), Inertia('vehicle', 5.0)),
        couplings=(SpringDamper('dmf', between=('engine', 'flywheel'), stiffness=600.0,
                                damping=2.0),
                   SpringDamper('shaft', between=('flywheel', 'vehicle'), stiffness=8000.0,
                                damping=1.0)),
        absorbers=pendulums)


def _run(d, swings, compiled):
    sim = ChainSimulator(d, step=2e-4, compiled=compiled)
    sim.set_mean_torque(80.0)
    sim.steady_start(200.0)
    sim.set_state(sim.z[:-2], pendulums=swings)
    return sim.run(300, every=10)


@pytest.mark.parametrize('compiled', [False, True])
def test_three_pendulums_in_unison_are_one_of_their_summed_mass(compiled):
    k = 3.0
    each = dict(SWING, mass=0.4, damping=0.003, stop_stiffness=600.0)
    whole = dict(SWING, mass=k * 0.4, damping=k * 0.003, stop_stiffness=k * 600.0)
    rider = dict(SWING, order=3.0, mass=0.2)
    riders = tuple(PendulumAbsorber(f'r{i}', on='engine', **rider) for i in range(2))
    three = _chain(tuple(PendulumAbsorber(f'p{i}', on='flywheel', **each) for i in range(3))
                   + riders)
    one = _chain((PendulumAbsorber('p', on='flywheel', **whole),) + riders)
    start = [0.9, 0.0]                   # let go on the stops (0.8), swinging off them
    many = _run(three, [start] * 3 + [[0.1, 0.0]] * 2, compiled)
    single = _run(one, [start] + [[0.1, 0.0]] * 2, compiled)
    assert np.max(np.abs(many.swings[:, 0])) > 0.8
    assert np.allclose(many.speeds, single.speeds, rtol=1e-12, atol=0.0)
    for i in range(3):
        assert np.allclose(many.swings[:, i], single.swings[:, 0], rtol=0.0, atol=1e-12)
    summed = many.pendulum_torques[:, :3].sum(axis=1)
    scale = np.max(np.abs(single.pendulum_torques[:, 0]))
    assert np.allclose(summed, single.pendulum_torques[:, 0], rtol=0.0, atol=1e-12 * scale)


@pytest.mark.parametrize('speed, swing', [(50.0, 0.1), (300.0, 0.1), (700.0, 0.1),
                                          (300.0, 0.79)])
def test_the_sub_steps_keep_the_swing_s_phase_to_substep_phase(speed, swing):
    e = PendulumAbsorber('p', on='host', mass=1.0, stop_stiffness=2000.0, **SWING)
    h = 1e-3
    counts = pendulum_step.substeps(e, swing, 5.0, speed, h)
    stops = e.stop_stiffness / (e.mass * e.length ** 2) if swing + 5.0 * h >= e.travel else 0.0
    frequency = math.sqrt((e.order * speed) ** 2 + stops)
    for length, count in zip(pendulum_step.INTERVALS, counts):
        phase = frequency * length * h
        assert phase / count <= pendulum_step.SUBSTEP_PHASE * (1.0 + 1e-12)
        assert count == 1 or phase / (count - 1) > pendulum_step.SUBSTEP_PHASE

"""
A described chain's published engine torque and pendulum torque, by hand.

- The engine torque Te = Mg + Σ_k (amplitude_k + per_mean_torque_k·Mg)·cos(k·θc + ψ_k)
  (elements.excitation) with θc the crank angle, the engine's angle since the
  steady start: the RWD car's four orders, one state and many.
- Newton's law of the engine inertia, J·θ'' = Te − the dual-mass flywheel's
  torque, and of the pendulum's host, J·θ'' = τ_in − τ_out + P: θ'' a
  five-point difference of the published speeds at a step of 1e-5 s
  (its error h⁴·θ⁽⁵⁾/30, below 1e-7 of the torques here).
- The Python step's Mg of the engine map at the speed it ends on, by hand; the
  time, n·h from the start or from the state's own time.
"""

import math

import numpy as np
import pytest

from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.assembly import Description
from drivetrain_sim.core.elements.gear import IdealGear
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.loads import EngineMap, RoadLoad, ThrottleTorque
from drivetrain_sim.files import description

H = 1e-5
MEAN = 120.0


def _started(path, speed=180.0):
    sim = ChainSimulator(description.load(path), step=H,
                         load=RoadLoad(final_drive_ratio=1.0))
    sim.set_mean_torque(MEAN)
    sim.steady_start(speed)
    return sim


def _te_by_hand(d, crank):
    return MEAN + sum((o.amplitude + o.per_mean_torque * MEAN) * math.cos(o.order * crank
                                                                          + o.phase)
                      for o in d.orders)


def test_the_engine_torque_is_the_orders_by_hand_for_one_state_and_many():
    sim = _started('config/drivetrain_rwd.yaml')
    d, engine = sim.description, sim.assembly.engine
    start = sim.outputs().angles[engine]
    sim.advance(37)
    one = sim.outputs()
    run = sim.run(400, every=20)
    expected = [_te_by_hand(d, a - start) for a in run.angles[:, engine]]
    assert len(d.orders) == 4
    assert float(one.engine_torque) == pytest.approx(_te_by_hand(d, one.angles[engine] - start),
                                                     abs=1e-12 * MEAN)
    assert np.allclose(run.engine_torque, expected, rtol=0.0, atol=1e-12 * MEAN)
    assert np.ptp(run.engine_torque) > 100.0            # the orders are in it


def _acceleration(sim, index):
    """Return (a run of 4 steps, θ'' of inertia `index` at its row 1, t = 2h: five points)."""
    start = sim.outputs().speeds[index]
    run = sim.run(4)
    w = np.concatenate([[start], run.speeds[:, index]])
    return run, (w[0] - 8.0 * w[1] + 8.0 * w[3] - w[4]) / (12.0 * H)


def test_the_engine_torque_drives_the_engine_inertia():
    sim = _started('config/drivetrain_rwd.yaml')
    sim.advance(123)
    a = sim.assembly
    run, acc = _acceleration(sim, a.engine)
    spring = a.spring_names.index('dual_mass_flywheel')
    torque = run.engine_torque[1] - run.torques[1, spring]
    assert abs(torque) > 10.0
    assert 0.14 * acc == pytest.approx(torque, abs=1e-7 * abs(run.engine_torque[1]))


def test_the_pendulum_torque_is_what_its_host_feels():
    """On the flywheel: J·θ'' = τ(dual-mass flywheel) − τ(input shaft) + P, swinging at 0.3 rad."""
    sim = _started('config/drivetrain_rwd_pendulum.yaml', speed=250.0)
    a = sim.assembly
    sim.set_state(sim.z[:-2], crank_angle=0.0, pendulums=[[0.3, -20.0]])
    sim.advance(50)
    host = a.names.index('flywheel')
    run, acc = _acceleration(sim, host)
    into, out = (a.spring_names.index(n) for n in ('dual_mass_flywheel', 'input_shaft'))
    p = run.pendulum_torque('pendulum')[1]
    assert abs(p) > 50.0
    assert 0.10 * acc == pytest.approx(run.torques[1, into] - run.torques[1, out] + p,
                                       abs=1e-7 * abs(p))


def test_the_python_step_keeps_mg_of_the_map_at_its_new_speed():
    """Half throttle at 1000 … 1600 rpm of the default map (150 → 172 N·m): Mg by hand."""
    d = Description(
        inertias=(Inertia('engine', 0.2), Inertia('vehicle', 3.0)),
        couplings=(SpringDamper('shaft', between=('engine', 'vehicle'), stiffness=4000.0,
                                damping=2.0),))
    sim = ChainSimulator(d, step=5e-4, compiled=False)
    sim.set_engine(ThrottleTorque(0.5, EngineMap()))
    sim.steady_start(150.0)
    for _ in range(3):
        sim.advance(7)
        out = sim.outputs()
        rpm = out.speeds[0] * 60.0 / (2.0 * math.pi)
        assert 1000.0 < rpm < 1600.0
        full = 150.0 + (172.0 - 150.0) * (rpm - 1000.0) / 600.0
        assert float(out.engine_torque) == pytest.approx(0.5 * full, rel=1e-13)


def test_the_time_counts_the_python_steps_from_the_start_or_the_state_s_time():
    """From a steady start: 0, then n·h; from set_state(time=2): 2 + n·h; in both paths."""
    for compiled in (False, True):
        sim = ChainSimulator(description.load('config/drivetrain_rwd.yaml'), step=H,
                             compiled=compiled)
        sim.set_state(sim.z[:-2], time=5.0)
        sim.steady_start(100.0)
        assert sim.time == 0.0 and sim.outputs().time == 0.0
        assert float(sim.advance(3).time) == pytest.approx(3 * H, rel=1e-15)
        sim.set_state(sim.z[:-2], time=2.0)
        assert float(sim.advance(30).time) == pytest.approx(2.0 + 30 * H, rel=1e-15)


def test_a_description_with_a_gear_for_a_shaft_is_refused_while_running():
    """The same inertias, one coordinate fewer: set_description refuses it, state kept."""
    d = Description(
        inertias=(Inertia('engine', 0.2), Inertia('vehicle', 3.0)),
        couplings=(SpringDamper('shaft', between=('engine', 'vehicle'), stiffness=4000.0),))
    geared = Description(inertias=d.inertias,
                         couplings=(IdealGear('shaft', between=('engine', 'vehicle')),))
    sim = ChainSimulator(d)
    with pytest.raises(ValueError, match='set_description: the elements must stay the same'):
        sim.set_description(geared)
    assert sim.assembly.description is d

"""
The assembly's gear loops and its torque into the load (elements.assembly), by hand.

- Gears around a loop: accepted when the ratios multiply up (2·3 = 6),
  refused in one line when they do not (2·3 ≠ 5), nor by 1e-9 between factors
  of 1e-3; a gear written from the later inertia to the earlier.
- Assembly.load_springs (the torque into the load inertia, the node's shaft
  torque of a described chain) against Newton's law of the load inertia,
  J·ω' = torque in − Tload, its ω' a central difference of a Python run: the
  RWD car (its two tyres, +1 each) and a chain whose load inertia drives a
  spring behind a gear (weight −1/ratio).
"""

import numpy as np
import pytest

from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.assembly import assemble, Description
from drivetrain_sim.core.elements.gear import IdealGear
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.loads import ConstantTorque
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description


def _loop(ratio_ac):
    """Three inertias geared a→b (2), b→c (3) and a→c (ratio_ac), a shaft to a fourth."""
    return Description(
        inertias=(Inertia('a', 1.0), Inertia('b', 0.5), Inertia('c', 0.2), Inertia('d', 1.0)),
        couplings=(IdealGear('ab', between=('a', 'b'), ratio=2.0),
                   IdealGear('bc', between=('b', 'c'), ratio=3.0),
                   IdealGear('ac', between=('a', 'c'), ratio=ratio_ac),
                   SpringDamper('shaft', between=('c', 'd'), stiffness=100.0)))


def test_a_gear_loop_whose_ratios_multiply_up_is_one_rigid_group():
    a = assemble(_loop(6.0))
    assert a.coordinates == ('a', 'd')
    # φb = φa/2, φc = φa/6: J = 1 + 0.5/4 + 0.2/36 on a's coordinate.
    assert a.mass[0, 0] == pytest.approx(1.0 + 0.5 / 4.0 + 0.2 / 36.0, rel=1e-15)
    with pytest.raises(ParameterError, match='^gears between a and c: the ratios around the '
                                             r'loop disagree \(the chain would lock\)$'):
        assemble(_loop(5.0))


def _newton_of_the_load(d, load_torque, x):
    """Return (J·ω' by central difference, load_springs·torques − Tload) at t = h."""
    h = 1e-5
    sim = ChainSimulator(d, step=h, load=ConstantTorque(load_torque), compiled=False)
    sim.set_mean_torque(50.0)
    sim.set_state(x)
    a = sim.assembly
    start = sim.outputs()
    run = sim.run(2)
    speed = np.concatenate([start.speeds[None, a.load], run.speeds[:, a.load]])
    inertia = {e.name: e.inertia for e in d.inertias}[a.names[a.load]]
    torque_in = run.torques[0] @ a.load_springs()
    return inertia * (speed[2] - speed[0]) / (2.0 * h), torque_in - run.load_torque[0]


def test_the_torque_into_the_rwd_car_s_vehicle_is_its_momentum_balance():
    """Both tyres drive the vehicle (+1 each): to 1e-5 of the torque in."""
    d = description.load('config/drivetrain_rwd.yaml')
    n = assemble(d).size
    rng = np.random.default_rng(4)
    x = np.zeros(2 * n)
    x[0::2] = rng.uniform(-0.02, 0.02, n)
    x[1::2] = 100.0 + rng.uniform(-5.0, 5.0, n)
    measured, balance = _newton_of_the_load(d, 300.0, x)
    torque_in = balance + 300.0
    assert abs(torque_in) > 100.0
    assert measured == pytest.approx(balance, abs=1e-5 * abs(torque_in))


def test_a_load_inertia_driving_a_geared_spring_feels_it_through_the_ratio():
    """Load on the middle inertia: +1 from the shaft into it, −1/2 from the geared one out."""
    d = Description(
        inertias=(Inertia('engine', 0.2), Inertia('middle', 0.5), Inertia('end', 0.3)),
        couplings=(SpringDamper('one', between=('engine', 'middle'), stiffness=2000.0,
                                damping=1.0),
                   SpringDamper('two', between=('middle', 'end'), stiffness=3000.0,
                                damping=2.0, ratio=2.0)),
        load='middle')
    assert list(assemble(d).load_springs()) == [1.0, -0.5]
    x = np.array([0.03, 50.0, 0.0, 48.0, -0.04, 30.0])
    measured, balance = _newton_of_the_load(d, 20.0, x)
    assert measured == pytest.approx(balance, abs=1e-5 * 100.0)


def test_a_gear_written_from_the_later_inertia_is_the_same_constraint():
    """Gear (b, a) of ratio 2: φb = 2·φa; a stays the coordinate, J = Ja + 4·Jb."""
    d = Description(
        inertias=(Inertia('a', 1.0), Inertia('b', 0.5), Inertia('c', 2.0)),
        couplings=(IdealGear('ba', between=('b', 'a'), ratio=2.0),
                   SpringDamper('shaft', between=('b', 'c'), stiffness=100.0)))
    a = assemble(d)
    assert a.coordinates == ('a', 'c')
    assert a.transform[1, 0] == 2.0
    assert a.mass[0, 0] == 1.0 + 4.0 * 0.5


def test_a_loop_of_large_ratios_off_by_1e_9_is_refused():
    """Both 1000 times slower than a, then b to c: the check is relative to their factors."""
    def loop(ratio):
        return Description(
            inertias=(Inertia('a', 1.0), Inertia('b', 1.0), Inertia('c', 1.0),
                      Inertia('d', 1.0)),
            couplings=(IdealGear('ab', between=('a', 'b'), ratio=1000.0),
                       IdealGear('ac', between=('a', 'c'), ratio=1000.0),
                       IdealGear('bc', between=('b', 'c'), ratio=ratio),
                       SpringDamper('shaft', between=('c', 'd'), stiffness=1.0)))
    assert assemble(loop(1.0)).coordinates == ('a', 'd')
    with pytest.raises(ParameterError, match='ratios around the loop disagree'):
        assemble(loop(1.0 + 1e-9))

"""
A clutch slipping backwards (its b side ahead: coasting, engine braking), in closed form.

Two free inertias joined by a clutch only, Ja = 0.3 and Jb = 0.5 kg·m², at
50 and 80 rad/s: the slip w = φa' − φb' is negative, so the friction torque
from a to b is −engagement·capacity = −40 N·m. a speeds up at 40/Ja, b slows
at 40/Jb until they meet at t* = 30/(40/Ja + 40/Jb) = 0.1406 s; from then on
they turn together at the momentum's speed (0.3·50 + 0.5·80)/0.8 = 68.75 rad/s.
"""

import pytest

from drivetrain_sim.core.elements.assembly import Description
from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.hybrid import HybridSimulator

JA, JB, TORQUE = 0.3, 0.5, 40.0


@pytest.mark.parametrize('compiled', [None, False])
def test_a_clutch_slipping_backwards_slows_its_faster_side_then_sticks(compiled):
    d = Description(inertias=(Inertia('a', JA), Inertia('b', JB)),
                    couplings=(Clutch('clutch', between=('a', 'b'), capacity=TORQUE),))
    sim = HybridSimulator(d, step=1e-4, compiled=compiled)
    sim.set_state([0.0, 50.0, 0.0, 80.0])
    slipping = sim.run(1000)                             # 0.1 s < t*
    assert slipping.speed('a')[-1] == pytest.approx(50.0 + TORQUE / JA * 0.1, rel=1e-9)
    assert slipping.speed('b')[-1] == pytest.approx(80.0 - TORQUE / JB * 0.1, rel=1e-9)
    stuck = sim.run(1000)                                # 0.2 s > t*
    assert stuck.speed('a')[-1] == pytest.approx(68.75, rel=1e-9)
    assert stuck.speed('b')[-1] == pytest.approx(68.75, rel=1e-9)

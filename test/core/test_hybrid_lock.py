"""
A gear engaged beside a stuck clutch of another ratio locks the chain: one line that says so.

Clutch and gearbox between the same two inertias: in neutral the clutch
alone joins them; gear 1 (ratio 2) with the clutch stuck (ratio 1) would
need φa = φb = 2·φb. The refusal names the stuck clutches and engaged gears,
not the assembly's gear loop (which the user did not describe).
"""

from dataclasses import replace

import pytest

from drivetrain_sim.core.elements.assembly import Description
from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.elements.gearbox import Gearbox
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.model import ParameterError


def test_a_gear_engaged_beside_a_stuck_clutch_is_refused_in_one_line():
    box = Gearbox('gearbox', between=('a', 'b'), ratios=(2.0,), gear=0)
    d = Description(inertias=(Inertia('a', 0.3), Inertia('b', 0.5), Inertia('c', 1.0)),
                    couplings=(Clutch('clutch', between=('a', 'b'), capacity=40.0), box,
                               SpringDamper('shaft', between=('b', 'c'), stiffness=100.0)))
    sim = HybridSimulator(d, step=1e-4)
    sim.set_state([0.0, 50.0, 0.0, 50.0, 0.0, 50.0])
    sim.run(10)
    geared = Description(d.inertias, (d.couplings[0], replace(box, gear=1), d.couplings[2]))
    with pytest.raises(ParameterError, match=r'^the stuck clutches and engaged gears lock the '
                                             r'chain \(their ratios around a loop disagree\)$'):
        sim.set_description(geared)
        sim.run(10)

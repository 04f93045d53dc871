"""
The driver's clutch pedal and gear lever (core.driver_inputs), by hand.

A clutch input is fresh for input_timeout after it came, whatever the time
of day it came at (the node's clock has run for hours); neutral (gear 0) is
a gear the lever takes, with the clutch released, and the clutch must be
released for any change, neutral included.
"""

import pytest

from drivetrain_sim.core.driver_inputs import CLUTCH, DriverInputs, GEAR
from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.elements.gearbox import Gearbox
from drivetrain_sim.core.model import ParameterError


def _driver(timeout=0.5):
    clutch = Clutch('clutch', between=('engine', 'gearbox_in'), capacity=300.0)
    box = Gearbox('gearbox', between=('gearbox_in', 'propshaft'), ratios=(3.5, 2.1, 1.4),
                  gear=1)
    return DriverInputs(clutch, box, timeout)


def test_a_clutch_input_is_fresh_for_the_timeout_after_it_came_late_in_the_run():
    """Sent at t = 3600 s, timeout 0.5 s: in force to 3600.5 s, the parameter after."""
    d = _driver()
    assert d.engagement_at(3600.0, 1.0) == 1.0           # none yet: the parameter
    d.offer(CLUTCH, 0.3, 3600.0, 1.0)
    assert d.engagement_at(3600.2, 1.0) == 0.3
    assert d.engagement_at(3600.5, 1.0) == 0.3           # 0.5 s old: still fresh
    assert d.engagement_at(3600.75, 1.0) == 1.0          # stale: the parameter again


def test_neutral_is_a_gear_and_every_change_wants_the_clutch_released():
    """1 → 0 (neutral) → 3 released; 3 → 0 refused engaged; the same gear again is no change."""
    d = _driver()
    d.offer(GEAR, 0, 0.0, 0.0)
    assert d.gear == 0
    d.offer(GEAR, 3, 0.1, 0.0)
    assert d.gear == 3
    with pytest.raises(ParameterError, match='driver/gear 3 to 0 refused: the clutch is '
                                             r'engaged \(0\.2\)'):
        d.offer(GEAR, 0, 0.2, 0.2)
    d.offer(GEAR, 3, 0.3, 1.0)                           # no change: allowed engaged
    assert d.gear == 3 and d.refused == 1
    for bad in (-1, 2.5):
        with pytest.raises(ParameterError, match=rf'driver/gear = {bad} is not allowed: a '
                                                 r'whole number 0 \(neutral\) to 3'):
            d.offer(GEAR, bad, 0.4, 0.0)
    d.offer(GEAR, 2.0, 0.5, 0.0)                         # a whole float (a Float64 topic)
    assert d.gear == 2 and isinstance(d.gear, int)

"""
The element kinds' defaults, limits and refusals (core.elements), by hand.

- Every kind made from its name (and its links) alone passes its own checks,
  and each field's default is the default its quantity table states (the
  table a user reads; a key without a default is required in a file).
- The clutch's static limit peak·engagement·capacity and kinetic torque
  through its μ table, numbers by hand.
- What each kind refuses, at and beyond its limits: one line naming the
  element and key.
"""

from dataclasses import fields
import math

import pytest

from drivetrain_sim.core.elements.absorber import SpringAbsorber
from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.elements.elasto_backlash import ElastoBacklash
from drivetrain_sim.core.elements.excitation import Order
from drivetrain_sim.core.elements.gear import IdealGear
from drivetrain_sim.core.elements.gearbox import Gearbox
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.pendulum import PendulumAbsorber
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.model import ParameterError

TWO_SIDED = (SpringDamper, ElastoBacklash, IdealGear, Clutch, Gearbox)
KINDS = TWO_SIDED + (Inertia, SpringAbsorber, PendulumAbsorber, Order)


@pytest.mark.parametrize('kind', KINDS, ids=lambda k: k.KIND)
def test_each_kind_s_defaults_are_its_quantity_table_s_and_pass_its_checks(kind):
    links = ({'between': ('a', 'b')} if kind in TWO_SIDED
             else {'on': 'a'} if kind in (SpringAbsorber, PendulumAbsorber) else {})
    element = kind('part', **links)
    defaults = {f.name: f.default for f in fields(kind)}
    for q in kind.QUANTITIES:
        if q.default is not None:
            assert defaults[q.key] == q.default, (kind.KIND, q.key)
        assert q.low <= getattr(element, q.key) <= q.high, (kind.KIND, q.key)


def test_the_defaults_a_user_reads():
    """docs/model.md's defaults: an order of phase 0, no Mg term; a 30 kJ clutch; direct drive."""
    order = Order('o')                  # the firing order of a four-cylinder four-stroke
    assert (order.order, order.amplitude, order.phase, order.per_mean_torque) == (
        2.0, 0.0, 0.0, 0.0)
    assert Clutch('c', between=('a', 'b')).energy_limit == 30000.0
    box = Gearbox('g', between=('a', 'b'))
    assert (box.ratios, box.gear, box.constraints()) == ((1.0,), 1, (('a', 'b', 1.0),))


def test_the_clutch_s_static_limit_and_kinetic_torque_by_hand():
    """Peak 1.5, engagement 0.4, capacity 250 N·m: 150 N·m held; μ(20) = 0.7 → 70 N·m."""
    c = Clutch('c', between=('a', 'b'), capacity=250.0, peak=1.5, engagement=0.4,
               slip_speeds=(0.0, 10.0, 30.0), friction=(1.0, 0.8, 0.6))
    assert c.static == pytest.approx(150.0, rel=1e-15)
    assert c.kinetic(-20.0) == pytest.approx(-70.0, rel=1e-15)
    assert c.kinetic(45.0) == pytest.approx(60.0, rel=1e-15)      # held beyond the table


def _refused(match, kind, **values):
    with pytest.raises(ParameterError, match=match) as error:
        kind('part', **values)
    assert '\n' not in str(error.value)


def test_a_clutch_refuses_a_table_not_starting_at_one_unequal_lists_three_sides():
    table = r'part\.slip_speeds/friction = .* is not allowed'
    _refused(table, Clutch, between=('a', 'b'), slip_speeds=(0.0, 10.0), friction=(1.2, 0.8))
    _refused(table, Clutch, between=('a', 'b'), slip_speeds=(0.0, 10.0),
             friction=(1.0, 0.8, 0.6))
    _refused(table, Clutch, between=('a', 'b'), slip_speeds=(0.0, 10.0, 20.0),
             friction=(1.0, 0.8))
    _refused(table, Clutch, between=('a', 'b'), slip_speeds=(0.0, 20.0, 10.0),
             friction=(1.0, 0.8, 0.6))
    _refused(table, Clutch, between=('a', 'b'), slip_speeds=(0.0, 10.0),
             friction=(1.0, math.nan))
    # A measured curve of 300 points (lengths beyond CPython's cached small ints).
    speeds = tuple(float(k) for k in range(300))
    long = Clutch('part', between=('a', 'b'), slip_speeds=speeds,
                  friction=tuple(1.0 / (1.0 + 0.01 * w) for w in speeds))
    assert len(long.friction) == 300
    _refused(r"part\.between = \['a', 'b', 'a'\] is not allowed: two different inertias",
             Clutch, between=('a', 'b', 'a'))
    _refused(r'part\.engagement = -0\.5 is not allowed: it must be a number in \[0, 1\]',
             Clutch, between=('a', 'b'), engagement=-0.5)


def test_an_order_takes_a_phase_of_two_turns_and_refuses_a_falling_speed_table():
    assert Order('part', phase=-6.0).phase == -6.0
    _refused(r'part\.phase = -6\.3 is not allowed', Order, phase=-6.3)
    _refused(r'part\.speeds/scale = \[100\.0, 50\.0\]/\[1\.0, 0\.5\] is not allowed', Order,
             speeds=(100.0, 50.0), scale=(1.0, 0.5))


def test_a_gearbox_takes_its_top_gear_and_ratios_from_1e_3_to_1e3_only():
    box = Gearbox('part', between=('a', 'b'), ratios=(3.5, 2.1, 1.4), gear=3)
    assert box.check_gear(3) == 3 and box.constraints() == (('a', 'b', 1.4),)
    assert Gearbox('part', between=('a', 'b'), ratios=(1e-3, -1e3)).ratios == (1e-3, -1e3)
    for bad in (1e-4, 5000.0, math.inf):
        _refused(r'part\.ratios = .* is not allowed: a list of gear ratios, each of size '
                 '0.001 to 1000', Gearbox, between=('a', 'b'), ratios=(2.0, bad))
    for bad in (4, 1.5, True):
        _refused(rf'part\.gear = {bad} is not allowed: an integer 0 \(neutral\) to 3',
                 Gearbox, between=('a', 'b'), ratios=(3.5, 2.1, 1.4), gear=bad)
    neutral = Gearbox('part', between=('a', 'b'), ratios=(3.5, 2.1, 1.4), gear=0)
    assert neutral.check_gear(0) == 0 and neutral.constraints() == ()

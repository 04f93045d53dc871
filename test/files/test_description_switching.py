"""
The description format's clutch, gearbox and backlash, and the scenario's clutch and gear.

The shipped launch car reads into its elements (an ElastoBacklash where a
coupling has lash, a Clutch, a Gearbox with its gear an integer
parameter); bad entries are one line naming the element and the key; a
scenario's clutch and gear columns are in every point or none, read as
the throttle is (clutch) or held (gear).
"""

import pytest

from drivetrain_sim.core import parameters as P
from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.elements.elasto_backlash import ElastoBacklash
from drivetrain_sim.core.elements.gearbox import Gearbox
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description, scenario

BASE = {'inertias': [{'name': 'engine', 'inertia': 0.2}, {'name': 'box', 'inertia': 0.01},
                     {'name': 'out', 'inertia': 0.01}, {'name': 'car', 'inertia': 100.0}]}


def tree(*couplings):
    """Return a description tree of BASE's inertias and these couplings."""
    return dict(BASE, couplings=list(couplings))


CLUTCH = {'name': 'clutch', 'kind': 'clutch', 'between': ['engine', 'box'], 'capacity': 200.0}
BOX = {'name': 'gearbox', 'kind': 'gearbox', 'between': ['box', 'out'], 'ratios': [3.0, 1.5]}
SHAFT = {'name': 'shaft', 'between': ['out', 'car'], 'stiffness': 5000.0, 'lash': 0.01}


def test_the_launch_car_reads_into_its_elements():
    """Kinds, the lash, the gear as an integer parameter with its range."""
    d = description.load('config/drivetrain_rwd_launch.yaml')
    assert isinstance(d.element('clutch'), Clutch)
    assert isinstance(d.element('gearbox'), Gearbox)
    assert isinstance(d.element('propshaft'), ElastoBacklash)
    assert d.element('propshaft').lash == 0.004
    spec = P.element_specs(d)['gearbox.gear']
    assert (spec.default, spec.low, spec.high) == (1, 0, 5)
    assert spec.check(3) == 3
    with pytest.raises(ParameterError, match='whole number'):
        spec.check(2.5)


@pytest.mark.parametrize('couplings, message', [
    ((dict(CLUTCH, capacity=-5.0), BOX, SHAFT), r'clutch\.capacity = -5\.0 is not allowed'),
    ((dict(CLUTCH, grip=1.0), BOX, SHAFT), "clutch: unknown key 'grip'"),
    ((CLUTCH, dict(BOX, ratios=3.0), SHAFT), r'gearbox\.ratios = 3\.0 is not allowed'),
    ((CLUTCH, dict(BOX, gear=4), SHAFT), r'gearbox\.gear = 4 is not allowed: an integer 0'),
    ((CLUTCH, BOX, dict(SHAFT, lash=-0.1)), r'shaft\.lash = -0\.1 is not allowed'),
    ((dict(CLUTCH, kind='clutchh'), BOX, SHAFT), r'did you mean clutch\?'),
])
def test_bad_entries_are_one_line_naming_the_element_and_the_key(couplings, message):
    """As every description error."""
    with pytest.raises(ParameterError, match=message):
        description.parse(tree(*couplings))


def test_a_scenario_s_clutch_and_gear_columns():
    """The clutch read linearly between points, the gear held."""
    s = scenario.parse({'points': [{'time': 0.0, 'throttle': 0.0, 'clutch': 0.0, 'gear': 1},
                                   {'time': 2.0, 'throttle': 0.5, 'clutch': 1.0, 'gear': 2}]})
    assert s.clutch_at([1.0]).tolist() == [0.5]
    assert s.gear_at([0.0, 1.99, 2.0]).tolist() == [1, 1, 2]
    assert scenario.parse({'duration': 1.0,
                           'points': [{'time': 0.0, 'throttle': 0.1}]}).clutch == ()


@pytest.mark.parametrize('points, message', [
    ([{'time': 0.0, 'throttle': 0.0, 'clutch': 0.0}, {'time': 1.0, 'throttle': 0.0}],
     'clutch is in some points only'),
    ([{'time': 0.0, 'throttle': 0.0, 'clutch': 1.5}], r'clutch = 1\.5 is not allowed'),
    ([{'time': 0.0, 'throttle': 0.0, 'gear': 1.5}], r'gear = 1\.5 is not allowed'),
])
def test_bad_clutch_and_gear_points_are_one_line(points, message):
    """What was wrong and what is allowed."""
    with pytest.raises(ParameterError, match=message):
        scenario.parse({'duration': 1.0, 'points': points})

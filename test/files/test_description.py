"""
Drivetrain descriptions (files.description): the shipped ones read, bad ones refused in one line.

Each refusal names the element and the key, with the closest known names;
the element quantities are parameters of a run (core.parameters.element_specs),
refused and applied through read_config as the paper's parameters are.
"""

import pytest

from drivetrain_sim.core.elements.assembly import assemble
from drivetrain_sim.core.errors import UserError
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description
from drivetrain_sim.files.config import read_config

GOOD = '''
inertias: [{name: engine, inertia: 0.15}, {name: gearbox, inertia: 0.01},
           {name: vehicle, inertia: 15.5}]
couplings:
  - {name: input_shaft, between: [engine, gearbox], stiffness: 2500.0, damping: 0.5}
  - {name: propshaft, between: [gearbox, vehicle], stiffness: 1160.0, damping: 0.35, ratio: 2.0}
absorbers: [{name: absorber, on: engine, stiffness: 200.0, inertia: 0.005, damping: 0.05}]
excitation: {orders: [{order: 2.0, amplitude: 50.0}, {order: 1.5, amplitude: 12.0}]}
'''


def write(tmp_path, text):
    path = tmp_path / 'chain.yaml'
    path.write_text(text, encoding='utf-8')
    return str(path)


@pytest.mark.parametrize('name', ['drivetrain_paper.yaml', 'drivetrain_rwd.yaml',
                                  'drivetrain_rwd_6cyl.yaml'])
def test_the_shipped_descriptions_read_and_assemble(name):
    d = description.load(f'config/{name}')
    a = assemble(d)
    assert a.names[0] == 'engine' and len(d.orders) >= 1


def test_the_issue_shaped_description_reads_with_its_defaults(tmp_path):
    d = description.load(write(tmp_path, GOOD))
    assert [o.name for o in d.orders] == ['order_2', 'order_1_5']
    assert d.element('absorber').on == 'engine'          # a bare `on` key, YAML 1.1's true
    assert d.engine_inertia == 'engine' and d.load_inertia == 'vehicle'
    assert assemble(d).stiffness[0, 1] == -2500.0


@pytest.mark.parametrize('change, expected', [
    (('stiffness: 2500.0,', 'stifness: 2500.0,'),
     "input_shaft: unknown key 'stifness' (did you mean stiffness?)"),
    (('between: [engine, gearbox]', 'between: [engine, gearbx]'),
     "input_shaft: unknown inertia 'gearbx' (did you mean gearbox?)"),
    (('on: engine', 'on: engin'), "absorber: unknown inertia 'engin' (did you mean engine?)"),
    (('inertia: 0.15', 'inertia: -0.15'),
     'engine.inertia = -0.15 is not allowed: it must be a number in [1e-06, 1e+06] kg·m²'),
    (('ratio: 2.0', 'ratio: two'), "propshaft.ratio = 'two' is not allowed"),
    (('damping: 0.35, ratio', 'kind: gera, damping: 0.35, ratio'),
     "propshaft.kind = 'gera' is not allowed (did you mean gear?)"),
    (('absorbers:', 'absorber:'), "unknown key 'absorber' (did you mean absorbers?)"),
    (('{order: 2.0, amplitude: 50.0}', '{order: 2.0}'), "order_2: missing key 'amplitude'"),
    (("  - {name: propshaft, between: [gearbox, vehicle], stiffness: 1160.0, damping: 0.35, "
      "ratio: 2.0}\n", ''), 'vehicle: this inertia is connected to nothing'),
])
def test_a_bad_description_is_one_line_naming_the_element_and_key(tmp_path, change, expected):
    path = write(tmp_path, GOOD.replace(*change))
    assert GOOD.replace(*change) != GOOD
    with pytest.raises(UserError) as error:
        description.load(path)
    message = str(error.value)
    assert '\n' not in message and message.startswith(path) and expected in message


def test_element_quantities_are_parameters_with_units_ranges_and_did_you_mean(tmp_path):
    path = write(tmp_path, GOOD)
    c = read_config(None, [f'model.file={path}', 'propshaft.stiffness=900',
                           'order_1_5.amplitude=3'])
    assert c.description.element('propshaft').stiffness == 900.0
    assert c.description.element('order_1_5').amplitude == 3.0
    with pytest.raises(ParameterError, match=r"did you mean propshaft\.stiffness"):
        read_config(None, [f'model.file={path}', 'propshaft.stifness=900'])
    with pytest.raises(ParameterError, match=r'propshaft\.ratio = 0\.0 +is not allowed: .*'
                                             r'\[0\.001, 1000\]'):
        read_config(None, [f'model.file={path}', 'propshaft.ratio=0'])
    with pytest.raises(ParameterError, match="unknown parameter 'propshaft.stiffness'"):
        read_config(None, ['propshaft.stiffness=900'])         # no model.file: the paper's car


def test_the_description_text_stands_for_the_file(tmp_path):
    """What a run records (model.description) is enough without the file."""
    path = write(tmp_path, GOOD)
    values = description.with_text({'model.file': path})
    assert values['model.description'] == GOOD
    d = description.from_values({'model.file': 'gone.yaml', 'model.description': GOOD})
    assert d == description.load(path)
    with pytest.raises(UserError, match='model.file: gone.yaml: No such file'):
        description.from_values({'model.file': 'gone.yaml'})

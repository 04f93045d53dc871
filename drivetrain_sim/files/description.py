"""
Reading a drivetrain description (YAML) into core.elements.assembly.Description.

The format (docs/model.md, "Described drivetrains"), SI units::

    inertias:  [{name: engine, inertia: 0.22}, …]          # from the engine to the road
    couplings:                                              # spring_damper unless kind: …
      - {name: clutch, kind: clutch, between: [flywheel, gearbox_in], capacity: 300.0,
         peak: 1.25, engagement: 0.0, slip_speeds: [0.0, 50.0], friction: [1.0, 0.9]}
      - {name: gearbox, kind: gearbox, between: [gearbox_in, gearbox_out],
         ratios: [3.6, 2.1, 1.4, 1.0, 0.8], gear: 1}
      - {name: propshaft, between: [gearbox_out, pinion], stiffness: 12000.0, damping: 1.0,
         lash: 0.002}                                       # lash: an ElastoBacklash
      - {name: final_drive, kind: gear, between: [pinion, differential], ratio: 3.9}
    absorbers:                                              # spring_absorber unless kind: …
      - {name: absorber, on: engine, stiffness: 200.0, inertia: 0.005, damping: 0.05}
      - {name: pendulum, kind: pendulum_absorber, on: flywheel, order: 2.0, mass: 1.0,
         length: 0.02, damping: 0.001, travel: 1.0}
    excitation: {orders: [{order: 2.0, amplitude: 50.0, phase: 0.0}, …]}
    engine: engine        # where the engine torque acts (default: the first inertia)
    load: vehicle         # where the road load acts (default: the last inertia)

A bad file is one line naming the element and the key (did-you-mean for
unknown names). No ROS imports.
"""

from . import yamlfile
from ..core.elements.absorber import SpringAbsorber
from ..core.elements.assembly import assemble, Description
from ..core.elements.clutch import Clutch
from ..core.elements.elasto_backlash import ElastoBacklash
from ..core.elements.excitation import default_name, Order
from ..core.elements.gear import IdealGear
from ..core.elements.gearbox import Gearbox
from ..core.elements.inertia import Inertia
from ..core.elements.pendulum import PendulumAbsorber
from ..core.elements.spring_damper import SpringDamper
from ..core.errors import suggest, UserError
from ..core.model import ParameterError

#: The element kinds a coupling may be, by the word of its `kind` key.
COUPLINGS = {'spring_damper': SpringDamper, 'gear': IdealGear, 'clutch': Clutch,
             'gearbox': Gearbox}
#: The element kinds an absorber may be, by the word of its `kind` key.
ABSORBERS = {'spring_absorber': SpringAbsorber, 'pendulum_absorber': PendulumAbsorber}
#: The keys each kind takes besides its quantities.
_LINKS = {Inertia: ('name',), SpringDamper: ('name', 'kind', 'between'),
          ElastoBacklash: ('name', 'kind', 'between'),
          IdealGear: ('name', 'kind', 'between'), SpringAbsorber: ('name', 'kind', 'on'),
          PendulumAbsorber: ('name', 'kind', 'on'),
          Clutch: ('name', 'kind', 'between', 'slip_speeds', 'friction'),
          Gearbox: ('name', 'kind', 'between', 'ratios', 'gear'),
          Order: ('name', 'speeds', 'scale')}
_TOP = ('inertias', 'couplings', 'absorbers', 'excitation', 'engine', 'load')


def load(path) -> Description:
    """Read and check a description file (UserError, one line, naming the element and key)."""
    tree = yamlfile.load(path, 'drivetrain description')
    try:
        return parse(tree)
    except (ParameterError, UserError) as error:
        raise UserError(f'{path}: {error}') from None


def from_values(values: dict) -> Description | None:
    """
    Return the Description a run's values name (model.description, else model.file), or None.

    None is the paper's three-mass car. The element quantities among the
    values (propshaft.stiffness=…) are not applied here: core.parameters.
    described() does that once they are checked against element_specs.
    """
    text = values.get('model.description') or ''
    if text:
        try:
            return parse(yamlfile.loads(text, source='model.description'))
        except ParameterError as error:
            raise UserError(f'model.description: {error}') from None
    path = values.get('model.file') or ''
    if not path:
        return None
    try:
        return load(path)
    except OSError as error:
        raise UserError(f'model.file: {path}: {error.strerror}') from None


def with_text(values: dict) -> dict:
    """Return values with model.description holding model.file's text (what a run records)."""
    if values.get('model.file') and not values.get('model.description'):
        with open(values['model.file'], encoding='utf-8') as stream:
            return dict(values, **{'model.description': stream.read()})
    return values


def parse(tree) -> Description:
    """Build and assemble a Description from the YAML tree (ParameterError if wrong)."""
    if not isinstance(tree, dict):
        raise ParameterError('a description is a mapping with inertias, couplings, …')
    for key in tree:
        if key not in _TOP:
            raise ParameterError(f'unknown key {key!r}{_hint(key, _TOP)}')
    inertias = tuple(_element(Inertia, e, 'inertias') for e in _list(tree, 'inertias'))
    couplings = tuple(_kind(COUPLINGS, 'spring_damper', e, 'couplings')
                      for e in _list(tree, 'couplings'))
    absorbers = tuple(_kind(ABSORBERS, 'spring_absorber', e, 'absorbers')
                      for e in _list(tree, 'absorbers'))
    excitation = tree.get('excitation') or {}
    if not isinstance(excitation, dict) or set(excitation) - {'orders'}:
        raise ParameterError('excitation: a mapping with one key, orders (a list)')
    orders = []
    for e in excitation.get('orders') or []:
        if isinstance(e, dict) and 'name' not in e and 'order' in e:
            e = dict(e, name=default_name(e['order']))
        orders.append(_element(Order, e, 'excitation.orders'))
    d = Description(inertias=inertias, couplings=couplings, absorbers=absorbers,
                    orders=tuple(orders), engine=str(tree.get('engine') or ''),
                    load=str(tree.get('load') or ''))
    assemble(d)
    return d


def _list(tree, key):
    value = tree.get(key) or []
    if not isinstance(value, list):
        raise ParameterError(f'{key}: must be a list of elements')
    return value


def _hint(name, known):
    return suggest(name, known) or f' (known: {", ".join(known)})'


def _kind(kinds, default, entry, where):
    """One element of a list whose entries name their kind (kinds: word -> class)."""
    kind = entry.get('kind', default) if isinstance(entry, dict) else None
    if kind not in kinds:
        name = entry.get('name', '?') if isinstance(entry, dict) else '?'
        raise ParameterError(f'{name}.kind = {kind!r} is not allowed{_hint(kind, kinds)}')
    cls = kinds[kind]
    if cls is SpringDamper and 'lash' in entry:
        cls = ElastoBacklash
    return _element(cls, entry, where)


def _element(cls, entry, where):
    """One element of kind cls from its mapping; errors name the element and the key."""
    if not isinstance(entry, dict) or 'name' not in entry:
        raise ParameterError(f'{where}: each entry is a mapping with a name, got {entry!r}')
    # YAML 1.1 (PyYAML) reads a bare key `on` as true: take it back as the word.
    entry = {('on' if k is True else k): v for k, v in entry.items()}
    name = entry['name']
    keys = _LINKS[cls] + tuple(q.key for q in cls.QUANTITIES)
    for key in entry:
        if key not in keys:
            raise ParameterError(f'{name}: unknown key {key!r}{_hint(key, keys)}')
    required = [q.key for q in cls.QUANTITIES if q.default is None]
    required += [k for k in ('between', 'on') if k in _LINKS[cls]]
    for key in required:
        if key not in entry:
            raise ParameterError(f'{name}: missing key {key!r}')
    values = {k: v for k, v in entry.items() if k != 'kind'}
    if 'between' in values:
        between = values['between']
        if not isinstance(between, list) or len(between) != 2:
            raise ParameterError(f'{name}.between = {between!r} is not allowed: '
                                 'a list of two inertia names')
        values['between'] = tuple(str(b) for b in between)
    for key in ('speeds', 'scale', 'slip_speeds', 'friction', 'ratios'):
        if key in values:
            if not isinstance(values[key], (list, tuple, type(None))):
                raise ParameterError(f'{name}.{key} = {values[key]!r} is not allowed: '
                                     'a list of numbers')
            values[key] = tuple(values[key] or ())
    return cls(**values)

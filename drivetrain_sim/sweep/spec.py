"""
A sweep's spec (YAML): parameter axes, drives and metrics, checked before anything runs.

A spec (see config/sweep_example.yaml)::

    parameters:                  # optional: values of every run (ROS names)
      absorber.enabled: true
    axes:                        # the designs: each axis one parameter
      absorber.stiffness: [150.0, 200.0, 250.0]                  # explicit values
      absorber.inertia: {grid: [0.004, 0.006], count: 3}         # a grid (scale: log too)
      absorber.damping: {sample: [0.01, 0.1]}                    # drawn by `sample`
    sample: {method: sobol, count: 8, seed: 1}                   # or latin_hypercube
    drives: [scenario_runup.yaml, 'recordings/*.mcap']           # relative to the spec
    metrics: [shaft_torque_max, dynamic_factor]                  # default: sweep.metrics.DEFAULT

The designs are the full factorial of the explicit and grid axes (the first
axis varies slowest) times the points of the space-filling sample over the
`sample` axes (scipy.stats.qmc, seeded: the same spec gives the same designs).
Refused with one line (SpecError): an unknown parameter or metric (with the
closest name), a value or range end outside the parameter's range, an empty
axis, a glob that matches no file. A drive named literally that is missing is
not refused: its rows record the error.

A described drivetrain (model.file under parameters, read from the spec's
folder when relative) makes its element quantities parameters and axes
(propshaft.stiffness, absorber.inertia) and measures its own metrics by
element name (sweep.metrics.chain_metrics: propshaft.torque_max, …). No ROS imports.
"""

from dataclasses import dataclass
import difflib
import glob
import itertools
import os
import warnings

import numpy as np
import yaml

from ..core import parameters as P
from ..core.errors import UserError
from ..core.model import ParameterError
from .metrics import chain_default, chain_metrics, DEFAULT, METRICS

SAMPLERS = ('sobol', 'latin_hypercube')
_KEYS = {'parameters', 'axes', 'sample', 'drives', 'metrics'}


class SpecError(ValueError):
    """A spec that cannot run: the message says what and what is allowed."""


@dataclass(frozen=True)
class SweepSpec:
    """What to run: designs (dicts by ROS name) × drives (paths), and what to measure."""

    source: str
    base: dict             # checked parameter values of every run
    axes: tuple            # the swept parameter names, in spec order
    designs: tuple         # one dict {axis: value} per design
    drives: tuple          # absolute paths, in spec order (globs expanded, sorted)
    metrics: tuple         # names in known_metrics
    specs: object = None   # ParameterSpecs by name (None: core.parameters.SPECS)
    known_metrics: object = None    # Metrics by name (None: sweep.metrics.METRICS)

    def parameter(self, name):
        """Return the ParameterSpec of a parameter of the spec's runs (its element's too)."""
        return (self.specs or P.SPECS)[name]

    def metric(self, name):
        """Return the Metric measured under `name`."""
        return (self.known_metrics or METRICS)[name]


def _closest(name, known):
    match = difflib.get_close_matches(name, list(known), n=1, cutoff=0.4)
    return f" (closest: {match[0]!r})" if match else ''


def _spec_of(name, where, specs=None):
    specs = P.SPECS if specs is None else specs
    if name not in specs:
        raise SpecError(f'{where}: unknown parameter {name!r}{_closest(name, specs)}')
    return specs[name]


def _checked(spec, value, where):
    try:
        return spec.check(value)
    except ParameterError as error:
        raise SpecError(f'{where}: {error}') from None


def _range(name, spec, bounds, where):
    if not isinstance(bounds, (list, tuple)) or len(bounds) != 2 or isinstance(
            spec.default, (bool, str, list)):
        raise SpecError(f'{where}: a range is [low, high] of a numeric parameter')
    low, high = (_checked(spec, b, where) for b in bounds)
    if not low < high:
        raise SpecError(f'{where}: the range [{low:g}, {high:g}] is empty: low must be < high')
    return low, high


def _scaled(unit, low, high, scale, where):
    """Map points of [0, 1] onto [low, high], linearly or logarithmically."""
    unit = np.asarray(unit, dtype=float)
    if scale == 'linear':
        return low + unit * (high - low)
    if scale == 'log':
        if low <= 0:
            raise SpecError(f'{where}: scale log needs low > 0, got {low:g}')
        return low * (high / low) ** unit
    raise SpecError(f"{where}: scale = {scale!r}: use 'linear' or 'log'")


def _axis(name, entry, where, specs=None):
    """Return ('values', [values]) or ('sample', (low, high, scale))."""
    spec = _spec_of(name, where, specs)
    if isinstance(spec.default, list):
        raise SpecError(f'{where}: a list parameter cannot be an axis: sweep a number, '
                        'a switch or a choice')
    if isinstance(entry, list):
        if not entry:
            raise SpecError(f'{where}: the axis is empty: give at least one value')
        return 'values', [_checked(spec, v, where) for v in entry]
    if not isinstance(entry, dict) or len({'grid', 'sample'} & set(entry)) != 1:
        raise SpecError(f'{where}: an axis is a list of values, {{grid: [low, high], count: N}}'
                        ' or {sample: [low, high]}')
    unknown = set(entry) - {'grid', 'sample', 'count', 'scale'}
    if unknown:
        raise SpecError(f'{where}: unknown key {sorted(unknown)[0]!r}: use grid or sample, '
                        'count, scale')
    scale = entry.get('scale', 'linear')
    if 'sample' in entry:
        low, high = _range(name, spec, entry['sample'], where)
        _scaled([], low, high, scale, where)
        return 'sample', (low, high, scale)
    low, high = _range(name, spec, entry['grid'], where)
    count = entry.get('count')
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise SpecError(f'{where}: count = {count!r}: a grid needs count, a whole number >= 1'
                        + (' (the axis is empty)' if count == 0 else ''))
    values = _scaled(np.linspace(0.0, 1.0, count), low, high, scale, where)
    values[0], values[-1] = low, high     # exact ends, whatever the scale's rounding
    return 'values', [float(v) for v in values]


def _sample(ranges, entry, source):
    """Points of a seeded space-filling sample over the sampled axes: (count, axes)."""
    from scipy.stats import qmc
    where = f'{source}: sample'
    if not isinstance(entry, dict):
        raise SpecError(f'{where}: sampled axes need sample: {{method: sobol or '
                        'latin_hypercube, count: N, seed: S}')
    method = entry.get('method', 'sobol')
    count, seed = entry.get('count'), entry.get('seed', 0)
    if method not in SAMPLERS:
        raise SpecError(f"{where}: method = {method!r}: use {' or '.join(SAMPLERS)}")
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise SpecError(f'{where}: count = {count!r}: a whole number >= 1'
                        + (' (the axis is empty)' if count == 0 else ''))
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SpecError(f'{where}: seed = {seed!r}: a whole number >= 0')
    engine = (qmc.Sobol(len(ranges), rng=seed) if method == 'sobol'
              else qmc.LatinHypercube(len(ranges), rng=seed))
    with warnings.catch_warnings():
        # Sobol's balance needs 2^m points; any other count is still a valid sample.
        warnings.simplefilter('ignore')
        unit = engine.random(count)
    return np.column_stack([_scaled(unit[:, i], low, high, scale, where)
                            for i, (low, high, scale) in enumerate(ranges)])


def _drives(entries, base_dir, source):
    if not isinstance(entries, list) or not entries:
        raise SpecError(f'{source}: drives: give a list of scenario files (.yaml) or '
                        'recordings (.mcap), globs allowed')
    paths = []
    for entry in entries:
        if not isinstance(entry, str) or not entry:
            raise SpecError(f'{source}: drives: {entry!r} is not a path')
        full = os.path.normpath(os.path.join(base_dir, os.path.expanduser(entry)))
        if glob.has_magic(entry):
            matches = sorted(glob.glob(full))
            if not matches:
                raise SpecError(f'{source}: drives: {entry!r} matches no file (relative '
                                f'paths are read from {base_dir})')
            paths += matches
        else:
            paths.append(full)
    return tuple(dict.fromkeys(paths))


def parse(document, source='spec', base_dir='.'):
    """Build a SweepSpec from a parsed YAML mapping; raise SpecError naming what is wrong."""
    if not isinstance(document, dict):
        raise SpecError(f'{source}: a sweep spec is a mapping with axes and drives')
    unknown = set(document) - _KEYS
    if unknown:
        key = sorted(unknown)[0]
        raise SpecError(f'{source}: unknown key {key!r}{_closest(key, _KEYS)}; allowed: '
                        + ', '.join(sorted(_KEYS)))
    parameters = document.get('parameters') or {}
    if not isinstance(parameters, dict):
        raise SpecError(f'{source}: parameters: a mapping of parameter names to values, '
                        'e.g. absorber: {damping: 0.3}')
    flat = P.flatten(parameters)
    described = _described(flat, base_dir, source)
    specs = P.model_specs(described[0]) if described else P.SPECS
    base = {}
    for name, value in flat.items():
        base[name] = _checked(_spec_of(name, f'{source}: parameters', specs), value,
                              f'{source}: parameters')
    if described:
        base.update(described[1])
    axes = document.get('axes')
    if not isinstance(axes, dict) or not axes:
        raise SpecError(f'{source}: axes: give at least one parameter axis, e.g. '
                        'absorber.stiffness: [150, 200]')
    listed, sampled = {}, {}
    for name, entry in axes.items():
        if str(name) in ('model.file', 'model.description'):
            raise SpecError(f'{source}: axes: {name}: the drivetrain is not an axis: give '
                            'model.file under parameters and sweep its element quantities')
        kind, value = _axis(str(name), entry, f'{source}: axes: {name}', specs)
        (listed if kind == 'values' else sampled)[str(name)] = value
    if 'sample' in document and not sampled:
        raise SpecError(f'{source}: sample: no axis is {{sample: [low, high]}}')
    points = (_sample(list(sampled.values()), document.get('sample'), source) if sampled
              else np.empty((1, 0)))
    designs = []
    for combo in itertools.product(*listed.values()):
        for point in points:
            design = dict(zip(listed, combo))
            design.update({name: float(v) for name, v in zip(sampled, point)})
            designs.append({name: design[name] for name in axes})
    # A value listed twice is one design, not two rows of the same numbers.
    unique = {}
    for design in designs:
        unique.setdefault(repr(sorted(design.items())), design)
    designs = list(unique.values())
    known = chain_metrics(described[2]) if described else METRICS
    metrics = document.get('metrics') or list(chain_default(described[2]) if described
                                              else DEFAULT)
    if not isinstance(metrics, list):
        raise SpecError(f'{source}: metrics: a list of names out of {", ".join(known)}')
    for name in metrics:
        if name not in known:
            raise SpecError(f'{source}: metrics: unknown metric {name!r}'
                            f'{_closest(str(name), known)}; known: {", ".join(known)}')
    return SweepSpec(source=source, base=base, axes=tuple(str(a) for a in axes),
                     designs=tuple(designs),
                     drives=_drives(document.get('drives'), base_dir, source),
                     metrics=tuple(dict.fromkeys(metrics)),
                     specs=specs if described else None,
                     known_metrics=known if described else None)


def _described(flat, base_dir, source):
    """
    Return (Description, {model.file, model.description}, Assembly) the parameters name, or None.

    model.file is read from the spec's folder when relative, and its text
    goes into every run's values (model.description): a run needs no other
    file, and a changed description is a new row's key, not a stale row.
    """
    from ..core.elements.assembly import assemble
    from ..files import description as D
    path, text = flat.get('model.file') or '', flat.get('model.description') or ''
    if not (path or text):
        return None
    where = f'{source}: parameters: model'
    if not isinstance(path, str) or not isinstance(text, str):
        raise SpecError(f'{where}: model.file is a path, model.description a text')
    values = {}
    if path:
        path = os.path.normpath(os.path.join(base_dir, os.path.expanduser(path)))
        values['model.file'] = path
    try:
        values = D.with_text(dict(values, **({'model.description': text} if text else {})))
        description = D.from_values(values)
    except OSError as error:
        raise SpecError(f'{where}.file: {path}: {error.strerror}') from None
    except (UserError, ParameterError) as error:
        raise SpecError(f'{where}: {error}') from None
    return description, values, assemble(description)


def load(path):
    """Read and check a spec file; relative drive paths are read from its folder."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except yaml.YAMLError as error:
        raise SpecError(f'{path}: not YAML: {str(error).splitlines()[0]}') from None
    return parse(document, source=str(path),
                 base_dir=os.path.dirname(os.path.abspath(path)))

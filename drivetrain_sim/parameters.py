"""The physical parameters by their ROS names, with units, meanings and ranges.

One table serves the node (it declares each entry with a descriptor and a
FloatingPointRange), the parameter YAML files (config/) and the CLI's
``--set name=value``. No ROS imports here.
"""

from dataclasses import dataclass
import math

import yaml

from .model import Drivetrain, ParameterError

NODE_NAME = 'drivetrain_sim'


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: ROS name, Drivetrain field (or None), default, unit, range."""

    name: str
    field: str
    default: object
    unit: str
    description: str
    low: float = None
    high: float = None
    live: bool = True

    @property
    def full_description(self):
        """Meaning and unit, as the node's descriptor shows them."""
        return f'{self.description} [{self.unit}]' if self.unit else self.description

    def check(self, value):
        """Refuse a value of the wrong type or outside [low, high]; return it as stored."""
        if isinstance(self.default, bool):
            if not isinstance(value, bool):
                raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                     'it must be true or false')
            return value
        if isinstance(self.default, str):
            if not isinstance(value, str):
                raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                     'it must be a string')
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                 f'it must be a number in {self.range_text()}')
        value = float(value)
        if not math.isfinite(value) or (self.low is not None and value < self.low) or (
                self.high is not None and value > self.high):
            raise ParameterError(f'{self.name} = {value!r} {self.unit} is not allowed: '
                                 f'it must be in {self.range_text()}')
        return value

    def range_text(self):
        """The allowed range, e.g. '[1e-06, 10000] kg·m²'."""
        return f'[{self.low:g}, {self.high:g}] {self.unit}'.rstrip()


_D = Drivetrain()

#: The drivetrain of eq. (1). Lower bounds of inertias and stiffnesses are
#: small positive numbers because the model refuses zero (a singular mass
#: matrix, or a chain that falls apart).
DRIVETRAIN = (
    ParameterSpec('engine.inertia', 'engine_inertia', _D.engine_inertia, 'kg·m²',
                  'J1: engine + gearbox reduced to the propeller shaft (paper: m)',
                  1e-6, 1e4),
    ParameterSpec('vehicle.inertia', 'vehicle_inertia', _D.vehicle_inertia, 'kg·m²',
                  'J2: vehicle reduced to the propeller shaft (paper: q)', 1e-6, 1e6),
    ParameterSpec('shaft.stiffness', 'shaft_stiffness', _D.shaft_stiffness, 'N·m/rad',
                  'C: stiffness of the elastic link J1–J2 (paper: c)', 1e-3, 1e8),
    ParameterSpec('shaft.damping', 'shaft_damping', _D.shaft_damping, 'N·m·s/rad',
                  'd: viscous damping of the elastic link (0 in the paper)', 0.0, 1e5),
    ParameterSpec('absorber.stiffness', 'absorber_stiffness', _D.absorber_stiffness,
                  'N·m/rad', 'Cn: absorber spring stiffness (paper: k)', 1e-3, 1e8),
    ParameterSpec('absorber.inertia', 'absorber_inertia', _D.absorber_inertia, 'kg·m²',
                  'Jn: absorber disc inertia (paper: r)', 1e-6, 1e4),
    ParameterSpec('absorber.damping', 'absorber_damping', _D.absorber_damping,
                  'N·m·s/rad', 'dn: absorber viscous damping (0 in the paper)', 0.0, 1e5),
    ParameterSpec('absorber.enabled', 'absorber_enabled', _D.absorber_enabled, '',
                  'the absorber is on the flywheel (false: taken off)'),
    ParameterSpec('excitation.amplitude', 'excitation_amplitude',
                  _D.excitation_amplitude, 'N·m',
                  'MB: amplitude of the periodic engine torque (paper: A)', 0.0, 1e5),
    ParameterSpec('excitation.frequency', 'excitation_frequency',
                  _D.excitation_frequency, 'rad/s',
                  'ωe when excitation.order is 0 (paper: w)', 0.0, 1e5),
    ParameterSpec('excitation.order', 'excitation_order', _D.excitation_order, '',
                  'k > 0: ωe = k·φ1\' (engine order per shaft revolution); 0: fixed ωe',
                  0.0, 48.0),
    ParameterSpec('engine.mean_torque', 'mean_torque', _D.mean_torque, 'N·m',
                  'Mg: mean engine torque at the shaft, until engine/torque or '
                  'engine/throttle set it', -1e5, 1e5),
)

#: The paper's resisting torque and start (not part of eq. (1)'s matrices).
LOAD_AND_START = (
    ParameterSpec('load.torque', None, 200.0, 'N·m',
                  'Mc: constant resisting torque on J2 (paper: Mc = Mg)', -1e5, 1e5),
    ParameterSpec('initial.speed', None, 196.0, 'rad/s',
                  'steady shaft speed at the start and after a reset (paper: w)',
                  -1e4, 1e4),
)

SPECS = {s.name: s for s in DRIVETRAIN + LOAD_AND_START}


def defaults():
    """Every parameter at its default, by ROS name."""
    return {name: spec.default for name, spec in SPECS.items()}


def check_values(values, specs=None):
    """Check each value against its spec; raise ParameterError for an unknown name."""
    specs = SPECS if specs is None else specs
    checked = {}
    for name, value in values.items():
        if name not in specs:
            raise ParameterError(f'unknown parameter {name!r}; known: {", ".join(sorted(specs))}')
        checked[name] = specs[name].check(value)
    return checked


def drivetrain(values, base=None):
    """Drivetrain with the given ROS-named values applied over base (default: the paper's)."""
    base = Drivetrain() if base is None else base
    changes = {SPECS[n].field: v for n, v in values.items()
               if n in SPECS and SPECS[n].field}
    return base.with_changes(**changes)


def flatten(tree, prefix=''):
    """{'absorber': {'inertia': 0.005}} -> {'absorber.inertia': 0.005}."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def load_parameter_file(path, node_name=NODE_NAME):
    """Read a ROS 2 parameter YAML file: the node's (or '/**') ros__parameters, flattened."""
    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream) or {}
    flat = {}
    for key in ('/**', node_name, '/' + node_name):
        section = document.get(key, {})
        flat.update(flatten(section.get('ros__parameters', {})))
    if not flat:
        raise ParameterError(f'{path}: no {node_name}: ros__parameters section')
    return flat


def parse_assignment(text):
    """'absorber.inertia=0.006' -> ('absorber.inertia', 0.006), typed by YAML rules."""
    name, sep, raw = text.partition('=')
    if not sep or not name:
        raise ParameterError(f'{text!r} is not NAME=VALUE')
    return name.strip(), yaml.safe_load(raw)

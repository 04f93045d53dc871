"""
The physical parameters by their ROS names, with units, meanings and ranges.

One table serves the node (it declares each entry with a descriptor and a
FloatingPointRange), the parameter YAML files (config/, read by files.config)
and the CLI's ``--set name=value``. No ROS, no YAML here.
"""

from dataclasses import dataclass
import math

from .errors import RENAMED, unknown_name
from .loads import EngineMap, IdleGovernor, RoadLoad
from .model import Drivetrain, ParameterError

NODE_NAME = 'drivetrain_sim'
_RAD_S_PER_RPM = math.pi / 30.0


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
            choices = CHOICES.get(self.name)
            if not isinstance(value, str) or (choices and value not in choices):
                allowed = ' or '.join(repr(c) for c in choices) if choices else 'a string'
                raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                     f'it must be {allowed}')
            return value
        if isinstance(self.default, list):
            if isinstance(value, (list, tuple)):
                value = [number(v) for v in value]
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) for v in value):
                raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                     f'it must be a list of finite numbers ({self.unit})')
            return [float(v) for v in value]
        value = number(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                 f'it must be a {self.kind} in {self.range_text()}')
        if isinstance(self.default, int):
            if not (math.isfinite(value) and value == int(value)):
                raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                     f'it must be a whole number in {self.range_text()}')
            value = int(value)
            if (self.low is not None and value < self.low) or (
                    self.high is not None and value > self.high):
                raise ParameterError(f'{self.name} = {value!r} is not allowed: '
                                     f'it must be in {self.range_text()}')
            return value
        value = float(value)
        if not math.isfinite(value) or (self.low is not None and value < self.low) or (
                self.high is not None and value > self.high):
            raise ParameterError(f'{self.name} = {value!r} {self.unit} is not allowed: '
                                 f'it must be in {self.range_text()}')
        return value

    @property
    def kind(self):
        """'whole number' for an integer parameter, else 'number'."""
        return 'whole number' if isinstance(self.default, int) and \
            not isinstance(self.default, bool) else 'number'

    def range_text(self):
        """Return the allowed range, e.g. '[1e-06, 10000] kg·m²' (bounds as one can type them)."""
        if self.low is None:
            return 'any finite value'
        return f'[{self.low:g}, {self.high:g}] {self.unit}'.rstrip()


def number(value):
    """
    Read a number written as text ('5e-3', '1E3', '.5') as Python's float() does.

    YAML 1.1 (PyYAML) and rclpy's -p parser leave some of these strings; a
    number parameter takes them as numbers. Anything else is returned as it is.
    """
    if isinstance(value, str):
        try:
            return float(value.strip())
        except ValueError:
            return value
    return value


_D = Drivetrain()

#: The drivetrain of eq. (1). Lower bounds of inertias and stiffnesses are
#: small positive numbers because the model refuses zero (a singular mass
#: matrix, or a chain that falls apart). Defaults are the node's built-in
#: car: the paper's GAZ, excited by engine order 2 (a 4-stroke four), driven
#: by its inputs, with some damping a real driveline has (d = 0.35 N·m·s/rad
#: is ~3 % of critical for the shaft mode, dn = 0.05 N·m·s/rad ~2.5 % for the
#: absorber); config/gaz_paper.yaml holds the paper's own, undamped case.
DRIVETRAIN = (
    ParameterSpec('engine.inertia', 'engine_inertia', _D.engine_inertia, 'kg·m²',
                  'J1: engine + gearbox reduced to the propeller shaft (paper: m)',
                  1e-6, 1e4),
    ParameterSpec('vehicle.inertia', 'vehicle_inertia', _D.vehicle_inertia, 'kg·m²',
                  'J2: vehicle reduced to the propeller shaft (paper: q)', 1e-6, 1e6),
    ParameterSpec('shaft.stiffness', 'shaft_stiffness', _D.shaft_stiffness, 'N·m/rad',
                  'C: stiffness of the elastic link J1–J2 (paper: c)', 1e-3, 1e8),
    ParameterSpec('shaft.damping', 'shaft_damping', 0.35, 'N·m·s/rad',
                  'd: viscous damping of the elastic link (0 in the paper)', 0.0, 1e5),
    ParameterSpec('absorber.stiffness', 'absorber_stiffness', _D.absorber_stiffness,
                  'N·m/rad', 'Cn: absorber spring stiffness (paper: k)', 1e-3, 1e8),
    ParameterSpec('absorber.inertia', 'absorber_inertia', _D.absorber_inertia, 'kg·m²',
                  'Jn: absorber disc inertia (paper: r)', 1e-6, 1e4),
    ParameterSpec('absorber.damping', 'absorber_damping', 0.05,
                  'N·m·s/rad', 'dn: absorber viscous damping (0 in the paper)', 0.0, 1e5),
    ParameterSpec('absorber.enabled', 'absorber_enabled', _D.absorber_enabled, '',
                  'the absorber is on the flywheel (false: taken off)'),
    ParameterSpec('excitation.amplitude', 'excitation_amplitude',
                  _D.excitation_amplitude, 'N·m',
                  'MB: amplitude of the periodic engine torque (paper: A)', 0.0, 1e5),
    ParameterSpec('excitation.frequency', 'excitation_frequency',
                  _D.excitation_frequency, 'rad/s',
                  'ωe when excitation.order is 0 (paper: w)', 0.0, 1e5),
    ParameterSpec('excitation.order', 'excitation_order', 2.0, '',
                  "k > 0: ωe = k·φ1' (engine order, the paper's direct gear); 0: fixed ωe",
                  0.0, 48.0),
    ParameterSpec('engine.mean_torque', 'mean_torque', 0.0, 'N·m',
                  'Mg: mean engine torque at the shaft while no engine/torque or '
                  'engine/throttle input has arrived', -1e4, 1e4),
)

_R = RoadLoad()
_E = EngineMap()

#: What resists J2, and where the run starts.
LOAD_AND_START = (
    ParameterSpec('load.model', None, 'road', '',
                  "'constant': load.torque (the paper's Mc); 'road': rolling + aero + grade"),
    ParameterSpec('load.torque', None, 200.0, 'N·m',
                  'Mc: constant resisting torque on J2 when load.model is constant',
                  -1e4, 1e4),
    ParameterSpec('load.vehicle_mass', None, _R.mass, 'kg', 'vehicle mass', 1.0, 1e6),
    ParameterSpec('load.rolling_resistance', None, _R.rolling_resistance, '',
                  'rolling resistance coefficient f', 0.0, 1.0),
    ParameterSpec('load.drag_area', None, _R.drag_area, 'm²', 'drag area Cd·A', 0.0, 100.0),
    ParameterSpec('load.air_density', None, _R.air_density, 'kg/m³', 'air density ρ',
                  0.0, 10.0),
    ParameterSpec('load.wheel_radius', None, _R.wheel_radius, 'm', 'driven wheel radius r',
                  0.01, 5.0),
    ParameterSpec('load.final_drive_ratio', None, _R.final_drive_ratio, '',
                  'final drive ratio i0 (shaft speed / wheel speed)', 0.1, 100.0),
    ParameterSpec('load.grade', None, _R.grade, 'rad', 'road grade α, uphill > 0',
                  -1.0, 1.0),
    ParameterSpec('engine.full_load.shaft_speeds', None,
                  [rpm * _RAD_S_PER_RPM for rpm in _E.speeds_rpm], 'rad/s',
                  "engine speeds φ1' of the full-load torque table, increasing "
                  '(rpm × π/30)'),
    ParameterSpec('engine.full_load.torques', None, list(_E.torques), 'N·m',
                  'full-load torque at each speed (throttle 1), at the shaft'),
    ParameterSpec('engine.idle_speed', None, 0.0, 'rad/s',
                  'idle governor: below this engine speed the throttle opens, fully at 0.9 '
                  'of it, so a pedal of 0 idles (docs/model.md); 0: off, as in the paper',
                  0.0, 1e3),
    ParameterSpec('engine.stall_speed', None, 30.0, 'rad/s',
                  '/diagnostics WARNs when the engine turns below this (a real engine '
                  'would stall); 0: only when it turns backwards', 0.0, 1e3),
    ParameterSpec('initial.speed', None, 60.0, 'rad/s',
                  'steady shaft speed at the start and after a reset (paper: w = 196)',
                  -1e4, 1e4),
)

#: How the node runs: read-only ones cannot change while it runs.
NODE = (
    ParameterSpec('timing.mode', None, 'realtime', '',
                  "'realtime' (steady clock), 'fast' (as fast as possible, publishes "
                  "/clock) or 'external' (lockstep with /clock; implied by use_sim_time)",
                  live=False),
    ParameterSpec('timing.step', None, 5e-4, 's', 'physics step h', 1e-6, 1e-2, live=False),
    ParameterSpec('timing.duration', None, 0.0, 's',
                  'simulated time after which the node stops by itself; 0: never',
                  0.0, 1e7, live=False),
    ParameterSpec('timing.fast_batch', None, 20, '',
                  'fast mode: publish periods run between two takes of the inputs '
                  '(a whole number; 1: every period, as in real time)', 1, 1000,
                  live=False),
    ParameterSpec('publish_rate', None, 1000.0, 'Hz',
                  'output rate (a whole number of physics steps per period)', 1.0, 10000.0,
                  live=False),
    ParameterSpec('input_timeout', None, 0.5, 's',
                  'an input older than this is stale: zero torque, zero throttle',
                  0.001, 3600.0),
    ParameterSpec('recording.enabled', None, False, '', 'record the run to MCAP',
                  live=False),
    ParameterSpec('recording.path', None, '', '',
                  'MCAP file of the run; empty: a timestamped file in ~/.ros/drivetrain_sim',
                  live=False),
    ParameterSpec('rerun.mode', None, 'off', '',
                  "stream the run to rerun: 'off', 'spawn' (a viewer; saves without a "
                  "display), 'connect' (to rerun.url) or 'save' (to rerun.path)", live=False),
    ParameterSpec('rerun.url', None, '', '',
                  "viewer to connect to; empty: rerun's default on this machine, "
                  'rerun+http://127.0.0.1:9876/proxy',
                  live=False),
    ParameterSpec('rerun.path', None, '', '',
                  '.rrd file for save mode; empty: beside the recording, or a timestamped file',
                  live=False),
    ParameterSpec('timing.max_catch_up', None, 1.0, 's',
                  'external mode: the most simulated time one /clock is integrated over; '
                  'a /clock further ahead makes the node jump (state held, time moved, WARN)',
                  1e-3, 1e7),
    ParameterSpec('timing.clock_timeout', None, 1.0, 's',
                  'external mode: WARN when no /clock arrived for this long (wall time)',
                  0.01, 3600.0),
    ParameterSpec('simulation.start_paused', None, False, '',
                  'start paused: nothing but /diagnostics until drivetrain/resume or '
                  'drivetrain/step', live=False),
    ParameterSpec('simulation.step_cycles', None, 1, '',
                  'publish periods one drivetrain/step call runs (a whole number)',
                  1, 1000000),
    ParameterSpec('node.allow_duplicate_name', None, False, '',
                  'start even when a node of the same fully qualified name is in the graph',
                  live=False),
    ParameterSpec('node.discovery_wait', None, 1.0, 's',
                  'how long discovery is given to show a node of the same name before the '
                  'first cycle', 0.0, 60.0, live=False),
    ParameterSpec('realtime.priority', None, 50, '',
                  'SCHED_FIFO priority of the realtime loop thread, 1 to 99, tried by default '
                  '(one WARN and the normal scheduler where the system refuses it); '
                  '0: the normal scheduler', 0, 99, live=False),
    ParameterSpec('realtime.cpu_affinity', None, '', '',
                  "CPUs the loop thread runs on, e.g. '1' or '0,1'; empty: any", live=False),
    ParameterSpec('realtime.lock_memory', None, False, '',
                  "lock the process's memory in RAM (mlockall)", live=False),
    ParameterSpec('realtime.switch_interval', None, 0.0, 's',
                  "Python's thread switch interval (sys.setswitchinterval); 0: Python's "
                  'default (0.005 s), in fast mode 0.0001 s', 0.0, 0.1, live=False),
)

#: Which drivetrain: the paper's three masses (the default) or one described in a file.
MODEL = (
    ParameterSpec('model.file', None, '', '',
                  "drivetrain description (YAML: inertias, couplings, absorbers, orders; "
                  "docs/model.md); its elements' quantities become parameters named "
                  "after them (propshaft.stiffness); empty: the paper's three-mass car",
                  live=False),
    ParameterSpec('model.description', None, '', '',
                  "the description's text (filled from model.file when a run starts, so a "
                  'recording carries it; given, it is used instead of the file)', live=False),
)

SPECS = {s.name: s for s in DRIVETRAIN + LOAD_AND_START + NODE + MODEL}
#: Allowed words of the string parameters.
CHOICES = {'load.model': ('constant', 'road'),
           'timing.mode': ('realtime', 'fast', 'external'),
           'rerun.mode': ('off', 'spawn', 'connect', 'save')}


def defaults() -> dict:
    """Every parameter at its default, by ROS name (lists copied)."""
    return {name: (list(spec.default) if isinstance(spec.default, list) else spec.default)
            for name, spec in SPECS.items()}


def check_values(values: dict, specs: dict | None = None) -> dict:
    """Check each value against its spec; raise ParameterError for an unknown name."""
    specs = SPECS if specs is None else specs
    checked = {}
    for name, value in values.items():
        if name not in specs:
            raise ParameterError(unknown_name(name, specs))
        checked[name] = specs[name].check(value)
    return checked


def drivetrain(values: dict) -> Drivetrain:
    """Drivetrain of the node's defaults with the given ROS-named values applied."""
    merged = dict(defaults(), **values)
    return Drivetrain(**{s.field: merged[s.name] for s in DRIVETRAIN})


def road_load(values: dict) -> RoadLoad:
    """Build the RoadLoad from the load.* values (defaults where absent)."""
    v = dict(defaults(), **values)
    return RoadLoad(mass=v['load.vehicle_mass'], rolling_resistance=v['load.rolling_resistance'],
                    drag_area=v['load.drag_area'], air_density=v['load.air_density'],
                    wheel_radius=v['load.wheel_radius'],
                    final_drive_ratio=v['load.final_drive_ratio'], grade=v['load.grade'])


#: The full-load speeds were in rpm under this name; REP 103 wants rad/s beside the rest.
RPM_SPEEDS = 'engine.full_load.speeds'
RENAMED[RPM_SPEEDS] = ('give engine.full_load.shaft_speeds, in rad/s (rpm × π/30: 600 rpm '
                       '= 62.83 rad/s)')


def upgrade(values: dict) -> dict:
    """
    Return a recording's parameter values in today's names and units.

    A recording made before the rename holds engine.full_load.speeds in rpm:
    it becomes engine.full_load.shaft_speeds in rad/s, so the run re-simulates
    as recorded. Given as input (--set, a params file) the old name is refused.
    """
    if RPM_SPEEDS not in values:
        return values
    out = {k: v for k, v in values.items() if k != RPM_SPEEDS}
    rpm = values[RPM_SPEEDS]
    out.setdefault('engine.full_load.shaft_speeds',
                   None if rpm is None else [float(n) * _RAD_S_PER_RPM for n in rpm])
    return out


def engine_map(values):
    """Build the EngineMap from engine.full_load.*, governed by engine.idle_speed if > 0."""
    v = dict(defaults(), **values)
    speeds = [float(w) for w in v['engine.full_load.shaft_speeds']]
    if not all(math.isfinite(w) for w in speeds) or \
            any(b <= a for a, b in zip(speeds, speeds[1:])):
        # Said here in the parameter's own unit: EngineMap's check would say rpm.
        raise ParameterError(f'engine.full_load.shaft_speeds {speeds} must be finite and '
                             'strictly increasing (rad/s)')
    table = EngineMap(speeds_rpm=tuple(w / _RAD_S_PER_RPM for w in speeds),
                      torques=tuple(v['engine.full_load.torques']))
    return IdleGovernor(table, v['engine.idle_speed']) if v['engine.idle_speed'] > 0 else table


def flatten(tree: dict, prefix: str = '') -> dict:
    """{'absorber': {'inertia': 0.005}} -> {'absorber.inertia': 0.005}."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def element_specs(description) -> dict:
    """
    Return the ParameterSpecs of a described drivetrain's elements, by ROS name.

    Each quantity of each element (core.elements) is a parameter named
    element.key with its unit and range, its default the description's value
    (propshaft.stiffness, absorber.inertia, order_2.amplitude).
    """
    specs = {}
    for e in description.elements:
        for q in e.QUANTITIES:
            name = f'{e.name}.{q.key}'
            specs[name] = ParameterSpec(name, None, getattr(e, q.key), q.unit,
                                        f'{e.KIND} {e.name}: {q.description}', q.low, q.high)
        # Whole-number quantities (a gearbox's gear) are integer parameters.
        for key, low, high, meaning in getattr(e, 'whole_quantities', lambda: ())():
            name = f'{e.name}.{key}'
            specs[name] = ParameterSpec(name, None, int(getattr(e, key)), '',
                                        f'{e.KIND} {e.name}: {meaning}', low, high)
    return specs


def model_specs(description) -> dict:
    """Return every parameter of a run of this description (None: the paper's car)."""
    if description is None:
        return SPECS
    return dict(SPECS, **element_specs(description))


def model_defaults(description) -> dict:
    """Every parameter at its default for this description (its elements' values win)."""
    values = defaults()
    if description is not None:
        values.update({name: spec.default for name, spec in element_specs(description).items()})
    return values


def described(description, values: dict):
    """Return the description with the element quantities among values applied."""
    changes = {k: v for k, v in values.items() if k in element_specs(description)}
    return description.with_values(changes) if changes else description

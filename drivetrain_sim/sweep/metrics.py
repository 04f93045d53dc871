"""
What a sweep measures on each drive: a registry of metrics, extensible by name.

Each metric takes the drive's series (DriveSeries: tick times, shaft torque M,
vehicle speed, absorber twist φn − φ1) and returns one number. The first five
are drive_metrics.summarize of today (the moving-mean dynamic factor and
fluctuation of the paper's K_y = M_max / p, see that module); the others are
plain statistics of M and of the absorber twist. `register` adds one.
A described drivetrain (model.file) has its own, by element name
(chain_metrics: each spring's peak torque, ...).
No ROS imports.
"""

from dataclasses import dataclass

import numpy as np

from ..core.drive_metrics import summarize


@dataclass(frozen=True)
class DriveSeries:
    """One drive's outputs at its ticks: s, N·m, m/s, rad."""

    time: np.ndarray
    shaft_torque: np.ndarray
    vehicle_speed: np.ndarray
    absorber_twist: np.ndarray


@dataclass(frozen=True)
class Metric:
    """A named number of a drive: its unit, whether lower is better (None: not ranked)."""

    name: str
    unit: str
    description: str
    compute: object
    lower_is_better: object = True


METRICS = {}


def register(name, unit, description, lower_is_better=True):
    """Register compute(series, summary) -> float under `name` (a decorator)."""
    def add(compute):
        METRICS[name] = Metric(name, unit, description, compute, lower_is_better)
        return compute
    return add


def _summary_field(field):
    return lambda series, summary: getattr(summary, field)


for _name, _unit, _text, _better in (
        ('shaft_torque_max', 'N·m', 'peak shaft torque max M', True),
        ('dynamic_factor', '', 'K = max M / M̄ (moving mean, drive_metrics)', True),
        ('fluctuation_max', 'N·m', 'largest |M − M̄|', True),
        ('speed_at_fluctuation_max', 'km/h', 'vehicle speed where |M − M̄| peaked', None),
        ('time_at_fluctuation_max', 's', 'time where |M − M̄| peaked', None)):
    register(_name, _unit, _text, _better)(_summary_field(_name))


@register('shaft_torque_rms', 'N·m', 'RMS shaft torque sqrt(mean M²)')
def _shaft_torque_rms(series, summary):
    m = np.asarray(series.shaft_torque, dtype=float)
    return float(np.sqrt(np.mean(m * m)))


@register('absorber_twist_max', 'rad', 'largest absorber twist |φn − φ1|')
def _absorber_twist_max(series, summary):
    return float(np.max(np.abs(series.absorber_twist)))


#: What a spec measures when it names no metrics.
DEFAULT = ('shaft_torque_max', 'shaft_torque_rms', 'dynamic_factor', 'fluctuation_max',
           'speed_at_fluctuation_max', 'absorber_twist_max')


def measure(series, names):
    """Return {name: value} of the named metrics of one drive."""
    if len(series.time) < 2:
        raise ValueError('the drive has fewer than two ticks')
    summary = summarize(series.time, series.shaft_torque, series.vehicle_speed)
    return {name: float(METRICS[name].compute(series, summary)) for name in names}


#: The metrics of each spring of a described drivetrain: (suffix, unit, text).
CHAIN_SPRING_METRICS = (
    ('torque_max', 'N·m', 'peak |torque| of the spring over the drive'),
    ('torque_rms', 'N·m', 'RMS torque of the spring sqrt(mean τ²)'),
    ('twist_max', 'rad', 'largest |twist| φa/ratio − φb of the spring'))


def _spring_metric(k, suffix):
    def compute(outputs):
        column = np.asarray(outputs.torques if suffix != 'twist_max' else outputs.twists,
                            dtype=float)[:, k]
        if suffix == 'torque_rms':
            return float(np.sqrt(np.mean(column * column)))
        return float(np.max(np.abs(column)))
    return compute


def chain_metrics(assembly):
    """
    Return {name: Metric} a sweep measures on a described drivetrain (model.file).

    SPRING.torque_max, SPRING.torque_rms and SPRING.twist_max of each spring
    (spring-dampers and absorbers, by the element's name), engine_speed_min
    (rad/s, below 0 the engine ran backwards, as it can in a chain without a
    clutch) and
    engine_speed_max. assembly: core.elements.assembly.Assembly; compute
    takes core.chain_simulator.ChainOutputs.
    """
    found, engine = {}, assembly.engine
    for k, spring in enumerate(assembly.spring_names):
        for suffix, unit, text in CHAIN_SPRING_METRICS:
            name = f'{spring}.{suffix}'
            found[name] = Metric(name, unit, f'{text} ({spring})', _spring_metric(k, suffix))
    found['engine_speed_min'] = Metric('engine_speed_min', 'rad/s', "engine inertia's lowest "
                                       'speed', lambda o: float(np.min(o.speeds[:, engine])), None)
    found['engine_speed_max'] = Metric('engine_speed_max', 'rad/s', "engine inertia's highest "
                                       'speed', lambda o: float(np.max(o.speeds[:, engine])), None)
    return found


def chain_default(assembly):
    """Return what a described drivetrain's spec measures when it names no metrics."""
    return tuple(f'{s}.torque_max' for s in assembly.spring_names) + ('engine_speed_min',)


def measure_chain(outputs, metrics):
    """Return {name: value} of the named Metrics (chain_metrics) of one drive's ChainOutputs."""
    if len(outputs.time) < 2:
        raise ValueError('the drive has fewer than two ticks')
    return {m.name: float(m.compute(outputs)) for m in metrics}

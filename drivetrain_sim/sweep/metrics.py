"""
What a sweep measures on each drive: a registry of metrics, extensible by name.

Each metric takes the drive's series (DriveSeries: tick times, shaft torque M,
vehicle speed, absorber twist φn − φ1) and returns one number. The first five
are drive_metrics.summarize of today (the moving-mean dynamic factor and
fluctuation of the paper's K_y = M_max / p, see that module); the others are
plain statistics of M and of the absorber twist. `register` adds one.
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

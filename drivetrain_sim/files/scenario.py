"""
Drive scenarios: time-stamped throttle or torque points, from YAML (config/*.yaml).

A scenario file (see config/scenario_runup.yaml)::

    duration: 20.0            # s of simulated time
    interpolation: linear     # or step: hold each point until the next
    parameters:               # optional overrides of node parameters
      absorber.enabled: true
    points:                   # each a time and a throttle (0..1) or a torque (N·m)
      - {time: 0.0, throttle: 0.3}
      - {time: 20.0, throttle: 0.8}

A drivetrain with a clutch and a gearbox (config/drivetrain_rwd_launch.yaml)
takes two more columns, in every point or none: clutch, the engagement
0 (pedal down) … 1 (pedal up), read between points as the throttle is;
gear, 0 (neutral) … the gearbox's gears, held from its point to the next
(config/scenario_launch.yaml).

No ROS imports.
"""

from dataclasses import dataclass, field

import numpy as np

from . import yamlfile
from ..core.errors import unknown_name
from ..core.inputs import THROTTLE, TORQUE, check_torque
from ..core.loads import check_throttle
from ..core.model import ParameterError
from ..core.parameters import flatten, number

#: The keys of a scenario file, and of each of its points.
KEYS = ('duration', 'interpolation', 'parameters', 'points')
POINT_KEYS = ('time', 'throttle', 'torque', 'clutch', 'gear')
#: The optional columns of a drivetrain with a clutch and a gearbox.
DRIVER_KEYS = ('clutch', 'gear')


@dataclass(frozen=True)
class Scenario:
    """Input points of one drive and how to read between them."""

    duration: float
    times: tuple
    topic: str                      # inputs.THROTTLE or inputs.TORQUE
    values: tuple
    interpolation: str = 'linear'
    parameters: dict = field(default_factory=dict)
    #: The clutch engagement 0..1 at each point (empty: none in the scenario).
    clutch: tuple = ()
    #: The gear at each point, held to the next (empty: none).
    gear: tuple = ()

    def clutch_at(self, t):
        """Return the clutch engagement at the times t, read as the main input is."""
        return self._column(self.clutch, t, self.interpolation)

    def gear_at(self, t):
        """Return the gear at the times t, each point's held until the next."""
        return self._column(self.gear, t, 'step').astype(int)

    def _column(self, column, t, interpolation):
        times, values = np.asarray(self.times, dtype=float), np.asarray(column, dtype=float)
        t = np.asarray(t, dtype=float)
        if interpolation == 'step':
            return values[np.maximum(np.searchsorted(times, t, side='right') - 1, 0)]
        return np.interp(t, times, values)

    def value_at(self, t):
        """Return the input at time t, s (held before the first and after the last point)."""
        return float(self.values_at(np.array([t], dtype=float))[0])

    def values_at(self, t):
        """Return the inputs at the times t (an array), as value_at() each."""
        times, values = np.asarray(self.times, dtype=float), np.asarray(self.values, dtype=float)
        t = np.asarray(t, dtype=float)
        if self.interpolation == 'step':
            k = np.searchsorted(times, t, side='right') - 1
            return values[np.maximum(k, 0)]
        return np.interp(t, times, values)


def parse(document, source='scenario'):
    """Build a Scenario from a parsed YAML mapping; raise ParameterError naming what is wrong."""
    if not isinstance(document, dict):
        raise ParameterError(f'{source}: a scenario is a mapping with duration and points '
                             '(see config/scenario_runup.yaml)')
    for key in document:
        if key not in KEYS:
            raise ParameterError(f'{source}: ' + unknown_name(key, KEYS, 'scenario key'))
    interpolation = document.get('interpolation', 'linear')
    if interpolation not in ('linear', 'step'):
        raise ParameterError(f"{source}: interpolation = {interpolation!r}: use 'linear' "
                             "or 'step'")
    points = document.get('points') or []
    if not points:
        raise ParameterError(f'{source}: no points: give a list of {{time, throttle}} or '
                             '{time, torque}')
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        raise ParameterError(f'{source}: points is a list of {{time, throttle}} or '
                             '{time, torque}')
    for p in points:
        for key in p:
            if key not in POINT_KEYS:
                raise ParameterError(f'{source}: ' + unknown_name(key, POINT_KEYS,
                                                                  'point key'))
    kinds = {k for p in points for k in p if k not in ('time',) + DRIVER_KEYS}
    if len(kinds) != 1 or not kinds <= {'throttle', 'torque'}:
        raise ParameterError(f'{source}: every point needs a time and one of throttle or '
                             f'torque, the same in all points (got {sorted(kinds)})')
    kind = kinds.pop()
    check = check_throttle if kind == 'throttle' else check_torque
    times, values = [], []
    for p in points:
        t = number(p.get('time'))
        if isinstance(t, bool) or not isinstance(t, (int, float)) or t < 0 or (
                times and t < times[-1]):
            raise ParameterError(f'{source}: point times must be numbers >= 0 in order, '
                                 f'got {t!r}')
        times.append(float(t))
        values.append(check(number(p[kind])))
    duration = number(document.get('duration', times[-1]))
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) or duration <= 0:
        raise ParameterError(f'{source}: duration = {duration!r} must be a number > 0 (s)')
    columns = {key: _driver_column(points, key, source) for key in DRIVER_KEYS}
    return Scenario(duration=float(duration), times=tuple(times),
                    topic=THROTTLE if kind == 'throttle' else TORQUE, values=tuple(values),
                    interpolation=interpolation,
                    parameters=_parameters(document.get('parameters'), source), **columns)


def _driver_column(points, key, source):
    """Return the clutch or gear column of the points (every point has it, or none)."""
    having = [key in p for p in points]
    if not any(having):
        return ()
    if not all(having):
        raise ParameterError(f'{source}: {key} is in some points only: give it in every '
                             'point or in none')
    values = []
    for p in points:
        v = number(p[key])
        if key == 'clutch' and (isinstance(v, bool) or not isinstance(v, (int, float))
                                or not 0.0 <= v <= 1.0):
            raise ParameterError(f'{source}: clutch = {v!r} is not allowed: an engagement '
                                 'from 0 (pedal down) to 1 (pedal up)')
        if key == 'gear' and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            raise ParameterError(f'{source}: gear = {v!r} is not allowed: a whole number, '
                                 '0 (neutral) or a gear of the gearbox')
        values.append(float(v) if key == 'clutch' else int(v))
    return tuple(values)


def _parameters(tree, source):
    if tree is None:
        return {}
    if not isinstance(tree, dict):
        raise ParameterError(f'{source}: parameters is a mapping of node parameters, '
                             'e.g. {absorber: {inertia: 0.006}}')
    return flatten(tree)


def load(path):
    """Read a scenario YAML file."""
    return parse(yamlfile.load(path, 'scenario (YAML)'), source=str(path))

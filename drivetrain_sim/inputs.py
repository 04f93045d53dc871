"""
Which mean engine torque Mg applies: engine/torque, engine/throttle or the parameter.

Rule: the most recent fresh input wins. An input is fresh while it is younger
than the timeout. When no input is fresh:

- if none ever arrived, Mg is the `engine.mean_torque` parameter (the node
  runs open-loop from its parameters, as the paper's free-running case);
- if inputs were arriving and stopped, the safe value applies: zero mean
  torque and zero throttle, reported as stale until an input returns.

Times are in seconds of whatever clock the caller uses (the steady clock in
real time, simulation time in lockstep), so lockstep stays deterministic.
"""

from dataclasses import dataclass
import math

from .loads import check_throttle
from .model import ParameterError

#: Largest |torque| accepted on engine/torque, N·m: above any car engine's
#: torque at the propeller shaft, below anything that would only be a fault.
TORQUE_LIMIT = 1e4

TORQUE, THROTTLE, PARAMETER, STALE = 'engine/torque', 'engine/throttle', 'parameter', 'stale'


def check_torque(value):
    """Refuse a torque that is not finite or beyond ±TORQUE_LIMIT."""
    if not (isinstance(value, (int, float)) and math.isfinite(value)
            and abs(value) <= TORQUE_LIMIT):
        raise ParameterError(f'torque = {value!r} N·m is not allowed: it must be a finite '
                             f'number in [{-TORQUE_LIMIT:g}, {TORQUE_LIMIT:g}] N·m')
    return float(value)


@dataclass
class _Latest:
    value: float = None
    time: float = None


class InputArbiter:
    """The latest torque and throttle inputs, their freshness, and the counts."""

    def __init__(self, timeout):
        """Treat inputs older than timeout (s) as stale."""
        self.timeout = float(timeout)
        self._torque = _Latest()
        self._throttle = _Latest()
        self.received = 0
        self.refused = 0
        self.stale_events = 0
        self.stale = False
        self.last_refusal = ''

    def offer(self, topic, value, now):
        """Take a value from engine/torque or engine/throttle; raise ParameterError if bad."""
        try:
            if topic == TORQUE:
                latest, value = self._torque, check_torque(value)
            elif topic == THROTTLE:
                latest, value = self._throttle, check_throttle(value)
            else:
                raise ValueError(f'unknown input {topic!r}')
        except ParameterError as error:
            self.refused += 1
            self.last_refusal = str(error)
            raise
        latest.value, latest.time = value, float(now)
        self.received += 1

    def source(self, now):
        """Which input applies now: TORQUE, THROTTLE, PARAMETER or STALE."""
        fresh = [(latest.time, name) for name, latest in
                 ((TORQUE, self._torque), (THROTTLE, self._throttle))
                 if latest.time is not None and now - latest.time <= self.timeout]
        if fresh:
            return max(fresh)[1]
        if self._torque.time is None and self._throttle.time is None:
            return PARAMETER
        return STALE

    def mean_torque(self, now, shaft_speed, engine_map, parameter_torque):
        """
        Return (Mg in N·m, source, changed) where changed flags a stale transition.

        With engine_map None, a throttle's Mg is not looked up (None): the
        caller reads the map itself, at every physics step.
        """
        source = self.source(now)
        was_stale, self.stale = self.stale, source == STALE
        if self.stale and not was_stale:
            self.stale_events += 1
        if source == TORQUE:
            torque = self._torque.value
        elif source == THROTTLE:
            torque = (None if engine_map is None
                      else engine_map.mean_torque(self._throttle.value, shaft_speed))
        elif source == PARAMETER:
            torque = parameter_torque
        else:
            torque = 0.0
        return torque, source, was_stale != self.stale

    def age(self, now):
        """Seconds since the newest input, or None if none arrived."""
        times = [t for t in (self._torque.time, self._throttle.time) if t is not None]
        return now - max(times) if times else None

    @property
    def throttle(self):
        """Return the last accepted throttle, 0..1, or None."""
        return self._throttle.value

    @property
    def torque(self):
        """Return the last accepted engine/torque, N·m, or None."""
        return self._torque.value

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
In lockstep an input's age is the simulated time the model ran since it
arrived: where the clock moves without the model running (a jump, a clock
gone back), the caller shifts the inputs' times with it (shift()).
"""

from dataclasses import dataclass
import math

import numpy as np

from .loads import check_throttle
from .model import ParameterError

#: Largest |torque| accepted on engine/torque, N·m: above any car engine's
#: torque at the propeller shaft, below anything that would only be a fault.
TORQUE_LIMIT = 1e4

TORQUE, THROTTLE, PARAMETER, STALE = 'engine/torque', 'engine/throttle', 'parameter', 'stale'


def check_torque(value: float) -> float:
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
        self.stale_ticks = np.zeros(0, dtype=bool)
        self.schedule_sources = np.zeros(0, dtype=object)
        self.schedule_arrivals = np.zeros(0)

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

    def source(self, now: float) -> str:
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

    def schedule(self, ticks, cutoffs, times, topics, values, parameter_torque):
        """
        Choose the source of Mg at many ticks at once, as offer() and mean_torque() one by one.

        ticks: tick times (n,); cutoffs: each tick takes the inputs stamped
        before its cutoff (n,); times, topics, values: the inputs (arrays) in
        time order, all before the last cutoff. Returns (throttle (n,), NaN where no
        throttle applies; torque (n,), the constant Mg where one does;
        accepted (len(inputs),) bool; the refusal reasons), and leaves the
        arbiter as offering each input and calling mean_torque(t) at each tick
        would have left it (latest values, counts, stale state). The offline
        driver's bulk path; test/files/test_scenario.py holds the bulk driver to the tick loop.
        """
        ticks = np.asarray(ticks, dtype=float)
        cutoffs = np.asarray(cutoffs, dtype=float)
        before = (_Latest(self._torque.value, self._torque.time),
                  _Latest(self._throttle.value, self._throttle.time))
        accepted, reasons, taken = self._offer_all(times, topics, values)
        columns = {}
        for name, prior in ((TORQUE, before[0]), (THROTTLE, before[1])):
            times, values = taken[name]
            count = np.searchsorted(times, cutoffs, side='left')
            new = count > 0
            last = np.maximum(count - 1, 0)
            before_time = np.nan if prior.time is None else prior.time
            before_value = np.nan if prior.value is None else prior.value
            when = np.where(new, times[last] if times.size else np.nan, before_time)
            value = np.where(new, values[last] if values.size else np.nan, before_value)
            has = new | (prior.time is not None)
            fresh = has & (ticks - when <= self.timeout)
            columns[name] = (when, value, has, fresh)
        t_when, t_value, t_has, t_fresh = columns[TORQUE]
        h_when, h_value, h_has, h_fresh = columns[THROTTLE]
        # max((time, name)): on equal times 'engine/torque' > 'engine/throttle'.
        torque_wins = t_fresh & (~h_fresh | (t_when >= h_when))
        throttle_wins = h_fresh & ~torque_wins
        none = ~t_fresh & ~h_fresh
        parameter = none & ~t_has & ~h_has
        stale = none & ~parameter
        throttle = np.where(throttle_wins, h_value, np.nan)
        torque = np.where(torque_wins, t_value, np.where(parameter, parameter_torque, 0.0))
        # Which ticks were stale: with an idle governor they run on a pedal of 0.
        self.stale_ticks = stale
        # Each tick's source and the arrival of the newest input (its age's origin).
        self.schedule_sources = np.where(torque_wins, TORQUE, np.where(
            throttle_wins, THROTTLE, np.where(parameter, PARAMETER, STALE))).astype(object)
        self.schedule_arrivals = np.where(parameter, np.nan, np.fmax(
            np.where(t_has, t_when, np.nan), np.where(h_has, h_when, np.nan)))
        if len(stale):
            previous = np.concatenate([[self.stale], stale[:-1]])
            self.stale_events += int(np.count_nonzero(stale & ~previous))
            self.stale = bool(stale[-1])
        return throttle, torque, accepted, reasons

    def _offer_all(self, times, topics, objects):
        """
        offer() each input in turn, checked at once where they are all numbers.

        Returns (accepted flags, reasons, {topic: (times, values) accepted}).
        """
        times = np.asarray(times, dtype=float)
        topics = np.asarray(topics, dtype=object)
        unknown = set(topics.tolist()) - {TORQUE, THROTTLE}
        if unknown:
            raise ValueError(f'unknown input {sorted(unknown)[0]!r}')
        is_torque = topics == TORQUE
        objects = np.asarray(objects)
        try:
            values = np.asarray(objects).astype(float)
            if objects.dtype == object and not all(
                    isinstance(v, (int, float)) for v in objects.tolist()):
                raise TypeError
        except (TypeError, ValueError):
            values = None
        if values is None:
            accepted = np.zeros(len(times), dtype=bool)
            for k in range(len(times)):
                try:
                    self.offer(topics[k], objects[k], float(times[k]))
                    accepted[k] = True
                except ParameterError:
                    pass
            values = np.array([float(objects[k]) if accepted[k] else np.nan
                               for k in range(len(times))])
            self.received -= int(accepted.sum())      # counted again below
            self.refused -= int((~accepted).sum())
        else:
            with np.errstate(invalid='ignore'):
                finite = np.isfinite(values)
                accepted = finite & np.where(is_torque, np.abs(values) <= TORQUE_LIMIT,
                                             (values >= 0.0) & (values <= 1.0))
        reasons = [''] * len(times)
        for k in np.flatnonzero(~accepted):
            value = objects[k].item() if hasattr(objects[k], 'item') else objects[k]
            try:
                (check_torque if is_torque[k] else check_throttle)(value)
            except ParameterError as error:
                reasons[k] = str(error)
                self.last_refusal = reasons[k]
        self.received += int(accepted.sum())
        self.refused += int((~accepted).sum())
        taken = {}
        for name, mask in ((TORQUE, is_torque & accepted), (THROTTLE, ~is_torque & accepted)):
            taken[name] = (times[mask], values[mask])
            if mask.any():
                latest = self._torque if name == TORQUE else self._throttle
                latest.value, latest.time = float(values[mask][-1]), float(times[mask][-1])
        return accepted, reasons, taken

    def shift(self, seconds: float) -> None:
        """Move the inputs' arrival times by `seconds`: time the model did not run ages none."""
        for latest in (self._torque, self._throttle):
            if latest.time is not None:
                latest.time += float(seconds)

    def age(self, now: float) -> float | None:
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

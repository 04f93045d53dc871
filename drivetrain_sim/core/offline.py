"""
The node's cycle, driven offline: ticks, inputs and parameter changes in time order.

The node takes an input or a parameter change at the simulation time it
arrives (under its lock, between cycles) and applies it from the next cycle
on. Replaying the same events with the same rule through the same Runtime
reproduces the node: an event stamped t applies to the first tick after t.

The ticks between two parameter changes run in one call of the compiled
kernel (Simulator.drive): the inputs of each tick are arbitrated first, as
the node's cycle does, into a torque source a tick, then the physics runs
them all; the sink takes the inputs and the outputs in bulk. The numbers
are those of a cycle-by-cycle loop, bit for bit (test/files/test_scenario.py).
No ROS imports.
"""

from dataclasses import dataclass, fields
import math

import numpy as np

from .model import ParameterError
from .simulator import Outputs

INPUT, PARAMETERS = 'input', 'parameters'


@dataclass(frozen=True)
class Event:
    """An input (topic, value) or a parameter change (value: dict) at time s."""

    time: float
    kind: str
    topic: str
    value: object


@dataclass(frozen=True)
class Inputs:
    """Many inputs of one topic: times (s) and values as arrays (a scenario, a recording)."""

    topic: str
    times: np.ndarray
    values: np.ndarray
    kind: str = 'inputs'

    def events(self):
        """Return the same inputs as Events, one each."""
        return [Event(t, INPUT, self.topic, v)
                for t, v in zip(np.asarray(self.times).tolist(),
                                np.asarray(self.values).tolist())]


@dataclass(frozen=True)
class Tick:
    """One tick's outputs, as runtime.Cycle gives them (Outputs of plain floats)."""

    outputs: Outputs


class Sink:
    """Where drive() reports; subclasses write files or collect arrays."""

    def on_event(self, event, accepted, reason):
        """Take an event as applied (accepted) or refused (with the reason)."""

    def on_output(self, time, cycle):
        """Take one tick's outputs (cycle.outputs) at simulation time `time`, s."""

    def on_events(self, events):
        """Take [(event, accepted, reason)] in time order; by default one on_event each."""
        for event, accepted, reason in events:
            self.on_event(event, accepted, reason)

    def on_inputs(self, topic, times, values, accepted, reasons):
        """Take many inputs of one topic (arrays) in time order; by default as on_events."""
        self.on_events([(Event(t, INPUT, topic, v), a, r) for t, v, a, r in zip(
            times.tolist(), values.tolist(), accepted.tolist(), reasons)])

    def on_inputs_in_effect(self, ticks, sources, torque, throttle, ages):
        """
        Take what drives the ticks that follow (arrays over `ticks`): by default nothing.

        sources: each tick's core.inputs source; torque: its constant Mg, N·m
        (NaN where a throttle applies); throttle: the pedal (NaN where none);
        ages: s since the newest input arrived (NaN before any).
        """

    def on_outputs(self, times, outputs):
        """Take the outputs of many ticks (Outputs of arrays); by default one on_output each."""
        names = [f.name for f in fields(Outputs)]
        for r, time in enumerate(times):
            row = Outputs(**{name: float(getattr(outputs, name)[r]) for name in names})
            self.on_output(float(time), Tick(row))


def scenario_inputs(scenario, period):
    """Scenario inputs as one Inputs block, one a period, each just before the tick it drives."""
    times = np.array([k * period for k in range(round(scenario.duration / period))])
    return Inputs(scenario.topic, times, scenario.values_at(times))


def ticks_of(duration: float, period: float) -> list[float]:
    """Tick times period, 2·period, … up to duration, s."""
    return [k * period for k in range(1, round(duration / period) + 1)]


def _drivers(runtime, topics):
    """
    Return (mask of the engine inputs, mask of the driver inputs or None) among topics.

    None where the runtime takes no driver inputs (the paper's car, a chain
    without a clutch or a gearbox): every input is the engine's then.
    """
    taken = runtime.driver.topics() if hasattr(runtime, 'driver_schedule') else ()
    if not taken:
        return np.ones(len(topics), dtype=bool), None
    driver = np.isin(topics.astype(str), list(taken)) if len(topics) else \
        np.zeros(0, dtype=bool)
    return ~driver, driver


def _merged(engine, accepted, reasons, taken, why):
    """Return the accepted flags and reasons of all inputs from the engine's and the driver's."""
    flags = np.empty(len(engine), dtype=bool)
    flags[engine], flags[~engine] = accepted, taken
    parts, words = iter(reasons), iter(why)
    return flags, [next(parts) if e else next(words) for e in engine.tolist()]


def _run(runtime, times, steps, throttle, torque, sink, columns=None):
    """
    Run ticks through the kernel; a non-finite tick is reset (Runtime.drive) and skipped.

    columns: the driver's clutch and gear of each tick ({} or None: none).
    """
    columns = {k: v for k, v in (columns or {}).items() if v is not None}
    start = 0
    while start < len(times):
        out, done, _ = runtime.drive(steps[start:], throttle[start:], torque[start:],
                                     **{k: v[start:] for k, v in columns.items()})
        if len(out.time):
            sink.on_outputs(times[start:start + len(out.time)], out)
        start += done


def _steps(runtime, ticks):
    """
    Physics steps before each tick: Runtime.steps_until at the time the steps before reach.

    Guessed at once (the steps to each tick from the start, never going back),
    then checked with the loop's own formula at every tick; where the guess
    and the formula disagree (a tick within rounding of a step), the loop.
    """
    sim, h = runtime.sim, runtime.step
    origin, done = sim._time_origin, sim._steps
    reached = np.maximum.accumulate(np.maximum(
        np.floor((ticks - origin) / h + 1e-6).astype(np.int64), done))
    before = np.concatenate([[done], reached[:-1]])
    formula = np.maximum(0, np.floor((ticks - (origin + before * h)) / h + 1e-6)).astype(np.int64)
    if np.array_equal(formula, reached - before):
        return formula
    steps = np.empty(len(ticks), dtype=np.int64)
    for k, t in enumerate(ticks.tolist()):
        n = max(0, math.floor((t - (origin + done * h)) / h + 1e-6))
        steps[k] = n
        done += n
    return steps


#: Ticks run in one call at most (the progress bar moves between calls).
_SEGMENT = 10_000


def _flatten(events):
    """
    Sort events into inputs (arrays: time, topic, value) and parameter changes [(time, Event)].

    Inputs blocks stay arrays; single input Events join them. Equal times keep
    their order (a stable sort), as sorted(events) did.
    """
    times, topics, values, changes, order = [], [], [], [], []
    rank = 0
    for event in events:
        if event.kind == 'inputs':
            n = len(event.times)
            times.append(np.asarray(event.times, dtype=float))
            topics.append(np.full(n, event.topic, dtype=object))
            values.append(np.asarray(event.values))
            order.append(rank + np.arange(n))
            rank += n
        elif event.kind == INPUT:
            times.append(np.array([event.time], dtype=float))
            topics.append(np.array([event.topic], dtype=object))
            numeric = isinstance(event.value, (int, float)) and not isinstance(event.value, bool)
            values.append(np.array([event.value], dtype=float if numeric else object))
            order.append(np.array([rank]))
            rank += 1
        else:
            changes.append((event.time, rank, event))
            rank += 1
    if times:
        times, topics, order = np.concatenate(times), np.concatenate(topics), np.concatenate(order)
        numeric = all(v.dtype.kind in 'fi' for v in values)
        values = np.concatenate([v.astype(float if numeric else object) for v in values])
        sort = np.lexsort((order, times))
        times, topics, values, order = times[sort], topics[sort], values[sort], order[sort]
    else:
        times, topics, values, order = (np.empty(0), np.empty(0, dtype=object),
                                        np.empty(0, dtype=object), np.empty(0, dtype=int))
    changes.sort(key=lambda c: (c[0], c[1]))
    return times, topics, values, order, changes


def _report(sink, times, topics, values, accepted, reasons):
    """Hand a run of inputs to the sink, a block per topic (in time order within each)."""
    for topic in dict.fromkeys(topics.tolist()):
        mask = topics == topic
        sink.on_inputs(topic, times[mask], values[mask], accepted[mask],
                       [r for r, m in zip(reasons, mask) if m])


def drive(runtime, ticks, events, sink, progress=None):
    """
    Advance runtime to each tick, applying first every event stamped before it.

    events: Events and Inputs blocks. Returns the counts (applied, refused).
    `progress(done, total)` is called now and then for a progress bar.
    Between two parameter changes the inputs are arbitrated for all ticks at
    once (InputArbiter.schedule) and the ticks run in one kernel call: the
    numbers of a loop over the ticks, bit for bit.
    """
    in_times, in_topics, in_values, in_order, changes = _flatten(events)
    ticks = np.asarray(ticks, dtype=float)
    total = len(ticks)
    half = 0.5 * runtime.step
    applied = refused = 0
    j = k = c = 0                 # next input, next tick, next parameter change
    while k < total:
        # The next parameter change, and the first tick it applies before.
        if c < len(changes):
            m = max(k, int(np.searchsorted(ticks - half, changes[c][0], side='right')))
            # Inputs stamped with it, or listed before it at the same time, come first.
            end = j + int(np.searchsorted(in_times[j:], changes[c][0], side='left'))
            while end < len(in_times) and in_times[end] == changes[c][0] \
                    and in_order[end] < changes[c][1]:
                end += 1
        else:
            m, end = total, len(in_times)
        m = min(m, k + _SEGMENT)
        if m > k:
            cutoffs = ticks[k:m] - half
            q = j + int(np.searchsorted(in_times[j:end], cutoffs[-1], side='left'))
            engine, driver = _drivers(runtime, in_topics[j:q])
            throttle, torque, accepted, reasons = runtime.inputs.schedule(
                ticks[k:m], cutoffs, in_times[j:q][engine], in_topics[j:q][engine],
                in_values[j:q][engine], runtime.values['engine.mean_torque'])
            columns = {}
            if driver is not None:
                # A chain's clutch and gear inputs: the node's rule tick by tick.
                columns, taken, why = runtime.driver_schedule(
                    ticks[k:m], cutoffs, in_times[j:q][driver], in_topics[j:q][driver],
                    in_values[j:q][driver])
                accepted, reasons = _merged(engine, accepted, reasons, taken, why)
            throttle = runtime.governed(throttle, runtime.inputs.stale_ticks)
            arbiter = runtime.inputs
            sink.on_inputs_in_effect(ticks[k:m], arbiter.schedule_sources, torque, throttle,
                                     ticks[k:m] - arbiter.schedule_arrivals)
            applied += int(accepted.sum())
            refused += int((~accepted).sum())
            _report(sink, in_times[j:q], in_topics[j:q], in_values[j:q], accepted, reasons)
            _run(runtime, ticks[k:m], _steps(runtime, ticks[k:m]), throttle, torque, sink,
                 columns)
            j, k = q, m
            if progress is not None:
                progress(k, total)
            continue
        # Before tick k: the inputs stamped before the change, then the change itself.
        for index in range(j, end):
            topic, value, time = in_topics[index], in_values[index], float(in_times[index])
            # A plain number, so a refusal names it as written (3.0, not np.float64(3.0)).
            value = value.item() if isinstance(value, np.generic) else value
            try:
                runtime.offer(topic, value, time)
                ok, reason = True, ''
            except ParameterError as error:
                ok, reason = False, str(error)
            applied, refused = applied + ok, refused + (not ok)
            _report(sink, in_times[index:index + 1], in_topics[index:index + 1],
                    in_values[index:index + 1], np.array([ok]), [reason])
        j = end
        event = changes[c][2]
        c += 1
        try:
            runtime.apply(event.value)
        except ParameterError as error:
            refused += 1
            sink.on_events([(event, False, str(error))])
            continue
        applied += 1
        sink.on_events([(event, True, '')])
    return applied, refused

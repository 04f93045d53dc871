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
are those of a cycle-by-cycle loop, bit for bit (test/test_scenario.py).
No ROS imports.
"""

from dataclasses import dataclass, fields
import math

import numpy as np

from .inputs import THROTTLE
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

    def on_outputs(self, times, outputs):
        """Take the outputs of many ticks (Outputs of arrays); by default one on_output each."""
        names = [f.name for f in fields(Outputs)]
        for r, time in enumerate(times):
            row = Outputs(**{name: float(getattr(outputs, name)[r]) for name in names})
            self.on_output(float(time), Tick(row))


def scenario_events(scenario, period):
    """Scenario inputs as events, one a period, each just before the tick it drives."""
    count = round(scenario.duration / period)
    return [Event(k * period, INPUT, scenario.topic, scenario.value_at(k * period))
            for k in range(count)]


def ticks_of(duration, period):
    """Tick times period, 2·period, … up to duration, s."""
    return [k * period for k in range(1, round(duration / period) + 1)]


class _Plan:
    """The ticks of one stretch without parameter changes: steps and torque source each."""

    def __init__(self):
        self.times, self.steps, self.throttle, self.torque = [], [], [], []

    def add(self, time, steps, throttle, torque):
        self.times.append(time)
        self.steps.append(steps)
        self.throttle.append(throttle)
        self.torque.append(torque)


def _run(runtime, plan, sink):
    """Run a plan's ticks through the kernel; reset after a non-finite tick, as the node."""
    sim = runtime.sim
    start = 0
    while start < len(plan.times):
        out, done = sim.drive(plan.steps[start:], plan.throttle[start:], plan.torque[start:],
                              runtime.components.engine_map)
        good = done if sim.is_finite() else done - 1
        if good:
            sink.on_outputs(np.asarray(plan.times[start:start + good]), _rows(out, good))
        if good < done:
            runtime.faults += 1
            runtime.reset()
        start += done


def _rows(out, count):
    if len(out.time) == count:
        return out
    return Outputs(**{f.name: getattr(out, f.name)[:count] for f in fields(Outputs)})


def drive(runtime, ticks, events, sink, progress=None):
    """
    Advance runtime to each tick, applying first every event stamped before it.

    Returns the counts (applied, refused). `progress(done, total)` is called
    now and then for a progress bar.
    """
    events = sorted(events, key=lambda e: e.time)
    applied = refused = 0
    j = 0
    total = len(ticks)
    half = 0.5 * runtime.step
    inputs = runtime.inputs
    reported = []
    plan = _Plan()
    planned = 0                   # steps planned beyond the simulator's present step
    k = 0
    while k < total:
        t = ticks[k]
        if j < len(events) and events[j].time < t - half and events[j].kind != INPUT:
            # A parameter change: the physics must first reach the ticks before it.
            sink.on_events(reported)
            reported = []
            _run(runtime, plan, sink)
            plan, planned = _Plan(), 0
            event = events[j]
            j += 1
            try:
                runtime.apply(event.value)
            except ParameterError as error:
                refused += 1
                sink.on_events([(event, False, str(error))])
                continue
            applied += 1
            sink.on_events([(event, True, '')])
            continue
        while j < len(events) and events[j].time < t - half and events[j].kind == INPUT:
            event = events[j]
            j += 1
            try:
                runtime.offer(event.topic, event.value, event.time)
            except ParameterError as error:
                refused += 1
                reported.append((event, False, str(error)))
                continue
            applied += 1
            reported.append((event, True, ''))
        if j < len(events) and events[j].time < t - half:
            continue                  # a parameter change comes next, before this tick
        # The tick: Runtime.advance's choice of torque, and steps_until at the planned time.
        torque, source, _ = inputs.mean_torque(t, None, None, runtime.values['engine.mean_torque'])
        sim = runtime.sim
        now = sim._time_origin + (sim._steps + planned) * sim.h     # Simulator.time then
        steps = max(0, math.floor((t - now) / runtime.step + 1e-6))
        if source == THROTTLE:
            plan.add(t, steps, inputs.throttle, 0.0)
        else:
            plan.add(t, steps, math.nan, torque)
        planned += steps
        k += 1
        if progress is not None and (k % 1000 == 0 or k == total):
            sink.on_events(reported)
            reported = []
            _run(runtime, plan, sink)
            plan, planned = _Plan(), 0
            progress(k, total)
    sink.on_events(reported)
    _run(runtime, plan, sink)
    return applied, refused

"""
The node's cycle, driven offline: ticks, inputs and parameter changes in time order.

The node takes an input or a parameter change at the simulation time it
arrives (under its lock, between cycles) and applies it from the next cycle
on. Replaying the same events with the same rule through the same Runtime
reproduces the node: an event stamped t applies to the first tick after t.
No ROS imports.
"""

from dataclasses import dataclass

from .model import ParameterError

INPUT, PARAMETERS = 'input', 'parameters'


@dataclass(frozen=True)
class Event:
    """An input (topic, value) or a parameter change (value: dict) at time s."""

    time: float
    kind: str
    topic: str
    value: object


class Sink:
    """Where drive() reports; subclasses write files or collect arrays."""

    def on_event(self, event, accepted, reason):
        """Take an event as applied (accepted) or refused (with the reason)."""

    def on_output(self, time, cycle):
        """Take one tick's runtime.Cycle at simulation time `time`, s."""


def scenario_events(scenario, period):
    """Scenario inputs as events, one a period, each just before the tick it drives."""
    count = round(scenario.duration / period)
    return [Event(k * period, INPUT, scenario.topic, scenario.value_at(k * period))
            for k in range(count)]


def ticks_of(duration, period):
    """Tick times period, 2·period, … up to duration, s."""
    return [k * period for k in range(1, round(duration / period) + 1)]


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
    for k, t in enumerate(ticks):
        while j < len(events) and events[j].time < t - 0.5 * runtime.step:
            event = events[j]
            j += 1
            try:
                if event.kind == INPUT:
                    runtime.offer(event.topic, event.value, event.time)
                else:
                    runtime.apply(event.value)
            except ParameterError as error:
                refused += 1
                sink.on_event(event, False, str(error))
                continue
            applied += 1
            sink.on_event(event, True, '')
        cycle = runtime.advance(runtime.steps_until(t), t)
        sink.on_output(t, cycle)
        if progress is not None and (k % 1000 == 0 or k == total - 1):
            progress(k + 1, total)
    return applied, refused

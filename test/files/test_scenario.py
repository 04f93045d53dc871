"""Scenario files and the offline event loop that replays the node's cycle."""

from pathlib import Path

import numpy as np
import pytest

from drivetrain_sim.core.inputs import THROTTLE
from drivetrain_sim.core.loads import EngineMap
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.core.offline import drive, Event, INPUT, Inputs, PARAMETERS, \
    scenario_inputs, Sink, ticks_of
from drivetrain_sim.core.runtime import Runtime
from drivetrain_sim.files.scenario import load, parse

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def test_example_scenario_reads_and_interpolates():
    """config/scenario_runup_paper.yaml: a 20-s ramp 0.3 → 0.8, 0.55 halfway, held at the ends."""
    s = load(CONFIG / 'scenario_runup_paper.yaml')
    assert s.duration == 20.0 and s.topic == THROTTLE
    assert s.value_at(10.0) == pytest.approx(0.55, rel=1e-12)
    assert s.value_at(-1.0) == 0.3 and s.value_at(99.0) == 0.8
    assert s.parameters == {'absorber.enabled': True}


def test_step_interpolation_holds_each_point():
    """interpolation: step holds a point until the next one."""
    s = parse({'interpolation': 'step', 'points': [{'time': 0, 'torque': 10},
                                                   {'time': 1, 'torque': 30}]})
    assert s.value_at(0.999) == 10.0 and s.value_at(1.0) == 30.0 and s.duration == 1.0


@pytest.mark.parametrize('document, words', [
    ({'points': []}, 'no points'),
    ({'points': [{'time': 0, 'throttle': 7}]}, 'throttle = 7'),
    ({'points': [{'time': 0, 'throttle': 0.1}, {'time': 1, 'torque': 5}]}, 'one of'),
    ({'points': [{'time': 2, 'throttle': 0.1}, {'time': 1, 'throttle': 0.2}]}, 'in order'),
    ({'duration': -1, 'points': [{'time': 0, 'throttle': 0.1}]}, 'duration'),
    ({'interpolation': 'cubic', 'points': [{'time': 0, 'throttle': 0.1}]}, 'interpolation'),
    ({'point': [{'time': 0, 'throttle': 0.1}]},
     r"unknown scenario key 'point' \(did you mean points\?\)"),
])
def test_bad_scenarios_are_refused_with_the_reason(document, words):
    """Each malformed scenario is refused, the message says what is wrong."""
    with pytest.raises(ParameterError, match=words):
        parse(document)


class Keep(Sink):
    """Collect what drive() reports."""

    def __init__(self):
        """Start empty."""
        self.outputs, self.refused = [], []

    def on_event(self, event, accepted, reason):
        """Keep the refusals."""
        if not accepted:
            self.refused.append(reason)

    def on_output(self, time, cycle):
        """Keep the shaft torque."""
        self.outputs.append((time, float(cycle.outputs.shaft_torque)))


def test_drive_equals_the_runtime_stepped_by_hand():
    """Events apply from the first tick after their time: the same numbers as a manual loop."""
    period = 1e-3
    events = [Event(0.0, INPUT, THROTTLE, 0.4), Event(0.0495, INPUT, THROTTLE, 0.9),
              Event(0.08, PARAMETERS, '', {'absorber.inertia': 0.006}),
              Event(0.09, INPUT, THROTTLE, 7.0)]
    sink = Keep()
    applied, refused = drive(Runtime(), ticks_of(0.12, period), events, sink)
    assert (applied, refused) == (3, 1) and 'throttle = 7' in sink.refused[0]
    rt = Runtime()
    manual = []
    for k in range(1, 121):
        if k == 1:
            rt.offer(THROTTLE, 0.4, 0.0)
        if k == 50:
            rt.offer(THROTTLE, 0.9, 0.0495)
        if k == 81:
            rt.apply({'absorber.inertia': 0.006})
        manual.append(float(rt.cycle(k * period).outputs.shaft_torque))
    assert [v for _, v in sink.outputs] == manual
    assert np.allclose([t for t, _ in sink.outputs], np.arange(1, 121) * period)


def test_scenario_events_precede_the_tick_they_drive():
    """One input a period, stamped a period before the tick, with the scenario's value."""
    s = parse({'duration': 0.01, 'points': [{'time': 0, 'throttle': 0.2},
                                            {'time': 0.01, 'throttle': 0.3}]})
    events = scenario_inputs(s, 1e-3).events()
    assert len(events) == 10 and events[0].time == 0.0
    assert events[5].value == pytest.approx(0.25, rel=1e-12)


@pytest.mark.parametrize('seed', range(4))
def test_bulk_drive_equals_the_tick_by_tick_loop_on_random_inputs(seed):
    """
    Random inputs: the bulk driver gives the tick loop's numbers and input state.

    Torque and throttle inputs at random times (ties, gaps longer than the
    timeout, refused values, parameter changes): offline.drive, which
    arbitrates a segment's ticks at once, gives the loop's numbers bit for
    bit, and leaves the inputs as the loop does.
    """
    rng = np.random.default_rng(seed)
    period = 1e-3
    ticks = ticks_of(0.6, period)
    events = []
    t = 0.0
    while t < 0.6:
        t += float(rng.choice([0.0, rng.uniform(0.0, 0.004), rng.uniform(0.03, 0.08)]))
        if rng.random() < 0.5:
            value = float(rng.choice([rng.uniform(0.0, 1.0), 1.5, float('nan')],
                                     p=[0.8, 0.1, 0.1]))
            events.append(Event(t, INPUT, THROTTLE, value))
        else:
            events.append(Event(t, INPUT, 'engine/torque', float(rng.uniform(-50.0, 250.0))))
    events.append(Event(0.2, PARAMETERS, '', {'input_timeout': 0.02}))
    events.append(Event(0.41, PARAMETERS, '',
                        {'engine.mean_torque': 90.0, 'absorber.inertia': 0.0062}))
    sink = Keep()
    bulk = Runtime({'input_timeout': 0.05})
    applied, refused = drive(bulk, ticks, events, sink)
    loop = Runtime({'input_timeout': 0.05})
    manual, j, counts = [], 0, [0, 0]
    ordered = sorted(events, key=lambda e: e.time)
    for tick in ticks:
        while j < len(ordered) and ordered[j].time < tick - 0.5 * loop.step:
            e = ordered[j]
            j += 1
            try:
                loop.offer(e.topic, e.value, e.time) if e.kind == INPUT else loop.apply(e.value)
                counts[0] += 1
            except ParameterError:
                counts[1] += 1
        manual.append(float(loop.advance(loop.steps_until(tick), tick).outputs.shaft_torque))
    assert (applied, refused) == tuple(counts) and refused > 0
    assert [v for _, v in sink.outputs] == manual
    a, b = bulk.inputs, loop.inputs
    assert (a.received, a.refused, a.stale_events, a.stale, a.last_refusal) == \
        (b.received, b.refused, b.stale_events, b.stale, b.last_refusal)
    assert b.stale_events > 0
    assert (a.torque, a.throttle, a.age(0.6)) == (b.torque, b.throttle, b.age(0.6))


def test_ticks_within_rounding_of_a_step_take_the_steps_the_node_takes():
    """
    A recording's clock stamped 1e-6 of a step short of its steps: the node's step counts.

    The node runs steps_until(tick) at each tick, a floor with a tolerance of
    1e-6 step; at such stamps the rounding of (tick − now)/h decides, and the
    offline drive must take the same steps, tick after tick (the times and
    the numbers of that loop, bit for bit), not a count from the start.
    """
    period, h = 1e-3, 5e-4
    ticks = [(2 * k - 1e-6) * h for k in range(1, 301)]
    events = [Event(0.0, INPUT, THROTTLE, 0.6), Event(0.07, INPUT, THROTTLE, 0.2)]
    rows = []

    class Times(Sink):
        """Keep each tick's time and shaft torque."""

        def on_output(self, time, cycle):
            """Keep one tick."""
            rows.append((cycle.outputs.time, float(cycle.outputs.shaft_torque)))

    bulk = Runtime({'timing.step': h, 'publish_rate': 1.0 / period})
    drive(bulk, ticks, events, Times())
    loop = Runtime({'timing.step': h, 'publish_rate': 1.0 / period})
    manual, counts, waiting = [], [], list(events)
    for tick in ticks:
        while waiting and waiting[0].time < tick - 0.5 * h:
            e = waiting.pop(0)
            loop.offer(e.topic, e.value, e.time)
        counts.append(loop.steps_until(tick))
        out = loop.advance(counts[-1], tick).outputs
        manual.append((out.time, float(out.shaft_torque)))
    # Some ticks get one step, the next three (the rounding of the tick's stamp decides);
    # the last, at 600 − 1e-6 steps, is at step 600 within the tolerance.
    assert set(counts) == {1, 2, 3} and sum(counts) == 600
    assert rows == manual


def test_of_two_input_blocks_stamped_alike_the_one_listed_last_wins_at_every_time():
    """
    Two throttle blocks with the same five stamps: the later-listed pedal is the latest each time.

    Equal times keep the order they are listed in, so every tick runs on
    0.7, not 0.2: Mg = 0.7·T_full(|φ1'|) worked out from the table here.
    """
    times = np.arange(5) * 0.01
    first, second = (Inputs(THROTTLE, times, np.full(5, pedal)) for pedal in (0.2, 0.7))
    rows = []

    class Engine(Sink):
        """Keep each tick's engine speed and torque."""

        def on_output(self, time, cycle):
            """Keep one tick."""
            rows.append((cycle.outputs.engine_speed, cycle.outputs.engine_torque))

    runtime = Runtime({'excitation.amplitude': 0.0})     # engine_torque: Mg alone
    assert drive(runtime, ticks_of(0.06, 1e-3), [first, second], Engine()) == (10, 0)
    speed, torque = np.array(rows).T
    table = EngineMap()
    full = np.interp(np.abs(speed) * 60.0 / (2.0 * np.pi), table.speeds_rpm, table.torques)
    assert len(rows) == 60
    np.testing.assert_allclose(torque, 0.7 * full, rtol=1e-12)


def test_inputs_stamped_with_a_parameter_change_apply_before_it_counted_and_reported():
    """An accepted and a refused input at the change's own time, listed first: offered first."""
    period = 1e-3
    events = [Event(0.02, INPUT, THROTTLE, 0.3),
              Event(0.05, INPUT, THROTTLE, 0.8), Event(0.05, INPUT, THROTTLE, 3.0),
              Event(0.05, PARAMETERS, '', {'absorber.inertia': 0.006})]
    sink = Keep()
    applied, refused = drive(Runtime(), ticks_of(0.08, period), events, sink)
    assert (applied, refused) == (3, 1)
    assert sink.refused == ['throttle = 3.0 is not allowed: it must be in [0, 1]']
    rt = Runtime()
    manual = []
    for k in range(1, 81):
        if k == 21:
            rt.offer(THROTTLE, 0.3, 0.02)
        if k == 51:
            rt.offer(THROTTLE, 0.8, 0.05)
            rt.apply({'absorber.inertia': 0.006})
        manual.append(float(rt.cycle(k * period).outputs.shaft_torque))
    assert [v for _, v in sink.outputs] == manual


def test_inputs_listed_before_a_change_at_its_time_are_reported_before_it():
    """The sink hears the two inputs stamped 0.05 s, then the change of the same time."""
    class Order(Sink):
        """Keep every event reported, in order."""

        def __init__(self):
            """Start empty."""
            self.events = []

        def on_event(self, event, accepted, reason):
            """Keep the event's kind and value."""
            self.events.append((event.kind, event.value, accepted))

    events = [Event(0.05, INPUT, THROTTLE, 0.8), Event(0.05, INPUT, THROTTLE, 3.0),
              Event(0.05, PARAMETERS, '', {'absorber.inertia': 0.006}),
              Event(0.05, INPUT, THROTTLE, 0.4)]
    sink = Order()
    drive(Runtime(), ticks_of(0.06, 1e-3), events, sink)
    assert sink.events == [(INPUT, 0.8, True), (INPUT, 3.0, False),
                           (PARAMETERS, {'absorber.inertia': 0.006}, True), (INPUT, 0.4, True)]

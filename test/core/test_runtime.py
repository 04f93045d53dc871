"""
The Runtime every shell drives, by hand: its refusals, the idle governor on stale inputs, faults.

Pure (no DDS): what a node, an offline drive and a sweep share, checked on
values worked out here rather than against another output of the same code.
"""

import math

import numpy as np
import pytest

from drivetrain_sim.core.loads import EngineMap
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.core.offline import drive, Event, INPUT, Sink, ticks_of
from drivetrain_sim.core.runtime import fast_batch, Runtime


@pytest.mark.parametrize('changes, says', [
    ({'timing.step': 0.01},
     'physics step 0.01 s resolves: it must be at most 100 rad/s'),
    ({'timing.step': 1e-3, 'excitation.order': 0.0, 'excitation.frequency': 1500.0},
     'excitation.frequency = 1500 rad/s is beyond what the physics step resolves: '
     'it must be at most 1000 rad/s')])
def test_a_step_too_coarse_for_the_motion_is_refused_with_the_largest_allowed(changes, says):
    """ω·h must stay <= 1: at h = 10 ms at most 100 rad/s, at 1 ms at most 1000 rad/s."""
    with pytest.raises(ParameterError, match=says):
        Runtime(changes)


@pytest.mark.parametrize('batch', [2.5, 0.999])
def test_a_fast_batch_that_is_not_whole_is_refused(batch):
    """timing.fast_batch counts periods: 2.5 is not a number of them."""
    with pytest.raises(ParameterError, match='whole number'):
        fast_batch({'timing.fast_batch': batch})
    assert fast_batch({'timing.fast_batch': 7.0}) == 7


def governed_torque(speed, idle=80.0):
    """Mg of a pedal of 0 under the governor: clamp((idle − ω)/(0.1·idle), 0, 1)·T_full(ω)."""
    g = min(1.0, max(0.0, (idle - speed) / (0.1 * idle)))
    full = np.interp(abs(speed) * 60.0 / (2.0 * math.pi), EngineMap().speeds_rpm,
                     EngineMap().torques)
    return g * float(full)


CHANGES = {'engine.idle_speed': 80.0, 'input_timeout': 0.05, 'excitation.amplitude': 0.0,
           'initial.speed': 70.0}


def test_stale_inputs_with_an_idle_governor_idle_cycle_by_cycle():
    """A throttle, then silence: once stale the engine runs on the governor alone (pedal 0)."""
    runtime = Runtime(CHANGES)
    runtime.offer('engine/throttle', 0.05, 0.0)
    for k in range(100):
        cycle = runtime.cycle(k * runtime.period)
    assert cycle.source == 'stale' and not cycle.fault
    out = cycle.outputs
    assert out.engine_torque == pytest.approx(governed_torque(out.engine_speed), rel=1e-9)
    assert out.engine_torque > 0.0


def test_stale_inputs_with_an_idle_governor_idle_in_a_fast_batch():
    """The same in one batch of cycles (the fast mode's and offline drives' path)."""
    runtime = Runtime(CHANGES)
    runtime.offer('engine/throttle', 0.05, 0.0)
    out, cycle = runtime.cycles(50, 1.0)
    assert cycle.source == 'stale' and not cycle.fault
    np.testing.assert_allclose(out.engine_torque,
                               [governed_torque(w) for w in out.engine_speed], rtol=1e-9)


class Rows(Sink):
    """Keep each tick's time, engine speed and engine torque."""

    def __init__(self):
        """Start empty."""
        self.rows = []

    def on_output(self, time, cycle):
        """Keep one tick."""
        out = cycle.outputs
        self.rows.append((time, out.engine_speed, out.engine_torque))


def test_stale_inputs_with_an_idle_governor_idle_in_an_offline_drive():
    """
    The offline drive (replay, simulate) of a throttle that stops: the stale ticks idle too.

    A pedal of 0.05 for 20 ms, then nothing: past input_timeout (50 ms) every
    tick runs on the governor alone, Mg = g(φ1')·T_full(φ1') worked out here,
    and the engine is held near the idle speed instead of stalling.
    """
    runtime = Runtime(CHANGES)
    events = [Event(0.001 * k, INPUT, 'engine/throttle', 0.05) for k in range(20)]
    sink = Rows()
    assert drive(runtime, ticks_of(0.3, runtime.period), events, sink) == (20, 0)
    stale = [(w, mg) for t, w, mg in sink.rows if t > 0.019 + 0.05 + runtime.period]
    assert len(stale) > 200
    np.testing.assert_allclose([mg for _, mg in stale],
                               [governed_torque(w) for w, _ in stale], rtol=1e-9)
    assert all(mg > 0.0 for _, mg in stale)
    assert 0.9 * 80.0 < stale[-1][0] < 80.0


def test_a_drive_that_turns_non_finite_keeps_only_the_good_cycles():
    """A NaN state: the faulty cycle's outputs are left out, the fault counted, the run reset."""
    runtime = Runtime()
    runtime.sim.z[1] = np.nan
    out, done, fault = runtime.drive(runtime.cycle_steps, np.full(5, 0.5), np.zeros(5))
    assert fault and done == 1 and len(out.time) == 0
    assert runtime.faults == 1 and runtime.sim.is_finite()


def test_the_load_model_is_the_one_named():
    """load.model road: the road-load law at the vehicle's speed; constant: load.torque."""
    road = Runtime({'initial.speed': 100.0})
    v = 100.0 * 0.34 / 4.1
    force = 1420.0 * 9.80665 * 0.015 * math.tanh(v / 0.5) + 0.5 * 1.2 * 0.9 * v * v
    assert road.sim.outputs().load_torque == pytest.approx(force * 0.34 / 4.1, rel=1e-12)
    constant = Runtime({'load.model': 'constant', 'load.torque': 150.0})
    assert constant.cycle(0.0).outputs.load_torque == 150.0


def test_a_publish_period_of_one_physics_step_is_allowed():
    """1 kHz publishing with a 1-ms step: one step a cycle; 0.3 of a step is refused."""
    assert Runtime({'timing.step': 1e-3}).cycle_steps == 1
    with pytest.raises(ParameterError, match='whole number of steps'):
        Runtime({'timing.step': 1e-4, 'publish_rate': 300.0})


def test_a_misspelled_parameter_is_refused_with_the_closest_name_first():
    """One line naming the name given and, first, the parameter it was meant to be."""
    with pytest.raises(ParameterError) as refused:
        Runtime({'absorber.inertai': 0.005})
    message = str(refused.value)
    assert message.startswith("unknown parameter 'absorber.inertai' "
                              '(did you mean absorber.inertia'), message
    assert '\n' not in message

"""
The plausibility monitor and its verdicts (core.plausibility), by hand.

The window's lowest speeds and its sample count over the per-cycle and the
batch path, and each rule of judge() and judge_clutches() on both sides of
its threshold: numbers a reader checks against the module docstring's rules,
not against another output of the code.
"""

import math

from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.plausibility import judge, judge_clutches, Monitor, Window


def test_the_window_is_the_lowest_speeds_and_the_count_of_both_paths():
    """Two cycles one by one and a batch of three: the minima and 5 samples; then empty."""
    monitor = Monitor()
    monitor.observe(50.0, 3.0)
    monitor.observe(40.0, 5.0)
    monitor.observe_many([45.0, 30.0, 60.0], [4.0, -1.0, 2.0])
    monitor.observe_many([], [])                 # an empty batch changes nothing
    window = monitor.take()
    assert (window.engine_speed_min, window.vehicle_speed_min, window.samples) == (
        30.0, -1.0, 5)
    again = monitor.take()
    assert (again.engine_speed_min, again.vehicle_speed_min, again.samples) == (
        math.inf, math.inf, 0)
    monitor.observe(12.0, 7.0)
    assert monitor.take().samples == 1


def test_a_batch_alone_is_judged():
    """The fast-mode path (observe_many only): an engine below the stall speed is reported."""
    monitor = Monitor()
    monitor.observe_many([80.0, 20.0], [10.0, 9.0])
    (warning,) = judge(monitor.take(), 30.0, None, 50.0).warnings
    assert warning.startswith('engine below the stall speed 30 rad/s (lowest 20.0 rad/s)')


def test_each_speed_rule_on_both_sides_of_its_threshold():
    """Backwards below 0, stalling below stall_speed, a car pushed back by a constant load."""
    def said(w1, w2, load, samples=5):
        return judge(Window(w1, w2, samples), 30.0, load, 80.0).warnings

    assert said(100.0, 10.0, 200.0) == ()              # forwards under a constant load
    assert said(100.0, 0.0, 200.0) == ()               # standing: not moving backwards
    assert said(100.0, -1.0, None) == ()               # a road load may roll it back
    assert said(100.0, -1.0, 0.0) == ()                # no load pushes it
    (back,) = said(100.0, -1.0, 200.0)
    assert back == ('vehicle moving backwards (shaft -1.0 rad/s) under the constant load '
                    '200 N·m with a drive of 80.0 N·m: a constant load is not a brake')
    assert said(30.0, 10.0, None) == ()                # at the stall speed: not below it
    (stall,) = said(29.0, 10.0, None)
    assert stall.startswith('engine below the stall speed 30 rad/s (lowest 29.0 rad/s)')
    (backwards,) = said(-2.0, 10.0, None)
    assert backwards.startswith('engine turned backwards (lowest speed -2.0 rad/s)')
    assert said(-2.0, -1.0, 200.0, samples=0) == ()    # no sample: nothing to judge


def test_a_pendulum_beyond_its_travel_and_a_clutch_beyond_its_limit_once():
    """Swing above travel warns (at it: not); a clutch's energy past its limit warns once."""
    at = judge(Window(math.inf, math.inf, 0, (('pendulum', 0.8, 0.8),)), 30.0, None, 0.0)
    assert at.warnings == ()
    (beyond,) = judge(Window(math.inf, math.inf, 0, (('pendulum', 0.9, 0.8),)), 30.0, None,
                      0.0).warnings
    assert beyond.startswith('pendulum absorber pendulum at its stops (swing up to 0.9 rad, '
                             'travel ±0.8 rad)')
    hot = Clutch('clutch', between=('engine', 'gearbox'), capacity=300.0, energy_limit=500.0)
    off = Clutch('spare', between=('engine', 'gearbox'), capacity=300.0, energy_limit=0.0)
    reported = set()
    assert judge_clutches([hot, off], [500.0, 1e9], reported) == []     # at the limit
    (warning,) = judge_clutches([hot, off], [1500.0, 1e9], reported)
    assert warning.startswith('clutch clutch dissipated 1.5 kJ slipping, beyond its limit '
                              'clutch.energy_limit = 0.5 kJ')
    assert judge_clutches([hot, off], [2500.0, 1e9], reported) == [] and reported == {'clutch'}
    (again,) = judge_clutches([hot], [12960.0], set())       # 12.96 kJ: '13.0', not '12.9'
    assert again.startswith('clutch clutch dissipated 13.0 kJ slipping')

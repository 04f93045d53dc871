"""
The input arbiter by hand: which Mg applies, freshness at the timeout's boundary, refusals.

Pure (no DDS): the node's rule of docs/usage.md (the most recent fresh input
wins; none ever: the parameter; inputs that stopped: zero, stale) checked on
hand-made timelines, and the bulk schedule() of offline drives against offer()
and mean_torque() one by one on random timelines.
"""

import numpy as np
import pytest

from drivetrain_sim.core.inputs import InputArbiter, PARAMETER, STALE, THROTTLE, TORQUE, \
    TORQUE_LIMIT
from drivetrain_sim.core.loads import EngineMap
from drivetrain_sim.core.model import ParameterError


def test_no_input_ever_is_the_parameter_and_the_latest_fresh_input_wins():
    """Parameter, then torque, then a later throttle, then the torque again."""
    a = InputArbiter(timeout=0.5)
    assert a.mean_torque(0.0, 100.0, EngineMap(), 77.0) == (77.0, PARAMETER, False)
    a.offer(TORQUE, 120.0, 1.0)
    assert a.mean_torque(1.0, 100.0, EngineMap(), 77.0) == (120.0, TORQUE, False)
    a.offer(THROTTLE, 0.5, 1.2)
    # 0.5 of the map at 100 rad/s = 955 rpm: 110 + (955 − 600)·40/400 by hand.
    rpm = 100.0 * 60.0 / (2.0 * np.pi)
    mg, source, _ = a.mean_torque(1.3, 100.0, EngineMap(), 77.0)
    assert source == THROTTLE and mg == pytest.approx(0.5 * (110.0 + (rpm - 600.0) * 0.1),
                                                      rel=1e-12)
    a.offer(TORQUE, -30.0, 1.4)
    assert a.mean_torque(1.4, 100.0, EngineMap(), 77.0)[:2] == (-30.0, TORQUE)
    assert (a.received, a.refused, a.torque, a.throttle) == (3, 0, -30.0, 0.5)
    assert a.age(1.9) == pytest.approx(0.5)


def test_an_input_is_fresh_up_to_the_timeout_and_stale_just_after():
    """Age = timeout still counts (<=); one ulp-sized step later it is stale, counted once."""
    a = InputArbiter(timeout=0.25)
    a.offer(TORQUE, 50.0, 2.0)
    assert a.source(2.25) == TORQUE
    assert a.mean_torque(2.25, 0.0, None, 9.0) == (50.0, TORQUE, False)
    assert a.mean_torque(2.2500001, 0.0, None, 9.0) == (0.0, STALE, True)
    assert a.mean_torque(3.0, 0.0, None, 9.0) == (0.0, STALE, False)
    assert a.stale and a.stale_events == 1
    a.offer(THROTTLE, 0.2, 3.1)
    mg, source, changed = a.mean_torque(3.1, 0.0, None, 9.0)
    assert (mg, source, changed, a.stale) == (None, THROTTLE, True, False)


@pytest.mark.parametrize('topic, value, allowed', [
    (TORQUE, float('nan'), '[-10000, 10000] N·m'), (TORQUE, TORQUE_LIMIT * 1.0001, '10000'),
    (TORQUE, 'fast', 'finite'), (THROTTLE, 1.01, '[0, 1]'), (THROTTLE, -0.01, '[0, 1]')])
def test_a_bad_input_is_refused_with_what_is_allowed_and_changes_nothing(topic, value, allowed):
    """One line naming the value and the allowed range; counts and the latest value kept."""
    a = InputArbiter(timeout=1.0)
    a.offer(TORQUE, 10.0, 0.0)
    with pytest.raises(ParameterError) as error:
        a.offer(topic, value, 0.1)
    assert allowed in str(error.value) and repr(value) in str(error.value)
    assert '\n' not in str(error.value) and a.last_refusal == str(error.value)
    assert (a.received, a.refused, a.torque) == (1, 1, 10.0)
    assert a.source(0.1) == TORQUE
    # The limits themselves are allowed.
    a.offer(TORQUE, -TORQUE_LIMIT, 0.2)
    a.offer(THROTTLE, 1.0, 0.3)
    a.offer(THROTTLE, 0.0, 0.4)


@pytest.mark.parametrize('seed', range(6))
def test_the_bulk_schedule_is_the_tick_by_tick_rule(seed):
    """Random inputs (bad ones too) and ticks: schedule() against offer()/mean_torque() in turn."""
    rng = np.random.default_rng(seed)
    count = 60
    times = np.sort(rng.uniform(0.0, 3.0, count))
    topics = rng.choice([TORQUE, THROTTLE], count)
    values = np.where(topics == TORQUE, rng.uniform(-200.0, 300.0, count),
                      rng.uniform(-0.1, 1.1, count))
    ticks = np.arange(0.0, 3.5, 0.01)
    cutoffs = ticks + 0.005
    keep = times < cutoffs[-1]
    times, topics, values = times[keep], topics[keep], values[keep]
    bulk = InputArbiter(timeout=0.1)
    throttle, torque, accepted, reasons = bulk.schedule(ticks, cutoffs, times, topics, values,
                                                        42.0)
    loop = InputArbiter(timeout=0.1)
    k = 0
    for i, tick in enumerate(ticks):
        while k < len(times) and times[k] < cutoffs[i]:
            try:
                loop.offer(str(topics[k]), float(values[k]), float(times[k]))
                assert accepted[k]
            except ParameterError as error:
                assert not accepted[k] and reasons[k] == str(error)
            k += 1
        mg, source, _ = loop.mean_torque(tick, 0.0, None, 42.0)
        if source == THROTTLE:
            assert throttle[i] == loop.throttle
        else:
            assert np.isnan(throttle[i]) and torque[i] == mg, (i, source)
    assert (bulk.received, bulk.refused, bulk.stale_events, bulk.stale) == (
        loop.received, loop.refused, loop.stale_events, loop.stale)
    assert (bulk.torque, bulk.throttle) == (loop.torque, loop.throttle)

"""
The /diagnostics figures a user reads, computed by hand: the pacer's timing, the inputs' age.

No DDS: the status functions of drivetrain_sim.ros.diagnostics over a Pacer
driven by a scripted steady clock (its clock argument) and an InputArbiter,
against the lateness, periods and percentiles worked out below.
"""

import pytest

from drivetrain_sim.core.inputs import InputArbiter, TORQUE
from drivetrain_sim.core.timing import Pacer
from drivetrain_sim.ros import diagnostics, messages as M

MS = 1_000_000


def scripted(*times_ns):
    """Return a steady clock giving these ns values in turn (the pacer reads two a cycle)."""
    values = iter(times_ns)
    return lambda: next(values)


def test_timing_figures_of_a_scripted_run_are_the_hand_calculation():
    """
    Period 1 ms from 0: wakes at 1.1, 2.8, 3.0, 200 and 201 ms.

    Lateness 0.1, 0.8 (late: > half a period), 0, 196 ms (late, and > 100
    periods behind: a resync, the schedule restarts at 201 ms) and 0; periods
    between wakes 1.7, 0.2, 197 and 1 ms: p50 1.35 ms, p99 (numpy's linear
    rule) 1.7 + 0.97·(197 − 1.7) = 191.141 ms, max 197 ms.
    """
    clock = scripted(0, 1 * MS, 1.1 * MS, 2.8 * MS, 2.8 * MS, 3 * MS, 3 * MS,
                     200 * MS, 200 * MS, 201 * MS, 201 * MS)
    pacer = Pacer(1e-3, clock=clock)
    for _ in range(5):
        pacer.wait()
    assert (pacer.cycles, pacer.late, pacer.resyncs) == (5, 2, 1)
    assert pacer.deadline_ns == 202 * MS
    part, level, message, values = diagnostics.timing_status('realtime', 1000.0, 5, pacer,
                                                             late_before=1)
    # One late cycle of the 5 since the (no) last report: 20 %, above the 1 % allowed.
    assert (part, level, message) == ('timing', M.WARN,
                                      '1 late cycles of 5 since the last report')
    assert values == {'mode': 'realtime', 'publish_rate_hz': '1000.0', 'published': 5,
                      'late_cycles': 2, 'resyncs': 1, 'max_lateness_ms': '196.000',
                      'period_p50_ms': '1.350', 'period_p99_ms': '191.141',
                      'period_max_ms': '197.000', 'publish_failures': 0,
                      'last_publish_error': '-'}
    # No new late cycle since the last report: on time again.
    assert diagnostics.timing_status('realtime', 1000.0, 5, pacer, late_before=2)[1:3] == (
        M.OK, 'on time')


def test_inputs_figures_are_the_arbiter_s_state_at_the_report():
    """A torque of 120 N·m at 1.0 s, one refusal: at 1.25 s age 0.250 s, fresh; at 2 s stale."""
    inputs = InputArbiter(timeout=0.5)
    inputs.offer(TORQUE, 120.0, 1.0)
    with pytest.raises(ValueError):
        inputs.offer(TORQUE, float('inf'), 1.1)
    part, level, message, values = diagnostics.inputs_status(inputs, 1.25, 120.0)
    assert (part, level, message) == ('inputs', M.OK, 'from engine/torque')
    assert values['age_s'] == '0.250' and values['mean_torque_Nm'] == '120.000'
    assert (values['received'], values['refused'], values['stale_events']) == (1, 1, 0)
    assert 'inf' in values['last_refusal']
    inputs.mean_torque(2.0, 0.0, None, 0.0)
    part, level, message, values = diagnostics.inputs_status(inputs, 2.0, 0.0)
    assert (level, message, values['source'], values['age_s']) == (
        M.WARN, 'stale: zero torque', 'stale', '1.000')
    assert values['stale_events'] == 1


def test_simulation_figures_hold_the_fault_for_its_hold_time():
    """ERROR for FAULT_HOLD s after a non-finite reset, then OK; the time to the microsecond."""
    hold = diagnostics.FAULT_HOLD
    assert diagnostics.simulation_status(12.3456789, 1, hold - 1e-3)[1:3] == (
        M.ERROR, 'state became non-finite: reset')
    part, level, message, values = diagnostics.simulation_status(12.3456789, 1, hold)
    assert (level, message, values) == (M.OK, 'finite',
                                        {'time_s': '12.345679', 'non_finite_resets': 1})

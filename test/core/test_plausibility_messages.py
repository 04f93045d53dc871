"""The plausibility verdict's messages (core.plausibility): numbers a user can read."""

from drivetrain_sim.core.plausibility import Window, judge


def test_a_speed_just_below_zero_is_not_printed_as_minus_zero():
    """-0.03 rad/s reads '-0.03', not '-0.0'; speeds of 0.1 rad/s and more keep one decimal."""
    (small,) = judge(Window(-0.03, 5.0, 10), 30.0, None, 0.0).warnings
    assert '(lowest speed -0.03 rad/s)' in small
    (large,) = judge(Window(-327.96, 5.0, 10), 30.0, None, 0.0).warnings
    assert '(lowest speed -328.0 rad/s)' in large
    stall, backwards = judge(Window(7.06, -0.004, 10), 30.0, 200.0, 0.0).warnings
    assert '(lowest 7.1 rad/s)' in stall and '(shaft -0.004 rad/s)' in backwards

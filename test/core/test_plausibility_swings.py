"""
The plausibility Monitor's pendulum swings, a node's cycle at a time and in batches.

A node's cycle hands one row of swings (the per-cycle path, in floats), a
fast-mode batch many (numpy): each pendulum's peak is the largest magnitude
seen, by hand, either way, and the windows they give are equal.
"""

from drivetrain_sim.core.plausibility import Monitor

NAMES, TRAVELS = ('front', 'rear'), (0.8, 0.5)
#: Swings of five cycles, rad: the front's peak −0.9 (its magnitude), the rear's 0.45.
ROWS = ((0.1, -0.2), (-0.9, 0.45), (0.3, 0.0), (0.85, -0.44), (-0.0, 0.1))


def test_one_row_at_a_time_and_a_batch_give_the_largest_magnitude_by_hand():
    """Peaks 0.9 and 0.45 (a negative swing by its magnitude), with the travels."""
    single, batch = Monitor(), Monitor()
    for row in ROWS:
        single.observe_swings(NAMES, TRAVELS, [row])
    batch.observe_swings(NAMES, TRAVELS, ROWS[:2])
    batch.observe_swings(NAMES, TRAVELS, ROWS[2:])
    by_hand = (('front', 0.9, 0.8), ('rear', 0.45, 0.5))
    assert single.take().swings == by_hand
    assert batch.take().swings == by_hand


def test_an_empty_batch_leaves_the_window_as_it_was():
    """No rows: nothing seen (a window with no swings)."""
    m = Monitor()
    m.observe_swings(NAMES, TRAVELS, [])
    assert m.take().swings == ()

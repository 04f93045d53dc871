"""
The engine map's vectorized Mg equals its per-call one bit for bit.

`simulate` writes the Mg in effect of every tick into drivetrain/state with
mean_torque_many (np.interp) while the node computes it a cycle at a time
with mean_torque (plain floats, np.interp's formula); a recording's states
are compared with simulate's bit for bit, so the two must be the same
numbers: at the table's points, between them, beyond both ends, reversed
speeds, in and out of the governor's band, and NaN.
"""

import math

import numpy as np

from drivetrain_sim.core.loads import EngineMap, IdleGovernor


def speeds_and_pedals():
    """Return speeds (rad/s) over the map and its edges, and pedals 0..1, as pairs."""
    m = EngineMap()
    points = np.array(m.speeds_rpm) * 2.0 * math.pi / 60.0
    rng = np.random.default_rng(7)
    speeds = np.concatenate([points, -points, np.nextafter(points, 0.0),
                             np.nextafter(points, np.inf), [0.0, -0.0, 1e-300, 1e6, np.nan],
                             rng.uniform(-600.0, 600.0, 2000), np.linspace(60.0, 95.0, 500)])
    pedals = np.concatenate([rng.uniform(0.0, 1.0, len(speeds) - 4), [0.0, 1.0, 0.5, 0.0]])
    return speeds, pedals


def test_mean_torque_many_is_mean_torque_of_each_pair_bit_for_bit():
    speeds, pedals = speeds_and_pedals()
    for engine_map in (EngineMap(), IdleGovernor(EngineMap(), 84.0),
                       EngineMap(speeds_rpm=(800.0, 5000.0), torques=(90.0, 90.0))):
        many = engine_map.mean_torque_many(pedals, speeds)
        one = np.array([engine_map.mean_torque(float(p), float(w))
                        for p, w in zip(pedals, speeds)])
        assert np.array_equal(many, one, equal_nan=True), type(engine_map).__name__
        assert np.isnan(one).sum() == 1 and np.ptp(one[np.isfinite(one)]) > 50.0


def test_the_governor_opens_below_idle_in_the_vectorized_form_too():
    """A pedal of 0 at 0.9·idle: full load, by hand between the map's first two points."""
    g = IdleGovernor(EngineMap(), 84.0)
    at = np.array([0.9 * 84.0, 0.95 * 84.0, 84.0, 100.0])
    got = g.mean_torque_many(np.zeros(4), at)
    rpm = 0.9 * 84.0 * 60.0 / (2.0 * math.pi)              # 721.9 rpm
    full = 110.0 + (150.0 - 110.0) * (rpm - 600.0) / (1000.0 - 600.0)
    assert abs(got[0] - full) <= 1e-12 * full
    rpm = 0.95 * 84.0 * 60.0 / (2.0 * math.pi)             # half open at 0.95·idle
    assert abs(got[1] - 0.5 * (110.0 + 40.0 * (rpm - 600.0) / 400.0)) <= 1e-9
    assert got[2] == 0.0 and got[3] == 0.0

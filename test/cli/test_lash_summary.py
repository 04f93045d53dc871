"""simulate's lash summary (the clunk): crossings of the free band and the strike's peak."""

from types import SimpleNamespace

import numpy as np

from drivetrain_sim.ros.simulate_chain import lash_crossings


def test_crossings_are_passes_from_flank_to_flank_and_the_peak_follows_the_strike():
    half = 0.002
    time = np.arange(0.0, 1.0, 0.001)
    # Coast flank, across the band to the drive flank at 0.3 s, back at 0.7 s; a touch of
    # the band at 0.5 s that returns to the same flank is no crossing.
    twist = np.where(time < 0.3, -0.003, np.where(time < 0.7, 0.003, -0.003))
    twist[500:505] = 0.001
    torque = np.where(np.abs(twist) > half, 10.0 * np.sign(twist), 0.0)
    torque[310] = 400.0                                   # the strike after the first
    outputs = SimpleNamespace(spring_names=('shaft',), time=time,
                              twists=twist[:, None], torques=torque[:, None])
    car = SimpleNamespace(element=lambda name: SimpleNamespace(lash=2 * half))
    got = lash_crossings(outputs, car)['shaft']
    assert got['crossings'] == 2
    assert got['strike_peak'] == 400.0 and abs(got['at'] - 0.31) < 1e-12

"""Drive summaries against signals whose answers are known in closed form."""

import numpy as np
import pytest

from drivetrain_sim.core.drive_metrics import moving_average, summarize


def test_steady_sine_gives_the_papers_dynamic_factor():
    """M = p + A·sin(ωt), window a whole number of periods: K = (p + A)/p, |M − M̄| = A."""
    t = np.arange(0.0, 2.0, 1e-3)
    p, a, omega = 200.0, 12.0, 2 * np.pi * 20.0      # 20 Hz: the 0.25-s window holds 5 periods
    s = summarize(t, p + a * np.sin(omega * t), np.full_like(t, 10.0))
    assert s.dynamic_factor == pytest.approx((p + a) / p, rel=2e-3)
    assert s.fluctuation_max == pytest.approx(a, rel=5e-3)
    # Sampled every 1 ms the crest is missed by at most A·(1 − cos(ω·dt/2)) = 0.024 N·m.
    assert s.shaft_torque_max == pytest.approx(p + a, abs=0.025)
    assert s.speed_at_fluctuation_max == pytest.approx(36.0, rel=1e-12)


def test_resonance_is_located_where_the_envelope_peaks():
    """A Gaussian envelope peaking at 6 s over a speed ramp: found at the ramp's speed at 6 s."""
    t = np.arange(0.0, 10.0, 1e-3)
    envelope = 80.0 * np.exp(-((t - 6.0) / 0.8) ** 2)
    torque = 100.0 + envelope * np.cos(2 * np.pi * 25.0 * t)
    speed = 5.0 + t                                   # m/s
    s = summarize(t, torque, speed)
    assert s.time_at_fluctuation_max == pytest.approx(6.0, abs=0.03)
    assert s.speed_at_fluctuation_max == pytest.approx((5.0 + 6.0) * 3.6, abs=0.15)
    # 0.25 s holds 6.25 periods of 25 Hz: M̄ leaks up to 80/(π·6.25) = 4.1 N·m.
    assert s.fluctuation_max == pytest.approx(80.0, abs=4.2)


def test_moving_average_of_a_line_is_the_line_inside():
    """A centred average leaves a straight line unchanged away from the ends."""
    x = np.linspace(0.0, 1.0, 1001) * 3.0 + 2.0
    avg = moving_average(x, 51)
    np.testing.assert_allclose(avg[30:-30], x[30:-30], rtol=1e-12)

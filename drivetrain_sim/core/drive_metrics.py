"""
What a drive did to the shaft: peak torque, dynamic factor, where the resonance was.

The paper's dynamic factor is K_y = M_max / p with p the mean torque. In a
run-up the mean torque changes, so here the mean is the moving average M̄(t)
over a window of several excitation periods, and K = max M(t) / M̄(t) where
M̄ carries load (above `min_mean`), judged where the window is whole (half
a window in from each end). A window that is not a whole number of
excitation periods leaks up to A/(π·periods) of an amplitude A into M̄.
No ROS imports.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

#: Moving-average window, s: at 60 rad/s shaft speed and order 2 the
#: excitation period is 52 ms, so 0.25 s spans about five of them.
WINDOW = 0.25


@dataclass(frozen=True)
class DriveSummary:
    """Peak shaft torque, dynamic factor and the resonance seen in one drive."""

    duration: float                  # s
    shaft_torque_max: float          # N·m
    shaft_torque_min: float          # N·m
    dynamic_factor: float            # max M / M̄
    fluctuation_max: float           # max |M − M̄|, N·m
    speed_at_fluctuation_max: float  # vehicle speed where it happened, km/h
    time_at_fluctuation_max: float   # s


def moving_average(values: ArrayLike, samples: int) -> np.ndarray:
    """Centered moving average over `samples` points (shorter at the ends)."""
    values = np.asarray(values, dtype=float)
    samples = max(1, min(int(samples), values.size))
    kernel = np.ones(samples)
    total = np.convolve(values, kernel, mode='same')
    count = np.convolve(np.ones_like(values), kernel, mode='same')
    return total / count


def summarize(time: ArrayLike, shaft_torque: ArrayLike, vehicle_speed: ArrayLike,
              window: float = WINDOW, min_mean: float = 10.0) -> DriveSummary:
    """Summarize a drive sampled at times (s): shaft torque (N·m), vehicle speed (m/s)."""
    time = np.asarray(time, dtype=float)
    torque = np.asarray(shaft_torque, dtype=float)
    speed = np.asarray(vehicle_speed, dtype=float)
    if time.size < 2:
        raise ValueError('a drive needs at least two samples')
    dt = float(np.median(np.diff(time)))
    samples = max(1, round(window / dt))
    mean = moving_average(torque, samples)
    fluctuation = torque - mean
    # Judge only where the window is whole: at the ends the mean is one-sided.
    inner = np.zeros(torque.size, dtype=bool)
    inner[samples // 2:torque.size - samples // 2] = True
    if not np.any(inner):
        inner[:] = True
    k = int(np.argmax(np.where(inner, np.abs(fluctuation), -1.0)))
    loaded = inner & (mean > min_mean)
    factor = float(np.max(torque[loaded] / mean[loaded])) if np.any(loaded) else float('nan')
    return DriveSummary(duration=float(time[-1] - time[0]),
                        shaft_torque_max=float(torque.max()),
                        shaft_torque_min=float(torque.min()),
                        dynamic_factor=factor,
                        fluctuation_max=float(abs(fluctuation[k])),
                        speed_at_fluctuation_max=float(speed[k] * 3.6),
                        time_at_fluctuation_max=float(time[k] - time[0]))

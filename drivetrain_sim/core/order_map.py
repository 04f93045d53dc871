"""
Order analysis of a recorded drive: short-time spectra of the shaft torque over engine order.

The pure computation behind ``drivetrain-sim view``'s order map and Campbell
diagram (viz/view logs them to rerun): a run-up's excitation order is a
horizontal line over engine speed, a resonance a band where the order crosses
a natural frequency. numpy only.
"""

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

#: Zero padding of each frame (interpolates the spectrum between its bins).
PADDING = 8


@dataclass(frozen=True)
class OrderMap:
    """
    Short-time spectra of a torque sorted by engine speed.

    speeds: engine-speed bin centres (rad/s); orders: order bin centres;
    amplitude: (orders, speeds) largest |FFT| amplitude in the bin, N·m
    (NaN where no frame fell); frequencies (rad/s) and campbell (frequencies,
    speeds) the same over frequency (speed bins: as many as leave none
    empty, up to 160, unless speed_bins); frame_times (s) and frame_speeds (rad/s)
    of the frames; dominant_order (largest median amplitude over the frames)
    and tracked (its amplitude per frame, N·m).
    """

    speeds: np.ndarray
    orders: np.ndarray
    amplitude: np.ndarray
    frequencies: np.ndarray
    campbell: np.ndarray
    frame_times: np.ndarray
    frame_speeds: np.ndarray
    dominant_order: float
    tracked: np.ndarray


def uniform(time: ArrayLike, *signals: ArrayLike) -> tuple[np.ndarray, ...]:
    """Resample signals onto a uniform grid at the median sample interval; return (t, ...)."""
    time = np.asarray(time, dtype=float)
    dt = float(np.median(np.diff(time)))
    grid = time[0] + dt * np.arange(int(math.floor((time[-1] - time[0]) / dt + 1e-9)) + 1)
    return (grid,) + tuple(np.interp(grid, time, np.asarray(s, dtype=float)) for s in signals)


def order_map(time: ArrayLike, torque: ArrayLike, engine_speed: ArrayLike, frame: float = 0.5,
              hop: float | None = None, max_order: float = 6.0, order_step: float = 0.05,
              speed_bins: int | None = None, frequency_bins: int = 200) -> OrderMap:
    """
    Return the OrderMap of a torque (N·m) against engine speed (rad/s) sampled at `time` (s).

    Each frame of `frame` s (every `hop` s, default frame/4) is detrended,
    Hann-windowed and transformed (zero-padded PADDING times, so the spectrum
    is interpolated between its bins); its amplitude spectrum 2|X|/Σw is read at
    ω = order · (the frame's mean |engine speed|) for every order bin.
    """
    t, x, w = uniform(time, torque, np.abs(np.asarray(engine_speed, dtype=float)))
    dt = t[1] - t[0]
    duration = t[-1] - t[0]
    frame = min(float(frame), duration / 2.0)
    length = max(8, int(round(frame / dt)))
    step = max(1, int(round((hop or frame / 4.0) / dt)))
    starts = np.arange(0, x.size - length + 1, step)
    if starts.size == 0:
        raise ValueError('the run is too short for an order map')
    window = np.hanning(length)
    n = np.arange(length)
    padded = 1 << int(math.ceil(math.log2(length * PADDING)))
    omega = 2.0 * np.pi * np.fft.rfftfreq(padded, dt)
    spectra = np.empty((starts.size, omega.size))
    for i, s in enumerate(starts):
        segment = x[s:s + length]
        segment = segment - np.polyval(np.polyfit(n, segment, 1), n)
        spectra[i] = 2.0 * np.abs(np.fft.rfft(segment * window, padded)) / window.sum()
    frame_speeds = np.array([w[s:s + length].mean() for s in starts])
    frame_times = t[starts + length // 2]
    orders = np.arange(0.0, max_order + order_step / 2, order_step)
    by_order = np.array([np.interp(orders * speed, omega, spectrum, right=np.nan)
                         for speed, spectrum in zip(frame_speeds, spectra)])
    top = float(max_order * frame_speeds.max())
    frequencies = np.linspace(0.0, min(top, omega[-1]), int(frequency_bins))
    by_frequency = np.array([np.interp(frequencies, omega, spectrum) for spectrum in spectra])
    low, high = float(frame_speeds.min()), float(frame_speeds.max())
    if high - low < 1e-9:
        low, high = low - 0.5, high + 0.5
    bins = int(speed_bins or _speed_bins(frame_speeds, low, high))
    edges = np.linspace(low, high, bins + 1)
    column = np.clip(np.searchsorted(edges, frame_speeds, side='right') - 1, 0, bins - 1)
    amplitude = np.full((orders.size, bins), np.nan)
    campbell = np.full((frequencies.size, bins), np.nan)
    for i, c in enumerate(column):
        amplitude[:, c] = np.fmax(amplitude[:, c], by_order[i])
        campbell[:, c] = np.fmax(campbell[:, c], by_frequency[i])
    # The excitation order is in every frame, a resonance only where the order
    # line crosses it: the median over the frames picks the former.
    usable = orders >= 0.5
    typical = np.nanmedian(np.where(np.isnan(by_order), 0.0, by_order)[:, usable], axis=0)
    dominant = int(np.flatnonzero(usable)[int(np.argmax(typical))])
    return OrderMap(speeds=(edges[:-1] + edges[1:]) / 2.0, orders=orders,
                    amplitude=amplitude, frequencies=frequencies, campbell=campbell,
                    frame_times=frame_times, frame_speeds=frame_speeds,
                    dominant_order=float(orders[dominant]), tracked=by_order[:, dominant])


def _speed_bins(speeds, low, high, most=160):
    """Return the most engine-speed bins (10..most) that leave none without a frame."""
    for bins in range(min(most, max(10, speeds.size // 2)), 9, -1):
        counts, _ = np.histogram(speeds, bins=bins, range=(low, high))
        if np.all(counts):
            return bins
    return 10

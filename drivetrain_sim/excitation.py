"""
The engine-order excitation's one-step columns, interpolated on a frequency grid.

With ωe = order·φ1' the excitation frequency changes every step, and a
fresh matrix exponential per step costs most of a real-time cycle. Only two
columns of the one-step map depend on ωe: how the unit oscillator
(cos φe, sin φe) drives the mechanics over a step,

    Ψ(ω) = ∫0^h e^{A(h−τ)}·b·MB·(cos ωτ, −sin ωτ) dτ,

and the oscillator's own rotation by ω·h, which is computed exactly. Ψ is
smooth in ω: its second derivative is bounded by about h²/3 of its size, so
linear interpolation between exact values (each from the full matrix
exponential) on a grid of spacing Δ is off by at most (Δ·h)²/24 of |Ψ|,
3e-11 at Δ = 0.25 rad/s and h = 1e-4 s, far below the error of holding ωe
over the step. No ROS imports.
"""

import math

import numpy as np

#: Grid spacing of the interpolation, rad/s.
SPACING = 0.25
#: Grid points kept (each 96 bytes of numbers): a run-up visits a few thousand.
_MAX_POINTS = 100_000


class ExcitationTable:
    """One-step map of one parameter set and step, for any ωe (see the module docstring)."""

    def __init__(self, params, step, discretize):
        """Keep the ωe-independent map; `discretize(ω)` returns the exact 10×10 map at ω."""
        self.h = step
        self._discretize = discretize
        self.base = discretize(0.0).copy()
        self.base[:6, 6:8] = 0.0
        self.base[6:8, 6:8] = np.eye(2)
        self._points = {}

    def _column_pair(self, k):
        pair = self._points.get(k)
        if pair is None:
            if len(self._points) >= _MAX_POINTS:
                self._points.clear()
            pair = self._discretize(k * SPACING)[:6, 6:8].copy()
            self._points[k] = pair
        return pair

    def columns(self, frequency):
        """Return Ψ(ω), the 6×2 excitation columns at ω rad/s, by linear interpolation."""
        x = frequency / SPACING
        if not math.isfinite(x):
            # A non-finite state: let it show as NaN, for the caller's check to reset.
            return np.full((6, 2), math.nan)
        k = math.floor(x)
        low = self._column_pair(k)
        return low + (x - k) * (self._column_pair(k + 1) - low)

    def step(self, z, frequency):
        """Return the augmented state one step on, with ωe = frequency held over the step."""
        oscillator = z[6:8].copy()
        out = self.base @ z
        out[:6] += self.columns(frequency) @ oscillator
        c, s = math.cos(frequency * self.h), math.sin(frequency * self.h)
        out[6] = c * oscillator[0] - s * oscillator[1]
        out[7] = s * oscillator[0] + c * oscillator[1]
        return out

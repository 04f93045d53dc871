"""
The engine's excitation as a table of orders (half orders allowed).

Each order k adds to the engine torque

    a_k(ω, Mg) · cos(k·θ + ψ_k),   a_k = (amplitude + per_mean_torque·Mg) · s_k(ω)

where θ is the crank angle (the engine inertia's angle from the start of
the run), ω its speed, Mg the mean torque in force and s_k the scale table
of the order over engine speed (linear between its points, held beyond
them; none: 1). A four-stroke engine of z cylinders fires z/2 times a
revolution, so its main orders are z/2 and its multiples (docs/model.md).
"""

from dataclasses import dataclass
import math

import numpy as np

from ..model import ParameterError
from .base import Element, Quantity


@dataclass(frozen=True)
class Order(Element):
    """One engine order: its number, amplitude, phase, load and speed dependence."""

    KIND = 'order'
    QUANTITIES = (
        Quantity('order', '', 1e-3, 96.0, 'excitations per crank revolution'),
        Quantity('amplitude', 'N·m', 0.0, 1e5, 'amplitude of the torque (at scale 1, Mg 0)'),
        Quantity('phase', 'rad', -2.0 * math.pi, 2.0 * math.pi, 'phase ψ at crank angle 0',
                 0.0),
        Quantity('per_mean_torque', '', 0.0, 100.0,
                 'amplitude added per N·m of mean engine torque Mg', 0.0),
    )
    order: float = 2.0
    amplitude: float = 0.0
    phase: float = 0.0
    per_mean_torque: float = 0.0
    #: Engine speeds, rad/s, increasing, of the scale table (empty: no table).
    speeds: tuple = ()
    #: Factor on the amplitude at each of `speeds`.
    scale: tuple = ()

    def __post_init__(self):
        """Check the quantities and the scale table."""
        super().__post_init__()
        speeds, scale = tuple(map(float, self.speeds)), tuple(map(float, self.scale))
        if len(speeds) != len(scale) or len(speeds) == 1 or not all(
                map(math.isfinite, speeds + scale)) or any(
                b <= a for a, b in zip(speeds, speeds[1:])):
            raise ParameterError(
                f'{self.name}.speeds/scale = {list(speeds)}/{list(scale)} is not allowed: '
                'two equally long lists of finite numbers (at least 2), speeds increasing')
        object.__setattr__(self, 'speeds', speeds)
        object.__setattr__(self, 'scale', scale)

    def amplitude_at(self, speed, mean_torque):
        """Return a_k at engine speed ω (rad/s) and mean torque Mg (N·m)."""
        a = self.amplitude + self.per_mean_torque * mean_torque
        if self.speeds:
            a = a * float(np.interp(speed, self.speeds, self.scale))
        return a


def default_name(order):
    """Return the name an order gets when the description gives none: order_2, order_1_5."""
    text = f'{float(order):g}'.replace('.', '_').replace('-', 'm').replace('+', '')
    return f'order_{text}'

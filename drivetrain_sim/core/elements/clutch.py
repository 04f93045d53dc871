"""
A dry friction clutch between two inertias (Modelica's Mechanics.Rotational.Clutch).

Slipping, it passes the torque τ = sign(w)·engagement·capacity·μ(|w|) from a
to b, w = φa' − φb' the slip speed and μ the friction table over slip speed
(a factor, 1 at zero slip: capacity is the kinetic torque at w → 0 and full
engagement, MSL's cgeo·fn_max·μ(0)). It sticks when w reaches 0 and the
torque that keeps w = 0 is within the static limit peak·engagement·capacity
(static above kinetic: peak ≥ 1), and breaks away when that torque passes
it. engagement (0..1, the pedal released = 1) is MSL's f_normalized. The
linearization (assembly.assemble, the frequency tools) is the stuck clutch,
a rigid coupling; the stepper in hybrid.py switches between stuck and
slipping (docs/model.md, "Clutch, backlash, gearbox").
"""

from dataclasses import dataclass
import math

import numpy as np

from ..model import ParameterError
from .base import Element, Quantity


@dataclass(frozen=True)
class Clutch(Element):
    """A friction clutch: its capacity, static/kinetic ratio, engagement and μ table."""

    KIND = 'clutch'
    ONLY_QUANTITY_CHECKS = True     # __post_init__: the sides and the table besides
    QUANTITIES = (
        Quantity('capacity', 'N·m', 0.0, 1e6,
                 'kinetic torque at zero slip and full engagement'),
        Quantity('peak', '', 1.0, 10.0, 'static torque / kinetic torque at zero slip', 1.0),
        Quantity('engagement', '', 0.0, 1.0,
                 'normal force / its maximum (1: pedal released)', 1.0),
        Quantity('energy_limit', 'J', 0.0, 1e9,
                 'slip energy /diagnostics WARNs beyond, once (0: none)', 30000.0),
    )
    between: tuple = ('', '')
    capacity: float = 0.0
    peak: float = 1.0
    engagement: float = 1.0
    energy_limit: float = 30000.0
    #: Slip speeds, rad/s, increasing from 0, of the friction table (empty: μ = 1).
    slip_speeds: tuple = ()
    #: μ(w)/μ(0) at each of slip_speeds (the first is 1).
    friction: tuple = ()

    def __post_init__(self):
        """Check the quantities, the two sides and the friction table."""
        super().__post_init__()
        _two_sides(self)
        speeds, mu = tuple(map(float, self.slip_speeds)), tuple(map(float, self.friction))
        if len(speeds) != len(mu) or len(speeds) == 1 or not all(
                map(math.isfinite, speeds + mu)) or any(
                b <= a for a, b in zip(speeds, speeds[1:])) or (
                speeds and (speeds[0] != 0.0 or mu[0] != 1.0 or min(mu) < 0.0)):
            raise ParameterError(
                f'{self.name}.slip_speeds/friction = {list(speeds)}/{list(mu)} is not allowed: '
                'two equally long lists (at least 2), speeds increasing from 0, '
                'friction factors >= 0 starting at 1')
        object.__setattr__(self, 'slip_speeds', speeds)
        object.__setattr__(self, 'friction', mu)

    def kinetic(self, slip_speed):
        """Return the sliding torque a passes to b at slip speed w, N·m (sign of w)."""
        w = abs(slip_speed)
        mu = float(np.interp(w, self.slip_speeds, self.friction)) if self.slip_speeds else 1.0
        return math.copysign(self.engagement * self.capacity * mu, slip_speed)

    @property
    def static(self):
        """Return the largest torque the stuck clutch holds, N·m."""
        return self.peak * self.engagement * self.capacity

    def constraints(self):
        """Return the stuck clutch, φa = φb: the linearization."""
        a, b = self.between
        return ((a, b, 1.0),)

    def connects(self):
        """Return a and b."""
        return tuple(self.between)

    def piecewise(self):
        """Return 'clutch': the stepper switches it between stuck and slipping."""
        return self.KIND


def _two_sides(element):
    """Refuse `between` that is not two different inertias (one line)."""
    if len(element.between) != 2 or len(set(element.between)) != 2:
        raise ParameterError(f'{element.name}.between = {list(element.between)!r} is not '
                             'allowed: two different inertias')

"""
A gearbox with selectable gears: an ideal gear whose ratio is one of a list (0: neutral).

In gear g (1…len(ratios)) it is Modelica's IdealGear with ratio ratios[g−1]
(φa = ratio·φb); in neutral (g = 0) its two sides turn freely. A change of
gear is a synchronizer's work: the stepper (hybrid.py) maps the motion onto
the new constraint keeping the momentum. The linearization
(assembly.assemble) is the gear selected.
"""

from dataclasses import dataclass
import math

from ..model import ParameterError
from .base import Element
from .clutch import _two_sides


@dataclass(frozen=True)
class Gearbox(Element):
    """Gears of `ratios` (a's speed / b's speed each), gear `gear` selected."""

    KIND = 'gearbox'
    between: tuple = ('', '')
    ratios: tuple = (1.0,)
    gear: int = 1

    def __post_init__(self):
        """Check the two sides, the ratios and the gear."""
        super().__post_init__()
        _two_sides(self)
        ratios = tuple(self.ratios) if isinstance(self.ratios, (list, tuple)) else ()
        if not ratios or not all(isinstance(r, (int, float)) and not isinstance(r, bool)
                                 and math.isfinite(r) and 1e-3 <= abs(r) <= 1e3
                                 for r in ratios):
            raise ParameterError(f'{self.name}.ratios = {self.ratios!r} is not allowed: a list '
                                 'of gear ratios, each of size 0.001 to 1000')
        object.__setattr__(self, 'ratios', tuple(map(float, ratios)))
        self.check_gear(self.gear)

    def check_gear(self, gear):
        """Return gear as an int if it is 0 (neutral) … len(ratios), else ParameterError."""
        if isinstance(gear, bool) or not isinstance(gear, int) or not 0 <= gear <= len(
                self.ratios):
            raise ParameterError(f'{self.name}.gear = {gear!r} is not allowed: an integer '
                                 f'0 (neutral) to {len(self.ratios)}')
        return gear

    def whole_quantities(self):
        """Return (key, low, high, meaning) of its whole-number quantities: the gear."""
        return (('gear', 0, len(self.ratios), 'gear selected (0: neutral)'),)

    def constraints(self):
        """Return φa = ratio·φb of the gear selected (none in neutral)."""
        if self.gear == 0:
            return ()
        a, b = self.between
        return ((a, b, self.ratios[self.gear - 1]),)

    def connects(self):
        """Return a and b."""
        return tuple(self.between)

    def piecewise(self):
        """Return 'gearbox': the stepper changes its constraint with the gear."""
        return self.KIND

"""An ideal rigid gear (Modelica's IdealGear: φ_a = ratio·φ_b, 0 = ratio·τ_a + τ_b)."""

from dataclasses import dataclass

from .base import Element, Quantity


@dataclass(frozen=True)
class IdealGear(Element):
    """
    A rigid gear pair: a turns `ratio` times as fast as b.

    The assembly removes the constraint by eliminating b's coordinate (b is
    then carried by a's, scaled by 1/ratio), so a gearbox's two sides need no
    stiff spring between them.
    """

    KIND = 'gear'
    QUANTITIES = (Quantity('ratio', '', 1e-3, 1e3, "a's speed / b's speed"),)
    between: tuple = ('', '')
    ratio: float = 1.0

    def constraints(self):
        """Return φ_a = ratio·φ_b."""
        a, b = self.between
        return ((a, b, self.ratio),)

    def connects(self):
        """Return a and b."""
        return tuple(self.between)

"""A rigid rotating inertia (Modelica's Inertia, openTorsion's Disk)."""

from dataclasses import dataclass

from .base import Element, Quantity


@dataclass(frozen=True)
class Inertia(Element):
    """A disc of moment of inertia `inertia`, kg·m², at its own shaft's speed."""

    KIND = 'inertia'
    QUANTITIES = (Quantity('inertia', 'kg·m²', 1e-6, 1e6, 'moment of inertia'),)
    inertia: float = 1.0

    def inertias(self):
        """Return itself."""
        return ((self.name, self.inertia),)

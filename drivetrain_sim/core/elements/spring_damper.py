"""A shaft: a linear spring and viscous damper, maybe behind a gear (Modelica's SpringDamper)."""

from dataclasses import dataclass

from .base import Element, Quantity, Spring


@dataclass(frozen=True)
class SpringDamper(Element):
    """
    Torque stiffness·twist + damping·twist' between inertias a and b.

    twist = φ_a/ratio − φ_b: with a ratio, an ideal gear of that ratio
    (a's speed / the shaft's) sits at a's end, so stiffness and damping are
    the physical shaft's on b's side (a propeller shaft before the final drive
    is written with its own stiffness, not one reduced by hand).
    """

    KIND = 'spring_damper'
    QUANTITIES = (
        Quantity('stiffness', 'N·m/rad', 1e-3, 1e9, 'torsional stiffness'),
        Quantity('damping', 'N·m·s/rad', 0.0, 1e6, 'viscous damping', 0.0),
        Quantity('ratio', '', 1e-3, 1e3, "gear ratio at a's end (a's speed / the shaft's)",
                 1.0),
    )
    between: tuple = ('', '')
    stiffness: float = 1.0
    damping: float = 0.0
    ratio: float = 1.0

    def springs(self):
        """Return the one spring-damper."""
        a, b = self.between
        return (Spring(a, b, self.stiffness, self.damping, self.ratio),)

    def connects(self):
        """Return a and b."""
        return tuple(self.between)

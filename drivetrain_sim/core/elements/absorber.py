"""A spring absorber: an inertia on a spring-damper on a host inertia (the paper's Jn, Cn, dn)."""

from dataclasses import dataclass

from .base import Element, Quantity, Spring


@dataclass(frozen=True)
class SpringAbsorber(Element):
    """
    A disc of `inertia` tied to the inertia `on` by stiffness and damping.

    Its disc is an inertia of the chain named after the absorber; tuned to
    √(stiffness/inertia) it takes the vibration of its host at that frequency
    (the paper's section 2).
    """

    KIND = 'spring_absorber'
    QUANTITIES = (
        Quantity('stiffness', 'N·m/rad', 1e-3, 1e9, 'absorber spring stiffness'),
        Quantity('inertia', 'kg·m²', 1e-6, 1e6, 'absorber disc inertia'),
        Quantity('damping', 'N·m·s/rad', 0.0, 1e6, 'absorber viscous damping', 0.0),
    )
    on: str = ''
    stiffness: float = 1.0
    inertia: float = 1.0
    damping: float = 0.0

    def inertias(self):
        """Return its disc."""
        return ((self.name, self.inertia),)

    def springs(self):
        """Return its spring-damper, host to disc."""
        return (Spring(self.on, self.name, self.stiffness, self.damping),)

    def connects(self):
        """Return the host."""
        return (self.on,)

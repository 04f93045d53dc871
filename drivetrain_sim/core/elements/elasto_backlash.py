"""
A shaft with backlash: Modelica's ElastoBacklash (a spring-damper with a free band).

With the twist t = φa/ratio − φb (as SpringDamper), total lash b (free
band ±b/2), τc the spring torque and τd = d·t' the damper's, the torque
from a to b is

    |t| ≤ b/2:       0                                 (in the gap)
    t > b/2:         τc = c·(t − b/2);  0 if τc + τd ≤ 0, else τc + min(τc, τd)
    t < −b/2:        τc = c·(t + b/2);  0 if τc + τd ≥ 0, else τc + max(τc, τd)

so it never pulls the flanks together and is continuous at contact (the
damper's share limited to the spring's). Each branch is linear: the stepper
(hybrid.py) takes them as modes. lash = 0 is the plain SpringDamper (no
limits on the damper). The linearization (assembly.assemble) is the shaft
in contact, its plain spring-damper.
"""

from dataclasses import dataclass

from .base import Quantity
from .spring_damper import SpringDamper

#: The branches of the torque, by the sign of the side in contact: the gap, the
#: spring and damper (τd ≤ τc), the spring doubled (τd > τc).
GAP, LINEAR, DOUBLED = 0, 1, 2


@dataclass(frozen=True)
class ElastoBacklash(SpringDamper):
    """A spring-damper with total lash `lash` (rad of b's side)."""

    KIND = 'elasto_backlash'
    QUANTITIES = SpringDamper.QUANTITIES + (
        Quantity('lash', 'rad', 0.0, 1.0, "total free play, on b's side", 0.0),)
    lash: float = 0.0

    def piecewise(self):
        """Return 'lash': the stepper switches its branches."""
        return 'lash'

    def branch(self, twist, rate):
        """Return the branch at a twist and twist rate: ±LINEAR, ±DOUBLED or GAP."""
        half = 0.5 * self.lash
        if self.lash == 0.0:
            return LINEAR
        side = 1 if twist > half else -1 if twist < -half else 0
        if side == 0:
            return GAP
        tc = self.stiffness * (twist - side * half)
        td = self.damping * rate
        if side * (tc + td) <= 0.0:
            return GAP
        return side * (DOUBLED if side * td > side * tc else LINEAR)

    def torque_at(self, twist, rate):
        """Return the ElastoBacklash torque from a to b, N·m."""
        b = self.branch(twist, rate)
        side = 1 if b > 0 else -1
        if b == GAP:
            return 0.0
        if self.lash == 0.0:
            return self.stiffness * twist + self.damping * rate
        tc = self.stiffness * (twist - side * 0.5 * self.lash)
        return 2.0 * tc if abs(b) == DOUBLED else tc + self.damping * rate

    def branch_terms(self, branch):
        """Return (stiffness, damping, offset) of a branch: τ = k·(t − offset) + d·t'."""
        if branch == GAP:
            return 0.0, 0.0, 0.0
        side = 1 if branch > 0 else -1
        offset = side * 0.5 * self.lash
        if abs(branch) == DOUBLED:
            return 2.0 * self.stiffness, 0.0, offset
        return self.stiffness, self.damping, offset

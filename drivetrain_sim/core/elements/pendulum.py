"""
An order-tuned centrifugal pendulum absorber on a host inertia (circular path).

Masses m (all the pendulums together, swinging in unison) hang at pivot
radius R on the host of angle θ; each swings by φ on a circular path of
radius r (the pendulum length) about its pivot. With Q = c·φ' + Ms(φ) the
torque of the damping and the stops on the swing, Lagrange's equations are

    φ'' + (1 + ρ·cos φ)·θ'' + ρ·θ'²·sin φ = −Q/(m r²),          ρ = R/r
    [J + m(R² + r² + 2Rr·cos φ)]·θ'' + m(r² + Rr·cos φ)·φ''
        − m·R·r·sin φ·(2θ'φ' + φ'²) = T

Linearized about a steady speed Ω the swing's frequency is Ω·√ρ: the
absorber is tuned to the engine order n = √(R/r), whatever the speed, and
R = n²·r here. Putting φ'' of the first equation into the second leaves

    J·θ'' = T + P,   P = τ(φ, φ', θ') − m R² sin²φ·θ''
    τ = m r² (1 + ρ cos φ)·(ρ θ'² sin φ + Q/(m r²)) + m R r sin φ·(2θ'φ' + φ'²)

P is the torque the pendulums put on their host (reaction()): the host
keeps its own inertia J, and the pendulums act on it as a torque of the
swing, its speed and the host's speed, but for the small term in θ''
(m R² sin²φ, zero at rest). The stops: an elastic contact of stiffness
stop_stiffness beyond ±travel, Ms = k_s·(|φ| − travel)·sign φ there.
docs/model.md ("The pendulum absorber") gives the limits. numpy only.
"""

from dataclasses import dataclass
import math

import numpy as np

from .base import Element, Quantity


@dataclass(frozen=True)
class PendulumAbsorber(Element):
    """
    Pendulums of total `mass` and length r on the inertia `on`, tuned to `order`.

    Its two states (swing φ, rad, and its speed) are the steppers' own
    (core.pendulum_step); it adds no inertia to the matrices: at rest it
    carries no torque, and its masses act through P alone.
    """

    KIND = 'pendulum_absorber'
    QUANTITIES = (
        Quantity('order', '', 0.1, 48.0, 'tuned engine order √(R/r) of the small swing'),
        Quantity('mass', 'kg', 1e-6, 1e3, 'mass of all its pendulums together'),
        Quantity('length', 'm', 1e-5, 1.0, 'pendulum length r: radius of the path about '
                 'the pivot'),
        Quantity('damping', 'N·m·s/rad', 0.0, 1e3, 'viscous damping of the swing', 0.0),
        Quantity('travel', 'rad', 1e-3, 3.0, 'swing to the stops, each way', 1.0),
        Quantity('stop_stiffness', 'N·m/rad', 0.0, 1e9,
                 'stiffness of the elastic stops on the swing beyond ±travel', 2000.0),
    )
    on: str = ''
    order: float = 2.0
    mass: float = 1.0
    length: float = 0.02
    damping: float = 0.0
    travel: float = 1.0
    stop_stiffness: float = 2000.0

    def connects(self):
        """Return the host."""
        return (self.on,)

    def torque(self):
        """Give the model of its state-dependent torque: the element itself (module docstring)."""
        return self

    # -- its physics, at one instant (the steppers and the outputs use these) --
    @property
    def ratio(self):
        """ρ = R/r = order²."""
        return self.order * self.order

    @property
    def pivot_radius(self):
        """R = order²·r, m."""
        return self.ratio * self.length

    @property
    def swing_inertia(self):
        """Give m r², kg·m²: the pendulums' inertia about their pivots."""
        return self.mass * self.length * self.length

    @property
    def rigid_inertia(self):
        """Give m (R + r)², kg·m²: the pendulums' inertia on the host at φ = 0 (held rigid)."""
        return self.mass * (self.pivot_radius + self.length) ** 2

    def stop_torque(self, swing):
        """Ms(φ): the stops' torque on the swing, N·m (0 within ±travel)."""
        excess = abs(swing) - self.travel
        return math.copysign(self.stop_stiffness * excess, swing) if excess > 0.0 else 0.0

    def internal(self, swing, swing_speed):
        """Q = c·φ' + Ms(φ), N·m: the torque of damping and stops on the swing."""
        return self.damping * swing_speed + self.stop_torque(swing)

    def swing_acceleration(self, swing, swing_speed, speed, acceleration):
        """φ'' from the swing, its speed and the host's speed θ' and acceleration θ''."""
        rho = self.ratio
        return (-(1.0 + rho * math.cos(swing)) * acceleration
                - rho * speed * speed * math.sin(swing)
                - self.internal(swing, swing_speed) / self.swing_inertia)

    def free_torque(self, swing, swing_speed, speed):
        """τ(φ, φ', θ'), N·m: P less its θ'' term (see the module docstring)."""
        rho, mr2 = self.ratio, self.swing_inertia
        s = math.sin(swing)
        return (mr2 * (1.0 + rho * math.cos(swing))
                * (rho * speed * speed * s + self.internal(swing, swing_speed) / mr2)
                + mr2 * rho * s * (2.0 * speed * swing_speed + swing_speed * swing_speed))

    def host_inertia(self, swing):
        """Give m R² sin²φ, kg·m²: the θ'' coupling the reaction keeps."""
        s = math.sin(swing)
        return self.mass * self.pivot_radius ** 2 * s * s

    def reaction(self, swing, swing_speed, speed, acceleration):
        """P, N·m: the torque on the host at host acceleration θ''."""
        return (self.free_torque(swing, swing_speed, speed)
                - self.host_inertia(swing) * acceleration)

    def reaction_parts(self, swing, swing_speed, speed):
        """Return free_torque() and host_inertia() of arrays (numpy: many outputs at once)."""
        rho, mr2 = self.ratio, self.swing_inertia
        if np.size(swing) == 1 and np.size(swing_speed) == 1 and np.size(speed) == 1:
            return self._reaction_parts_of_one(swing, swing_speed, speed)
        s, c = np.sin(swing), np.cos(swing)
        excess = np.abs(swing) - self.travel
        stop = np.where(excess > 0.0, np.copysign(self.stop_stiffness * excess, swing), 0.0)
        internal = self.damping * swing_speed + stop
        free = (mr2 * (1.0 + rho * c) * (rho * speed * speed * s + internal / mr2)
                + mr2 * rho * s * (2.0 * speed * swing_speed + swing_speed * swing_speed))
        return free, self.mass * self.pivot_radius ** 2 * s * s

    def _reaction_parts_of_one(self, swing, swing_speed, speed):
        """
        Return reaction_parts() of one instant by the same operations on floats.

        np.sin and np.cos of the swing as an array, as of many instants (the
        same function's bits); the rest is IEEE arithmetic either way.
        """
        rho, mr2 = self.ratio, self.swing_inertia
        angle, rate, theta = (np.asarray(x, float) for x in (swing, swing_speed, speed))
        shape = (angle.shape if angle.shape == rate.shape == theta.shape
                 else np.broadcast(angle, rate, theta).shape)
        s, c = np.sin(angle).item(), np.cos(angle).item()
        phi, rate, theta = angle.item(), rate.item(), theta.item()
        excess = abs(phi) - self.travel
        stop = math.copysign(self.stop_stiffness * excess, phi) if excess > 0.0 else 0.0
        internal = self.damping * rate + stop
        free = (mr2 * (1.0 + rho * c) * (rho * theta * theta * s + internal / mr2)
                + mr2 * rho * s * (2.0 * theta * rate + rate * rate))
        return (np.full(shape, free), np.full(shape, self.mass * self.pivot_radius ** 2 * s * s))

    def energy(self, swing, swing_speed, speed):
        """Return the pendulums' kinetic energy and the stops' spring energy, J."""
        r, big = self.length, self.pivot_radius
        w = speed + swing_speed
        kinetic = 0.5 * self.mass * (big * big * speed * speed + r * r * w * w
                                     + 2.0 * big * r * speed * w * math.cos(swing))
        excess = max(abs(swing) - self.travel, 0.0)
        return kinetic + 0.5 * self.stop_stiffness * excess * excess

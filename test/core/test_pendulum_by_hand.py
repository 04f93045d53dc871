"""
The pendulum absorber's reaction and energy at one instant (elements.pendulum), by hand.

- P, the torque on the host, straight from the two Lagrange equations of the
  module docstring (P = J·θ'' − T from the host's equation, φ'' from the
  swing's), not from their rearranged τ − m R² sin²φ·θ'': on and off the stops,
  damped, at a host acceleration θ'' ≠ 0, through every path that gives it
  (reaction(), reaction_parts() of one instant and of many).
- The kinetic energy from the pendulum mass's velocity as a vector,
  R·θ'·t(θ) + r·(θ' + φ')·t(θ + φ), t the unit tangent, and the stops'
  ½·k_s·(|φ| − travel)².
"""

import math

import numpy as np
import pytest

from drivetrain_sim.core.elements.pendulum import PendulumAbsorber

PENDULUM = PendulumAbsorber('pendulum', on='engine', order=2.0, mass=1.3, length=0.015,
                            damping=0.02, travel=0.8, stop_stiffness=2000.0)
#: (φ, φ', θ', θ''): a free swing, one on a stop (1.0 > 0.8), one backwards on the other.
INSTANTS = [(0.3, -4.0, 150.0, 800.0), (1.0, 2.5, 90.0, -1200.0),
            (-0.95, -7.0, 210.0, 300.0)]


def lagrange_reaction(e, swing, swing_speed, speed, acceleration):
    """P = J·θ'' − T of the host's Lagrange equation, its φ'' from the swing's equation."""
    m, r = e.mass, e.length
    big = e.order ** 2 * r
    excess = abs(swing) - e.travel
    q = e.damping * swing_speed + (math.copysign(e.stop_stiffness * excess, swing)
                                   if excess > 0.0 else 0.0)
    swing_acc = (-(1.0 + big / r * math.cos(swing)) * acceleration
                 - big / r * speed ** 2 * math.sin(swing) - q / (m * r * r))
    # [J + m(R² + r² + 2Rr cos φ)]·θ'' + m(r² + Rr cos φ)·φ'' − m R r sin φ (2θ'φ' + φ'²) = T
    return (-m * (big ** 2 + r * r + 2.0 * big * r * math.cos(swing)) * acceleration
            - m * (r * r + big * r * math.cos(swing)) * swing_acc
            + m * big * r * math.sin(swing) * (2.0 * speed * swing_speed + swing_speed ** 2))


@pytest.mark.parametrize('instant', INSTANTS)
def test_the_reaction_is_the_lagrange_equations_on_every_path(instant):
    swing, swing_speed, speed, acceleration = instant
    expected = lagrange_reaction(PENDULUM, *instant)
    scale = PENDULUM.rigid_inertia * (speed ** 2 + abs(acceleration))
    assert abs(expected) > 1e-3 * scale
    tolerance = 1e-12 * scale
    assert PENDULUM.reaction(*instant) == pytest.approx(expected, abs=tolerance)
    free, host = PENDULUM.reaction_parts(swing, swing_speed, speed)       # one instant
    assert free - host * acceleration == pytest.approx(expected, abs=tolerance)
    free, host = PENDULUM.reaction_parts(np.full(3, swing), np.full(3, swing_speed),
                                         np.full(3, speed))              # many instants
    assert np.allclose(free - host * acceleration, expected, rtol=0.0, atol=tolerance)


@pytest.mark.parametrize('instant', INSTANTS)
def test_the_energy_is_the_mass_s_velocity_squared_and_the_stops_spring(instant):
    swing, swing_speed, speed, _ = instant
    theta = 0.7                                   # the host's angle: the energy ignores it
    big, r = PENDULUM.order ** 2 * PENDULUM.length, PENDULUM.length

    def tangent(angle):
        return np.array([-math.sin(angle), math.cos(angle)])

    velocity = big * speed * tangent(theta) + r * (speed + swing_speed) * tangent(theta + swing)
    excess = max(abs(swing) - PENDULUM.travel, 0.0)
    expected = (0.5 * PENDULUM.mass * velocity @ velocity
                + 0.5 * PENDULUM.stop_stiffness * excess ** 2)
    assert PENDULUM.energy(swing, swing_speed, speed) == pytest.approx(expected, rel=1e-13)

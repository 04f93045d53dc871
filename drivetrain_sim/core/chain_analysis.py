"""
Natural frequencies, mode shapes, steady response and the Campbell diagram of any chain.

For an assembled chain (elements.assembly) M q'' + C q' + K q = f: the
undamped modes solve K·v = ω²·M·v (M diagonal, so through the symmetric
M^-1/2·K·M^-1/2); the shapes are given at every inertia (φ = T·v), the
largest |component| 1. The steady response to an engine torque of one
harmonic solves (K − ω²M + iωC)·q = Tᵀ_e. A linear chain's natural
frequencies do not change with engine speed, so its Campbell diagram is
flat lines, and an order k crosses mode r at engine speed ω_r/k. A chain
with pendulum absorbers is linearized about rigid rotation at each engine
speed (linearized()): the swings' centrifugal stiffness grows with the
speed squared, so its frequencies rise with it, and each pendulum is an
order line of its own (pendulum_orders()). No ROS.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .elements.assembly import Assembly

#: A frequency below this fraction of the largest is the rigid-body mode.
_RIGID = 1e-9


@dataclass(frozen=True)
class ChainModes:
    """Elastic modes: frequencies rad/s (increasing), shapes (mode, inertia), inertia names."""

    names: tuple
    frequencies: np.ndarray
    shapes: np.ndarray


def modes(a: Assembly) -> ChainModes:
    """Return the elastic (non-rigid) undamped modes of the chain."""
    scale = 1.0 / np.sqrt(np.diag(a.mass))
    sym = a.stiffness * np.outer(scale, scale)
    eigenvalues, vectors = np.linalg.eigh((sym + sym.T) / 2.0)
    omega2 = np.clip(eigenvalues, 0.0, None)
    keep = omega2 > _RIGID * omega2.max() if omega2.max() > 0 else np.zeros(len(omega2), bool)
    shapes = (a.transform @ (vectors[:, keep] * scale[:, None])).T
    for s in shapes:
        s /= s[np.argmax(np.abs(s))]
    return ChainModes(names=a.names, frequencies=np.sqrt(omega2[keep]), shapes=shapes)


@dataclass(frozen=True)
class ChainResponse:
    """Steady response to 1 N·m at the engine: complex amplitudes of angles and spring torques."""

    frequency: np.ndarray
    angles: np.ndarray          # (frequency, inertia), rad per N·m
    torques: np.ndarray         # (frequency, spring), N·m per N·m


def forced_response(a: Assembly, frequency: ArrayLike) -> ChainResponse:
    """Solve (K − ω²M + iωC)·q = Tᵀ_e·1 N·m at each ω (rad/s, > 0)."""
    w = np.atleast_1d(np.asarray(frequency, float))
    force = a.transform[a.engine].astype(complex)
    q = np.array([np.linalg.solve(a.stiffness - x * x * a.mass + 1j * x * a.damping, force)
                  for x in w])
    twist = q @ a.twists.T
    return ChainResponse(frequency=w, angles=q @ a.transform.T,
                         torques=twist * (a.spring_stiffness + 1j * w[:, None]
                                          * a.spring_damping))


@dataclass(frozen=True)
class Campbell:
    """
    A Campbell diagram: natural frequencies against engine speed and the order lines.

    speeds: engine speeds, rad/s; frequencies: (speed, mode) rad/s; orders:
    the engine orders; crossings: (order, mode, engine speed rad/s) where
    order·ω equals a natural frequency within the speed range.
    """

    speeds: np.ndarray
    frequencies: np.ndarray
    orders: tuple
    crossings: tuple
    #: (name, order) of each pendulum absorber: its tuned order in engine revolutions.
    absorber_orders: tuple = ()

    def as_json(self):
        """Return the diagram's numbers as a JSON-ready dict."""
        return {'speeds': self.speeds.tolist(),
                'natural_frequencies': self.frequencies.tolist(),
                'orders': list(self.orders),
                'crossings': [{'order': k, 'mode': m, 'engine_speed': s,
                               'frequency': k * s} for k, m, s in self.crossings],
                'absorber_orders': [{'name': n, 'order': k} for n, k in self.absorber_orders]}


def campbell(a: Assembly, speeds: ArrayLike, orders: ArrayLike | None = None) -> Campbell:
    """Campbell diagram of the chain over engine speeds (rad/s) for its orders (or those given)."""
    speeds = np.asarray(speeds, float)
    if orders is None:
        orders = [o.order for o in a.description.orders]
    orders = tuple(float(k) for k in orders)
    if a.pendulums:
        return _campbell_of_pendulums(a, speeds, orders)
    f = modes(a).frequencies
    low, high = speeds.min(), speeds.max()
    crossings = tuple((k, m, float(w / k)) for k in orders for m, w in enumerate(f)
                      if low <= w / k <= high)
    return Campbell(speeds=speeds, frequencies=np.tile(f, (len(speeds), 1)), orders=orders,
                    crossings=crossings)


# -- chains with pendulum absorbers: linearized about a steady engine speed ------------

@dataclass(frozen=True)
class LinearChain:
    """
    M x'' + C x' + K x = f of a chain with pendulums, about rigid rotation at one speed.

    x = (the coordinates q, then each pendulum's swing φ). Linearized about
    φ = 0 at engine speed Ω (elements.pendulum's equations): the host's row
    gains the masses' inertia m(R + r)², host and swing are coupled by
    m r (R + r), the swing has inertia m r², the centrifugal stiffness
    m R r θ'², its damping c; the Coriolis terms are of second order.
    speed: Ω, rad/s; host_speeds: each pendulum's host speed θ' there.
    """

    speed: float
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    host_speeds: tuple


def host_speed_ratios(a: Assembly) -> tuple:
    """Return each pendulum's host speed per engine speed in rigid rotation."""
    if not a.pendulums:
        return ()
    if len(a.twists):
        mode = np.linalg.svd(a.twists)[2][-1]
    else:
        mode = np.ones(a.size)
    engine = a.transform[a.engine] @ mode
    return tuple(float(f * mode[c] / engine) for _, c, f in a.pendulums)


def pendulum_orders(a: Assembly) -> tuple:
    """Return (name, order in engine revolutions) of each pendulum: its order × host ratio."""
    return tuple((e.name, e.order * abs(r))
                 for (e, _, _), r in zip(a.pendulums, host_speed_ratios(a)))


def linearized(a: Assembly, speed: float) -> LinearChain:
    """Return the LinearChain of a at engine speed `speed` (rad/s)."""
    n, p = a.size, len(a.pendulums)
    mass = np.zeros((n + p, n + p))
    mass[:n, :n] = a.mass
    damping = np.zeros_like(mass)
    damping[:n, :n] = a.damping
    stiffness = np.zeros_like(mass)
    stiffness[:n, :n] = a.stiffness
    hosts = tuple(r * speed for r in host_speed_ratios(a))
    for k, ((e, c, f), host) in enumerate(zip(a.pendulums, hosts)):
        s = n + k
        mass[c, c] += f * f * e.rigid_inertia
        mass[c, s] = mass[s, c] = f * e.mass * e.length * (e.length + e.pivot_radius)
        mass[s, s] = e.swing_inertia
        damping[s, s] = e.damping
        stiffness[s, s] = e.mass * e.pivot_radius * e.length * host * host
    return LinearChain(speed=float(speed), mass=mass, damping=damping, stiffness=stiffness,
                       host_speeds=hosts)


def linear_frequencies(chain: LinearChain) -> np.ndarray:
    """Return the undamped natural frequencies (rad/s, increasing) less the rigid mode."""
    from scipy.linalg import eigh
    omega2 = np.clip(eigh(chain.stiffness, chain.mass, eigvals_only=True), 0.0, None)
    keep = omega2 > _RIGID * omega2.max() if omega2.max() > 0 else np.zeros(len(omega2), bool)
    return np.sqrt(omega2[keep])


def order_response(a: Assembly, speeds: ArrayLike, order: float) -> ChainResponse:
    """
    Steady response to 1 N·m of engine order `order` at each engine speed (rad/s).

    forced_response() with the pendulums: at each speed the LinearChain
    there, excited at ω = order·speed (its centrifugal stiffness moves with
    the speed, so the response is not one curve in ω). angles: the inertias'.
    """
    speeds = np.atleast_1d(np.asarray(speeds, float))
    n = a.size
    q = []
    for speed in speeds:
        lin = linearized(a, speed)
        w = order * speed
        force = np.zeros(len(lin.mass), complex)
        force[:n] = a.transform[a.engine]
        q.append(np.linalg.solve(lin.stiffness - w * w * lin.mass + 1j * w * lin.damping,
                                 force)[:n])
    q = np.array(q).reshape(len(speeds), n)
    w = order * speeds
    twist = q @ a.twists.T
    return ChainResponse(frequency=w, angles=q @ a.transform.T,
                         torques=twist * (a.spring_stiffness + 1j * w[:, None]
                                          * a.spring_damping))


def _campbell_of_pendulums(a, speeds, orders):
    """campbell() of a chain with pendulums: the frequencies move with the speed."""
    f = np.array([linear_frequencies(linearized(a, s)) for s in speeds])
    crossings = []
    for k in orders:
        for m in range(f.shape[1]):
            gap = f[:, m] - k * speeds
            for i in np.flatnonzero(np.sign(gap[:-1]) * np.sign(gap[1:]) < 0):
                t = gap[i] / (gap[i] - gap[i + 1])
                crossings.append((k, m, float(speeds[i] + t * (speeds[i + 1] - speeds[i]))))
    return Campbell(speeds=speeds, frequencies=f, orders=orders, crossings=tuple(crossings),
                    absorber_orders=pendulum_orders(a))

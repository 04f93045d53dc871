"""
Natural frequencies, mode shapes, steady response and the Campbell diagram of any chain.

For an assembled chain (elements.assembly) M q'' + C q' + K q = f: the
undamped modes solve K·v = ω²·M·v (M diagonal, so through the symmetric
M^-1/2·K·M^-1/2); the shapes are given at every inertia (φ = T·v), the
largest |component| 1. The steady response to an engine torque of one
harmonic solves (K − ω²M + iωC)·q = Tᵀ_e. A linear chain's natural
frequencies do not change with engine speed, so its Campbell diagram is
flat lines, and an order k crosses mode r at engine speed ω_r/k. No ROS.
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

    def as_json(self):
        """Return the diagram's numbers as a JSON-ready dict."""
        return {'speeds': self.speeds.tolist(),
                'natural_frequencies': self.frequencies.tolist(),
                'orders': list(self.orders),
                'crossings': [{'order': k, 'mode': m, 'engine_speed': s,
                               'frequency': k * s} for k, m, s in self.crossings]}


def campbell(a: Assembly, speeds: ArrayLike, orders: ArrayLike | None = None) -> Campbell:
    """Campbell diagram of the chain over engine speeds (rad/s) for its orders (or those given)."""
    speeds = np.asarray(speeds, float)
    if orders is None:
        orders = [o.order for o in a.description.orders]
    orders = tuple(float(k) for k in orders)
    f = modes(a).frequencies
    low, high = speeds.min(), speeds.max()
    crossings = tuple((k, m, float(w / k)) for k in orders for m, w in enumerate(f)
                      if low <= w / k <= high)
    return Campbell(speeds=speeds, frequencies=np.tile(f, (len(speeds), 1)), orders=orders,
                    crossings=crossings)

"""
One step of a described chain (elements.assembly) by exponential collocation.

The chain x' = A·x + B·u(x), x = (q1, q1', …, qn, qn'), u = (Te, −Tload),
steps as the paper's chain does in collocation.py (the same two Gauss
points, Taylor prediction and ITERATIONS fixed-point passes, the same
exact weights from step_matrices_of), with the engine torque of several
orders (elements.excitation):

    Te = Mg(ω) + Σ_k a_k(ω, Mg)·cos(k·(θ + θ0) + ψ_k)

θ, ω the engine inertia's angle and speed, θ0 the crank offset (so θ + θ0
is the crank angle, 0 at the start of the run). The state is augmented
with Mg and Tload at the present state: z = (x, Mg, Tload). This module is
the pure-Python reference of the compiled chain kernel (_kernel.c). No ROS.
"""

import math

import numpy as np

from .collocation import ITERATIONS, NODES


class ChainTorques:
    """u(x) of a chain: the engine model, the load model, the orders, where they act."""

    def __init__(self, engine, load, orders, crank_offset, engine_at, load_at):
        """engine_at, load_at: (coordinate, factor) of the engine's and the load's inertia."""
        self.engine, self.load, self.orders = engine, load, tuple(orders)
        self.crank_offset = crank_offset
        self.engine_at, self.load_at = engine_at, load_at

    def excitation(self, angle, speed, mean):
        """Σ_k a_k(ω, Mg)·cos(k·(θ + θ0) + ψ_k) at engine angle θ, speed ω, Mg."""
        crank = angle + self.crank_offset
        return sum(o.amplitude_at(speed, mean) * math.cos(o.order * crank + o.phase)
                   for o in self.orders)

    def excitation_many(self, angle, speed, mean):
        """excitation() of arrays of angles, speeds and Mg (numpy, for many outputs at once)."""
        crank = np.asarray(angle, float) + self.crank_offset
        speed, mean = np.asarray(speed, float), np.asarray(mean, float)
        shape = np.broadcast(crank, speed, mean).shape
        total = np.zeros(shape)
        if not self.orders:
            return total
        # Every order at once, each element by the arithmetic of one order at a time
        # (a + k·Mg, times its table, times cos(k·θ + ψ)); the sum in the orders' order.
        amplitude, per_mean, order, phase, tables = _order_arrays(self.orders)
        if total.size == 1:
            # One sample (a node's cycle): the same operations on floats, np.cos on
            # the orders' array as on many samples' (the same function's bits).
            c, w, g = float(crank.flat[0]), float(speed.flat[0]), float(mean.flat[0])
            # A node's cycle asks for its end's sample twice (a stuck clutch's record,
            # the outputs' engine torque): the last one's value, kept with its inputs.
            last = _LAST_SAMPLE[0]
            if last is not None and last[0] is self.orders and last[1] == (c, w, g):
                total[...] = last[2]
                return total
            a = [x + y * g for x, y in zip(amplitude.tolist(), per_mean.tolist())]
            for k, speeds, scale in tables:
                a[k] = a[k] * float(np.interp(w, speeds, scale))
            value = 0.0
            for x, y in zip(a, np.cos(order * c + phase).tolist()):
                value = value + x * y
            _LAST_SAMPLE[0] = (self.orders, (c, w, g), value)
            total[...] = value
            return total
        a = amplitude + per_mean * mean[..., None]
        if tables:
            a = np.array(np.broadcast_to(a, shape + a.shape[-1:]))
            for k, speeds, scale in tables:
                a[..., k] = a[..., k] * np.interp(speed, speeds, scale)
        terms = a * np.cos(order * crank[..., None] + phase)
        for k in range(len(self.orders)):
            total = total + terms[..., k]
        return total

    def at(self, angle, engine_speed, load_speed):
        """Return (Te, −Tload) at the engine's angle and speed and the load's speed."""
        mean = self.engine.torque(engine_speed)
        return (mean + self.excitation(angle, engine_speed, mean),
                -self.load.torque(load_speed))


_ORDER_ARRAYS = {}
#: excitation_many's last sample of one: (orders, (crank, speed, Mg), value). Equal inputs
#: give equal bits (a signed zero among them too: it leaves the sum as it is).
_LAST_SAMPLE = [None]


def cached_by_identity(cache, key, build):
    """
    Return build(key), kept in `cache` while `key` is the same object (not an equal one).

    The orders of a description are immutable tuples, rebuilt when they change: their
    identity is their version. The cache is cleared past 64 entries.
    """
    entry = cache.get(id(key))
    if entry is None or entry[0] is not key:
        if len(cache) > 64:
            cache.clear()
        entry = cache[id(key)] = (key, build(key))
    return entry[1]


def _order_arrays(orders):
    """Return (amplitudes, per mean torque, orders, phases, speed tables) of an order tuple."""
    return cached_by_identity(_ORDER_ARRAYS, orders, lambda orders: (
        np.array([o.amplitude for o in orders], float),
        np.array([o.per_mean_torque for o in orders], float),
        np.array([o.order for o in orders], float),
        np.array([o.phase for o in orders], float),
        tuple((k, o.speeds, o.scale) for k, o in enumerate(orders) if o.speeds)))


def step(z: np.ndarray, m, torques: ChainTorques) -> np.ndarray:
    """Return z one step of m.h on (m: collocation.StepMatrices of the chain)."""
    n2 = len(z) - 2
    x = z[:n2]
    (ce, fe), (cl, fl) = torques.engine_at, torques.load_at
    ie, il = 2 * ce, 2 * cl + 1
    u0 = np.array([z[n2] + torques.excitation(fe * x[ie], fe * x[ie + 1], z[n2]), -z[n2 + 1]])
    acc = m.a @ x + m.b @ u0
    u = []
    for c in NODES:
        tau = c * m.h
        u.append(torques.at(fe * (x[ie] + x[ie + 1] * tau + 0.5 * acc[ie + 1] * tau * tau),
                            fe * (x[ie + 1] + acc[ie + 1] * tau), fl * (x[il] + acc[il] * tau)))
    u = np.array(u)
    for _ in range(ITERATIONS):
        stages = [m.stage_expm[i] @ x + m.stage_weights[i, 0] @ u[0]
                  + m.stage_weights[i, 1] @ u[1] for i in range(2)]
        u = np.array([torques.at(fe * s[ie], fe * s[ie + 1], fl * s[il]) for s in stages])
    out = np.empty(n2 + 2)
    out[:n2] = m.expm_h @ x + m.weights[0] @ u[0] + m.weights[1] @ u[1]
    out[n2] = torques.engine.torque(fe * out[ie + 1])
    out[n2 + 1] = torques.load.torque(fl * out[il])
    return out

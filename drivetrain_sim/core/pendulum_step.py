"""
One step of a described chain with pendulum absorbers (elements.pendulum).

The chain steps as chain_step does (exponential collocation: the linear
part exact, the torques at the two Gauss points of the step); each
pendulum's reaction P_k (elements.pendulum: J·θ'' = T + P) is one more
torque at its host, taken at the same two points, its exact weights built
as the engine torque's are (collocation.step_matrices_of of the column of
a torque on the host). The pendulum's own states (swing φ, φ') are
integrated within the step by RK4 sub-steps against the host's motion:
its speed θ'(τ) the quartic through θ'(0), θ''(0) and the collocation's
θ' at c1·h, c2·h and h, θ'' its derivative. The sub-steps end on the Gauss
points; their number keeps the swing's fastest frequency (n·θ', and the
stops' contact where the swing can reach them in the step) to
SUBSTEP_PHASE rad a sub-step, at most MAX_SUBSTEPS between two points
(bounded work per step). The stage torques, P included, are found by
ITERATIONS fixed-point passes as the chain's (each divides the error in P
by about (m(R+r)²/J)·(1 − cos n·θ'·h): 0.05 for the shipped car at 6000 rpm
and 1 ms). This module is the pure-Python reference of the kernel's
pendulum path. No ROS.
"""

from dataclasses import dataclass
import math

import numpy as np

from .collocation import ITERATIONS, NODES, step_matrices_of

#: The swing's phase a sub-step may take, rad (RK4: 2e-6 of frequency error).
SUBSTEP_PHASE = 0.25
#: The most sub-steps between two points of the step (0, c1·h, c2·h, h).
MAX_SUBSTEPS = 16
#: The three intervals the step is cut in by its Gauss points, fractions of h.
INTERVALS = (NODES[0], NODES[1] - NODES[0], 1.0 - NODES[1])


@dataclass(frozen=True)
class PendulumMatrices:
    """
    What one step needs of the pendulums of a chain at step h.

    elements: the PendulumAbsorbers; coordinate, factor: their hosts' (θ =
    factor·q); per_mass: factor / M of the host coordinate; weights (P, 2, 2n):
    the weight of P_k at node j in x(h); stage_weights (P, 2, 2, 2n): at node
    j in the state at stage i; poly (5, 5): the speed quartic's coefficients
    from (θ'(0), h·θ''(0), θ'(c1 h), θ'(c2 h), θ'(h)).
    """

    h: float
    elements: tuple
    coordinate: tuple
    factor: tuple
    per_mass: tuple
    weights: np.ndarray
    stage_weights: np.ndarray
    poly: np.ndarray


def speed_polynomial():
    """Return the (5, 5) map from the data to the quartic's coefficients (s = τ/h)."""
    c1, c2 = NODES
    rows = [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0],
            [c1 ** k for k in range(5)], [c2 ** k for k in range(5)], [1.0] * 5]
    return np.linalg.inv(np.array(rows))


def pendulum_matrices(assembly, a, h) -> PendulumMatrices:
    """Build the PendulumMatrices of an Assembly with state matrix a at step h."""
    n2 = a.shape[0]
    count = len(assembly.pendulums)
    weights = np.zeros((count, 2, n2))
    stage_weights = np.zeros((count, 2, 2, n2))
    masses = np.diag(assembly.mass)
    per_mass = tuple(f / masses[c] for _, c, f in assembly.pendulums)
    for first in range(0, count, 2):
        # Two hosts' torque columns a call: the weights come out as the engine's do.
        pair = range(first, min(first + 2, count))
        b = np.zeros((n2, 2))
        for col, k in enumerate(pair):
            b[2 * assembly.pendulums[k][1] + 1, col] = per_mass[k]
        m = step_matrices_of(a, b, h)
        for col, k in enumerate(pair):
            weights[k] = m.weights[:, :, col]
            stage_weights[k] = m.stage_weights[:, :, :, col]
    return PendulumMatrices(
        h=float(h), elements=tuple(e for e, _, _ in assembly.pendulums),
        coordinate=tuple(c for _, c, _ in assembly.pendulums),
        factor=tuple(f for _, _, f in assembly.pendulums), per_mass=per_mass,
        weights=weights, stage_weights=stage_weights, poly=speed_polynomial())


def substeps(e, swing, swing_speed, speed, h):
    """Return the sub-steps of each of the three intervals for this pendulum and step."""
    rate = e.ratio * speed * speed
    if abs(swing) + abs(swing_speed) * h >= e.travel:
        rate += e.stop_stiffness / e.swing_inertia
    omega_h = math.sqrt(rate) * h / SUBSTEP_PHASE
    return tuple(min(MAX_SUBSTEPS, max(1, math.ceil(length * omega_h)))
                 for length in INTERVALS)


def host_accelerations(pm, pendulum_states, speeds, rest):
    """
    Return each pendulum's θ'' and P at one instant, the host's θ'' exact.

    rest: q'' of every coordinate without the pendulums (A·x + B·u, odd
    entries); speeds: each pendulum's θ'. J·θ'' = T + τ − m R² sin²φ·θ'' is
    solved for θ'' coordinate by coordinate (pendulums sharing a host add up).
    """
    top, bottom = {}, {}
    free = []
    for k, e in enumerate(pm.elements):
        c, f = pm.coordinate[k], pm.factor[k]
        swing, swing_speed = pendulum_states[k]
        tau = e.free_torque(swing, swing_speed, speeds[k])
        free.append(tau)
        top[c] = top.get(c, rest[c]) + pm.per_mass[k] * tau
        bottom[c] = bottom.get(c, 1.0) + pm.per_mass[k] * f * e.host_inertia(swing)
    accelerations = [pm.factor[k] * top[c] / bottom[c] for k, c in enumerate(pm.coordinate)]
    reactions = [free[k] - e.host_inertia(pendulum_states[k][0]) * accelerations[k]
                 for k, e in enumerate(pm.elements)]
    return accelerations, reactions


def reactions_of(pm, rest, speeds, w):
    """
    Return each pendulum's reaction P at many instants, (rows, pendulums), hosts' θ'' exact.

    As host_accelerations, for rows at once: rest (rows, coordinates) the
    q'' without the pendulums, speeds (rows, pendulums) their hosts' θ', w
    (rows, pendulums, 2) their (φ, φ').
    """
    parts = [e.reaction_parts(w[:, k, 0], w[:, k, 1], speeds[:, k])
             for k, e in enumerate(pm.elements)]
    top, bottom = rest.copy(), np.ones_like(rest)
    for (free, host), c, f, per_mass in zip(parts, pm.coordinate, pm.factor, pm.per_mass):
        top[:, c] += per_mass * free
        bottom[:, c] += per_mass * f * host
    return np.column_stack([free - host * f * top[:, c] / bottom[:, c]
                            for (free, host), c, f in zip(parts, pm.coordinate, pm.factor)])


def _horner(coefficients, s):
    """Return p(s) and dp/ds of the quartic."""
    c0, c1, c2, c3, c4 = coefficients
    return (c0 + s * (c1 + s * (c2 + s * (c3 + s * c4))),
            c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4))))


def swing(e, start, coefficients, h, counts):
    """
    RK4 sub-steps of one pendulum over the step against the host's speed quartic.

    Return its (φ, φ', θ', θ'') at c1·h, c2·h and h.
    """
    phi, rate = start
    s = 0.0
    ends = []
    for length, count in zip(INTERVALS, counts):
        ds = length / count
        dt = ds * h
        for _ in range(count):
            v, a = _horner(coefficients, s)
            k1p, k1v = rate, e.swing_acceleration(phi, rate, v, a / h)
            v, a = _horner(coefficients, s + 0.5 * ds)
            k2p = rate + 0.5 * dt * k1v
            k2v = e.swing_acceleration(phi + 0.5 * dt * k1p, k2p, v, a / h)
            k3p = rate + 0.5 * dt * k2v
            k3v = e.swing_acceleration(phi + 0.5 * dt * k2p, k3p, v, a / h)
            v, a = _horner(coefficients, s + ds)
            k4p = rate + dt * k3v
            k4v = e.swing_acceleration(phi + dt * k3p, k4p, v, a / h)
            phi += dt / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p)
            rate += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            s += ds
        v, a = _horner(coefficients, s)
        ends.append((phi, rate, v, a / h))
    return ends


def advance(x, w, m, pm: PendulumMatrices, u0, inputs, predict):
    """
    Return (x(h), w(h), stages, their inputs): one step of m.h of x and the swings w.

    The core of step() and of a hybrid mode's step (hybrid.HybridSimulator):
    m: the linear system's collocation.StepMatrices (inputs u through m.b);
    u0: the inputs at x; inputs(s): the inputs at a stage state s;
    predict(acc): the inputs at the two Gauss points from the state's
    acceleration acc (the pendulums' reactions in it).
    """
    h = m.h
    acc = m.a @ x + m.b @ u0
    speeds = [pm.factor[k] * x[2 * c + 1] for k, c in enumerate(pm.coordinate)]
    start_acc, p0 = host_accelerations(pm, w, speeds, acc[1::2])
    for k, c in enumerate(pm.coordinate):
        acc[2 * c + 1] += pm.per_mass[k] * p0[k]
    counts = [substeps(e, w[k][0], w[k][1], speeds[k], h) for k, e in enumerate(pm.elements)]
    u = predict(acc)
    p = np.array([[r, r] for r in p0]).reshape(len(p0), 2)
    ends = None
    stages = None
    for _ in range(ITERATIONS):
        stages = [m.stage_expm[i] @ x + m.stage_weights[i, 0] @ u[0]
                  + m.stage_weights[i, 1] @ u[1]
                  + sum(pm.stage_weights[k, i, 0] * p[k, 0] + pm.stage_weights[k, i, 1] * p[k, 1]
                        for k in range(len(p))) for i in range(2)]
        end = (m.expm_h @ x + m.weights[0] @ u[0] + m.weights[1] @ u[1]
               + sum(pm.weights[k, 0] * p[k, 0] + pm.weights[k, 1] * p[k, 1]
                     for k in range(len(p))))
        u = np.array([inputs(s) for s in stages])
        ends = []
        for k, e in enumerate(pm.elements):
            row, f = 2 * pm.coordinate[k] + 1, pm.factor[k]
            data = np.array([speeds[k], h * start_acc[k], f * stages[0][row],
                             f * stages[1][row], f * end[row]])
            ends.append(swing(e, w[k], pm.poly @ data, h, counts[k]))
            p[k] = [e.reaction(*ends[k][i]) for i in range(2)]
    out = (m.expm_h @ x + m.weights[0] @ u[0] + m.weights[1] @ u[1]
           + sum(pm.weights[k, 0] * p[k, 0] + pm.weights[k, 1] * p[k, 1]
                 for k in range(len(p))))
    w_out = np.array([[e[2][0], e[2][1]] for e in ends]).reshape(len(pm.elements), 2)
    return out, w_out, stages, u


def step(z, w, m, pm: PendulumMatrices, torques):
    """
    Return (z, w) one step of m.h on: z as chain_step.step's, w the pendulums' (φ, φ').

    m: the chain's collocation.StepMatrices; pm: pendulum_matrices(); torques:
    chain_step.ChainTorques.
    """
    n2 = len(z) - 2
    x = z[:n2]
    (ce, fe), (cl, fl) = torques.engine_at, torques.load_at
    ie, il = 2 * ce, 2 * cl + 1
    h = m.h
    u0 = np.array([z[n2] + torques.excitation(fe * x[ie], fe * x[ie + 1], z[n2]), -z[n2 + 1]])

    def predict(acc):
        u = []
        for c in NODES:
            tau = c * h
            u.append(torques.at(fe * (x[ie] + x[ie + 1] * tau + 0.5 * acc[ie + 1] * tau * tau),
                                fe * (x[ie + 1] + acc[ie + 1] * tau),
                                fl * (x[il] + acc[il] * tau)))
        return np.array(u)

    def inputs(s):
        return torques.at(fe * s[ie], fe * s[ie + 1], fl * s[il])

    x_end, w_out, _, _ = advance(x, w, m, pm, u0, inputs, predict)
    out = np.empty(n2 + 2)
    out[:n2] = x_end
    out[n2] = torques.engine.torque(fe * out[ie + 1])
    out[n2 + 1] = torques.load.torque(fl * out[il])
    return out, w_out

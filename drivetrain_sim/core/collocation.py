"""
Exponential collocation: the step of eq. (1) when its torques depend on the state.

With an engine order (ωe = order·φ1', so Te = Mg + MB·cos(order·φ1 + φ0)),
a road load Tload(φ2') or a throttle through the full-load map Mg(φ1'),
eq. (1) is x' = A·x + B·u(x) with the linear part A exact and the torques
u = (Te, −Tload) a function of the state. Over a step the variation of
constants gives, exactly,

    x(h) = e^{Ah}·x(0) + ∫0^h e^{A(h−τ)}·B·u(τ) dτ.

Here u(τ) is replaced by the line through its values at the two Gauss
points c1,2 = 1/2 ∓ √3/6 of the step, and that line is integrated against
e^{A(h−τ)} exactly (the weights W_j below come from one matrix exponential
of an augmented matrix). The values at the Gauss points are those of the
states there, x(c_i·h) = e^{A c_i h}·x(0) + Σ_j V_ij·u_j, found by fixed-point
iteration from a Taylor prediction (φ + φ'·τ + φ''·τ²/2, speeds + φ''·τ).
This is the two-stage Gauss collocation method in exponential form: fourth
order in h for smooth torques (measured: the error falls 16× per halving),
exact for the linear part and for constant torques, whatever the step. A
full-load map that is linear between its points has kinks, where the order
drops locally (measured on the built-in run-up: 1.4e-4 of the peak shaft
torque at h = 0.5 ms, against 6.3e-3 for the former midpoint hold at
0.1 ms; docs/kernel.md).

Each fixed-point iteration divides the error by about h²·order·MB/J1
(8e-4 at h = 0.5 ms), so ITERATIONS = 3 after the prediction leave the
stage values converged (measured on the 60-s run-up: 6e-8 N·m, 8e-11 of
the peak, from 5 iterations).

With a fixed frequency (order 0) the excitation at the Gauss points is
MB·cos(φe + ω·c_i·h), from the oscillator state, which rotates exactly.
No ROS imports: this module is the pure-Python reference of the kernel.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy.linalg import expm

from .model import Drivetrain, state_matrix

#: The two Gauss–Legendre points of a step, as fractions of it.
NODES = (0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0)
#: Fixed-point iterations on the stage values after the Taylor prediction.
ITERATIONS = 3


@dataclass(frozen=True)
class StepMatrices:
    """
    The constant matrices of one step of size h for one parameter set.

    expm_h: e^{Ah} (6×6). weights: W_j (2, 6, 2), the exact weights of the
    stage torques u_j in x(h). stage_expm: e^{A c_i h} (2, 6, 6). stage_weights:
    V_ij (2, 2, 6, 2), those of u_j in the state at stage i. a, b: A and B.
    rotation: cos, sin of ω·h; stage_rotation: cos, sin of ω·c_i·h (2, 2).
    """

    h: float
    a: np.ndarray
    b: np.ndarray
    expm_h: np.ndarray
    weights: np.ndarray
    stage_expm: np.ndarray
    stage_weights: np.ndarray
    rotation: tuple
    stage_rotation: np.ndarray


def _lagrange():
    """Coefficients (l0, l1) of the line L_j(θ) = l0 + l1·θ that is 1 at node j, 0 at the other."""
    c1, c2 = NODES
    return ((-c2 / (c1 - c2), 1.0 / (c1 - c2)), (-c1 / (c2 - c1), 1.0 / (c2 - c1)))


def step_matrices(params: Drivetrain, h: float, frequency: float = 0.0) -> StepMatrices:
    """
    Build the StepMatrices of params at step h (frequency: ωe of a fixed excitation).

    ∫0^t e^{A(t−τ)}·B·(α + β·τ) dτ is the top-right block of the exponential
    of [[A, B, 0], [0, 0, I], [0, 0, 0]]·t applied to (0, α, β): its two
    blocks P0(t), P1(t) weigh α and β, and the line through u_1, u_2 at the
    nodes has α = Σ l0_j·u_j, β = Σ l1_j·u_j / h.
    """
    a, b = state_matrix(params)
    return step_matrices_of(a, b, h, frequency)


def step_matrices_of(a: np.ndarray, b: np.ndarray, h: float,
                     frequency: float = 0.0) -> StepMatrices:
    """Build the StepMatrices of x' = A·x + B·u, any size (n states, k inputs); see above."""
    n, k = a.shape[0], b.shape[1]
    m = np.zeros((n + 2 * k, n + 2 * k))
    m[:n, :n] = a
    m[:n, n:n + k] = b
    m[n:n + k, n + k:n + 2 * k] = np.eye(k)
    lines = _lagrange()

    def blocks(t):
        x = expm(m * t)
        p0, p1 = x[:n, n:n + k], x[:n, n + k:n + 2 * k]
        return x[:n, :n].copy(), np.array([p0 * l0 + p1 * (l1 / h) for l0, l1 in lines])

    expm_h, weights = blocks(h)
    stages = [blocks(c * h) for c in NODES]
    return StepMatrices(
        h=float(h), a=a, b=b, expm_h=np.ascontiguousarray(expm_h),
        weights=np.ascontiguousarray(weights),
        stage_expm=np.ascontiguousarray([s[0] for s in stages]),
        stage_weights=np.ascontiguousarray([s[1] for s in stages]),
        rotation=(math.cos(frequency * h), math.sin(frequency * h)),
        stage_rotation=np.array([[math.cos(frequency * c * h), math.sin(frequency * c * h)]
                                 for c in NODES]))


class Torques:
    """u(x) = (Te, −Tload) at a state: the engine, the load and the excitation of eq. (1)."""

    def __init__(self, engine, load, amplitude, order, phase_offset):
        """Hold the torque models, MB, the order (0: fixed ωe) and φe − order·φ1."""
        self.engine, self.load = engine, load
        self.amplitude, self.order, self.phase_offset = amplitude, order, phase_offset

    def at(self, angle, engine_speed, vehicle_speed, cos_phase):
        """Return (Te, −Tload) for φ1, φ1', φ2' and, with a fixed ωe, cos φe."""
        if self.order > 0.0:
            cos_phase = math.cos(self.order * angle + self.phase_offset)
        return (self.engine.torque(engine_speed) + self.amplitude * cos_phase,
                -self.load.torque(vehicle_speed))


def step(z: np.ndarray, m: StepMatrices, torques: 'Torques') -> np.ndarray:
    """
    Return the augmented state z (10,) one step of m.h on (see the module docstring).

    z = (φ1, φ1', φ2, φ2', φn, φn', cos φe, sin φe, Mg, Tload); Mg and Tload
    come out evaluated at the new state, as the outputs report them.
    """
    x = z[:6]
    c0, s0 = z[6], z[7]
    cos_at = [c0 * rc - s0 * rs for rc, rs in m.stage_rotation]
    # The torques at the start are those the state holds: Mg, MB·cos φe and Tload.
    u0 = np.array([z[8] + torques.amplitude * c0, -z[9]])
    acc = m.a @ x + m.b @ u0
    u = []
    for i, c in enumerate(NODES):
        tau = c * m.h
        u.append(torques.at(x[0] + x[1] * tau + 0.5 * acc[1] * tau * tau,
                            x[1] + acc[1] * tau, x[3] + acc[3] * tau, cos_at[i]))
    u = np.array(u)
    for _ in range(ITERATIONS):
        stages = [m.stage_expm[i] @ x + m.stage_weights[i, 0] @ u[0]
                  + m.stage_weights[i, 1] @ u[1] for i in range(2)]
        u = np.array([torques.at(s[0], s[1], s[3], cos_at[i]) for i, s in enumerate(stages)])
    out = np.empty(10)
    out[:6] = m.expm_h @ x + m.weights[0] @ u[0] + m.weights[1] @ u[1]
    rc, rs = m.rotation
    out[6], out[7] = rc * c0 - rs * s0, rs * c0 + rc * s0
    out[8] = torques.engine.torque(out[1])
    out[9] = torques.load.torque(out[3])
    return out

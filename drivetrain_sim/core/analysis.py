"""
Natural frequencies, mode shapes and the steady forced response of eq. (1).

Coordinates are (φ1, φ2, φn), or (φ1, φ2) without the absorber (see
model.matrices). The excitation MB·cos(ωt) acts on J1, as in the paper.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import eig, eigh

from .model import Drivetrain, matrices, state_matrix

# Below this an undamped eigenvalue ω² is the free-free chain's rigid-body mode.
_RIGID_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Modes:
    """
    Undamped modes: frequencies (rad/s, ascending, rigid mode 0 included) and shapes.

    shapes[:, r] is mode r, normalized to unit largest |component| with the
    largest component positive.
    """

    frequencies: np.ndarray
    shapes: np.ndarray

    @property
    def elastic_frequencies(self) -> np.ndarray:
        """Return the non-zero natural frequencies, rad/s, ascending."""
        return self.frequencies[self.frequencies > 0.0]


def undamped_modes(params: Drivetrain) -> Modes:
    """Solve K·v = ω²·M·v (eq. (1) with d = dn = 0); see Modes."""
    mass, _, stiff = matrices(params)
    omega2, vectors = eigh(stiff, mass)
    scale = np.sqrt(np.max(np.abs(np.diag(stiff)) / np.diag(mass)))
    omega2 = np.where(np.abs(omega2) < _RIGID_TOLERANCE * scale ** 2, 0.0, omega2)
    frequencies = np.sqrt(omega2)
    shapes = np.array([_normalize(v) for v in vectors.T]).T
    return Modes(frequencies=frequencies, shapes=shapes)


@dataclass(frozen=True)
class DampedMode:
    """One complex mode of the damped system."""

    eigenvalue: complex
    damped_frequency: float      # |Im λ|, rad/s
    natural_frequency: float     # |λ|, rad/s
    damping_ratio: float         # −Re λ / |λ|
    shape: np.ndarray            # complex (φ1, φ2[, φn]), largest |component| = 1


def damped_modes(params: Drivetrain) -> list[DampedMode]:
    """
    Eigenvalues of the state matrix, one per oscillating mode (Im λ > 0), ascending.

    The rigid-body pair (λ = 0, and −d·(…) for a damped shaft) is left out: it
    does not oscillate.
    """
    a, _ = state_matrix(params)
    keep = [0, 2, 4] if params.absorber_enabled else [0, 2]
    rows = [i for k in keep for i in (k, k + 1)]
    a = a[np.ix_(rows, rows)]
    values, vectors = eig(a)
    # The rigid-body pair is a Jordan block at λ = 0: rounding splits it by
    # about √(ε·‖A‖), far above ε·‖A‖, so it is recognised by its size.
    rigid = np.sqrt(np.finfo(float).eps * np.linalg.norm(a, 1)) * 1e3
    modes = []
    for lam, vec in zip(values, vectors.T):
        if lam.imag <= 0.0 or abs(lam) < rigid:
            continue
        shape = vec[0::2]
        shape = shape / shape[np.argmax(np.abs(shape))]
        modes.append(DampedMode(
            eigenvalue=complex(lam), damped_frequency=float(lam.imag),
            natural_frequency=float(abs(lam)),
            damping_ratio=float(-lam.real / abs(lam)), shape=shape))
    return sorted(modes, key=lambda m: m.damped_frequency)


@dataclass(frozen=True)
class ForcedResponse:
    """
    Complex steady amplitudes at excitation frequencies ω (arrays over ω).

    A quantity q(t) = Re(Q·e^{iωt}); |Q| is its amplitude. Angles in rad,
    torques in N·m. phin is None without the absorber.
    """

    frequency: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    phin: np.ndarray
    shaft_torque: np.ndarray
    absorber_torque: np.ndarray


def forced_response(params: Drivetrain, frequency: ArrayLike,
                    amplitude: float | None = None) -> ForcedResponse:
    """
    Steady response to amplitude·cos(ωt) on J1: (K − ω²M + iωD)·X = F.

    frequency: a number or an array, rad/s (> 0: the free-free chain has no
    static response). amplitude: N·m, by default the excitation amplitude MB.
    Shaft torque (C + iωd)(X1 − X2), absorber torque (Cn + iωdn)(X1 − Xn).
    """
    omega = np.atleast_1d(np.asarray(frequency, dtype=float))
    if np.any(omega <= 0.0):
        raise ValueError('forced response needs excitation frequencies > 0 rad/s')
    if amplitude is None:
        amplitude = params.excitation_amplitude
    mass, damp, stiff = matrices(params)
    dyn = (stiff[None] - omega[:, None, None] ** 2 * mass[None]
           + 1j * omega[:, None, None] * damp[None])
    force = np.zeros(mass.shape[0], dtype=complex)
    force[0] = amplitude
    x = np.linalg.solve(dyn, np.broadcast_to(force, (omega.size, force.size))[..., None])[..., 0]
    shaft = (params.shaft_stiffness + 1j * omega * params.shaft_damping) * (x[:, 0] - x[:, 1])
    if params.absorber_enabled:
        phin = x[:, 2]
        absorber = ((params.absorber_stiffness + 1j * omega * params.absorber_damping)
                    * (x[:, 0] - phin))
    else:
        phin, absorber = None, np.zeros_like(shaft)
    squeeze = np.ndim(frequency) == 0

    def out(v):
        return None if v is None else (v[0] if squeeze else v)
    return ForcedResponse(frequency=out(omega), phi1=out(x[:, 0]), phi2=out(x[:, 1]),
                          phin=out(phin), shaft_torque=out(shaft),
                          absorber_torque=out(absorber))


def _normalize(vector):
    k = np.argmax(np.abs(vector))
    return vector / vector[k]

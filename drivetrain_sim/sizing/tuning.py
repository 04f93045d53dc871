"""
Sizing the absorber (Cn, Jn, dn): the paper's criterion, Den Hartog's, and a numerical one.

(a) The paper's (section 4): the least steady shaft-torque amplitude at
    the resonance. For a fixed Cn the steady shaft torque at ω is
    −F·ω²·J2·ks·q/Den with q = Cn + iω·dn − ω²·Jn (frequency_response), so
    for dn = 0 it is exactly 0 at Jn = Cn/ω²: the undamped antiresonance,
    the paper's ω = √(Cn/Jn) (section 2).
(b) Den Hartog's fixed-point optimum for a damped absorber on an undamped
    single-degree-of-freedom primary of mass m and natural frequency ωp,
    mass ratio μ = Jn/m (J. P. Den Hartog, Mechanical Vibrations, 4th ed.,
    1956, section 3.3)::

        f_opt = ωa/ωp = 1/(1 + μ),   ζ_opt = dn/(2·Jn·ωp) = √(3μ / (8·(1 + μ)³))

    and the response at both fixed points is √(1 + 2/μ) times the static
    one. The free-free chain J1–C–J2 stands in for the primary through its
    elastic mode at the target frequency: m is the mode's effective
    (modal) inertia at the flywheel, m = vᵀ·M·v / v1², ωp its frequency.
(c) Numerical: minimise the worst shaft-torque amplitude over a band of
    excitation frequencies over (Jn, Cn, dn), with Jn within a mass budget
    and the absorber's twist amplitude within the spring's travel: a grid
    of candidates evaluated at once (frequency_response.worst_over_band),
    then scipy's SLSQP on the epigraph form (minimise t subject to
    |T(ωi)| ≤ t at every band frequency ωi, and the twist bound).
"""

from dataclasses import dataclass, field
import math

import numpy as np
from scipy.optimize import minimize

from ..core.analysis import undamped_modes
from .frequency_response import frequency_grid, refined_peaks, response, worst_over_band
from ..core.model import matrices

#: Frequencies of the optimiser's band grid, and of the fine grid of the final figures.
BAND_POINTS = 500
FINE_POINTS = 2001
#: Search box of (c): tuning ratio f = √(Cn/Jn)/ωp and ζ = dn/(2·Jn·ωp). Wide in f,
#: so a band away from the resonance can push the absorbed chain's modes out of it.
TUNING_RATIO_BOUNDS = (0.25, 4.0)
DAMPING_RATIO_BOUNDS = (1e-3, 1.0)
#: Smallest Jn (c) considers, as a share of the mass budget.
LEAST_INERTIA_SHARE = 0.05
#: The optimiser keeps the twist this much below the limit on its grid, so the
#: refined peak between grid points stays within the limit.
_TWIST_MARGIN = 0.995


def den_hartog(mass_ratio):
    """Return Den Hartog's (f_opt, ζ_opt) for a mass ratio μ > 0; see the module docstring."""
    mu = float(mass_ratio)
    if not (mu > 0.0 and math.isfinite(mu)):
        raise ValueError(f'mass ratio = {mass_ratio!r} is not allowed: it must be > 0')
    return 1.0 / (1.0 + mu), math.sqrt(3.0 * mu / (8.0 * (1.0 + mu) ** 3))


def den_hartog_peak(mass_ratio):
    """Height of Den Hartog's fixed points, √(1 + 2/μ), in units of the static response."""
    return math.sqrt(1.0 + 2.0 / mass_ratio)


@dataclass(frozen=True)
class PrimaryMode:
    """The elastic mode of the chain without the absorber that the absorber is to tame."""

    frequency: float             # ωp, rad/s
    effective_inertia: float     # vᵀ·M·v / v1², kg·m²
    shape: tuple                 # (φ1, φ2), φ1 = 1


def primary_mode(params, frequency):
    """Return the PrimaryMode of the chain without the absorber nearest `frequency` (rad/s)."""
    bare = params.with_changes(absorber_enabled=False)
    found = undamped_modes(bare)
    elastic = [r for r, w in enumerate(found.frequencies) if w > 0.0]
    r = min(elastic, key=lambda k: abs(found.frequencies[k] - frequency))
    v = found.shapes[:, r] / found.shapes[0, r]
    mass, _, _ = matrices(bare)
    return PrimaryMode(frequency=float(found.frequencies[r]),
                       effective_inertia=float(v @ mass @ v), shape=tuple(float(x) for x in v))


@dataclass(frozen=True)
class Band:
    """A band of excitation frequencies, rad/s, and the target frequency inside it."""

    low: float
    high: float
    target: float

    def grid(self, count=BAND_POINTS):
        """Return `count` frequencies over the band, log-spaced."""
        return frequency_grid(self.low, self.high, count)


@dataclass(frozen=True)
class Assessment:
    """What an absorber (Cn, Jn, dn) does over a band, per N·m of excitation."""

    stiffness: float
    inertia: float
    damping: float
    peak_shaft_torque: float          # largest |shaft torque| per N·m
    peak_shaft_torque_frequency: float
    peak_twist: float                 # largest |φ1 − φn| per N·m, rad
    peak_twist_frequency: float
    shaft_torque_at_target: float
    twist_at_target: float
    natural_frequencies: tuple        # undamped, with this absorber


def assess(params, band, stiffness=None, inertia=None, damping=None, absorber=True,
           points=FINE_POINTS):
    """
    Assess an absorber (default: the one of params) over the band, per N·m on J1.

    The worst values are the largest local maxima of the response on a fine
    log grid, each refined between its neighbours (frequency_response.
    refined_peaks). absorber=False assesses the chain without the absorber.
    """
    if absorber:
        cn = params.absorber_stiffness if stiffness is None else float(stiffness)
        jn = params.absorber_inertia if inertia is None else float(inertia)
        dn = params.absorber_damping if damping is None else float(damping)
        chain = params.with_changes(absorber_enabled=True, absorber_stiffness=cn,
                                    absorber_inertia=jn, absorber_damping=dn)
    else:
        cn = jn = dn = 0.0
        chain = params.with_changes(absorber_enabled=False)
    grid = frequency_grid(band.low, band.high, points)

    def torque(w):
        return np.abs(response(chain, w).shaft_torque)

    def twist(w):
        return np.abs(response(chain, w).absorber_twist)

    t_w, t_peak = max(refined_peaks(torque, grid), key=lambda pair: pair[1])
    if absorber:
        tw_w, tw_peak = max(refined_peaks(twist, grid), key=lambda pair: pair[1])
        tw_target = float(twist(np.array([band.target]))[0])
    else:
        tw_w, tw_peak, tw_target = float('nan'), 0.0, 0.0
    return Assessment(
        stiffness=cn, inertia=jn, damping=dn, peak_shaft_torque=t_peak,
        peak_shaft_torque_frequency=t_w, peak_twist=tw_peak, peak_twist_frequency=tw_w,
        shaft_torque_at_target=float(torque(np.array([band.target]))[0]),
        twist_at_target=tw_target,
        natural_frequencies=tuple(float(w) for w in undamped_modes(chain).elastic_frequencies))


@dataclass(frozen=True)
class Recommendation:
    """One recommended absorber: Cn (N·m/rad), Jn (kg·m²), dn (N·m·s/rad) and why."""

    method: str
    stiffness: float
    inertia: float
    damping: float
    assessment: Assessment
    details: dict = field(default_factory=dict)


def paper_criterion(params, band, stiffness=None, damping=None):
    """
    Return (a): for a fixed Cn (default the configuration's), Jn = Cn/ω² at the target.

    damping: dn, by default the configuration's (0 in the paper). With dn = 0
    the steady shaft torque at the target is exactly 0.
    """
    cn = params.absorber_stiffness if stiffness is None else float(stiffness)
    dn = params.absorber_damping if damping is None else float(damping)
    jn = cn / band.target ** 2
    return Recommendation(
        method='paper_criterion', stiffness=cn, inertia=jn, damping=dn,
        assessment=assess(params, band, cn, jn, dn),
        details={'target_frequency_rad_s': band.target,
                 'tuning_frequency_rad_s': math.sqrt(cn / jn),
                 'fixed': 'stiffness'})


def den_hartog_absorber(params, band, inertia=None):
    """
    Return (b): Den Hartog's optimum for Jn (default the configuration's) on the chain's mode.

    The mode is the chain's elastic mode nearest the target frequency.
    """
    jn = params.absorber_inertia if inertia is None else float(inertia)
    mode = primary_mode(params, band.target)
    mu = jn / mode.effective_inertia
    f_opt, zeta_opt = den_hartog(mu)
    wa = f_opt * mode.frequency
    cn, dn = jn * wa ** 2, 2.0 * zeta_opt * jn * mode.frequency
    return Recommendation(
        method='den_hartog', stiffness=cn, inertia=jn, damping=dn,
        assessment=assess(params, band, cn, jn, dn),
        details={'mass_ratio': mu, 'effective_inertia': mode.effective_inertia,
                 'primary_frequency_rad_s': mode.frequency, 'mode_shape': list(mode.shape),
                 'tuning_ratio': f_opt, 'damping_ratio': zeta_opt,
                 'tuning_frequency_rad_s': wa,
                 'fixed_point_height_static_units': den_hartog_peak(mu)})


@dataclass(frozen=True)
class Limits:
    """Bounds of (c): the mass budget Jn ≤ max_inertia, the twist amplitude ≤ max_twist."""

    max_inertia: float
    max_twist: float = None          # rad, at the excitation amplitude; None: no bound
    amplitude: float = 1.0           # MB, N·m: the twist bound is on MB·|twist per N·m|

    def twist_per_unit(self):
        """Return the twist bound per N·m of excitation (inf without a bound)."""
        if self.max_twist is None or self.amplitude <= 0.0:
            return math.inf
        return self.max_twist / self.amplitude


def _unpack(x, omega_p):
    jn, f, zeta = np.exp(x[0]), np.exp(x[1]), np.exp(x[2])
    return jn * (f * omega_p) ** 2, jn, 2.0 * zeta * jn * omega_p


def _pack(cn, jn, dn, omega_p):
    wa = math.sqrt(cn / jn)
    return np.log([jn, wa / omega_p, max(dn, 1e-12) / (2.0 * jn * omega_p)])


def candidate_grid(limits, omega_p, inertia_levels=4, tuning_levels=50, damping_levels=50):
    """
    Return (Cn, Jn, dn) arrays of the coarse search of (c), the product of three grids.

    Jn up to the budget, f = √(Cn/Jn)/ωp and ζ = dn/(2·Jn·ωp) over their
    bounds; 4 × 50 × 50 = 10 000 candidates by default.
    """
    jn = limits.max_inertia * np.geomspace(LEAST_INERTIA_SHARE, 1.0, inertia_levels)
    f = np.geomspace(*TUNING_RATIO_BOUNDS, tuning_levels)
    zeta = np.geomspace(*DAMPING_RATIO_BOUNDS, damping_levels)
    jj, ff, zz = (a.ravel() for a in np.meshgrid(jn, f, zeta, indexing='ij'))
    return jj * (ff * omega_p) ** 2, jj, 2.0 * zz * jj * omega_p


def optimise(params, band, limits, starts=(), progress=None):
    """
    Return (c): the absorber of least worst shaft torque over the band within the limits.

    starts: extra (Cn, Jn, dn) starting points (e.g. the closed forms),
    tried beside the best of the coarse grid. The result is the best
    feasible one by the fine assessment; the details say which start won,
    whether a bound is active and what the optimiser reported.
    """
    omega = band.grid()
    mode = primary_mode(params, band.target)
    wp = mode.frequency
    twist_bound = limits.twist_per_unit()
    cn, jn, dn = candidate_grid(limits, wp)
    worst = worst_over_band(params, omega, cn, jn, dn)
    feasible = worst.absorber_twist <= twist_bound * _TWIST_MARGIN
    if progress:
        progress.update(None, 'tune: grid of %d candidates' % cn.size)
    if not np.any(feasible):
        k = int(np.argmin(worst.absorber_twist))
        raise InfeasibleTwist(limits, worst.absorber_twist[k] * limits.amplitude)
    ranked = np.flatnonzero(feasible)[np.argsort(worst.shaft_torque[feasible])]
    points = [('grid', cn[k], jn[k], dn[k]) for k in ranked[:3]]
    points += [(name, c, j, d) for name, c, j, d in starts
               if j <= limits.max_inertia * (1 + 1e-12)]
    lower = np.log([limits.max_inertia * LEAST_INERTIA_SHARE, TUNING_RATIO_BOUNDS[0],
                    DAMPING_RATIO_BOUNDS[0]])
    upper = np.log([limits.max_inertia, TUNING_RATIO_BOUNDS[1], DAMPING_RATIO_BOUNDS[1]])
    base = params.with_changes(absorber_enabled=True)

    def curves(x):
        c, j, d = _unpack(x, wp)
        r = response(base, omega, c, j, d)
        return np.abs(r.shaft_torque), np.abs(r.absorber_twist)

    results = []
    for name, c, j, d in points:
        x0 = np.clip(_pack(c, j, d, wp), lower, upper)
        t0 = float(np.max(curves(x0)[0]))
        constraints = [{'type': 'ineq', 'fun': lambda y: y[3] - curves(y[:3])[0]}]
        if math.isfinite(twist_bound):
            constraints.append({'type': 'ineq', 'fun': lambda y: (
                twist_bound * _TWIST_MARGIN - curves(y[:3])[1])})
        found = minimize(lambda y: y[3], np.append(x0, t0), method='SLSQP',
                         bounds=list(zip(np.append(lower, 0.0), np.append(upper, None))),
                         constraints=constraints, options={'maxiter': 200, 'ftol': 1e-10})
        for label, x in ((name, x0), (name + ' + SLSQP', np.clip(found.x[:3], lower, upper))):
            c2, j2, d2 = _unpack(x, wp)
            a = assess(params, band, c2, j2, d2)
            if a.peak_twist <= twist_bound:
                results.append((a.peak_shaft_torque, label, a, found))
        if progress:
            progress.update(None, 'tune: optimising from %s' % name)
    if not results:
        raise InfeasibleTwist(limits, None)
    best_value, label, a, found = min(results, key=lambda item: item[0])
    improved = label.endswith('SLSQP')
    return Recommendation(
        method='optimised', stiffness=a.stiffness, inertia=a.inertia, damping=a.damping,
        assessment=a,
        details={'started_from': label.replace(' + SLSQP', ''), 'slsqp_improved': improved,
                 'optimiser_message': str(found.message), 'optimiser_iterations': int(found.nit),
                 'candidates_on_grid': int(cn.size), 'band_points': int(omega.size),
                 'mass_ratio': a.inertia / mode.effective_inertia,
                 'tuning_frequency_rad_s': math.sqrt(a.stiffness / a.inertia),
                 'tuning_ratio': math.sqrt(a.stiffness / a.inertia) / wp,
                 'damping_ratio': a.damping / (2.0 * a.inertia * wp),
                 'inertia_bound_active': a.inertia >= limits.max_inertia * (1 - 1e-3),
                 'twist_bound_active': bool(math.isfinite(twist_bound)
                                            and a.peak_twist >= 0.98 * twist_bound)})


class InfeasibleTwist(ValueError):
    """No absorber within the mass budget keeps the twist within the spring's travel."""

    def __init__(self, limits, least):
        """Say which bound cannot be met, and the least twist found."""
        text = (f'no absorber with Jn <= {limits.max_inertia:g} kg*m^2 keeps the twist '
                f'amplitude within {limits.max_twist:g} rad at MB = {limits.amplitude:g} N*m')
        if least is not None:
            text += f'; the least found on the grid is {least:.4g} rad'
        super().__init__(text)

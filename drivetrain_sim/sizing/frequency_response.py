"""
Steady frequency response of the chain over engine and vehicle speed, vectorised.

The chain of eq. (1) (errata applied, model.matrices): the engine + gearbox
J1 on the shaft C (damping d) to the vehicle J2, the absorber Jn on the
spring Cn (damping dn) on J1, and the excitation F·cos(ωt) on J1. With
ks = C + iωd, ka = Cn + iωdn, p = ks − ω²J2, q = ka − ω²Jn the steady
complex amplitudes solve (K − ω²M + iωD)·X = (F, 0, 0) in closed form::

    Den = −ω²·(J1·p + J2·ks)·q − ω²·Jn·ka·p
    X1 = F·p·q/Den,  X2 = F·ks·q/Den,  Xn = F·ka·p/Den
    shaft torque    ks·(X1 − X2) = −F·ω²·J2·ks·q/Den
    absorber twist  X1 − Xn      = −F·ω²·Jn·p/Den

(Without the absorber q = 1 and Jn = 0.) The shaft torque vanishes where
q = 0, i.e. at ω² = Cn/Jn for dn = 0: the undamped antiresonance the paper
tunes to (its section 2, ω = √(Cn/Jn)). Written as polynomials there is no
intermediate infinity, so any number of candidate absorbers (Cn, Jn, dn)
are evaluated at once by broadcasting: (N candidates) × (F frequencies).

Speeds: the excitation of engine order k (2 for a 4-stroke 4-cylinder) has
ω = k·φ1'; the paper's car is in direct gear (engine speed = propeller
shaft speed, 1:1), so the vehicle speed is v = (ω/k)·r/i0.
"""

from dataclasses import dataclass, field
import math

import numpy as np
from scipy.optimize import minimize_scalar

from ..core.analysis import damped_modes, undamped_modes
from ..core.loads import RoadLoad

#: Damping ratio put on a link whose damping the configuration leaves at 0
#: (the paper's assumption b), for the curves that need a finite peak: 2 %
#: of critical, a usual figure for a steel drivetrain without a damper.
DEFAULT_DAMPING_RATIO = 0.02
#: Elements per block of the vectorised evaluation (keeps the temporaries in cache).
_BLOCK_ELEMENTS = 1 << 17
_RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
_KMH_PER_M_S = 3.6


# -- configuration -----------------------------------------------------------
@dataclass(frozen=True)
class SpeedScale:
    """
    Engine order and driveline that turn an excitation frequency into speeds.

    ω = order·φ1' (rad/s); engine speed φ1' = propeller shaft speed (direct
    gear); vehicle speed v = φ1'·wheel_radius/final_drive_ratio.
    """

    order: float = 2.0
    wheel_radius: float = RoadLoad.wheel_radius
    final_drive_ratio: float = RoadLoad.final_drive_ratio
    source: str = 'RoadLoad defaults'

    def engine_speed(self, frequency):
        """Engine speed φ1', rad/s, at which the order excites `frequency` (rad/s)."""
        return np.asarray(frequency, dtype=float) / self.order

    def engine_rpm(self, frequency):
        """Engine speed, rpm, at which the order excites `frequency` (rad/s)."""
        return self.engine_speed(frequency) * _RPM_PER_RAD_S

    def vehicle_speed_km_h(self, frequency):
        """Vehicle speed, km/h, at which the order excites `frequency` (rad/s)."""
        return (self.engine_speed(frequency) * self.wheel_radius / self.final_drive_ratio
                * _KMH_PER_M_S)

    def frequency_at_km_h(self, speed):
        """Excitation frequency, rad/s, of the order at a vehicle speed in km/h."""
        return (np.asarray(speed, dtype=float) / _KMH_PER_M_S * self.final_drive_ratio
                / self.wheel_radius * self.order)

    def frequency_at_rpm(self, rpm):
        """Excitation frequency, rad/s, of the order at an engine speed in rpm."""
        return np.asarray(rpm, dtype=float) / _RPM_PER_RAD_S * self.order

    def as_dict(self):
        """Return the scale as JSON-ready numbers."""
        return {'order': self.order, 'wheel_radius_m': self.wheel_radius,
                'final_drive_ratio': self.final_drive_ratio, 'gear': 'direct (1:1)',
                'source': self.source}


def speed_scale(values, order=None):
    """
    Build the SpeedScale of a configuration's values.

    order: as given, else the configuration's excitation.order when > 0,
    else 2 (a 4-stroke 4-cylinder engine). The wheel radius and final drive
    come from load.wheel_radius and load.final_drive_ratio, RoadLoad's
    defaults where the values have none.
    """
    if order is None:
        order = float(values.get('excitation.order', 0.0)) or 2.0
    if not (order > 0.0 and math.isfinite(order)):
        raise ValueError(f'engine order = {order!r} is not allowed: it must be > 0')
    defaults = RoadLoad()
    given = [n for n in ('load.wheel_radius', 'load.final_drive_ratio') if n in values]
    source = ('configuration' if len(given) == 2 else
              'configuration and RoadLoad defaults' if given else 'RoadLoad defaults')
    return SpeedScale(order=float(order),
                      wheel_radius=float(values.get('load.wheel_radius',
                                                    defaults.wheel_radius)),
                      final_drive_ratio=float(values.get('load.final_drive_ratio',
                                                         defaults.final_drive_ratio)),
                      source=source)


# -- damping -----------------------------------------------------------------
def shaft_damping_for_ratio(params, ratio):
    """Shaft damping d, N·m·s/rad, giving the two-mass chain J1–C–J2 the damping ratio."""
    j1, j2 = params.engine_inertia, params.vehicle_inertia
    return 2.0 * ratio * math.sqrt(params.shaft_stiffness * j1 * j2 / (j1 + j2))


def absorber_damping_for_ratio(stiffness, inertia, ratio):
    """Absorber damping dn, N·m·s/rad, for a damping ratio of Jn on Cn alone."""
    return 2.0 * ratio * math.sqrt(stiffness * inertia)


@dataclass(frozen=True)
class Damping:
    """The damping put on the curves, and where each value comes from."""

    shaft: float
    absorber: float
    shaft_source: str
    absorber_source: str
    ratio: float

    def as_dict(self):
        """Return the damping as JSON-ready values."""
        return {'shaft_damping': self.shaft, 'absorber_damping': self.absorber,
                'shaft_source': self.shaft_source, 'absorber_source': self.absorber_source,
                'default_damping_ratio': self.ratio}


def damping_for_curves(params, ratio=DEFAULT_DAMPING_RATIO):
    """
    Return the Damping of the damped curves: the configuration's, or the ratio where 0.

    A zero shaft damping becomes the ratio of the two-mass chain, a zero
    absorber damping the ratio of the absorber alone (√(Cn/Jn)).
    """
    d, dn = params.shaft_damping, params.absorber_damping
    text = f'default damping ratio {ratio:g}; the configuration has 0'
    return Damping(
        shaft=d if d > 0.0 else shaft_damping_for_ratio(params, ratio),
        absorber=dn if dn > 0.0 else absorber_damping_for_ratio(
            params.absorber_stiffness, params.absorber_inertia, ratio),
        shaft_source='configuration' if d > 0.0 else text,
        absorber_source='configuration' if dn > 0.0 else text, ratio=ratio)


# -- the vectorised response ------------------------------------------------
@dataclass(frozen=True)
class Response:
    """
    Complex steady amplitudes per unit of excitation amplitude (arrays).

    Shape (F,) for one chain, (N, F) for N candidate absorbers. phin and
    absorber_twist are None without the absorber. Angles rad, torques N·m.
    """

    frequency: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    phin: np.ndarray
    shaft_torque: np.ndarray
    absorber_twist: np.ndarray
    absorber_torque: np.ndarray = field(default=None)


def _primary(params, omega):
    w2 = omega * omega
    ks = params.shaft_stiffness + 1j * omega * params.shaft_damping
    p = ks - w2 * params.vehicle_inertia
    # Den = base·q − ω²·Jn·ka·p with base = −ω²·(J1·p + J2·ks)
    base = -w2 * (params.engine_inertia * p + params.vehicle_inertia * ks)
    return w2, ks, p, base


def response(params, frequency, stiffness=None, inertia=None, damping=None, absorber=None):
    """
    Steady response per N·m of excitation on J1, at the frequencies (rad/s, > 0).

    With stiffness, inertia and damping given (numbers or 1-D arrays of N
    candidates) they replace the absorber's Cn, Jn, dn and the result has
    shape (N, F) (or (F,) for numbers); otherwise the absorber of params.
    absorber: False to take it off (default: params.absorber_enabled).
    """
    omega = np.asarray(frequency, dtype=float)
    if np.any(omega <= 0.0):
        raise ValueError('the response needs excitation frequencies > 0 rad/s')
    if absorber is None:
        absorber = params.absorber_enabled or stiffness is not None
    w2, ks, p, base = _primary(params, omega)
    with np.errstate(divide='ignore', invalid='ignore'):
        if not absorber:
            den = base
            return Response(frequency=omega, phi1=p / den, phi2=ks / den, phin=None,
                            shaft_torque=-w2 * params.vehicle_inertia * ks / den,
                            absorber_twist=None, absorber_torque=np.zeros_like(den))
        cn, jn, dn = _candidates(params, stiffness, inertia, damping)
        ka = cn + 1j * omega * dn
        q = ka - w2 * jn
        den = base * q - w2 * jn * ka * p
        twist = -w2 * jn * p / den
        return Response(frequency=omega, phi1=p * q / den, phi2=ks * q / den,
                        phin=ka * p / den,
                        shaft_torque=-w2 * params.vehicle_inertia * ks * q / den,
                        absorber_twist=twist, absorber_torque=ka * twist)


def _candidates(params, stiffness, inertia, damping):
    """Return (Cn, Jn, dn) as numbers or (N, 1) columns broadcasting against ω."""
    given = [stiffness, inertia, damping]
    own = [params.absorber_stiffness, params.absorber_inertia, params.absorber_damping]
    values = [own[k] if v is None else v for k, v in enumerate(given)]
    if all(np.ndim(v) == 0 for v in values):
        return tuple(float(v) for v in values)
    arrays = np.broadcast_arrays(*[np.atleast_1d(np.asarray(v, dtype=float))
                                   for v in values])
    return tuple(a[:, None] for a in arrays)


@dataclass(frozen=True)
class Worst:
    """Per candidate: the largest |shaft torque| and |absorber twist| per N·m, and where."""

    shaft_torque: np.ndarray
    shaft_torque_frequency: np.ndarray
    absorber_twist: np.ndarray
    absorber_twist_frequency: np.ndarray


def worst_over_band(params, frequency, stiffness, inertia, damping):
    """
    Worst shaft torque and absorber twist per N·m of excitation of N candidates.

    The candidates (1-D arrays, broadcast together) are evaluated in blocks
    at the frequencies (1-D, rad/s), so memory stays small for any N.
    """
    omega = np.asarray(frequency, dtype=float)
    cn, jn, dn = np.broadcast_arrays(*[np.atleast_1d(np.asarray(v, dtype=float))
                                       for v in (stiffness, inertia, damping)])
    n = cn.size
    out = [np.empty(n) for _ in range(4)]
    w2, ks, p, base = _primary(params, omega)
    torque_numerator = -w2 * params.vehicle_inertia * ks
    block = max(1, _BLOCK_ELEMENTS // max(omega.size, 1))
    with np.errstate(divide='ignore', invalid='ignore'):
        for start in range(0, n, block):
            s = slice(start, min(start + block, n))
            jn_s = jn[s, None]
            ka = cn[s, None] + 1j * omega * dn[s, None]
            q = ka - w2 * jn_s
            den = base * q - w2 * jn_s * ka * p
            den2 = den.real ** 2 + den.imag ** 2
            torque2 = _abs2(torque_numerator * q) / den2
            twist2 = _abs2(w2 * jn_s * p) / den2
            for values, i in ((torque2, 0), (twist2, 2)):
                arg = np.argmax(np.where(np.isnan(values), -np.inf, values), axis=1)
                out[i][s] = np.sqrt(values[np.arange(arg.size), arg])
                out[i + 1][s] = omega[arg]
    return Worst(*out)


def shaft_torque_matrix(params, frequency, stiffness, inertia, damping):
    """
    Complex shaft torque per N·m of N candidates at F frequencies, an (N, F) array.

    The same closed form as response(), filled in blocks into one array
    (no (N, F) temporaries), for callers that need every value.
    """
    omega = np.asarray(frequency, dtype=float)
    cn, jn, dn = np.broadcast_arrays(*[np.atleast_1d(np.asarray(v, dtype=float))
                                       for v in (stiffness, inertia, damping)])
    out = np.empty((cn.size, omega.size), dtype=complex)
    w2, ks, p, base = _primary(params, omega)
    torque_numerator = -w2 * params.vehicle_inertia * ks
    block = max(1, _BLOCK_ELEMENTS // max(omega.size, 1))
    with np.errstate(divide='ignore', invalid='ignore'):
        for start in range(0, cn.size, block):
            s = slice(start, min(start + block, cn.size))
            jn_s = jn[s, None]
            ka = cn[s, None] + 1j * omega * dn[s, None]
            q = ka - w2 * jn_s
            np.divide(torque_numerator * q, base * q - w2 * jn_s * ka * p, out=out[s])
    return out


def _abs2(z):
    return z.real ** 2 + z.imag ** 2


# -- peaks, modes and speeds -------------------------------------------------
def frequency_grid(low, high, count=801):
    """Return `count` frequencies from low to high, rad/s, evenly spaced in log."""
    if not (0.0 < low < high):
        raise ValueError(f'frequency range [{low!r}, {high!r}] rad/s must have 0 < low < high')
    return np.geomspace(low, high, count)


def refined_peaks(curve, grid, values=None, largest_only=False):
    """
    Local maxima of a positive curve(ω) on a grid, each refined between its neighbours.

    curve: function of an array of ω (rad/s) returning the magnitudes.
    Returns a list of (ω, value), ascending in ω (or only the largest). A
    maximum at an end of the grid is kept there (the band's edge).
    """
    grid = np.asarray(grid, dtype=float)
    values = np.asarray(curve(grid) if values is None else values, dtype=float)
    finite = np.where(np.isfinite(values), values, np.inf)
    inner = np.flatnonzero((finite[1:-1] >= finite[:-2]) & (finite[1:-1] > finite[2:])) + 1
    candidates = list(inner)
    if finite[0] > finite[1]:
        candidates.insert(0, 0)
    if finite[-1] >= finite[-2]:
        candidates.append(grid.size - 1)
    if largest_only:
        candidates = [int(np.argmax(finite))]
    peaks = []
    for i in candidates:
        if i in (0, grid.size - 1) or not np.isfinite(finite[i]):
            peaks.append((float(grid[i]), float(finite[i])))
            continue
        found = minimize_scalar(lambda w: -float(curve(np.array([w]))[0]),
                                bounds=(grid[i - 1], grid[i + 1]), method='bounded',
                                options={'xatol': 1e-9 * grid[i]})
        best = -found.fun if found.success and -found.fun >= finite[i] else finite[i]
        where = found.x if best > finite[i] else grid[i]
        peaks.append((float(where), float(best)))
    return peaks


def modes(params, scale):
    """
    Undamped natural frequencies and shapes, each with the speeds the order excites it at.

    Returns a list of dicts (elastic modes only, ascending) with
    frequency_rad_s, frequency_hz, engine_speed_rad_s, engine_rpm,
    vehicle_speed_km_h and shape {engine, vehicle[, absorber]} (largest
    |component| 1).
    """
    found = undamped_modes(params)
    names = ['engine', 'vehicle', 'absorber'][:params.degrees_of_freedom]
    out = []
    for r, w in enumerate(found.frequencies):
        if w <= 0.0:
            continue
        out.append({
            'frequency_rad_s': float(w), 'frequency_hz': float(w / (2.0 * math.pi)),
            'engine_speed_rad_s': float(scale.engine_speed(w)),
            'engine_rpm': float(scale.engine_rpm(w)),
            'vehicle_speed_km_h': float(scale.vehicle_speed_km_h(w)),
            'shape': {n: float(v) for n, v in zip(names, found.shapes[:, r])}})
    return out


def damped_mode_table(params):
    """Damped natural frequencies and damping ratios of the oscillating modes."""
    return [{'damped_frequency_rad_s': m.damped_frequency,
             'natural_frequency_rad_s': m.natural_frequency,
             'damping_ratio': m.damping_ratio} for m in damped_modes(params)]


def antiresonance(params):
    """Return √(Cn/Jn), rad/s, where the undamped absorber stops the shaft torque."""
    return math.sqrt(params.absorber_stiffness / params.absorber_inertia)

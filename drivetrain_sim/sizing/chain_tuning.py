"""
Tuning an absorber on any inertia of a described drivetrain against one engine order.

tune_chain() picks the absorber's stiffness and damping (its inertia given)
that make the worst steady torque in one spring, per N·m of the order's
excitation at the engine, smallest over an engine-speed band: the minimax
criterion `tune` uses for the paper's car, here on the assembled chain's
steady response (core.chain_analysis.forced_response). It starts from the
classic tuning (the absorber's frequency √(k/J) on the chain's mode in the
band that the spring feels most, Den Hartog's damping ratio for the mass
ratio) and refines by Nelder–Mead over log k, log d. tune_pendulum() sizes
a centrifugal pendulum absorber instead (its order and its mass: the
least mass whose swing stays within a design swing over the band, the
order raised for the circular path's softening there). No ROS, no plotting.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy.optimize import minimize

from ..core import chain_analysis
from ..core.elements.assembly import assemble, Description
from ..core.elements.absorber import SpringAbsorber
from ..core.errors import unknown_name
from ..core.model import ParameterError

_RPM = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True)
class ChainTuning:
    """The tuned absorber and the worst spring torque per N·m before and after."""

    absorber: str
    spring: str
    order: float
    rpm_band: tuple
    inertia: float
    stiffness: float
    damping: float
    start: tuple                      # (stiffness, damping) of the classic tuning
    worst_before: float               # with the description's absorber
    worst_after: float
    worst_without: float              # with the absorber taken off (its spring 0)

    def as_json(self):
        """Return the tuning as a JSON-ready dict."""
        return {'model': 'described', 'absorber': self.absorber, 'spring': self.spring,
                'order': self.order, 'rpm_band': list(self.rpm_band),
                'recommended': {f'{self.absorber}.inertia': self.inertia,
                                f'{self.absorber}.stiffness': self.stiffness,
                                f'{self.absorber}.damping': self.damping},
                'absorber_frequency_rad_s': math.sqrt(self.stiffness / self.inertia),
                'classic_start': {'stiffness': float(self.start[0]),
                                  'damping': float(self.start[1])},
                'worst_torque_per_nm': {'without_absorber': self.worst_without,
                                        'description': self.worst_before,
                                        'recommended': self.worst_after}}


def _worst(description, absorber, spring, order, speeds, stiffness, damping):
    d = description.with_values({f'{absorber}.stiffness': stiffness,
                                 f'{absorber}.damping': damping})
    a = assemble(d)
    r = chain_analysis.forced_response(a, order * speeds)
    return float(np.max(np.abs(r.torques[:, a.spring_names.index(spring)])))


def tune_chain(description: Description, order: float, rpm_band, absorber: str = '',
               spring: str = '', points: int = 300) -> ChainTuning:
    """Tune `absorber` (default: the only one) for `spring`'s torque (default: the first)."""
    absorbers = [e.name for e in description.absorbers]
    if not absorbers:
        raise ParameterError('the description has no absorber to tune (add one under '
                             'absorbers:)')
    absorber = absorber or absorbers[0]
    element = description.element(absorber) if absorber in absorbers else None
    if not isinstance(element, SpringAbsorber):
        raise ParameterError(unknown_name(absorber, absorbers, 'absorber'))
    a = assemble(description)
    spring = spring or a.spring_names[0]
    if spring not in a.spring_names or spring == absorber:
        raise ParameterError(unknown_name(spring, [s for s in a.spring_names if s != absorber],
                                          'spring'))
    low, high = sorted(rpm_band)
    if not 0.0 < low < high:
        raise ParameterError(f'--rpm-band {low:g} {high:g}: two engine speeds > 0, rpm')
    speeds = np.linspace(low, high, points) / _RPM
    tiny = 1e-3                             # the smallest stiffness an element takes
    without = _worst(description, absorber, spring, order, speeds, tiny, 0.0)
    before = _worst(description, absorber, spring, order, speeds, element.stiffness,
                    element.damping)
    # The classic start: the absorber on the mode the spring feels most in the band.
    bare = description.with_values({f'{absorber}.stiffness': tiny,
                                    f'{absorber}.damping': 0.0})
    r = chain_analysis.forced_response(assemble(bare), order * speeds)
    target = order * speeds[int(np.argmax(np.abs(r.torques[:, a.spring_names.index(spring)])))]
    k0 = element.inertia * target ** 2
    host = assemble(bare).mass[a.coordinate_of(a.names.index(element.on))[0]]
    mu = element.inertia / float(np.max(host))
    zeta = math.sqrt(3.0 * mu / (8.0 * (1.0 + mu) ** 3))
    d0 = 2.0 * zeta * math.sqrt(k0 * element.inertia)

    def cost(x):
        k, d = math.exp(x[0]), math.exp(x[1])
        if not (tiny <= k <= 1e9 and 0.0 <= d <= 1e6):
            return math.inf
        return _worst(description, absorber, spring, order, speeds, k, d)
    best = minimize(cost, [math.log(k0), math.log(max(d0, 1e-6))], method='Nelder-Mead',
                    options={'xatol': 1e-4, 'fatol': 1e-9, 'maxiter': 400})
    k, d = math.exp(best.x[0]), math.exp(best.x[1])
    return ChainTuning(absorber=absorber, spring=spring, order=float(order),
                       rpm_band=(float(low), float(high)), inertia=element.inertia,
                       stiffness=k, damping=d, start=(k0, d0), worst_before=before,
                       worst_after=float(best.fun), worst_without=without)


@dataclass(frozen=True)
class PendulumTuning:
    """
    A pendulum absorber sized for one order over a band: its order and mass.

    mass: the least that keeps the swing within `swing` at every speed of
    the band (the torque it must cancel over its largest reaction per rad,
    m·R·(R + r)·Ω²); order: the excitation's, raised by the circular path's
    softening at that swing (ω(A) = n·Ω·(1 − A²/16)); length r as described.
    needed: the largest torque (N·m, the order's amplitude included) it must
    put on its host (the host held still) and the speed that asks the most
    mass; worst_*: the spring's worst torque per
    N·m of the order without the pendulum and with the recommended one
    (linearized: at the tuned order the host is nearly a node).
    """

    absorber: str
    spring: str
    order: float
    rpm_band: tuple
    amplitude: float
    swing: float
    tuned_order: float
    mass: float
    length: float
    needed: float
    needed_rpm: float
    worst_without: float
    worst_after: float

    def as_json(self):
        """Return the sizing as a JSON-ready dict."""
        return {'model': 'described', 'absorber': self.absorber, 'kind': 'pendulum_absorber',
                'spring': self.spring, 'order': self.order, 'rpm_band': list(self.rpm_band),
                'excitation_amplitude_nm': self.amplitude, 'design_swing_rad': self.swing,
                'recommended': {f'{self.absorber}.order': self.tuned_order,
                                f'{self.absorber}.mass': self.mass},
                'length_m': self.length,
                'pivot_radius_m': self.tuned_order ** 2 * self.length,
                'needed_torque_nm': {'largest': self.needed, 'at_rpm': self.needed_rpm},
                'worst_torque_per_nm': {'without_absorber': self.worst_without,
                                        'recommended': self.worst_after}}


def _held_host_torque(a, coordinate, factor, omega):
    """Torque per N·m at the engine a held host takes from the chain, at each ω."""
    keep = [i for i in range(a.size) if i != coordinate]
    force = a.transform[a.engine].astype(complex)
    out = []
    for w in omega:
        z = a.stiffness - w * w * a.mass + 1j * w * a.damping
        q = np.linalg.solve(z[np.ix_(keep, keep)], force[keep]) if keep else np.zeros(0)
        out.append(abs((z[coordinate, keep] @ q - force[coordinate]) / factor))
    return np.array(out)


def tune_pendulum(description: Description, order: float, rpm_band, absorber: str = '',
                  spring: str = '', mean_torque: float = 0.0, swing: float | None = None,
                  points: int = 300) -> PendulumTuning:
    """
    Size the pendulum absorber `absorber` (order and mass) for `order` over rpm_band.

    The order's amplitude is the description's at mean_torque (1 N·m if it
    has no such order); swing: the design swing, rad (default: half the
    travel). See PendulumTuning.
    """
    from ..core.elements.pendulum import PendulumAbsorber
    pendulums = [e.name for e in description.absorbers if isinstance(e, PendulumAbsorber)]
    if not pendulums:
        raise ParameterError('the description has no pendulum absorber to size (add one '
                             'under absorbers: with kind: pendulum_absorber)')
    absorber = absorber or pendulums[0]
    if absorber not in pendulums:
        raise ParameterError(unknown_name(absorber, pendulums, 'pendulum absorber'))
    element = description.element(absorber)
    a = assemble(description)
    # By default the first spring the engine does not twist directly: behind the host.
    ce = a.coordinate_of(a.engine)[0]
    behind = [n for n, g in zip(a.spring_names, a.twists) if g[ce] == 0.0]
    spring = spring or (behind or list(a.spring_names))[0]
    if spring not in a.spring_names:
        raise ParameterError(unknown_name(spring, list(a.spring_names), 'spring'))
    low, high = sorted(rpm_band)
    if not 0.0 < low < high:
        raise ParameterError(f'--rpm-band {low:g} {high:g}: two engine speeds > 0, rpm')
    swing = 0.5 * element.travel if swing is None else float(swing)
    if not 0.0 < swing <= element.travel:
        raise ParameterError(f'--swing {swing:g}: a swing in (0, {element.travel:g}] rad '
                             f'(the travel of {absorber})')
    speeds = np.linspace(low, high, points) / _RPM
    matching = [o for o in description.orders if abs(o.order - order) < 1e-9]
    amplitudes = (np.array([matching[0].amplitude_at(s, mean_torque) for s in speeds])
                  if matching else np.ones(len(speeds)))
    (_, c, f), = [p for p in a.pendulums if p[0].name == absorber]
    names = [p[0].name for p in a.pendulums]
    host = abs(chain_analysis.host_speed_ratios(a)[names.index(absorber)])
    # The host's order is the engine's over the speed ratio to it.
    host_order = order / host
    needed = amplitudes * _held_host_torque(a, c, f, order * speeds)
    tuned = host_order / (1.0 - swing * swing / 16.0)
    r = element.length
    big = tuned * tuned * r
    per_mass = big * (big + r) * (host * speeds) ** 2 * swing
    worst = int(np.argmax(needed / per_mass))
    mass = float(np.clip(needed[worst] / per_mass[worst], 1e-6, 1e3))
    i = a.spring_names.index(spring)
    bare = description.with_values({f'{absorber}.mass': 1e-6})
    without = chain_analysis.order_response(assemble(bare), speeds, order)
    after = chain_analysis.order_response(
        assemble(description.with_values({f'{absorber}.mass': mass,
                                          f'{absorber}.order': tuned})), speeds, order)
    return PendulumTuning(
        absorber=absorber, spring=spring, order=float(order), rpm_band=(float(low), float(high)),
        amplitude=float(np.max(amplitudes)), swing=swing, tuned_order=float(tuned), mass=mass,
        length=r, needed=float(np.max(needed)), needed_rpm=float(speeds[worst] * _RPM),
        worst_without=float(np.max(np.abs(without.torques[:, i]))),
        worst_after=float(np.max(np.abs(after.torques[:, i]))))

"""
Tuning an absorber on any inertia of a described drivetrain against one engine order.

tune_chain() picks the absorber's stiffness and damping (its inertia given)
that make the worst steady torque in one spring, per N·m of the order's
excitation at the engine, smallest over an engine-speed band: the minimax
criterion `tune` uses for the paper's car, here on the assembled chain's
steady response (core.chain_analysis.forced_response). It starts from the
classic tuning (the absorber's frequency √(k/J) on the chain's mode in the
band that the spring feels most, Den Hartog's damping ratio for the mass
ratio) and refines by Nelder–Mead over log k, log d. No ROS, no plotting.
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

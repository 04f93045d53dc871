"""
The result of `analyze` on a described drivetrain: its modes, Campbell diagram, response.

analyze_chain() gathers core.chain_analysis for one Description: the
undamped natural frequencies with their shapes at every inertia, the
Campbell diagram of its engine orders over an engine-speed range (the
crossing speeds), and the steady torque in every spring per N·m of engine
torque at each order's frequency over that range (with pendulum
absorbers: linearized at each engine speed, chain_analysis.order_response;
the modes are then those with the pendulums' masses left out, the
Campbell diagram's frequencies those with them). as_json() is what
`analyze --json` prints. No ROS, no plotting.
"""

from dataclasses import dataclass
import math

import numpy as np

from ..core import chain_analysis
from ..core.elements.assembly import assemble, Description

_RPM = 60.0 / (2.0 * math.pi)
#: Engine speeds of the diagram when none are asked for, rpm.
DEFAULT_RPM = (500.0, 6500.0)


@dataclass(frozen=True)
class ChainAnalysis:
    """Modes, Campbell diagram and spring-torque response of one described chain."""

    description: Description
    modes: chain_analysis.ChainModes
    campbell: chain_analysis.Campbell
    response: dict

    def as_json(self):
        """Return the analysis as a JSON-ready dict (rad/s, Hz, rpm, N·m per N·m)."""
        a = assemble(self.description)
        return {
            'model': 'described',
            'inertias': list(a.names),
            'coordinates': list(a.coordinates),
            'springs': list(a.spring_names),
            'orders': [{'name': o.name, 'order': o.order, 'amplitude': o.amplitude,
                        'per_mean_torque': o.per_mean_torque}
                       for o in self.description.orders],
            'modes': [{'mode': r + 1, 'frequency_rad_s': float(w),
                       'frequency_hz': float(w / (2.0 * math.pi)),
                       'shape': dict(zip(self.modes.names, map(float, shape)))}
                      for r, (w, shape) in enumerate(zip(self.modes.frequencies,
                                                         self.modes.shapes))],
            'campbell': {
                'engine_rpm': (self.campbell.speeds * _RPM).tolist(),
                'natural_frequencies_hz': (self.campbell.frequencies
                                           / (2.0 * math.pi)).tolist(),
                'orders': list(self.campbell.orders),
                'crossings': [{'order': k, 'mode': m + 1, 'engine_speed_rad_s': s,
                               'engine_rpm': s * _RPM,
                               'frequency_hz': k * s / (2.0 * math.pi)}
                              for k, m, s in self.campbell.crossings],
                'pendulum_orders': [{'name': n, 'order': k}
                                    for n, k in self.campbell.absorber_orders]},
            'response': self.response,
        }


def analyze_chain(description: Description, rpm_range=None, points=400) -> ChainAnalysis:
    """Analyze a described chain over engine speeds rpm_range (default DEFAULT_RPM)."""
    a = assemble(description)
    low, high = rpm_range or DEFAULT_RPM
    speeds = np.linspace(low, high, points) / _RPM
    orders = [o.order for o in description.orders] or [1.0]
    response = {'engine_rpm': (speeds * _RPM).tolist(), 'orders': {}}
    for k in orders:
        r = (chain_analysis.order_response(a, speeds, k) if a.pendulums
             else chain_analysis.forced_response(a, k * speeds))
        response['orders'][f'{k:g}'] = {
            name: np.abs(r.torques[:, i]).tolist() for i, name in enumerate(a.spring_names)}
    return ChainAnalysis(description=description, modes=chain_analysis.modes(a),
                         campbell=chain_analysis.campbell(a, speeds, orders), response=response)

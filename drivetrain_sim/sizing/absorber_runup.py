"""
The paper's kind of absorber against an order-tuned pendulum through one run-up.

compare_runup() takes a described drivetrain with a pendulum absorber and
runs the same drive three times (full throttle held through the engine
map from a start speed, the road load at the load inertia, the engine
order compared alone in the excitation): without an absorber, with a
spring absorber of the pendulum's inertia on the same host (the paper's
kind: one frequency, tuned by chain_tuning.tune_chain for the order over
the band), and with the pendulum. The figure shows one spring's torque at
the order over engine speed, by order tracking (a line and the order's
cos and sin of the crank angle fitted in each bin): the spring absorber
is tuned at one speed and splits the resonance in two; the pendulum
follows the order through the band. Computation only: text and plots are
cli/'s. No ROS.
"""

from dataclasses import dataclass
import math

import numpy as np

from ..core.chain_simulator import ChainSimulator
from ..core.elements.absorber import SpringAbsorber
from ..core.elements.assembly import Description
from ..core.elements.pendulum import PendulumAbsorber
from ..core.loads import EngineMap, RoadLoad, ThrottleTorque
from ..core.model import ParameterError
from .chain_tuning import tune_chain

_RPM = 60.0 / (2.0 * math.pi)
#: The start's transient, s, left out of the bins (the drives start twisted, not swinging).
SETTLE = 1.0
#: The three drives, in the order of the report.
VARIANTS = ('no absorber', 'spring absorber', 'pendulum absorber')


@dataclass(frozen=True)
class RunUpComparison:
    """
    One spring's torque amplitude over engine speed for the three drives.

    rpm: the bins' centres; amplitudes: {variant: (bins,)} N·m, the order's
    amplitude in the spring's torque (nan: the drive did not pass the bin);
    peaks: {variant: largest amplitude};
    spring_absorber: (stiffness, inertia, damping) of the tuned spring
    absorber; pendulum: the PendulumAbsorber; swing_max: its largest swing,
    rad; end_rpm: the engine speed each drive reached.
    """

    spring: str
    order: float
    rpm: np.ndarray
    amplitudes: dict
    peaks: dict
    spring_absorber: tuple
    pendulum: PendulumAbsorber
    swing_max: float
    end_rpm: dict
    seconds: float

    def as_json(self):
        """Return the comparison as a JSON-ready dict."""
        k, j, d = self.spring_absorber
        p = self.pendulum
        return {'spring': self.spring, 'order': self.order, 'seconds': self.seconds,
                'engine_rpm': self.rpm.tolist(),
                'amplitude_nm': {v: a.tolist() for v, a in self.amplitudes.items()},
                'peak_amplitude_nm': dict(self.peaks), 'end_rpm': dict(self.end_rpm),
                'spring_absorber': {'stiffness': k, 'inertia': j, 'damping': d,
                                    'frequency_rad_s': math.sqrt(k / j)},
                'pendulum_absorber': {'name': p.name, 'order': p.order, 'mass': p.mass,
                                      'length': p.length, 'inertia': p.rigid_inertia,
                                      'travel': p.travel, 'swing_max_rad': self.swing_max}}


def compare_runup(description: Description, order: float, rpm_band, spring: str = '',
                  seconds: float = 30.0, start_speed: float = 110.0, throttle: float = 1.0,
                  step: float = 5e-4, bin_rpm: float = 100.0) -> RunUpComparison:
    """Run the three drives (see the module docstring); rpm_band: the spring absorber's band."""
    pendulums = [e for e in description.absorbers if isinstance(e, PendulumAbsorber)]
    if not pendulums:
        raise ParameterError('the comparison needs a pendulum absorber in the description')
    pendulum = pendulums[0]
    others = tuple(e for e in description.absorbers if e is not pendulum)
    # The order alone excites the drives: the others, the same in all three, would mask it.
    orders = tuple(o for o in description.orders if abs(o.order - order) < 1e-9)
    if not orders:
        raise ParameterError(f'the description has no engine order {order:g} to compare at')
    description = Description(description.inertias, description.couplings,
                              description.absorbers, orders, description.engine,
                              description.load)
    bare = Description(description.inertias, description.couplings, others,
                       description.orders, description.engine, description.load)
    disc = SpringAbsorber('spring_absorber', on=pendulum.on,
                          stiffness=pendulum.rigid_inertia * (order * 200.0) ** 2,
                          inertia=pendulum.rigid_inertia, damping=0.0)
    with_disc = Description(bare.inertias, bare.couplings, others + (disc,), bare.orders,
                            bare.engine, bare.load)
    tuning = tune_chain(with_disc, order, rpm_band, absorber=disc.name, spring=spring)
    with_disc = with_disc.with_values({f'{disc.name}.stiffness': tuning.stiffness,
                                       f'{disc.name}.damping': tuning.damping})
    cycles = int(round(seconds / 1e-3))
    edges = np.arange(0.0, 10000.0 + bin_rpm, bin_rpm)
    amplitudes, peaks, end_rpm = {}, {}, {}
    swing_max = 0.0
    for variant, d in zip(VARIANTS, (bare, with_disc, description)):
        sim = ChainSimulator(d, step=step, load=RoadLoad(final_drive_ratio=1.0))
        engine_map = EngineMap()
        # Started twisted by the throttle's torque (a tip-in would ring the shuffle mode).
        sim.set_engine(ThrottleTorque(throttle, engine_map))
        sim.steady_start(start_speed)
        out, _ = sim.drive(round(1e-3 / step), np.full(cycles, throttle), np.zeros(cycles),
                           engine_map)
        engine = sim.assembly.names[sim.assembly.engine]
        rpm = out.speed(engine) * _RPM
        crank = order * out.angle(engine)
        torque = out.torque(tuning.spring)
        which = np.digitize(rpm, edges) - 1
        # The start's transient, the speeds below where it ends and that bin are left out.
        settled = min(int(np.searchsorted(out.time, SETTLE)), len(rpm) - 1)
        which[(out.time < SETTLE) | (which <= which[settled])] = -1
        amp = np.full(len(edges) - 1, np.nan)
        for b in np.unique(which[(which >= 0) & (which < len(amp))]):
            here = which == b
            if np.count_nonzero(here) < 20:
                continue
            # Order tracking: a line (the mean's drift) and the order's cos and sin of
            # the crank angle, fitted to the bin's samples; the order's amplitude.
            t = out.time[here]
            basis = np.column_stack([np.ones_like(t), t - t[0], np.cos(crank[here]),
                                     np.sin(crank[here])])
            fit = np.linalg.lstsq(basis, torque[here], rcond=None)[0]
            amp[b] = math.hypot(fit[2], fit[3])
        amplitudes[variant] = amp
        peaks[variant] = float(np.nanmax(amp))
        end_rpm[variant] = float(rpm[-1])
        if variant == VARIANTS[2]:
            swing_max = float(np.max(np.abs(out.swing(pendulum.name))))
    used = np.flatnonzero(np.any([~np.isnan(a) for a in amplitudes.values()], axis=0))
    keep = slice(used[0], used[-1] + 1) if len(used) else slice(0, 0)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return RunUpComparison(
        spring=tuning.spring, order=float(order), rpm=centres[keep],
        amplitudes={v: a[keep] for v, a in amplitudes.items()}, peaks=peaks,
        spring_absorber=(tuning.stiffness, disc.inertia, tuning.damping), pendulum=pendulum,
        swing_max=swing_max, end_rpm=end_rpm, seconds=float(seconds))

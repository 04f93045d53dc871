"""
Is the motion physically plausible? What the model does not forbid, but a car cannot do.

Eq. (1) is linear and has no clutch, no brake and no idle control: nothing
stops the engine turning backwards, or a constant load Mc pushing the car
backwards once the drive is gone. The node keeps simulating (the equations
hold), and reports it: the lowest engine speed φ1' and shaft speed φ2' seen
since the last report are judged against the stall speed and the load
(docs/model.md, "What the model does not include"). A pendulum absorber
that swung onto its stops in the window is reported once, with its
largest swing. No ROS imports.
"""

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class Window:
    """The lowest speeds published since the last report (inf: no sample)."""

    engine_speed_min: float     # φ1', rad/s
    vehicle_speed_min: float    # φ2' (propeller shaft), rad/s
    samples: int
    #: Each pendulum absorber's (name, largest |swing| rad, travel rad) in the window.
    swings: tuple = ()


@dataclass(frozen=True)
class Verdict:
    """What a Window means: a list of warnings (empty: plausible) and the window."""

    warnings: tuple
    window: Window


class Monitor:
    """Lowest engine and shaft speed over the outputs since the last take()."""

    def __init__(self):
        """Start with an empty window."""
        self._engine = self._vehicle = math.inf
        self._samples = 0
        self._swings = {}

    def observe(self, engine_speed, vehicle_speed):
        """Take one cycle's published φ1' and φ2', rad/s (the per-cycle path: no numpy)."""
        self._engine = min(self._engine, float(engine_speed))
        self._vehicle = min(self._vehicle, float(vehicle_speed))
        self._samples += 1

    def observe_many(self, engine_speed, vehicle_speed):
        """Take a batch's published φ1' and φ2' (arrays), rad/s."""
        if np.size(engine_speed) == 0:
            return
        self._engine = min(self._engine, float(np.min(engine_speed)))
        self._vehicle = min(self._vehicle, float(np.min(vehicle_speed)))
        self._samples += int(np.size(engine_speed))

    def observe_swings(self, names, travels, swings):
        """Take a batch's pendulum swings (samples, pendulums), rad, with their travels."""
        swings = np.asarray(swings, float).reshape(-1, len(names))
        if not len(swings):
            return
        # One row (a node's cycle): its magnitudes in floats, the same numbers as the max.
        peaks = ([abs(x) for x in swings[0].tolist()] if len(swings) == 1
                 else np.max(np.abs(swings), axis=0))
        for name, travel, peak in zip(names, travels, peaks):
            seen = self._swings.get(name, (0.0, travel))[0]
            self._swings[name] = (max(seen, float(peak)), float(travel))

    def take(self):
        """Return the Window so far and start a new one."""
        window = Window(self._engine, self._vehicle, self._samples,
                        tuple((n, s, t) for n, (s, t) in self._swings.items()))
        self.__init__()
        return window


def _speed(value):
    """Format a speed for a message: 0.1 rad/s steps, small ones to two digits (not '-0.0')."""
    return f'{value:.1f}' if abs(value) >= 0.1 else f'{value:.2g}'


def judge(window, stall_speed, constant_load, drive_torque):
    """
    Return the Verdict of a Window.

    stall_speed: engine.stall_speed, rad/s (0: not judged); constant_load:
    load.torque, N·m, when load.model is constant, else None; drive_torque:
    the mean engine torque Mg in use, N·m (for the message).
    """
    warnings = []
    w1, w2 = window.engine_speed_min, window.vehicle_speed_min
    if window.samples:
        if w1 < 0.0:
            warnings.append(f'engine turned backwards (lowest speed {_speed(w1)} rad/s): '
                            'a real engine stalls first')
        elif w1 < stall_speed:
            warnings.append(f'engine below the stall speed {stall_speed:g} rad/s (lowest '
                            f'{_speed(w1)} rad/s): a real engine would stall; engine.idle_speed '
                            'adds an idle governor')
        if constant_load is not None and constant_load > 0.0 and w2 < 0.0:
            warnings.append(f'vehicle moving backwards (shaft {_speed(w2)} rad/s) under the '
                            f'constant load {constant_load:g} N·m with a drive of '
                            f'{drive_torque:.1f} N·m: a constant load is not a brake')
    for name, swing, travel in window.swings:
        if swing > travel:
            warnings.append(f'pendulum absorber {name} at its stops (swing up to {swing:.3g} '
                            f'rad, travel ±{travel:g} rad): it no longer follows its order; '
                            'more mass or travel keeps it off them')
    return Verdict(tuple(warnings), window)


def judge_clutches(clutches, energies, reported):
    """
    Return the warnings of clutches whose slip energy passed their limit, each once.

    clutches: the Clutch elements; energies: their slip energies since the
    start, J; reported: the names already warned of (updated in place).
    """
    warnings = []
    for c, energy in zip(clutches, energies):
        if c.energy_limit > 0.0 and energy > c.energy_limit and c.name not in reported:
            reported.add(c.name)
            warnings.append(f'clutch {c.name} dissipated {energy / 1e3:.1f} kJ slipping, '
                            f'beyond its limit {c.name}.energy_limit = '
                            f'{c.energy_limit / 1e3:g} kJ: a real lining would overheat')
    return warnings

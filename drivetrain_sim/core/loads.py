"""
Road load and engine torque map: what drives J1 and resists J2 beyond the paper.

The paper runs free (Mg = Mc, constant speed). To drive the car up through
the resonance a user needs a resistance that grows with speed and an engine
whose torque follows the pedal; both are reduced to the propeller shaft, as
the paper reduces everything. Units SI; speeds of the shaft in rad/s.
"""

import bisect
from dataclasses import dataclass
import math

import numpy as np

from .model import ParameterError, STANDARD_GRAVITY, check_finite, check_non_negative, \
    check_positive

#: Speed (m/s) over which rolling resistance builds up from zero, so the
#: load is smooth through standstill instead of a step of ±f·m·g.
_ROLLING_RAMP = 0.5


class ConstantTorque:
    """A torque that does not depend on speed, N·m: the paper's Mg, or its load Mc."""

    depends_on_speed = False

    def __init__(self, torque=0.0):
        """Hold the torque, N·m, reduced to the propeller shaft."""
        check_finite('torque', torque)
        self.value = float(torque)

    def torque(self, shaft_speed):
        """Return the resisting torque, whatever the speed."""
        return self.value


@dataclass(frozen=True)
class RoadLoad:
    """
    Rolling, aerodynamic and grade resistance reduced to the propeller shaft.

    F = m·g·(f·cos α + sin α) + ½·ρ·CdA·v·|v|, T = F·r / i0, v = φ2'·r / i0.
    Defaults: a GAZ-24-like car (1420 kg, 0.34-m wheels, final drive 4.1).
    """

    mass: float = 1420.0                  # kg
    rolling_resistance: float = 0.015     # f
    drag_area: float = 0.9                # Cd·A, m²
    air_density: float = 1.2              # ρ, kg/m³
    wheel_radius: float = 0.34            # r, m
    final_drive_ratio: float = 4.1        # i0
    grade: float = 0.0                    # α, rad (uphill > 0)

    depends_on_speed = True

    def __post_init__(self):
        """Validate every field."""
        for name in ('mass', 'wheel_radius', 'final_drive_ratio'):
            check_positive(name, getattr(self, name))
        for name in ('rolling_resistance', 'drag_area', 'air_density'):
            check_non_negative(name, getattr(self, name))
        check_finite('grade', self.grade)
        if abs(self.grade) >= math.pi / 2:
            raise ParameterError(f'grade = {self.grade!r} rad is not allowed: '
                                 'it must be in (-pi/2, pi/2)')

    def vehicle_speed(self, shaft_speed):
        """Vehicle speed, m/s, from the propeller shaft's speed φ2', rad/s."""
        return shaft_speed * self.wheel_radius / self.final_drive_ratio

    def shaft_speed(self, vehicle_speed):
        """Propeller shaft speed, rad/s, at a vehicle speed, m/s."""
        return vehicle_speed * self.final_drive_ratio / self.wheel_radius

    def force(self, vehicle_speed):
        """Resisting force at the wheels, N."""
        weight = self.mass * STANDARD_GRAVITY
        rolling = weight * self.rolling_resistance * math.cos(self.grade) * math.tanh(
            vehicle_speed / _ROLLING_RAMP)
        aero = 0.5 * self.air_density * self.drag_area * vehicle_speed * abs(vehicle_speed)
        return rolling + aero + weight * math.sin(self.grade)

    def torque(self, shaft_speed):
        """Resisting torque on J2 at the propeller shaft, N·m."""
        return self.force(self.vehicle_speed(shaft_speed)) * self.wheel_radius \
            / self.final_drive_ratio


@dataclass(frozen=True)
class EngineMap:
    """
    Full-load torque over engine speed, and the pedal's share of it.

    Mg = throttle · T_full(n), linear between the table's points and held
    beyond them; n = φ1' in rpm (the paper's direct gear: the engine turns
    with the propeller shaft). Default: a ZMZ-24D-like 2.4-l engine, 186 N·m
    at 2400 rpm. A throttle of 0 gives no torque (no engine braking).
    """

    speeds_rpm: tuple = (600.0, 1000.0, 1600.0, 2400.0, 3400.0, 4500.0)
    torques: tuple = (110.0, 150.0, 172.0, 186.0, 178.0, 150.0)

    def __post_init__(self):
        """Validate the table: increasing speeds, finite non-negative torques."""
        speeds, torques = np.asarray(self.speeds_rpm, float), np.asarray(self.torques, float)
        if speeds.ndim != 1 or speeds.size < 2 or speeds.shape != torques.shape:
            raise ParameterError('engine full-load table needs two equally long lists of at '
                                 f'least 2 points, got {len(self.speeds_rpm)} speeds and '
                                 f'{len(self.torques)} torques')
        if not (np.all(np.isfinite(speeds)) and np.all(np.diff(speeds) > 0)):
            raise ParameterError(f'engine full-load speeds {list(self.speeds_rpm)} must be '
                                 'finite and strictly increasing (rpm)')
        if not (np.all(np.isfinite(torques)) and np.all(torques >= 0)):
            raise ParameterError(f'engine full-load torques {list(self.torques)} must be '
                                 'finite and >= 0 (N·m)')

    def full_load_torque(self, shaft_speed):
        """
        T_full at a shaft speed in rad/s, N·m.

        np.interp's rule and formula (held beyond the ends, slope·(x − x_j) + y_j),
        in plain floats: a call a cycle, where numpy's overhead would be 5 µs.
        """
        rpm = abs(shaft_speed) * 60.0 / (2.0 * math.pi)
        speeds, torques = self.speeds_rpm, self.torques
        if rpm != rpm:
            return rpm
        if rpm <= speeds[0]:
            return float(torques[0])
        if rpm >= speeds[-1]:
            return float(torques[-1])
        j = bisect.bisect_right(speeds, rpm) - 1
        slope = (torques[j + 1] - torques[j]) / (speeds[j + 1] - speeds[j])
        return float(slope * (rpm - speeds[j]) + torques[j])

    def mean_torque(self, throttle, shaft_speed):
        """Mg for a pedal position 0..1 at a shaft speed, N·m."""
        return throttle * self.full_load_torque(shaft_speed)

    def full_load_torque_many(self, shaft_speeds):
        """full_load_torque of many speeds at once (np.interp: the same numbers)."""
        rpm = np.abs(np.asarray(shaft_speeds, dtype=float)) * 60.0 / (2.0 * math.pi)
        return np.interp(rpm, self.speeds_rpm, self.torques)

    def mean_torque_many(self, throttles, shaft_speeds):
        """mean_torque of many (pedal, speed) pairs at once, N·m."""
        return np.asarray(throttles, dtype=float) * self.full_load_torque_many(shaft_speeds)


#: Speed band of the idle governor as a share of the idle speed: the governor
#: opens the throttle fully at (1 − IDLE_BAND)·idle speed.
IDLE_BAND = 0.1


class IdleGovernor:
    """
    An engine map with a proportional idle governor (engine.idle_speed > 0).

    Mg = max(u, g(φ1'))·T_full(φ1'), g = clamp((ω_idle − φ1') / (IDLE_BAND·ω_idle), 0, 1):
    below the idle speed the governor opens the throttle, fully at
    (1 − IDLE_BAND)·ω_idle, so a pedal of 0 idles instead of stalling. Not in
    the paper (docs/model.md, "The idle governor").
    """

    depends_on_speed = True

    def __init__(self, engine_map, idle_speed):
        """Govern `engine_map` (an EngineMap) to idle at `idle_speed`, rad/s (> 0)."""
        check_positive('idle_speed', idle_speed)
        self.engine_map = engine_map
        self.idle_speed = float(idle_speed)
        self.band = IDLE_BAND * self.idle_speed

    def governor(self, shaft_speed):
        """Return the governor's throttle g at the engine speed φ1', rad/s, 0..1."""
        return min(1.0, max(0.0, (self.idle_speed - shaft_speed) / self.band))

    def full_load_torque(self, shaft_speed):
        """T_full of the governed map, N·m."""
        return self.engine_map.full_load_torque(shaft_speed)

    def mean_torque(self, throttle, shaft_speed):
        """Mg for a pedal position 0..1 at a shaft speed, governed, N·m."""
        return max(throttle, self.governor(shaft_speed)) * \
            self.engine_map.full_load_torque(shaft_speed)

    def mean_torque_many(self, throttles, shaft_speeds):
        """mean_torque of many (pedal, speed) pairs at once, governed, N·m."""
        speeds = np.asarray(shaft_speeds, dtype=float)
        governor = np.minimum(1.0, np.maximum(0.0, (self.idle_speed - speeds) / self.band))
        return (np.maximum(np.asarray(throttles, dtype=float), governor)
                * self.engine_map.full_load_torque_many(speeds))


class ThrottleTorque:
    """Mg = throttle · T_full(φ1') at a held pedal position: the engine's torque source."""

    depends_on_speed = True

    def __init__(self, throttle, engine_map):
        """Hold the pedal position 0..1 and the engine's map."""
        self.throttle = check_throttle(throttle)
        self.engine_map = engine_map

    def torque(self, shaft_speed):
        """Return Mg, N·m, at the engine (shaft) speed φ1', rad/s."""
        return self.engine_map.mean_torque(self.throttle, shaft_speed)


def check_throttle(value: float) -> float:
    """Refuse a throttle that is not a finite number in [0, 1]."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ParameterError(f'throttle = {value!r} is not allowed: it must be in [0, 1]')
    return float(value)

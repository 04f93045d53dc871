"""
The paper's three-mass drivetrain: parameters, derived quantities and matrices.

Model (docs/model.md; the paper's eq. (1) with the errata applied)::

    J1 φ1'' = Te(t) − C(φ1−φ2) − d(φ1'−φ2') − Cn(φ1−φn) − dn(φ1'−φn')
    J2 φ2'' = C(φ1−φ2) + d(φ1'−φ2') − Tload
    Jn φn'' = Cn(φ1−φn) + dn(φ1'−φn')
    Te(t)   = Mg + MB·cos(φe),   φe' = ωe

Erratum 1: the paper's eq. (1) line 1 writes C(φ1 − φn) for the absorber
spring; its own Figure 4 program and line 3 use Cn, which is what is
implemented. The paper has d = dn = 0 (its assumption b); both default to 0.

No ROS imports here: the node, the CLI and the tests share this module.
"""

from dataclasses import dataclass, fields, replace
import math

import numpy as np

#: Standard gravity, m/s², used by the reduction of the vehicle's weight Q.
STANDARD_GRAVITY = 9.80665


class ParameterError(ValueError):
    """A physical parameter outside its allowed range."""


def check_positive(name: str, value: float) -> None:
    """Refuse a value that is not a finite number > 0."""
    if not _is_finite_number(value) or value <= 0.0:
        raise ParameterError(
            f'{name} = {value!r} is not allowed: it must be a finite number > 0')


def check_non_negative(name: str, value: float) -> None:
    """Refuse a value that is not a finite number >= 0."""
    if not _is_finite_number(value) or value < 0.0:
        raise ParameterError(
            f'{name} = {value!r} is not allowed: it must be a finite number >= 0')


def check_finite(name: str, value: float) -> None:
    """Refuse a value that is not a finite number."""
    if not _is_finite_number(value):
        raise ParameterError(
            f'{name} = {value!r} is not allowed: it must be a finite number')


def _is_finite_number(value):
    return (isinstance(value, (int, float, np.floating, np.integer))
            and not isinstance(value, bool) and math.isfinite(value))


@dataclass(frozen=True)
class Drivetrain:
    """
    Parameters of the three-mass chain, SI units, reduced to the propeller shaft.

    engine_inertia        J1, engine + gearbox, kg·m² (the paper's m)
    vehicle_inertia       J2, vehicle reduced to the propeller shaft, kg·m² (q)
    shaft_stiffness       C, elastic link J1–J2, N·m/rad (c)
    shaft_damping         d, viscous, N·m·s/rad (0 in the paper)
    absorber_stiffness    Cn, absorber spring, N·m/rad (k)
    absorber_inertia      Jn, absorber disc, kg·m² (r)
    absorber_damping      dn, viscous, N·m·s/rad (0 in the paper)
    absorber_enabled      False: the absorber is taken off the flywheel
    excitation_amplitude  MB, amplitude of the periodic engine torque, N·m (A)
    excitation_frequency  ωe when excitation_order is 0, rad/s (w)
    excitation_order      k > 0: ωe = k · φ1' (an engine order); 0: fixed ωe
    mean_torque           Mg, mean engine torque at the shaft, N·m
    """

    engine_inertia: float = 0.03
    vehicle_inertia: float = 15.5
    shaft_stiffness: float = 1160.0
    shaft_damping: float = 0.0
    absorber_stiffness: float = 200.0
    absorber_inertia: float = 0.005
    absorber_damping: float = 0.0
    absorber_enabled: bool = True
    excitation_amplitude: float = 50.0
    excitation_frequency: float = 196.0
    excitation_order: float = 0.0
    mean_torque: float = 200.0

    def __post_init__(self):
        """Validate every field; raise ParameterError naming the first bad one."""
        for name in ('engine_inertia', 'vehicle_inertia', 'shaft_stiffness',
                     'absorber_stiffness', 'absorber_inertia'):
            check_positive(name, getattr(self, name))
        for name in ('shaft_damping', 'absorber_damping', 'excitation_amplitude',
                     'excitation_frequency', 'excitation_order'):
            check_non_negative(name, getattr(self, name))
        check_finite('mean_torque', self.mean_torque)
        if not isinstance(self.absorber_enabled, (bool, np.bool_)):
            raise ParameterError(
                f'absorber_enabled = {self.absorber_enabled!r} is not allowed: '
                'it must be true or false')

    def with_changes(self, **changes: float | bool) -> 'Drivetrain':
        """Return a validated copy with some fields changed."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ParameterError(f'unknown drivetrain parameter(s): {sorted(unknown)}')
        return replace(self, **changes)

    @property
    def absorber_frequency(self) -> float:
        """Tuning frequency of the absorber alone, √(Cn/Jn), rad/s (paper section 2)."""
        return math.sqrt(self.absorber_stiffness / self.absorber_inertia)

    @property
    def degrees_of_freedom(self) -> int:
        """Coordinates of the linear model: (φ1, φ2, φn), or (φ1, φ2) without absorber."""
        return 3 if self.absorber_enabled else 2


def vehicle_inertia(wheel_inertia: float, wheel_count: float, vehicle_weight: float,
                    wheel_diameter: float, final_drive_ratio: float) -> float:
    """
    Vehicle reduced to the propeller shaft, J2, kg·m².

    Corrected form of the paper's J2 = Jk·n + Q·D²/(4·g·i²) (erratum 4 in
    docs/model.md): the kinetic energy of the wheels and of the translating
    vehicle both pass through the final drive, so both divide by i²::

        J2 = (n·Jk + Q·D²/(4g)) / i²

    wheel_inertia Jk kg·m², wheel_count n, vehicle_weight Q in N (a weight,
    as in the paper), wheel_diameter D m, final_drive_ratio i.
    """
    check_non_negative('wheel_inertia', wheel_inertia)
    check_positive('wheel_count', wheel_count)
    check_positive('vehicle_weight', vehicle_weight)
    check_positive('wheel_diameter', wheel_diameter)
    check_positive('final_drive_ratio', final_drive_ratio)
    return ((wheel_count * wheel_inertia
             + vehicle_weight * wheel_diameter ** 2 / (4.0 * STANDARD_GRAVITY))
            / final_drive_ratio ** 2)


def shaft_stiffness(propeller_stiffness: float, half_axle_stiffness: float,
                    final_drive_ratio: float) -> float:
    """
    Return the unit stiffness of the link J1–J2 at the propeller shaft, C, N·m/rad.

    Corrected form of the paper's C = 2C1C2/(2C1C2 + 2C2 + i²C2) (erratum 5):
    C1 (propeller shaft and clutch springs) in series with the two half-axles
    C2 in parallel (2·C2), the latter reduced through i (2·C2/i²)::

        C = 2·C1·C2 / (2·C2 + i²·C1)
    """
    check_positive('propeller_stiffness', propeller_stiffness)
    check_positive('half_axle_stiffness', half_axle_stiffness)
    check_positive('final_drive_ratio', final_drive_ratio)
    c1, c2, i = propeller_stiffness, half_axle_stiffness, final_drive_ratio
    return 2.0 * c1 * c2 / (2.0 * c2 + i * i * c1)


def matrices(p: Drivetrain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the mass, damping and stiffness matrices M, D, K of eq. (1), coordinates (φ1, φ2, φn).

    Without the absorber the chain is (φ1, φ2). The absorber term uses Cn
    (erratum 1).
    """
    c, d = p.shaft_stiffness, p.shaft_damping
    if not p.absorber_enabled:
        mass = np.diag([p.engine_inertia, p.vehicle_inertia])
        stiff = np.array([[c, -c], [-c, c]])
        damp = np.array([[d, -d], [-d, d]])
        return mass, damp, stiff
    cn, dn = p.absorber_stiffness, p.absorber_damping
    mass = np.diag([p.engine_inertia, p.vehicle_inertia, p.absorber_inertia])
    stiff = np.array([[c + cn, -c, -cn], [-c, c, 0.0], [-cn, 0.0, cn]])
    damp = np.array([[d + dn, -d, -dn], [-d, d, 0.0], [-dn, 0.0, dn]])
    return mass, damp, stiff


def state_matrix(p: Drivetrain) -> tuple[np.ndarray, np.ndarray]:
    """
    First-order form x' = A·x + B·u of eq. (1).

    State x = (φ1, φ1', φ2, φ2', φn, φn'), the ordering of the paper's
    Figure 4 program (y0..y5); input u = (torque on J1, torque on J2).
    When the absorber is disabled it exerts no torque and its rows copy the
    flywheel's, so it is carried along with J1, weightless: enabling it
    later starts it untwisted, and the motion stays continuous.
    """
    a = np.zeros((6, 6))
    b = np.zeros((6, 2))
    j1, j2, jn = p.engine_inertia, p.vehicle_inertia, p.absorber_inertia
    c, d = p.shaft_stiffness, p.shaft_damping
    cn, dn = ((p.absorber_stiffness, p.absorber_damping) if p.absorber_enabled
              else (0.0, 0.0))
    for row in (0, 2, 4):
        a[row, row + 1] = 1.0
    a[1] = np.array([-(c + cn), -(d + dn), c, d, cn, dn]) / j1
    a[3] = np.array([c, d, -c, -d, 0.0, 0.0]) / j2
    b[1, 0] = 1.0 / j1
    b[3, 1] = 1.0 / j2
    if p.absorber_enabled:
        a[5] = np.array([cn, dn, 0.0, 0.0, -cn, -dn]) / jn
    else:
        a[5], b[5] = a[1], b[1]
    return a, b

"""
The vectorised frequency response against analysis.forced_response and OpenTorsion.

frequency_response evaluates the closed form of the 3×3 solve for many
candidate absorbers at once; analysis.forced_response solves the matrices
of model.matrices per frequency, and OpenTorsion 0.3.2 assembles the same
chain from its own elements (see test_analysis_opentorsion.py for its API).
"""

import math

import numpy as np
import opentorsion as ot
import pytest

from drivetrain_sim.core.analysis import damped_modes, forced_response
from drivetrain_sim.sizing.frequency_response import damping_for_curves, modes, refined_peaks, \
    response, shaft_damping_for_ratio, shaft_torque_matrix, SpeedScale, speed_scale, \
    worst_over_band
from drivetrain_sim.core.model import Drivetrain

# Random candidates around the paper's absorber, with and without damping.
_RNG = np.random.default_rng(20240611)
_N = 40
CANDIDATES = (_RNG.uniform(50.0, 800.0, _N), _RNG.uniform(1e-3, 2e-2, _N),
              np.where(np.arange(_N) % 4 == 0, 0.0, _RNG.uniform(0.0, 1.5, _N)))
GRID = np.geomspace(30.0, 900.0, 300)
CHAINS = [pytest.param(Drivetrain(), id='paper-undamped'),
          pytest.param(Drivetrain(shaft_damping=0.4, absorber_damping=0.05), id='damped'),
          pytest.param(Drivetrain(engine_inertia=0.1, vehicle_inertia=2.0,
                                  shaft_stiffness=3000.0, shaft_damping=1.0),
                       id='light-vehicle')]


def _reference(params, cn, jn, dn, omega):
    """Solve per candidate with analysis.forced_response (1 N·m on J1)."""
    chain = params.with_changes(absorber_enabled=True, absorber_stiffness=cn,
                                absorber_inertia=jn, absorber_damping=dn)
    return forced_response(chain, omega, 1.0)


@pytest.mark.parametrize('params', CHAINS)
def test_vectorised_response_equals_forced_response_per_candidate(params):
    """Every amplitude of every candidate equals the 3×3 solve, to 1e-9 relative."""
    cn, jn, dn = CANDIDATES
    ours = response(params, GRID, cn, jn, dn)
    assert ours.shaft_torque.shape == (_N, GRID.size)
    for k in range(_N):
        ref = _reference(params, cn[k], jn[k], dn[k], GRID)
        # Tolerance: 1e-9 of each value's magnitude; both are backward stable for a
        # 3×3 system whose condition number here stays below ~1e5 (grid points are
        # never within 1e-5 of an undamped pole), so ~1e-11 is what is measured.
        for name, theirs in (('phi1', ref.phi1), ('phi2', ref.phi2), ('phin', ref.phin),
                             ('shaft_torque', ref.shaft_torque),
                             ('absorber_torque', ref.absorber_torque),
                             ('absorber_twist', ref.phi1 - ref.phin)):
            np.testing.assert_allclose(getattr(ours, name)[k], theirs, rtol=1e-9, atol=0.0,
                                       err_msg=f'{name}, candidate {k}')


@pytest.mark.parametrize('params', CHAINS)
def test_without_absorber_equals_forced_response(params):
    """The chain without the absorber (q = 1, Jn = 0) equals the 2×2 solve."""
    bare = params.with_changes(absorber_enabled=False)
    ours = response(bare, GRID)
    ref = forced_response(bare, GRID, 1.0)
    np.testing.assert_allclose(ours.shaft_torque, ref.shaft_torque, rtol=1e-9, atol=0.0)
    np.testing.assert_allclose(ours.phi1, ref.phi1, rtol=1e-9, atol=0.0)
    assert ours.phin is None


def test_worst_over_band_and_matrix_equal_the_per_candidate_maxima():
    """worst_over_band's maxima and shaft_torque_matrix equal the per-candidate solves."""
    params = Drivetrain(shaft_damping=0.3)
    cn, jn, dn = CANDIDATES
    worst = worst_over_band(params, GRID, cn, jn, dn)
    matrix = shaft_torque_matrix(params, GRID, cn, jn, dn)
    for k in range(_N):
        ref = _reference(params, cn[k], jn[k], dn[k], GRID)
        torque, twist = np.abs(ref.shaft_torque), np.abs(ref.phi1 - ref.phin)
        np.testing.assert_allclose(matrix[k], ref.shaft_torque, rtol=1e-9, atol=0.0)
        assert worst.shaft_torque[k] == pytest.approx(torque.max(), rel=1e-9)
        assert worst.shaft_torque_frequency[k] == GRID[np.argmax(torque)]
        assert worst.absorber_twist[k] == pytest.approx(twist.max(), rel=1e-9)
        assert worst.absorber_twist_frequency[k] == GRID[np.argmax(twist)]


def test_response_matches_opentorsion():
    """Shaft torque and absorber twist agree with OpenTorsion's ss_response (1e-8)."""
    for cn, jn, dn, d in ((200.0, 0.005, 0.0, 0.3), (140.0, 0.005, 0.39, 0.0),
                          (600.0, 0.02, 0.1, 1.0)):
        params = Drivetrain(shaft_damping=d, absorber_stiffness=cn, absorber_inertia=jn,
                            absorber_damping=dn)
        # OpenTorsion nodes: absorber 0, flywheel 1, vehicle 2 (a serial chain).
        assembly = ot.Assembly(
            [ot.Shaft(0, 1, k=cn, c=dn), ot.Shaft(1, 2, k=params.shaft_stiffness, c=d)],
            disk_elements=[ot.Disk(0, jn), ot.Disk(1, params.engine_inertia),
                           ot.Disk(2, params.vehicle_inertia)])
        excitation = ot.PeriodicExcitation(assembly.dofs, GRID)
        excitation.add_sines(1, GRID, np.ones(GRID.size), np.zeros(GRID.size))
        q, _ = assembly.ss_response(excitation.excitation_matrix(), GRID)
        theirs_torque = (params.shaft_stiffness + 1j * GRID * d) * (q[1] - q[2])
        ours = response(params, GRID)
        # Tolerance 1e-8: two independent solves of a system with condition < ~1e5.
        np.testing.assert_allclose(ours.shaft_torque, theirs_torque, rtol=1e-8, atol=0.0)
        np.testing.assert_allclose(ours.absorber_twist, q[1] - q[0], rtol=1e-8, atol=0.0)


def test_undamped_shaft_torque_vanishes_at_the_absorber_frequency():
    """At ω = √(Cn/Jn), dn = 0, the closed form gives exactly zero shaft torque."""
    params = Drivetrain(shaft_damping=0.5)
    w = math.sqrt(params.absorber_stiffness / params.absorber_inertia)
    r = response(params, np.array([w]))
    bare = response(params.with_changes(absorber_enabled=False), np.array([w]))
    assert abs(r.shaft_torque[0]) <= 1e-12 * abs(bare.shaft_torque[0])
    # The flywheel stands still and the spring holds the excitation: its torque
    # Cn·(φ1 − φn) is +1 N·m per N·m, acting on J1 as −1 (1e-9).
    assert abs(r.phi1[0]) <= 1e-12 * abs(bare.phi1[0])
    assert r.absorber_torque[0] == pytest.approx(1.0, rel=1e-9)


def test_speeds_of_an_order():
    """ω → rpm and km/h by hand: ω/k rad/s, · 60/2π, · r/i0 · 3.6; and back."""
    scale = SpeedScale(order=2.0, wheel_radius=0.34, final_drive_ratio=4.1)
    w = 196.8286
    assert scale.engine_rpm(w) == pytest.approx(98.4143 * 60.0 / (2.0 * math.pi), rel=1e-12)
    assert scale.vehicle_speed_km_h(w) == pytest.approx(98.4143 * 0.34 / 4.1 * 3.6, rel=1e-12)
    assert scale.frequency_at_km_h(scale.vehicle_speed_km_h(w)) == pytest.approx(w, rel=1e-12)
    assert scale.frequency_at_rpm(scale.engine_rpm(w)) == pytest.approx(w, rel=1e-12)
    # A configuration's own driveline wins over RoadLoad's defaults; order 0 means 2.
    own = speed_scale({'load.wheel_radius': 0.3, 'load.final_drive_ratio': 3.9,
                       'excitation.order': 0.0})
    assert (own.order, own.wheel_radius, own.final_drive_ratio) == (2.0, 0.3, 3.9)
    assert speed_scale({}, order=1.0).source == 'RoadLoad defaults'


def test_modes_and_their_speeds():
    """The two-mass chain's mode: ω = √(C(1/J1 + 1/J2)), shape (1, −J1/J2)."""
    params = Drivetrain(absorber_enabled=False)
    scale = SpeedScale(order=2.0, wheel_radius=0.34, final_drive_ratio=4.1)
    (mode,) = modes(params, scale)
    w = math.sqrt(1160.0 * (1.0 / 0.03 + 1.0 / 15.5))
    assert mode['frequency_rad_s'] == pytest.approx(w, rel=1e-12)
    assert mode['shape']['vehicle'] == pytest.approx(-0.03 / 15.5, rel=1e-9)
    assert mode['vehicle_speed_km_h'] == pytest.approx(w / 2 * 0.34 / 4.1 * 3.6, rel=1e-12)


def test_refined_peak_of_a_damped_oscillator():
    """The peak of 1/|k − mω² + icω| is at ωn√(1−2ζ²), 1/(2ζ√(1−ζ²)·k) (closed form)."""
    m, k, zeta = 2.0, 5000.0, 0.03
    wn = math.sqrt(k / m)
    c = 2.0 * zeta * m * wn

    def curve(w):
        return 1.0 / np.abs(k - m * w * w + 1j * c * w)
    ((w, value),) = refined_peaks(curve, np.geomspace(10.0, 200.0, 101))
    assert w == pytest.approx(wn * math.sqrt(1.0 - 2.0 * zeta ** 2), rel=1e-6)
    assert value == pytest.approx(1.0 / (2.0 * zeta * math.sqrt(1.0 - zeta ** 2) * k),
                                  rel=1e-9)


def test_default_damping_ratio_where_the_configuration_has_none():
    """A zero d becomes 2ζ√(C·J1J2/(J1+J2)), a zero dn 2ζ√(Cn·Jn); given ones stay."""
    params = Drivetrain()
    damping = damping_for_curves(params, 0.02)
    assert damping.shaft == pytest.approx(
        2 * 0.02 * math.sqrt(1160.0 * 0.03 * 15.5 / 15.53), rel=1e-12)
    assert damping.absorber == pytest.approx(2 * 0.02 * math.sqrt(200.0 * 0.005), rel=1e-12)
    # The free-free two-mass chain is an oscillator of J1·J2/(J1 + J2) on C, so its
    # damped mode has exactly that ratio (1e-9: the eigenvalue solver's rounding).
    chain = params.with_changes(absorber_enabled=False,
                                shaft_damping=shaft_damping_for_ratio(params, 0.02))
    assert damped_modes(chain)[0].damping_ratio == pytest.approx(0.02, rel=1e-9)
    given = damping_for_curves(params.with_changes(shaft_damping=0.7), 0.02)
    assert given.shaft == 0.7 and given.shaft_source == 'configuration'

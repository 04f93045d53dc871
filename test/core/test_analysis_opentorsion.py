"""
Cross-check drivetrain_sim.core.analysis against OpenTorsion 0.3.2, an independent library.

The chain Jn –Cn– J1 –C– J2 (absorber on the flywheel J1) is built from
OpenTorsion's own elements. OpenTorsion numbers the nodes of a serial chain
from the left, so the absorber is node 0, the flywheel node 1 and the vehicle
node 2; without the absorber the flywheel is node 0 and the vehicle node 1.
Our coordinates are (φ1, φ2, φn) (model.matrices), hence the permutation
_OT_NODE below.

OpenTorsion 0.3.2 API used (read from its source):

- Disk(node, I, c=0, k=0): inertia I on a node.
- Shaft(nl, nr, k=..., c=..., I=0.0): with k given, L/odl are ignored; the
  element stiffness is k·[[1, -1], [-1, 1]], its damping c·[[1, -1], [-1, 1]]
  and its mass I·[[2, 1], [1, 2]] (0 here: massless links, as in eq. (1)).
- Assembly(shaft_elements, disk_elements=...): .M, .K, .C assembled from the
  elements (.C is the element damping matrix, not modal damping).
- undamped_modal_analysis() -> (lam, vec) of scipy.linalg.eig(K, M):
  lam = ω² (complex, unordered), vec[:, r] the shape of lam[r].
- modal_analysis(C=None) -> (wn, wd, zeta) for all 2N eigenvalues λ of the
  first-order form with the full damping matrix, sorted by |λ|:
  wn = |λ|, wd = Im λ (both signs), zeta = −Re λ / |λ|.
- PeriodicExcitation(n_dofs, omegas).add_sines(node, omegas, amplitudes,
  phases): U[node, i] = a·e^{i·p}.
- ss_response(U, omegas, C=None) -> (q, iω·q), q[:, i] solving
  (K − ω²M + iωC)·q = U[:, i]; vibratory_torque(excitation) -> (S·q, …) with
  S the shaft stiffness rows: k·(q_nl − q_nr), the elastic torque only.
- state_space() -> (A, B, …) of x = (q, q'), x' = A·x + B·u.
"""

import warnings

import numpy as np
import opentorsion as ot
import pytest
from scipy.linalg import expm

from drivetrain_sim.core.analysis import damped_modes, forced_response, undamped_modes
from drivetrain_sim.core.model import Drivetrain, matrices

# OpenTorsion node of our coordinate k: (φ1, φ2, φn) -> nodes (1, 2, 0); (φ1, φ2) -> (0, 1).
_OT_NODE = {True: [1, 2, 0], False: [0, 1]}

# The paper's case and three others that move the two elastic modes around.
PARAMETER_SETS = [
    pytest.param(Drivetrain(), id='paper'),
    pytest.param(Drivetrain(absorber_inertia=0.02, absorber_stiffness=800.0),
                 id='heavy-absorber'),
    pytest.param(Drivetrain(shaft_stiffness=5000.0), id='stiff-shaft'),
    pytest.param(Drivetrain(engine_inertia=0.1, vehicle_inertia=2.0, shaft_stiffness=3000.0,
                            absorber_stiffness=150.0, absorber_inertia=0.004),
                 id='light-vehicle'),
]
ABSORBER = [pytest.param(True, id='absorber'), pytest.param(False, id='no-absorber')]
# (shaft damping d, absorber damping dn), N·m·s/rad: light and moderate (ζ up to ~0.2).
UNDAMPED = pytest.param((0.0, 0.0), id='undamped')
DAMPING = [pytest.param((0.5, 0.05), id='light-damping'),
           pytest.param((2.0, 0.3), id='moderate-damping')]

# An eigenvalue with |λ| below this fraction of the largest |λ| is the free-free chain's
# rigid-body pair. That pair is a defective double eigenvalue 0 (θ = a + b·t), which a
# rounding error ε·‖A‖ splits by about √(ε·‖A‖) ≈ √(2e-16 · 5e4) ≈ 3e-6 rad/s, about
# 1e-8 of the highest |λ|; every elastic mode here is above 1e-1 of it.
_RIGID_FRACTION = 1e-6

# Excitation grid of the forced-response tests, rad/s.
_GRID = np.logspace(np.log10(20.0), np.log10(600.0), 50)
# Grid points closer than this (relative) to an undamped resonance are dropped.
_RESONANCE_GAP = 2e-3


def _assembly(params):
    """Build the chain of params from OpenTorsion's own Disk and Shaft elements."""
    j1, j2 = params.engine_inertia, params.vehicle_inertia
    c, d = params.shaft_stiffness, params.shaft_damping
    if params.absorber_enabled:
        disks = [ot.Disk(0, params.absorber_inertia), ot.Disk(1, j1), ot.Disk(2, j2)]
        shafts = [ot.Shaft(0, 1, k=params.absorber_stiffness, c=params.absorber_damping),
                  ot.Shaft(1, 2, k=c, c=d)]
    else:
        disks = [ot.Disk(0, j1), ot.Disk(1, j2)]
        shafts = [ot.Shaft(0, 1, k=c, c=d)]
    return ot.Assembly(shafts, disk_elements=disks)


def _nodes(params):
    return _OT_NODE[bool(params.absorber_enabled)]


def _hand_frequencies(params):
    """
    Elastic natural frequencies in closed form, rad/s, ascending.

    Two masses: ω² = C·(1/J1 + 1/J2). Three masses: det(K − ω²M) = −ω²·(a·ω⁴ − b·ω² + c)
    with a = J1·J2·Jn, b = Cn·J2·(J1 + Jn) + C·Jn·(J1 + J2), c = C·Cn·(J1 + J2 + Jn).
    """
    j1, j2, c = params.engine_inertia, params.vehicle_inertia, params.shaft_stiffness
    if not params.absorber_enabled:
        return np.array([np.sqrt(c * (1.0 / j1 + 1.0 / j2))])
    jn, cn = params.absorber_inertia, params.absorber_stiffness
    a = j1 * j2 * jn
    b = cn * j2 * (j1 + jn) + c * jn * (j1 + j2)
    q = c * cn * (j1 + j2 + jn)
    root = np.sqrt(b * b - 4.0 * a * q)
    # The smaller root as q / (a·larger root), free of cancellation.
    larger = (b + root) / (2.0 * a)
    return np.sqrt(np.array([q / (a * larger), larger]))


def _ot_elastic_modes(assembly):
    """Oscillating modes (wd > 0, rigid pair left out) of modal_analysis, by wd ascending."""
    with warnings.catch_warnings(), np.errstate(invalid='ignore', divide='ignore'):
        warnings.simplefilter('ignore', RuntimeWarning)  # ζ of an exact λ = 0 is 0/0
        wn, wd, zeta = (np.asarray(v, dtype=float) for v in assembly.modal_analysis())
    keep = (wd > 0.0) & (wn > _RIGID_FRACTION * np.max(wn))
    order = np.argsort(wd[keep])
    return wn[keep][order], wd[keep][order], zeta[keep][order]


def _grid(params):
    """_GRID without the points within _RESONANCE_GAP of an undamped resonance."""
    resonances = _hand_frequencies(params)
    gap = np.min(np.abs(_GRID[:, None] / resonances[None, :] - 1.0), axis=1)
    grid = _GRID[gap > _RESONANCE_GAP]
    assert grid.size >= 45
    return grid


def _ot_response(params, omegas):
    """Return the steady complex amplitudes of ss_response in our order, for MB on J1."""
    assembly = _assembly(params)
    nodes = _nodes(params)
    excitation = ot.PeriodicExcitation(assembly.dofs, omegas)
    amplitude = np.full(omegas.size, params.excitation_amplitude)
    excitation.add_sines(nodes[0], omegas, amplitude, np.zeros(omegas.size))
    q, speed = assembly.ss_response(excitation.excitation_matrix(), omegas)
    return assembly, excitation, q[nodes], speed[nodes]


@pytest.mark.parametrize('absorber', ABSORBER)
@pytest.mark.parametrize('base', PARAMETER_SETS)
def test_opentorsion_assembles_the_same_matrices(base, absorber):
    """The assembled M, K and element damping C equal model.matrices, node by node."""
    params = base.with_changes(absorber_enabled=absorber, shaft_damping=0.7,
                               absorber_damping=0.11)
    mass, damp, stiff = matrices(params)
    assembly = _assembly(params)
    nodes = _nodes(params)
    picked = np.ix_(nodes, nodes)
    # Exact: both only add and negate the same parameters.
    np.testing.assert_array_equal(assembly.M[picked], mass)
    np.testing.assert_array_equal(assembly.K[picked], stiff)
    np.testing.assert_array_equal(assembly.C[picked], damp)


@pytest.mark.parametrize('absorber', ABSORBER)
@pytest.mark.parametrize('base', PARAMETER_SETS)
def test_undamped_frequencies_match_opentorsion(base, absorber):
    """Undamped natural frequencies agree with OpenTorsion and the closed form."""
    params = base.with_changes(absorber_enabled=absorber)
    ours = undamped_modes(params)
    lam, _ = _assembly(params).undamped_modal_analysis()
    omega2 = np.sort(lam.real)
    # Tolerance: relative 1e-9. Both solve a symmetric-definite pencil with a
    # backward-stable solver: the error in ω² is about ε·max ω² ≈ 1e-11 against an
    # elastic ω² ≥ 1e3, i.e. ~1e-14 relative (measured: < 1e-15).
    assert ours.frequencies.size == params.degrees_of_freedom
    assert np.max(np.abs(lam.imag)) <= 1e-9 * np.max(omega2)
    # The rigid-body mode: ours is exactly 0, OpenTorsion's ω² is rounding noise.
    assert ours.frequencies[0] == 0.0
    assert abs(omega2[0]) <= 1e-9 * omega2[-1]
    theirs = np.sqrt(omega2[1:])
    np.testing.assert_allclose(ours.elastic_frequencies, theirs, rtol=1e-9, atol=0.0)
    np.testing.assert_allclose(ours.elastic_frequencies, _hand_frequencies(params),
                               rtol=1e-9, atol=0.0)


@pytest.mark.parametrize('absorber', ABSORBER)
@pytest.mark.parametrize('base', PARAMETER_SETS)
def test_undamped_mode_shapes_match_opentorsion(base, absorber):
    """Undamped mode shapes agree with OpenTorsion's eigenvectors."""
    params = base.with_changes(absorber_enabled=absorber)
    ours = undamped_modes(params)
    lam, vec = _assembly(params).undamped_modal_analysis()
    order = np.argsort(lam.real)
    theirs = vec.real[np.ix_(_nodes(params), order)]
    for r in range(theirs.shape[1]):
        shape = theirs[:, r] / theirs[np.argmax(np.abs(theirs[:, r])), r]
        # Tolerance: 1e-9 of the unit largest component; the eigenvalue gaps are wide
        # (ratio > 1.2), so the shapes are as well conditioned as the frequencies.
        np.testing.assert_allclose(ours.shapes[:, r], shape, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('damping', [UNDAMPED] + DAMPING)
@pytest.mark.parametrize('absorber', ABSORBER)
@pytest.mark.parametrize('base', PARAMETER_SETS)
def test_damped_modes_match_opentorsion(base, absorber, damping):
    """Damped and natural frequencies and damping ratios agree with OpenTorsion."""
    params = base.with_changes(absorber_enabled=absorber, shaft_damping=damping[0],
                               absorber_damping=damping[1])
    wn, wd, zeta = _ot_elastic_modes(_assembly(params))
    assert wd.size == params.degrees_of_freedom - 1
    # The same rigid-pair filter as for OpenTorsion; that damped_modes itself leaves
    # the pair out is test_damped_modes_leave_out_the_rigid_body_pair.
    modes = [m for m in damped_modes(params)
             if m.natural_frequency > _RIGID_FRACTION * np.max(wn)]
    assert len(modes) == wd.size
    # Tolerances: relative 1e-9 on the frequencies, absolute 1e-9 on ζ ∈ [0, 1]
    # (undamped ζ is 0). Eigenvalue errors are ≈ ε·‖A‖ ≈ 1e-11 rad/s against
    # |λ| ≥ 1e2 rad/s (measured: < 2e-15 relative, < 1e-15 on ζ).
    np.testing.assert_allclose([m.damped_frequency for m in modes], wd, rtol=1e-9, atol=0.0)
    np.testing.assert_allclose([m.natural_frequency for m in modes], wn, rtol=1e-9, atol=0.0)
    np.testing.assert_allclose([m.damping_ratio for m in modes], zeta, rtol=0.0, atol=1e-9)
    if damping == (0.0, 0.0):
        np.testing.assert_allclose(wd, _hand_frequencies(params), rtol=1e-9, atol=0.0)
    else:
        assert np.all(zeta > 1e-3)  # the damping matrix did reach the modes


def _rigid_cases():
    for base in PARAMETER_SETS:
        for absorber in ABSORBER:
            for damping in [UNDAMPED] + DAMPING:
                key = (base.id, absorber.id, damping.id)
                yield pytest.param(base.values[0], absorber.values[0], damping.values[0],
                                   id='-'.join(key))


@pytest.mark.parametrize('base, absorber, damping', list(_rigid_cases()))
def test_damped_modes_leave_out_the_rigid_body_pair(base, absorber, damping):
    """damped_modes returns one mode per elastic mode, none near the rigid λ = 0."""
    params = base.with_changes(absorber_enabled=absorber, shaft_damping=damping[0],
                               absorber_damping=damping[1])
    lowest = _hand_frequencies(params)[0]
    modes = damped_modes(params)
    # damped_modes' docstring: the rigid-body pair does not oscillate and is left out.
    # Every elastic |λ| here is above 100 rad/s; 1 rad/s separates them from the pair.
    assert [m.natural_frequency > 1.0 for m in modes] == [True] * len(modes)
    assert len(modes) == params.degrees_of_freedom - 1
    assert modes[0].natural_frequency > 0.5 * lowest


@pytest.mark.parametrize('damping', [UNDAMPED] + DAMPING)
@pytest.mark.parametrize('absorber', ABSORBER)
@pytest.mark.parametrize('base', PARAMETER_SETS)
def test_forced_response_matches_opentorsion(base, absorber, damping):
    """Complex steady amplitudes of φ1, φ2, φn and the torques agree with ss_response."""
    params = base.with_changes(absorber_enabled=absorber, shaft_damping=damping[0],
                               absorber_damping=damping[1])
    omegas = _grid(params)
    ours = forced_response(params, omegas)
    _, _, q, speed = _ot_response(params, omegas)
    # Phase convention: both take a quantity as Re(X·e^{+iωt}) and MB·cos(ωt) as the
    # phasor MB (OpenTorsion solves (K − ω²M + iωC)·q = U with U = a·e^{i·phase}, phase
    # 0 here), so the amplitudes compare directly, with no conjugation;
    # test_phase_convention_in_the_time_domain checks that convention for both.
    theirs = {'phi1': q[0], 'phi2': q[1]}
    if absorber:
        theirs['phin'] = q[2]
    else:
        assert ours.phin is None
    c, d = params.shaft_stiffness, params.shaft_damping
    theirs['shaft_torque'] = (c + 1j * omegas * d) * (q[0] - q[1])
    if absorber:
        cn, dn = params.absorber_stiffness, params.absorber_damping
        theirs['absorber_torque'] = (cn + 1j * omegas * dn) * (q[0] - q[2])
    # Tolerance: 1e-8 of each quantity's largest |amplitude| over the grid. Both solve
    # the same 2x2/3x3 complex system; with the grid kept 2e-3 off resonance the
    # condition number stays below ~1e7 (measured: < 2e-13).
    for name, value in theirs.items():
        mine = getattr(ours, name)
        scale = np.max(np.abs(value))
        assert scale > 0.0
        np.testing.assert_allclose(mine, value, rtol=0.0, atol=1e-8 * scale, err_msg=name)
    # ss_response's second output is the speed phasor iω·q.
    np.testing.assert_allclose(speed[0], 1j * omegas * ours.phi1, rtol=0.0,
                               atol=1e-8 * np.max(np.abs(speed[0])))


@pytest.mark.parametrize('damping', [UNDAMPED] + DAMPING)
@pytest.mark.parametrize('base', PARAMETER_SETS)
def test_vibratory_torque_is_the_elastic_torque(base, damping):
    """The vibratory_torque equals the spring parts of our shaft and absorber torque."""
    params = base.with_changes(shaft_damping=damping[0], absorber_damping=damping[1])
    omegas = _grid(params)
    ours = forced_response(params, omegas)
    assembly, excitation, _, _ = _ot_response(params, omegas)
    torque, _ = assembly.vibratory_torque(excitation)
    # Row r is shaft r, k·(q_nl − q_nr), springs only (OpenTorsion's S matrix leaves the
    # dampers out): row 0 is Cn·(φn − φ1), the negative of our Cn part; row 1 is
    # C·(φ1 − φ2). Tolerance: 1e-8 of the largest |torque|, as above.
    spring_shaft = params.shaft_stiffness * (ours.phi1 - ours.phi2)
    spring_absorber = params.absorber_stiffness * (ours.phi1 - ours.phin)
    for mine, value in ((spring_shaft, torque[1]), (-spring_absorber, torque[0])):
        np.testing.assert_allclose(mine, value, rtol=0.0,
                                   atol=1e-8 * np.max(np.abs(value)))
    if damping == (0.0, 0.0):
        np.testing.assert_allclose(ours.shaft_torque, torque[1], rtol=0.0,
                                   atol=1e-8 * np.max(np.abs(torque[1])))


@pytest.mark.parametrize('absorber', ABSORBER)
@pytest.mark.parametrize('omega', [60.0, 150.0, 196.0, 310.0])
def test_phase_convention_in_the_time_domain(omega, absorber):
    """Re(X·e^{iωt}) from both libraries is the motion under MB·cos(ωt), integrated exactly."""
    params = Drivetrain(absorber_enabled=absorber, shaft_damping=2.0, absorber_damping=0.3)
    ours = forced_response(params, omega)
    _, _, q, _ = _ot_response(params, np.array([omega]))
    q = q[:, 0]
    mine = np.array([ours.phi1, ours.phi2] + ([ours.phin] if absorber else []))
    # Exact integration, independent of both: OpenTorsion's state space x = (q, q')
    # augmented with the oscillator z = (cos ωt, sin ωt), z' = [[0, −ω], [ω, 0]]·z,
    # whose first component drives J1 with MB·cos(ωt); expm gives the exact flow.
    assembly = _assembly(params)
    a, b, _, _ = assembly.state_space()
    n = a.shape[0]
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = a
    big[:n, n] = b[:, _nodes(params)[0]] * params.excitation_amplitude
    big[n, n + 1], big[n + 1, n] = -omega, omega
    times = np.linspace(0.0, 3.0 * 2.0 * np.pi / omega, 61)
    nodes = np.argsort(_nodes(params))  # our coordinate of OpenTorsion node k

    def motion(phasor):
        """Integrate from the phasor's state at t = 0; return integrated and phasor angles."""
        x0 = np.concatenate([phasor.real, (1j * omega * phasor).real])
        x0 = np.concatenate([x0[np.r_[nodes, nodes + len(nodes)]], [1.0, 0.0]])
        flow = np.array([expm(big * t) @ x0 for t in times])[:, :len(nodes)]
        steady = (phasor[None, :] * np.exp(1j * omega * times)[:, None]).real
        return flow[:, _nodes(params)], steady

    scale = np.max(np.abs(q))
    # Tolerance: 1e-8 of the largest amplitude; expm is accurate to ~1e-13 here.
    for phasor in (mine, q):
        flow, steady = motion(phasor)
        np.testing.assert_allclose(flow, steady, rtol=0.0, atol=1e-8 * scale)
    # The other convention (a quantity as Re(X·e^{−iωt}), i.e. the conjugate phasor under
    # e^{+iωt}) would put the damped response on the wrong side of the force: it fails.
    flow, steady = motion(np.conj(q))
    assert np.max(np.abs(flow - steady)) > 1e-3 * scale

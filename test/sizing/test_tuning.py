"""
The three recommendations of tuning against independent references.

- The paper's criterion: the undamped antiresonance Jn = Cn/ω², found again
  by a scalar minimisation of the 3×3 solve of analysis.forced_response.
- Den Hartog's optimum on the classic two-mass case (a mass on a spring to
  ground, a damped absorber on it), solved here with a 2×2 numpy solve of
  its own: the fixed points' frequencies and heights in closed form.
- The optimiser: no worse over the band than either closed form, within
  its bounds, and its figures recomputed with analysis.forced_response.
"""

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from drivetrain_sim.core.analysis import forced_response
from drivetrain_sim.sizing.frequency_response import shaft_damping_for_ratio
from drivetrain_sim.core.model import Drivetrain
from drivetrain_sim.sizing.tuning import assess, Band, den_hartog, den_hartog_absorber, \
    den_hartog_peak, InfeasibleTwist, Limits, optimise, paper_criterion, primary_mode


def _paper_chain():
    """Return the paper's chain with 2 % damping on the shaft (as tune puts on it)."""
    base = Drivetrain()
    return base.with_changes(shaft_damping=shaft_damping_for_ratio(base, 0.02))


def _band(params, low=0.5, high=2.0):
    w = primary_mode(params, 0.0).frequency
    return Band(low=low * w, high=high * w, target=w)


# -- (a) the paper's criterion ----------------------------------------------
def test_paper_criterion_is_the_undamped_antiresonance():
    """Jn = Cn/ω² gives zero steady shaft torque at ω; a search over Jn finds it too."""
    params = _paper_chain()
    band = _band(params)
    rec = paper_criterion(params, band)
    w = band.target
    assert rec.stiffness == params.absorber_stiffness
    assert rec.inertia == pytest.approx(params.absorber_stiffness / w ** 2, rel=1e-14)
    assert rec.damping == 0.0

    def shaft(jn):
        chain = params.with_changes(absorber_inertia=jn, absorber_damping=0.0)
        return abs(forced_response(chain, w, 1.0).shaft_torque)
    bare = abs(forced_response(params.with_changes(absorber_enabled=False), w, 1.0)
               .shaft_torque)
    # Independent: the least |shaft torque| at ω over Jn, by Brent's method on the
    # 3×3 solve. It is a V-shaped zero, so Jn is found to ~xatol.
    found = minimize_scalar(shaft, bounds=(0.5 * rec.inertia, 2.0 * rec.inertia),
                            method='bounded', options={'xatol': 1e-12})
    assert found.x == pytest.approx(rec.inertia, rel=1e-6)
    assert shaft(rec.inertia) <= 1e-10 * bare
    assert rec.assessment.shaft_torque_at_target <= 1e-10 * bare
    # The absorber then holds MB alone: twist MB/Cn per N·m (1e-9).
    assert rec.assessment.twist_at_target == pytest.approx(1.0 / rec.stiffness, rel=1e-9)


# -- (b) Den Hartog on the classic two-mass case ----------------------------
def _two_mass(g, mu, f, zeta):
    """|X1|·K/F of a mass M on K to ground with an absorber μM, f, ζ (2×2 solve each)."""
    # Units: M = K = 1, so ωp = 1 and g = ω/ωp; ka = μ·f² + i·g·2ζμ (ζ = c/(2·m·ωp)).
    out = np.empty(g.size)
    for i, w in enumerate(g):
        ka = mu * f * f + 1j * w * 2.0 * zeta * mu
        a = np.array([[1.0 + ka - w * w, -ka], [-ka, ka - w * w * mu]])
        out[i] = abs(np.linalg.solve(a, np.array([1.0, 0.0]))[0])
    return out


def _fixed_points(mu):
    """Return the fixed-point frequencies g at f = 1/(1+μ): g² = (1 ∓ √(μ/(2+μ)))/(1+μ)."""
    root = math.sqrt(mu / (2.0 + mu))
    return np.sqrt(np.array([1.0 - root, 1.0 + root]) / (1.0 + mu))


@pytest.mark.parametrize('mu', [0.05, 0.1, 0.25])
def test_den_hartog_fixed_points_have_equal_height(mu):
    """At f_opt every damping passes the two fixed points at the same height √(1 + 2/μ)."""
    f_opt, _ = den_hartog(mu)
    assert f_opt == pytest.approx(1.0 / (1.0 + mu), rel=1e-15)
    points = _fixed_points(mu)
    for zeta in (0.0, 0.03, 0.1, 0.3, 3.0):
        heights = _two_mass(points, mu, f_opt, zeta)
        # Tolerance 1e-9: rounding of a well-conditioned 2×2 solve.
        np.testing.assert_allclose(heights, den_hartog_peak(mu), rtol=1e-9)
    # Away from f_opt the fixed points are unequal: the first heights differ by > 10 %.
    detuned = _two_mass(points, mu, 1.0, 0.1)
    assert abs(detuned[0] / detuned[1] - 1.0) > 0.1


@pytest.mark.parametrize('mu', [0.05, 0.1, 0.25])
def test_den_hartog_damping_makes_the_response_flat_at_the_fixed_points(mu):
    """With ζ_opt the peak is within 2μ % above √(1 + 2/μ); ζ_opt·1.2 and /1.2 are worse."""
    f_opt, zeta_opt = den_hartog(mu)
    assert zeta_opt == pytest.approx(math.sqrt(3.0 * mu / (8.0 * (1.0 + mu) ** 3)), rel=1e-15)
    g = np.linspace(0.6, 1.4, 4001)
    peak = _two_mass(g, mu, f_opt, zeta_opt).max()
    # Den Hartog's ζ_opt averages the two values that make each fixed point a maximum,
    # so the curve rises slightly above the fixed points: by about 1.7·μ % (0.08 % at
    # μ = 0.05, 0.4 % at 0.25, measured). 2·μ % bounds it; a ζ off by the factor 1 + μ
    # (ζ referred to the absorber's frequency instead of ωp) exceeds it at every μ here.
    assert den_hartog_peak(mu) <= peak <= (1.0 + 0.02 * mu) * den_hartog_peak(mu)
    for factor in (1.2, 1 / 1.2):
        assert _two_mass(g, mu, f_opt, zeta_opt * factor).max() > peak


def test_primary_mode_is_the_two_mass_chain_mode():
    """ωp = √(C(1/J1+1/J2)), effective inertia J1·(1 + J1/J2) at the flywheel."""
    params = _paper_chain()
    mode = primary_mode(params, 190.0)
    assert mode.frequency == pytest.approx(math.sqrt(1160.0 * (1 / 0.03 + 1 / 15.5)), rel=1e-12)
    assert mode.effective_inertia == pytest.approx(0.03 * (1.0 + 0.03 / 15.5), rel=1e-12)
    assert mode.shape == pytest.approx((1.0, -0.03 / 15.5), rel=1e-9)


def test_den_hartog_on_the_drivetrain_gives_two_equal_peaks():
    """On the chain (J2 ≫ J1: nearly grounded) (b) levels the two shaft-torque peaks."""
    params = _paper_chain().with_changes(shaft_damping=0.0)
    band = _band(params)
    rec = den_hartog_absorber(params, band)
    mu = rec.details['mass_ratio']
    assert rec.inertia == params.absorber_inertia
    assert math.sqrt(rec.stiffness / rec.inertia) == pytest.approx(
        primary_mode(params, 0).frequency / (1 + mu), rel=1e-12)
    w = band.grid(4001)
    torque = np.abs(forced_response(params.with_changes(
        absorber_stiffness=rec.stiffness, absorber_damping=rec.damping), w, 1.0).shaft_torque)
    inner = (torque[1:-1] > torque[:-2]) & (torque[1:-1] > torque[2:])
    peaks = torque[1:-1][inner]
    assert peaks.size == 2
    # Equal within 2 %, and the height is Den Hartog's √(1 + 2/μ) times the static
    # shaft torque (1 N·m per N·m as J2 ≫ J1) within 2 %: the chain is not quite
    # the grounded primary, and the shaft torque not quite C·φ1.
    assert peaks.max() / peaks.min() < 1.02
    assert peaks.max() == pytest.approx(den_hartog_peak(mu), rel=0.02)


# -- (c) the optimiser -----------------------------------------------------
@pytest.fixture(scope='module')
def paper_case():
    """Tune the paper's chain over its band: the three recommendations, no twist limit."""
    params = _paper_chain()
    band = _band(params)
    limits = Limits(max_inertia=params.absorber_inertia, amplitude=50.0)
    a = paper_criterion(params, band)
    b = den_hartog_absorber(params, band, inertia=limits.max_inertia)
    c = optimise(params, band, limits,
                 starts=[('den_hartog', b.stiffness, b.inertia, b.damping)])
    return params, band, limits, a, b, c


def test_optimiser_is_no_worse_than_either_closed_form(paper_case):
    """(c)'s worst shaft torque over the band is below (a)'s and (b)'s, by > 1 % for (b)."""
    params, band, limits, a, b, c = paper_case
    worst = {r.method: r.assessment.peak_shaft_torque for r in (a, b, c)}
    assert worst['optimised'] <= worst['den_hartog']
    assert worst['optimised'] <= worst['paper_criterion']
    # Den Hartog's is an approximation (the averaged ζ, a chain not a grounded mass):
    # measured 3 % better; 1 % proves the optimiser moved.
    assert worst['optimised'] < 0.99 * worst['den_hartog']
    assert c.inertia <= limits.max_inertia * (1 + 1e-12)


def test_optimiser_figures_agree_with_a_dense_forced_response(paper_case):
    """The reported worst torque and twist are the maxima of a dense 3×3-solve sweep."""
    params, band, _, _, _, c = paper_case
    w = band.grid(20001)
    chain = params.with_changes(absorber_stiffness=c.stiffness, absorber_inertia=c.inertia,
                                absorber_damping=c.damping)
    r = forced_response(chain, w, 1.0)
    # A 20001-point grid over a factor 4 resolves a peak of ζ ≈ 0.2 to < 1e-6; the
    # refined maxima may sit between its points, so allow 1e-6 below and 1e-9 above.
    assert np.abs(r.shaft_torque).max() == pytest.approx(c.assessment.peak_shaft_torque,
                                                         rel=1e-6)
    assert np.abs(r.phi1 - r.phin).max() == pytest.approx(c.assessment.peak_twist, rel=1e-6)
    assert np.abs(r.shaft_torque).max() <= c.assessment.peak_shaft_torque * (1 + 1e-9)


def test_optimiser_respects_a_twist_limit(paper_case):
    """With the spring's travel below (c)'s free optimum the bound holds and is active."""
    params, band, _, _, b, free = paper_case
    limit = 0.7 * free.assessment.peak_twist * 50.0
    limits = Limits(max_inertia=params.absorber_inertia, max_twist=limit, amplitude=50.0)
    c = optimise(params, band, limits,
                 starts=[('den_hartog', b.stiffness, b.inertia, b.damping)])
    assert c.assessment.peak_twist * 50.0 <= limit
    assert c.details['twist_bound_active']
    # Less travel costs torque: worse than the free optimum, but still far below the
    # chain without the absorber.
    bare = assess(params, band, absorber=False).peak_shaft_torque
    assert free.assessment.peak_shaft_torque < c.assessment.peak_shaft_torque < 0.5 * bare


def test_an_impossible_twist_limit_is_refused():
    """A travel no absorber within the mass budget can keep raises InfeasibleTwist."""
    params = _paper_chain()
    limits = Limits(max_inertia=params.absorber_inertia, max_twist=1e-4, amplitude=50.0)
    with pytest.raises(InfeasibleTwist, match='twist amplitude within 0.0001 rad'):
        optimise(params, _band(params), limits)

"""
The paper's Figure 4 program, run as printed, beside the exact solution.

The program (symbols as printed)::

    m := 0.03  A := 50  p := 200  c := 1160  k := 200  w := 196  r := 0.005  q := 15.5
    G(t, y) := (y1, −c/m·y0 + A·cos(w·t)/m + c/m·y2 − k/m·y0 + k/m·y4,
                y3, c/q·y0 − c/q·y2, y5, k/r·y0 − k/r·y4)
    U := rkfixed(y, 0, 1, 200, G)
    M := c·(U<1> − U<3>) + p

It integrates the deviations from the free-running steady state (Mg = Mc),
so the shaft torque is the deviation's plus p. The run without absorber
(the paper's Figure 5) is the same program with k := 0.
"""

from dataclasses import asdict, dataclass

import numpy as np

from ..core.analysis import forced_response, undamped_modes
from ..core.model import Drivetrain
from .rkfixed import rkfixed
from ..core.simulator import Simulator

#: Figure 4's symbols.
PROGRAM = dict(m=0.03, A=50.0, p=200.0, c=1160.0, k=200.0, w=196.0, r=0.005, q=15.5)
DURATION = 1.0
PROGRAM_STEPS = 200
#: Step at which the exact solution is sampled for its peaks over 0..1 s:
#: the peaks are then within ~(ω·h)²/8 ≈ 2e-4 of the continuous maxima.
EXACT_SAMPLE_STEP = 1e-4

#: What the paper states (its text, section 4 and Figure 6).
PAPER_STATED = {
    'dynamic_factor': 1.05,
    'phi1_amplitude': 0.1,
    'phin_amplitude': 0.5,
    'phi2_amplitude': 2.5,
    'absorber_stiffness': 200.0,
    'absorber_inertia': 5e-2,
    'resonance_frequency': 196.0,
}


@dataclass(frozen=True)
class TimeMetrics:
    """Peaks over 0..1 s of a time run (the JSON's M)."""

    phi1_peak: float
    phi2_peak: float
    phin_peak: float
    shaft_torque_max: float
    shaft_torque_min: float
    dynamic_factor: float


@dataclass(frozen=True)
class SteadyMetrics:
    """Steady amplitudes at w = 196 rad/s (the JSON's S)."""

    phi1_amplitude: float
    phi2_amplitude: float
    phin_amplitude: float
    shaft_torque_amplitude: float
    dynamic_factor: float


def paper_drivetrain(with_absorber=True):
    """Figure 4's system as Drivetrain parameters, deviations only (Mg = 0)."""
    s = PROGRAM
    return Drivetrain(engine_inertia=s['m'], vehicle_inertia=s['q'], shaft_stiffness=s['c'],
                      absorber_stiffness=s['k'], absorber_inertia=s['r'],
                      absorber_enabled=with_absorber, excitation_amplitude=s['A'],
                      excitation_frequency=s['w'], mean_torque=0.0)


def figure4_derivative(with_absorber=True):
    """G(t, y) exactly as printed in Figure 4 (with k := 0 for the run without absorber)."""
    s = PROGRAM
    m, a, c, w, r, q = s['m'], s['A'], s['c'], s['w'], s['r'], s['q']
    k = s['k'] if with_absorber else 0.0

    def g(t, y):
        return np.array([
            y[1],
            -c / m * y[0] + a * np.cos(w * t) / m + c / m * y[2] - k / m * y[0] + k / m * y[4],
            y[3],
            c / q * y[0] - c / q * y[2],
            y[5],
            k / r * y[0] - k / r * y[4],
        ])
    return g


def run_program(with_absorber=True):
    """U := rkfixed(y, 0, 1, 200, G): Mathcad's result matrix (201 × 7)."""
    return rkfixed(np.zeros(6), 0.0, DURATION, PROGRAM_STEPS, figure4_derivative(with_absorber))


def _metrics(phi1, phi2, phin, shaft_deviation):
    p = PROGRAM['p']
    shaft = shaft_deviation + p
    return TimeMetrics(phi1_peak=float(np.max(np.abs(phi1))),
                       phi2_peak=float(np.max(np.abs(phi2))),
                       phin_peak=float(np.max(np.abs(phin))),
                       shaft_torque_max=float(shaft.max()), shaft_torque_min=float(shaft.min()),
                       dynamic_factor=float(shaft.max() / p))


def program_metrics(with_absorber=True):
    """M of the program as printed; absorber torque uses U<5> (erratum 7), not U<3>."""
    u = run_program(with_absorber)
    return _metrics(u[:, 1], u[:, 3], u[:, 5], PROGRAM['c'] * (u[:, 1] - u[:, 3]))


def exact_run(with_absorber=True, step=EXACT_SAMPLE_STEP):
    """Return the exact solution of Figure 4's system from rest over 0..1 s, as Outputs."""
    sim = Simulator(paper_drivetrain(with_absorber), step=step)
    return sim.run(round(DURATION / step))


def exact_metrics(with_absorber=True, step=EXACT_SAMPLE_STEP):
    """M of the exact solution sampled every `step` (start included)."""
    o = exact_run(with_absorber, step)
    zero = np.zeros(1)
    return _metrics(np.concatenate([zero, o.engine_angle]),
                    np.concatenate([zero, o.vehicle_angle]),
                    np.concatenate([zero, o.absorber_angle]),
                    np.concatenate([zero, o.shaft_torque]))


def steady_metrics(with_absorber=True):
    """S: the steady forced response at w, where the transient has died out."""
    params = paper_drivetrain(with_absorber)
    r = forced_response(params, PROGRAM['w'])
    torque = abs(r.shaft_torque)
    return SteadyMetrics(phi1_amplitude=float(abs(r.phi1)), phi2_amplitude=float(abs(r.phi2)),
                         phin_amplitude=float(abs(r.phin)) if r.phin is not None else 0.0,
                         shaft_torque_amplitude=float(torque),
                         dynamic_factor=float((PROGRAM['p'] + torque) / PROGRAM['p']))


def reproduce():
    """Everything `drivetrain-sim paper --json` prints, as one dict."""
    result = {}
    for key, with_absorber in (('with_absorber', True), ('without_absorber', False)):
        result[key] = {'rkfixed': asdict(program_metrics(with_absorber)),
                       'exact': asdict(exact_metrics(with_absorber)),
                       'steady_state': asdict(steady_metrics(with_absorber))}
    params = paper_drivetrain(True)
    result['paper'] = dict(PAPER_STATED)
    result['derived'] = {
        'absorber_frequency': params.absorber_frequency,
        'shaft_frequency_sqrt_C_over_J1': float(np.sqrt(PROGRAM['c'] / PROGRAM['m'])),
        'natural_frequencies_without_absorber':
            undamped_modes(paper_drivetrain(False)).elastic_frequencies.tolist(),
        'natural_frequencies_with_absorber':
            undamped_modes(params).elastic_frequencies.tolist(),
    }
    return result

"""
Run-up through the resonance in the time domain, with the package's Simulator.

The engine drives the chain of eq. (1) with the engine-order excitation
MB·cos(φe), φe' = k·φ1' (simulator: excitation_order k), while its speed
rises at a steady rate α. The mean torques are prescribed so the rigid
chain accelerates at exactly α: a constant load on J2::

    Tload = Mg − α·(J1 + J2 + Jn)

so the shaft carries, besides the vibration, the steady torque
Ts = Tload + J2·α (≈ Mg for J2 ≫ J1, Jn), and the absorber Jn·α. The run
starts in that quasi-steady state plus the steady forced response at the
start frequency, so no free vibration of the start is mixed in (the paper's
undamped chain would keep it for ever). Results: the peak shaft torque,
the dynamic factor K = max shaft torque / Ts (the paper's K_y), the peak
absorber twist, and the speeds where they occur.

The Simulator locks the excitation's phase to the crank, φe = k·φ1 + φe(0),
after every step, so the peaks fall where they should in a run-up, and steps
this state-dependent drive by exponential collocation (collocation.py) in
the compiled kernel (kernel.py): a step is a few small products, not an
exponential.
"""

from dataclasses import dataclass
import math
import time

import numpy as np

from .frequency_response import response
from ..core.simulator import ConstantTorque, Simulator

#: Physics step of the run-up, s: exact for the linear part; at 400 rad/s the
#: excitation turns 0.2 rad a step (peaks are interpolated between samples).
DEFAULT_STEP = 5e-4
#: Default rate of the run-up, engine rpm per second.
DEFAULT_RATE_RPM_S = 200.0
_RPM = 60.0 / (2.0 * math.pi)
#: Samples kept for the JSON/plots of each run (decimated evenly).
TRACE_POINTS = 2000


@dataclass(frozen=True)
class RunupSpec:
    """
    A run-up: engine speed from start to end (rad/s) at rate (rad/s²), order k.

    mean_torque: Mg, N·m (the load is chosen to give the rate); amplitude:
    MB, N·m; step: physics step h, s.
    """

    start_speed: float
    end_speed: float
    rate: float
    mean_torque: float
    amplitude: float
    order: float = 2.0
    step: float = DEFAULT_STEP

    def __post_init__(self):
        """Refuse a run that does not go up, or a non-positive rate, order or step."""
        if not (0.0 < self.start_speed < self.end_speed):
            raise ValueError(f'run-up from {self.start_speed!r} to {self.end_speed!r} rad/s: '
                             'it needs 0 < start < end')
        for name in ('rate', 'order', 'step'):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f'run-up {name} = {value!r} is not allowed: it must be > 0')

    @property
    def duration(self):
        """Return the simulated time of the run, s."""
        return (self.end_speed - self.start_speed) / self.rate

    @property
    def steps(self):
        """Return the number of physics steps."""
        return int(math.ceil(self.duration / self.step))


@dataclass(frozen=True)
class RunupResult:
    """One run-up: figures, and a decimated trace (time, speeds, torques)."""

    name: str
    stiffness: float
    inertia: float
    damping: float
    absorber: bool
    load_torque: float
    steady_shaft_torque: float
    peak_shaft_torque: float
    min_shaft_torque: float
    dynamic_factor: float
    peak_vibratory_torque: float
    peak_engine_speed: float       # rad/s of the ramp (mean speed) where the torque peaks
    peak_twist: float              # largest |φ1 − φn − steady twist|, rad
    peak_twist_engine_speed: float  # rad/s of the ramp
    steps: int
    wall_time: float
    trace: dict


def initial_state(params, spec):
    """
    Return (φ1, φ1', φ2, φ2', φn, φn') at the start of the run-up, and the load torque.

    Quasi-steady acceleration at spec.start_speed plus the steady forced
    response to MB·cos(ωt), ω = k·start_speed, at t = 0.
    """
    j1, j2 = params.engine_inertia, params.vehicle_inertia
    jn = params.absorber_inertia if params.absorber_enabled else 0.0
    load = spec.mean_torque - spec.rate * (j1 + j2 + jn)
    shaft = (load + j2 * spec.rate) / params.shaft_stiffness
    twist = jn * spec.rate / params.absorber_stiffness if params.absorber_enabled else 0.0
    w = spec.order * spec.start_speed
    r = response(params, np.array([w]))
    x1, x2 = spec.amplitude * r.phi1[0], spec.amplitude * r.phi2[0]
    xn = spec.amplitude * r.phin[0] if params.absorber_enabled else x1
    y = np.array([shaft + x1.real, spec.start_speed + (1j * w * x1).real,
                  x2.real, spec.start_speed + (1j * w * x2).real,
                  shaft - twist + xn.real, spec.start_speed + (1j * w * xn).real])
    return y, load


def run_up(params, spec, name='', progress=None, chunks=50):
    """
    Run the chain of params (its absorber, or none) up through the speeds of spec.

    progress: a Progress whose count advances by `chunks` over the run.
    """
    chain = params.with_changes(excitation_order=spec.order, mean_torque=spec.mean_torque,
                                excitation_amplitude=spec.amplitude)
    y, load = initial_state(chain, spec)
    sim = Simulator(chain, step=spec.step, load=ConstantTorque(load))
    sim.set_state(y)
    steps = spec.steps
    sizes = np.diff(np.linspace(0, steps, chunks + 1).round().astype(int))
    parts = []
    begin = time.perf_counter()
    for size in sizes:
        if size:
            parts.append(sim.run(int(size)))
        if progress:
            progress.update(None, 'run-up: %s' % name)
    wall = time.perf_counter() - begin
    cat = {k: np.concatenate([getattr(o, k) for o in parts])
           for k in ('time', 'engine_speed', 'vehicle_speed', 'shaft_torque',
                     'engine_angle', 'absorber_angle')}
    steady = load + chain.vehicle_inertia * spec.rate
    torque = cat['shaft_torque']

    def ramp(index):
        return float(spec.start_speed + spec.rate * cat['time'][index])
    k, peak = sampled_peak(torque)
    vibratory = max(peak - steady, sampled_peak(-torque)[1] + steady)
    if chain.absorber_enabled:
        twist = cat['engine_angle'] - cat['absorber_angle']
        twist_dev = twist - chain.absorber_inertia * spec.rate / chain.absorber_stiffness
        kt, peak_twist = max(sampled_peak(twist_dev), sampled_peak(-twist_dev),
                             key=lambda pair: pair[1])
        twist_speed = ramp(kt)
    else:
        twist = np.zeros_like(torque)
        peak_twist, twist_speed = 0.0, float('nan')
    keep = np.unique(np.linspace(0, torque.size - 1, TRACE_POINTS).round().astype(int))
    trace = {'time_s': cat['time'][keep], 'engine_speed_rad_s': cat['engine_speed'][keep],
             'ramp_engine_speed_rad_s': spec.start_speed + spec.rate * cat['time'][keep],
             'vehicle_shaft_speed_rad_s': cat['vehicle_speed'][keep],
             'shaft_torque_nm': torque[keep], 'absorber_twist_rad': twist[keep]}
    # Envelope: max and min over windows of one excitation period at the start
    # (the longest period of the run), so it brackets the vibration.
    window = max(1, int(round(2.0 * math.pi / (spec.order * spec.start_speed) / spec.step)))
    edges = np.arange(0, torque.size, window)
    trace['envelope_ramp_engine_speed_rad_s'] = spec.start_speed + spec.rate * cat['time'][
        np.minimum(edges + window // 2, torque.size - 1)]
    trace['envelope_max_shaft_torque_nm'] = np.maximum.reduceat(torque, edges)
    trace['envelope_min_shaft_torque_nm'] = np.minimum.reduceat(torque, edges)
    return RunupResult(
        name=name, stiffness=chain.absorber_stiffness if chain.absorber_enabled else 0.0,
        inertia=chain.absorber_inertia if chain.absorber_enabled else 0.0,
        damping=chain.absorber_damping if chain.absorber_enabled else 0.0,
        absorber=bool(chain.absorber_enabled), load_torque=float(load),
        steady_shaft_torque=float(steady), peak_shaft_torque=float(peak),
        min_shaft_torque=float(-sampled_peak(-torque)[1]),
        dynamic_factor=float(peak / steady) if steady > 0.0 else float('nan'),
        peak_vibratory_torque=float(vibratory),
        peak_engine_speed=ramp(k), peak_twist=peak_twist,
        peak_twist_engine_speed=twist_speed, steps=int(steps), wall_time=wall, trace=trace)


def sampled_peak(values):
    """
    Return (index, value) of the largest sample, the value refined by a parabola.

    A sinusoid sampled at 0.2 rad a sample has its samples' maximum up to
    0.5 % low; the parabola through the three samples around it brings
    that below 1e-4.
    """
    k = int(np.argmax(values))
    if 0 < k < values.size - 1:
        a, b, c = values[k - 1], values[k], values[k + 1]
        curvature = a - 2.0 * b + c
        if curvature < 0.0:
            return k, float(b - 0.125 * (a - c) ** 2 / curvature)
    return k, float(values[k])

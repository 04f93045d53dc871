"""
The recommendations for a configuration: what `drivetrain-sim tune` reports.

The three absorbers of tuning.py for a band of excitation frequencies
((a) the paper's criterion, (b) Den Hartog's optimum, (c) the numerical
optimum), the figures behind each, a sentence on where each comes from
and, on request, the run-up of runup.py through the band. Every number of
the command's text is in Recommendation.as_json(); cli/tune.py formats it
and cli/_sizing_plots.py draws it.

Damping, where the configuration has none (the paper's assumption b): the
damping ratio goes on a zero shaft damping, so that "before" (no absorber)
has a finite peak; the absorber's damping is what each recommendation says.
"""

import dataclasses
import math

from ._figures import float_list, parameters_dict, speeds
from .frequency_response import DEFAULT_DAMPING_RATIO, shaft_damping_for_ratio, speed_scale
from .runup import DEFAULT_RATE_RPM_S, DEFAULT_STEP, run_up, RunupSpec
from .tuning import assess, Band, den_hartog_absorber, Limits, optimise, paper_criterion, \
    primary_mode

_RPM = 60.0 / (2.0 * math.pi)
#: Default band around the target frequency (factors).
BAND_FACTORS = (0.5, 2.0)


@dataclasses.dataclass(frozen=True)
class Recommendation:
    """
    The recommendations, one field per part of the report (dicts, lists, floats).

    target, band: the excitation frequencies judged and where they come
    from; shaft_damping: the d used and why; limits: the mass budget and the
    twist limit; before: the chain without and with the configured absorber;
    recommendations: (a), (b), (c) with their figures and `why`; runup: the
    run-up of the three chains, or None when not asked for.
    """

    parameters: dict
    speed_scale: dict
    target: dict
    band: dict
    primary_mode: dict
    shaft_damping: dict
    excitation_amplitude_nm: float
    reference_torque_nm: float
    limits: dict
    notes: list
    before: dict
    recommendations: dict
    runup: dict = None

    def as_json(self):
        """Return the fields as one dict, in the order of the report (no runup if None)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if out['runup'] is None:
            del out['runup']
        return out


def reference_torque(values):
    """
    Return the steady torque the dynamic factor refers to, N·m.

    engine.mean_torque when it is not 0 (the paper's p = 200), else
    load.torque (free running: Mg = Mc; 200 N·m by default).
    """
    mean = float(values.get('engine.mean_torque', 0.0))
    return mean if mean != 0.0 else float(values.get('load.torque', 200.0))


def progress_units(runup=False):
    """Return the units of work recommend() reports to its progress (for the bar's total)."""
    return 8 + (150 if runup else 0)


class _Silent:
    """The progress of a caller that wants none."""

    def update(self, done=None, label=None):
        """Do nothing."""


def recommend(params, values, frequency=None, speed_band=None, order=None, max_inertia=None,
              max_twist=None, damping_ratio=DEFAULT_DAMPING_RATIO, runup=False,
              runup_rate=DEFAULT_RATE_RPM_S, runup_step=DEFAULT_STEP, progress=None):
    """
    Return the Recommendation for a Drivetrain (eq. 1) and its configuration's values.

    values: the flat ROS-named values the speeds and the reference torque
    come from. frequency: the target excitation frequency, rad/s (default:
    the chain's resonance without the absorber); speed_band: (low, high)
    km/h of the band of (c) (default: BAND_FACTORS × the target).
    max_inertia: the mass budget (default: the configuration's Jn);
    max_twist: the spring's travel, rad (default: none). runup: also run the
    three chains up through the band at runup_rate (engine rpm per second).
    progress: an object with update(done, label) for progress_units(runup)
    units (default: none).
    """
    if frequency is not None and speed_band is not None:
        raise ValueError('give either a target frequency or a speed band, not both')
    bar = _Silent() if progress is None else progress
    scale = speed_scale(values, order)
    base = params.with_changes(absorber_enabled=True)
    shaft_d, shaft_source = base.shaft_damping, 'configuration'
    if shaft_d == 0.0:
        shaft_d = shaft_damping_for_ratio(base, damping_ratio)
        shaft_source = (f'default damping ratio {damping_ratio:g}; the configuration has 0, '
                        'which would leave the chain without absorber an infinite peak')
    chain = base.with_changes(shaft_damping=shaft_d)
    resonance = primary_mode(chain, 0.0).frequency
    notes = []
    if speed_band is not None:
        low, high = sorted(float(w) for w in scale.frequency_at_km_h(speed_band))
        if not 0.0 < low < high:
            raise ValueError(f'speed band {speed_band!r} km/h must have 0 < low < high')
        target, source = min(max(resonance, low), high), 'the shaft resonance without absorber'
        if target != resonance:
            source = 'the band edge nearest the resonance'
            notes.append(f'the resonance ({resonance:.2f} rad/s) lies outside the band')
        band_source = 'given (km/h)'
    else:
        target = resonance if frequency is None else float(frequency)
        source = ('the shaft resonance without absorber' if frequency is None
                  else 'given')
        if not target > 0.0:
            raise ValueError(f'target frequency {frequency!r} rad/s must be > 0')
        low, high = BAND_FACTORS[0] * target, BAND_FACTORS[1] * target
        band_source = 'default: %g to %g x the target' % BAND_FACTORS
    band = Band(low=low, high=high, target=target)
    amplitude = chain.excitation_amplitude
    limits = Limits(max_inertia=base.absorber_inertia if max_inertia is None
                    else float(max_inertia), max_twist=max_twist, amplitude=amplitude)
    mean = reference_torque(values)
    total = progress_units(runup)
    before = {'without_absorber': assess(chain, band, absorber=False),
              'configured_absorber': assess(chain, band)}
    bar.update(1, 'tune: closed forms')
    a = paper_criterion(chain, band)
    b = den_hartog_absorber(chain, band, inertia=limits.max_inertia)
    starts = [('paper_criterion', a.stiffness, a.inertia, a.damping),
              ('den_hartog', b.stiffness, b.inertia, b.damping)]
    c = optimise(chain, band, limits, starts=starts, progress=bar)
    mode = primary_mode(chain, band.target)
    recommendations = {
        r.method: dict(_figures(r.assessment, scale, amplitude, mean, band), **r.details,
                       why=_why(r, limits, scale, amplitude, band))
        for r in (a, b, c)}
    for r in recommendations.values():
        r['within_mass_budget'] = r['inertia'] <= limits.max_inertia * (1 + 1e-9)
        r['within_twist_limit'] = (None if max_twist is None
                                   else r['twist_amplitude_rad'] <= max_twist)
    result = Recommendation(
        parameters=parameters_dict(params), speed_scale=scale.as_dict(),
        target=dict(speeds(scale, target), source=source),
        band={'frequency_rad_s': [low, high],
              'engine_rpm': [float(v) for v in scale.engine_rpm([low, high])],
              'vehicle_speed_km_h': [float(v) for v in scale.vehicle_speed_km_h([low, high])],
              'source': band_source},
        primary_mode={'frequency_rad_s': mode.frequency,
                      'effective_inertia': mode.effective_inertia,
                      'shape': list(mode.shape)},
        shaft_damping={'value': shaft_d, 'source': shaft_source},
        excitation_amplitude_nm=amplitude, reference_torque_nm=mean,
        limits={'max_inertia': limits.max_inertia, 'max_twist_rad': max_twist,
                'max_inertia_source': 'given' if max_inertia is not None
                else "the configuration's Jn"},
        notes=notes,
        before={k: _figures(v, scale, amplitude, mean, band) for k, v in before.items()},
        recommendations=recommendations,
        runup=_runup(chain, band, scale, c, runup_rate, runup_step, mean, bar) if runup
        else None)
    bar.update(total, 'tune: done')
    return result


def _figures(a, scale, amplitude, mean, band):
    peak = a.peak_shaft_torque * amplitude
    out = {'stiffness': a.stiffness, 'inertia': a.inertia, 'damping': a.damping,
           'peak_shaft_torque_per_nm': a.peak_shaft_torque,
           'peak_shaft_torque_amplitude_nm': peak,
           'peak_shaft_torque_nm': mean + peak,
           'steady_dynamic_factor': (mean + peak) / mean if mean > 0 else None,
           'peak_at': speeds(scale, a.peak_shaft_torque_frequency),
           'shaft_torque_amplitude_at_target_nm': a.shaft_torque_at_target * amplitude,
           'natural_frequencies_rad_s': list(a.natural_frequencies)}
    if a.inertia > 0.0:
        out.update({'twist_amplitude_rad': a.peak_twist * amplitude,
                    'twist_at': speeds(scale, a.peak_twist_frequency),
                    'twist_amplitude_at_target_rad': a.twist_at_target * amplitude,
                    'spring_torque_amplitude_nm': a.peak_twist * amplitude * a.stiffness})
    return out


def _why(r, limits, scale, amplitude, band):
    """Return a sentence or two on where a recommendation comes from and what it costs."""
    a = r.assessment
    modes_text = ' and '.join('%.1f' % w for w in a.natural_frequencies)
    tuned = math.sqrt(r.stiffness / r.inertia)
    nearest = min(a.natural_frequencies, key=lambda w: abs(w - a.peak_twist_frequency))
    if abs(nearest / a.peak_twist_frequency - 1.0) < 0.03:
        where = ('at the %s mode of the chain with this absorber (%.1f rad/s), where the '
                 'disc swings against the flywheel' % (
                     'lower' if nearest == min(a.natural_frequencies) else 'upper', nearest))
    elif abs(tuned / a.peak_twist_frequency - 1.0) < 0.05:
        where = ('near the absorber\'s own frequency sqrt(Cn/Jn) = %.1f rad/s, where its '
                 'spring takes up most of the engine\'s excitation' % tuned)
    else:
        where = 'between the modes of the chain with this absorber (%s rad/s)' % modes_text
    twist = ('The spring must survive a twist amplitude of %.3g rad (%.3g N*m) at %.1f km/h, '
             '%s.' % (a.peak_twist * amplitude, a.peak_twist * amplitude * r.stiffness,
                      scale.vehicle_speed_km_h(a.peak_twist_frequency), where))
    if r.method == 'paper_criterion':
        return ('Jn = Cn/w^2 with the configured Cn puts the undamped antiresonance sqrt(Cn/Jn) '
                'on w = %.2f rad/s: there the absorber\'s spring torque balances MB, the '
                'flywheel stands still and the steady shaft torque is %.2g N*m. But the chain '
                'now has modes at %s rad/s, %s, and the worst over the band is there. %s' % (
                    r.details['target_frequency_rad_s'], a.shaft_torque_at_target * amplitude,
                    modes_text, 'damped by the shaft alone' if r.damping == 0.0 else
                    'damped only by the shaft and dn = %.3g N*m*s/rad' % r.damping, twist))
    if r.method == 'den_hartog':
        d = r.details
        return ('Jn = %.4g kg*m^2 is mu = %.4f of the mode\'s effective inertia %.4g kg*m^2 '
                '(flywheel plus (J1/J2)^2 J2); f_opt = 1/(1+mu) = %.4f tunes it to %.2f rad/s '
                'and zeta_opt = %.4f gives dn; both fixed points then sit at sqrt(1+2/mu) = '
                '%.3f x static, the response flat there. %s' % (
                    r.inertia, d['mass_ratio'], d['effective_inertia'], d['tuning_ratio'],
                    d['tuning_frequency_rad_s'], d['damping_ratio'],
                    d['fixed_point_height_static_units'], twist))
    d = r.details
    bounds = []
    if d['inertia_bound_active']:
        bounds.append('the mass budget Jn <= %.4g kg*m^2 is active (more inertia would help)'
                      % limits.max_inertia)
    if d['twist_bound_active']:
        bounds.append('the twist limit %.3g rad is active' % limits.max_twist)
    outside = [w for w in a.natural_frequencies if not band.low <= w <= band.high]
    if outside:
        bounds.append('the chain\'s mode(s) at %s km/h lie outside the band and are not '
                      'judged' % ' and '.join('%.1f' % scale.vehicle_speed_km_h(w)
                                              for w in outside))
    return ('SLSQP on the worst shaft torque over the band (%d frequencies), started from the '
            'best of %d grid candidates and the closed forms; the winner started from %s%s. '
            'Tuning ratio %.4f, damping ratio %.4f. %s%s' % (
                d['band_points'], d['candidates_on_grid'], d['started_from'],
                '' if d['slsqp_improved'] else ' (SLSQP did not improve it)',
                d['tuning_ratio'], d['damping_ratio'],
                _sentence('; '.join(bounds)), twist))


def _sentence(text):
    return text[:1].upper() + text[1:] + '. ' if text else ''


def _runup(params, band, scale, tuned, rate_rpm, step, mean, bar):
    spec = RunupSpec(start_speed=float(scale.engine_speed(band.low)),
                     end_speed=float(scale.engine_speed(band.high)),
                     rate=rate_rpm / _RPM, mean_torque=mean,
                     amplitude=params.excitation_amplitude, order=scale.order, step=step)
    cases = [('without_absorber', params.with_changes(absorber_enabled=False)),
             ('configured_absorber', params),
             ('optimised', params.with_changes(absorber_stiffness=tuned.stiffness,
                                               absorber_inertia=tuned.inertia,
                                               absorber_damping=tuned.damping))]
    out = {'rate_rpm_per_s': rate_rpm, 'rate_rad_s2': spec.rate, 'step_s': step,
           'duration_s': spec.duration, 'order': spec.order,
           'engine_rpm': [spec.start_speed * _RPM, spec.end_speed * _RPM],
           'mean_engine_torque_nm': mean,
           'method': 'Simulator (exact stepping), excitation phase locked to order x crank '
                     'angle; constant load Mg - rate x (J1 + J2 + Jn) so the chain '
                     'accelerates at the rate; starts in the steady forced state',
           'cases': {}}
    done = 8.0
    for name, chain in cases:
        sub = _Share(bar, done, 50.0)
        r = run_up(chain, spec, name=name, progress=sub)
        done += 50.0
        out['cases'][name] = {
            'stiffness': r.stiffness, 'inertia': r.inertia, 'damping': r.damping,
            'peak_shaft_torque_nm': r.peak_shaft_torque, 'min_shaft_torque_nm': r.min_shaft_torque,
            'steady_shaft_torque_nm': r.steady_shaft_torque, 'dynamic_factor': r.dynamic_factor,
            'peak_vibratory_torque_nm': r.peak_vibratory_torque,
            'peak_at': {'engine_rpm': r.peak_engine_speed * _RPM,
                        'vehicle_speed_km_h': float(scale.vehicle_speed_km_h(
                            r.peak_engine_speed * scale.order))},
            'peak_twist_rad': r.peak_twist if r.absorber else None,
            'peak_twist_at_engine_rpm': r.peak_twist_engine_speed * _RPM if r.absorber else None,
            'load_torque_nm': r.load_torque, 'steps': r.steps, 'wall_time_s': r.wall_time,
            'trace': {k: float_list(v) for k, v in r.trace.items()}}
    return out


class _Share:
    """A Progress seen as a share of a larger one: `span` units from `offset`."""

    def __init__(self, bar, offset, span, parts=50):
        """Map `parts` updates onto [offset, offset + span] of bar."""
        self.bar, self.offset, self.step, self.count = bar, offset, span / parts, 0

    def update(self, done=None, label=None):
        """Advance one part."""
        self.count += 1
        self.bar.update(self.offset + self.count * self.step, label)

"""
`drivetrain-sim analyze` and `drivetrain-sim tune`: the results as dicts, text and plots.

analyze(): natural frequencies and mode shapes with and without the
absorber, the speeds at which the engine order excites each mode, and the
shaft torque per N·m of excitation over engine and vehicle speed, undamped
and damped. tune(): the three recommendations of tuning, the figures
behind them and, on request, the run-up of runup. Every number of the
text is in the JSON too; plot_*() draw the curves.

Damping, where the configuration has none (the paper's assumption b): the
undamped curves are shown as they are (infinite at the natural
frequencies), and the damped ones use DEFAULT_DAMPING_RATIO on each link
left at 0 (frequency_response.damping_for_curves). tune() puts that ratio
on a zero shaft damping too, so that "before" (no absorber) has a finite
peak; the absorber's damping is what each recommendation says.
"""

import math
import os

import numpy as np

from ..sizing.frequency_response import antiresonance, damped_mode_table, damping_for_curves, \
    DEFAULT_DAMPING_RATIO, frequency_grid, modes, refined_peaks, response, \
    shaft_damping_for_ratio, speed_scale
from ._json import finite_json
from ..files.config import read_config
from ..core.model import Drivetrain
from ._progress import Progress
from ..sizing.runup import DEFAULT_RATE_RPM_S, DEFAULT_STEP, run_up, RunupSpec
from ..sizing.tuning import assess, Band, den_hartog_absorber, Limits, optimise, paper_criterion, \
    primary_mode

_RPM = 60.0 / (2.0 * math.pi)
#: Default band of tune around the target frequency (factors).
BAND_FACTORS = (0.5, 2.0)
#: Points of analyze's response curves.
CURVE_POINTS = 801


def reference_torque(values):
    """
    Return the steady torque the dynamic factor refers to, N·m.

    engine.mean_torque when it is not 0 (the paper's p = 200), else
    load.torque (free running: Mg = Mc; 200 N·m by default).
    """
    mean = float(values.get('engine.mean_torque', 0.0))
    return mean if mean != 0.0 else float(values.get('load.torque', 200.0))


def _parameters(p):
    return {'engine_inertia': p.engine_inertia, 'vehicle_inertia': p.vehicle_inertia,
            'shaft_stiffness': p.shaft_stiffness, 'shaft_damping': p.shaft_damping,
            'absorber_enabled': bool(p.absorber_enabled),
            'absorber_stiffness': p.absorber_stiffness, 'absorber_inertia': p.absorber_inertia,
            'absorber_damping': p.absorber_damping,
            'absorber_frequency_rad_s': p.absorber_frequency,
            'excitation_amplitude': p.excitation_amplitude}


def _json_list(values):
    """Return floats for JSON: an infinite or undefined value becomes None."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def _speeds(scale, w):
    return {'frequency_rad_s': float(w), 'engine_rpm': float(scale.engine_rpm(w)),
            'vehicle_speed_km_h': float(scale.vehicle_speed_km_h(w))}


# -- analyze -------------------------------------------------------------------
def analyze(path=None, assignments=(), order=None, damping_ratio=DEFAULT_DAMPING_RATIO,
            rpm_range=None, points=CURVE_POINTS):
    """Return the analysis of a configuration as one JSON-ready dict (see the module)."""
    config = read_config(path, assignments)
    scale = speed_scale(config.values, order)
    params = config.params
    with_abs = params.with_changes(absorber_enabled=True)
    without = params.with_changes(absorber_enabled=False)
    damping = damping_for_curves(with_abs, damping_ratio)
    undamped = {'shaft_damping': 0.0, 'absorber_damping': 0.0}
    damped = {'shaft_damping': damping.shaft, 'absorber_damping': damping.absorber}
    modes_with, modes_without = modes(with_abs, scale), modes(without, scale)
    if rpm_range is None:
        elastic = [m['frequency_rad_s'] for m in modes_with + modes_without]
        low, high = 0.4 * min(elastic), 1.6 * max(elastic)
    else:
        low, high = (float(w) for w in scale.frequency_at_rpm(rpm_range))
    grid = frequency_grid(low, high, points)
    curves = {}
    result = {
        'command': 'analyze', 'config': path, 'ignored_parameters': list(config.ignored),
        'parameters': _parameters(params), 'speed_scale': scale.as_dict(),
        'excitation_amplitude_nm': params.excitation_amplitude,
    }
    config_undamped = params.shaft_damping == 0.0 and params.absorber_damping == 0.0
    result['damping'] = dict(damping.as_dict(), note=(
        'the configuration has no damping (the paper\'s assumption b): the undamped curves '
        'are infinite at the natural frequencies; the damped curves use the default damping '
        f'ratio {damping_ratio:g} on each link left at 0' if config_undamped else
        'damped curves: the configuration\'s damping, the default damping ratio '
        f'{damping_ratio:g} on a link left at 0; undamped curves: d = dn = 0'))
    for key, chain, found in (('with_absorber', with_abs, modes_with),
                              ('without_absorber', without, modes_without)):
        d_chain = chain.with_changes(**{k: v for k, v in damped.items()
                                        if chain.absorber_enabled or k == 'shaft_damping'})
        u_chain = chain.with_changes(**undamped)

        def magnitude(w, c=d_chain):
            return np.abs(response(c, w).shaft_torque)
        d_curve = magnitude(grid)
        u_curve = np.abs(response(u_chain, grid).shaft_torque)
        curves[key] = {'undamped': u_curve, 'damped': d_curve}
        peaks = [dict(_speeds(scale, w), shaft_torque_per_nm=v,
                      shaft_torque_amplitude_nm=v * params.excitation_amplitude)
                 for w, v in refined_peaks(magnitude, grid, d_curve)]
        entry = {
            'natural_frequencies_rad_s': [m['frequency_rad_s'] for m in found],
            'natural_frequencies_hz': [m['frequency_hz'] for m in found],
            'modes': found,
            'damped_modes': damped_mode_table(d_chain),
            'damped_response_peaks': peaks,
        }
        if chain.absorber_enabled:
            entry['antiresonance'] = _speeds(scale, antiresonance(chain))
        result[key] = entry
    result['frequency_response'] = {
        'quantity': 'shaft torque amplitude per N*m of excitation amplitude on J1',
        'frequency_rad_s': grid.tolist(),
        'engine_rpm': scale.engine_rpm(grid).tolist(),
        'vehicle_speed_km_h': scale.vehicle_speed_km_h(grid).tolist(),
        'with_absorber': {k: _json_list(v) for k, v in curves['with_absorber'].items()},
        'without_absorber': {k: _json_list(v) for k, v in curves['without_absorber'].items()},
    }
    return finite_json(result)


def analyze_text(result, rows=16):
    """Return the analysis as readable text."""
    p, s = result['parameters'], result['speed_scale']
    lines = [f"drivetrain-sim analyze: {result['config'] or 'built-in defaults'}",
             f"  J1 = {p['engine_inertia']:g} kg*m^2, J2 = {p['vehicle_inertia']:g} kg*m^2, "
             f"C = {p['shaft_stiffness']:g} N*m/rad, d = {p['shaft_damping']:g} N*m*s/rad",
             f"  absorber: Cn = {p['absorber_stiffness']:g} N*m/rad, Jn = "
             f"{p['absorber_inertia']:g} kg*m^2, dn = {p['absorber_damping']:g} N*m*s/rad, "
             f"sqrt(Cn/Jn) = {p['absorber_frequency_rad_s']:.2f} rad/s"
             + ('' if p['absorber_enabled'] else ' (disabled in the configuration)'),
             f"  speeds: engine order {s['order']:g}, direct gear, wheel radius "
             f"{s['wheel_radius_m']:g} m, final drive {s['final_drive_ratio']:g} "
             f"({s['source']})", '']
    if result['ignored_parameters']:
        lines.insert(-1, '  not used here: ' + ', '.join(result['ignored_parameters']))
    lines.append('Natural frequencies (undamped) and the speeds at which order '
                 f"{s['order']:g} excites them:")
    lines.append('  %-17s %4s %9s %7s %10s %9s  %s' % (
        '', 'mode', 'rad/s', 'Hz', 'engine rpm', 'km/h', 'shape (engine, vehicle, absorber)'))
    for key in ('without_absorber', 'with_absorber'):
        for r, m in enumerate(result[key]['modes'], 1):
            shape = ', '.join('%.4g' % v for v in m['shape'].values())
            lines.append('  %-17s %4d %9.2f %7.2f %10.0f %9.1f  (%s)' % (
                key.replace('_', ' ') if r == 1 else '', r, m['frequency_rad_s'],
                m['frequency_hz'], m['engine_rpm'], m['vehicle_speed_km_h'], shape))
    a = result['with_absorber']['antiresonance']
    lines.append('  with the absorber the undamped shaft torque vanishes at sqrt(Cn/Jn) = '
                 f"{a['frequency_rad_s']:.2f} rad/s ({a['engine_rpm']:.0f} rpm, "
                 f"{a['vehicle_speed_km_h']:.1f} km/h)")
    d = result['damping']
    lines += ['', 'Damping: ' + d['note'] + '.',
              f"  damped curves: d = {d['shaft_damping']:.4g} N*m*s/rad ({d['shaft_source']}), "
              f"dn = {d['absorber_damping']:.4g} N*m*s/rad ({d['absorber_source']})", '',
              'Shaft torque per N*m of excitation, damped, peaks (x MB = '
              f"{result['excitation_amplitude_nm']:g} N*m for the amplitude):"]
    for key in ('without_absorber', 'with_absorber'):
        for k in result[key]['damped_response_peaks']:
            lines.append('  %-17s %8.3f  = %7.1f N*m  at %7.2f rad/s, %5.0f rpm, %5.1f km/h' % (
                key.replace('_', ' '), k['shaft_torque_per_nm'], k['shaft_torque_amplitude_nm'],
                k['frequency_rad_s'], k['engine_rpm'], k['vehicle_speed_km_h']))
    for key in ('without_absorber', 'with_absorber'):
        for m in result[key]['damped_modes']:
            lines.append('  %-17s damped mode %.2f rad/s, damping ratio %.4f' % (
                key.replace('_', ' '), m['damped_frequency_rad_s'], m['damping_ratio']))
    fr = result['frequency_response']
    lines += ['', 'Shaft torque per N*m of excitation over speed (every %dth point of %d):' % (
        max(1, len(fr['frequency_rad_s']) // rows), len(fr['frequency_rad_s'])),
        '  %9s %7s %7s | %12s %10s | %12s %10s' % (
            'rad/s', 'rpm', 'km/h', 'none undamp.', 'damped', 'with undamp.', 'damped')]
    step = max(1, len(fr['frequency_rad_s']) // rows)

    def cell(v):
        return '%12s' % 'inf' if v is None else '%12.4g' % v
    for i in range(0, len(fr['frequency_rad_s']), step):
        lines.append('  %9.2f %7.0f %7.1f | %s %10.4g | %s %10.4g' % (
            fr['frequency_rad_s'][i], fr['engine_rpm'][i], fr['vehicle_speed_km_h'][i],
            cell(fr['without_absorber']['undamped'][i]), fr['without_absorber']['damped'][i],
            cell(fr['with_absorber']['undamped'][i]), fr['with_absorber']['damped'][i]))
    return '\n'.join(lines)


def plot_analysis(result, directory):
    """Write response.png (shaft torque over rpm and km/h) and modes.png into directory."""
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    fr, s = result['frequency_response'], result['speed_scale']
    rpm = np.array(fr['engine_rpm'])
    fig, ax = plt.subplots(figsize=(9, 5))
    for key, colour in (('without_absorber', 'tab:red'), ('with_absorber', 'tab:blue')):
        for kind, style in (('undamped', ':'), ('damped', '-')):
            values = np.array([np.nan if v is None else v for v in fr[key][kind]])
            ax.semilogy(rpm, values, style, color=colour,
                        label=f"{key.replace('_', ' ')}, {kind}")
        for m in result[key]['modes']:
            ax.axvline(m['engine_rpm'], color=colour, lw=0.5, alpha=0.5)
    ax.set_xlabel(f"engine speed [rpm] (order {s['order']:g} excitation, direct gear)")
    ax.set_ylabel('shaft torque per N·m of excitation')
    ax.set_ylim(1e-2, None)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    factor = s['wheel_radius_m'] / s['final_drive_ratio'] * 3.6 / _RPM
    top = ax.secondary_xaxis('top', functions=(lambda x: x * factor, lambda v: v / factor))
    top.set_xlabel('vehicle speed [km/h]')
    paths = [os.path.join(directory, 'response.png')]
    fig.tight_layout()
    fig.savefig(paths[0], dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax, key in zip(axes, ('without_absorber', 'with_absorber')):
        found = result[key]['modes']
        names = list(found[0]['shape'])
        for r, m in enumerate(found):
            ax.bar(np.arange(len(names)) + 0.35 * r, list(m['shape'].values()), width=0.35,
                   label=f"{m['frequency_rad_s']:.1f} rad/s ({m['vehicle_speed_km_h']:.1f} km/h)")
        ax.set_xticks(np.arange(len(names)) + 0.175 * (len(found) - 1))
        ax.set_xticklabels(names)
        ax.set_title(key.replace('_', ' '))
        ax.axhline(0.0, color='k', lw=0.5)
        ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(os.path.join(directory, 'modes.png'))
    fig.savefig(paths[1], dpi=120)
    plt.close(fig)
    return paths


# -- tune ------------------------------------------------------------------------
def tune(path=None, assignments=(), frequency=None, speed_band=None, order=None,
         max_inertia=None, max_twist=None, damping_ratio=DEFAULT_DAMPING_RATIO,
         runup=False, runup_rate=DEFAULT_RATE_RPM_S, runup_step=DEFAULT_STEP, progress=None):
    """
    Return the three recommendations for a configuration as one JSON-ready dict.

    frequency: the target excitation frequency, rad/s (default: the chain's
    resonance without the absorber); speed_band: (low, high) km/h of the
    band of (c) (default: BAND_FACTORS × the target). max_inertia: the
    mass budget (default: the configuration's Jn); max_twist: the spring's
    travel, rad (default: none). runup: also run the three chains up
    through the band at runup_rate (engine rpm per second). progress: show
    a bar on stderr (None: when stderr is a terminal).
    """
    if frequency is not None and speed_band is not None:
        raise ValueError('give either a target frequency or a speed band, not both')
    config = read_config(path, assignments)
    scale = speed_scale(config.values, order)
    base = config.params.with_changes(absorber_enabled=True)
    shaft_d, shaft_source = base.shaft_damping, 'configuration'
    if shaft_d == 0.0:
        shaft_d = shaft_damping_for_ratio(base, damping_ratio)
        shaft_source = (f'default damping ratio {damping_ratio:g}; the configuration has 0, '
                        'which would leave the chain without absorber an infinite peak')
    params = base.with_changes(shaft_damping=shaft_d)
    resonance = primary_mode(params, 0.0).frequency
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
    amplitude = params.excitation_amplitude
    limits = Limits(max_inertia=base.absorber_inertia if max_inertia is None
                    else float(max_inertia), max_twist=max_twist, amplitude=amplitude)
    mean = reference_torque(config.values)
    total = 8 + (150 if runup else 0)
    bar = Progress(total, 'tune', enabled=progress)
    before = {'without_absorber': assess(params, band, absorber=False),
              'configured_absorber': assess(params, band)}
    bar.update(1, 'tune: closed forms')
    a = paper_criterion(params, band)
    b = den_hartog_absorber(params, band, inertia=limits.max_inertia)
    starts = [('paper_criterion', a.stiffness, a.inertia, a.damping),
              ('den_hartog', b.stiffness, b.inertia, b.damping)]
    c = optimise(params, band, limits, starts=starts, progress=bar)
    mode = primary_mode(params, band.target)
    result = {
        'command': 'tune', 'config': path, 'ignored_parameters': list(config.ignored),
        'parameters': _parameters(config.params), 'speed_scale': scale.as_dict(),
        'target': dict(_speeds(scale, target), source=source),
        'band': {'frequency_rad_s': [low, high],
                 'engine_rpm': [float(v) for v in scale.engine_rpm([low, high])],
                 'vehicle_speed_km_h': [float(v) for v in scale.vehicle_speed_km_h([low, high])],
                 'source': band_source},
        'primary_mode': {'frequency_rad_s': mode.frequency,
                         'effective_inertia': mode.effective_inertia,
                         'shape': list(mode.shape)},
        'shaft_damping': {'value': shaft_d, 'source': shaft_source},
        'excitation_amplitude_nm': amplitude, 'reference_torque_nm': mean,
        'limits': {'max_inertia': limits.max_inertia, 'max_twist_rad': max_twist,
                   'max_inertia_source': 'given' if max_inertia is not None
                   else "the configuration's Jn"},
        'notes': notes,
        'before': {k: _figures(v, scale, amplitude, mean, band) for k, v in before.items()},
        'recommendations': {r.method: dict(_figures(r.assessment, scale, amplitude, mean, band),
                                           **r.details,
                                           why=_why(r, limits, scale, amplitude, band))
                            for r in (a, b, c)},
    }
    for r in result['recommendations'].values():
        r['within_mass_budget'] = r['inertia'] <= limits.max_inertia * (1 + 1e-9)
        r['within_twist_limit'] = (None if max_twist is None
                                   else r['twist_amplitude_rad'] <= max_twist)
    if runup:
        result['runup'] = _runup(params, band, scale, c, runup_rate, runup_step, mean, bar)
    bar.update(total, 'tune: done')
    bar.close()
    return finite_json(result)


def _figures(a, scale, amplitude, mean, band):
    peak = a.peak_shaft_torque * amplitude
    out = {'stiffness': a.stiffness, 'inertia': a.inertia, 'damping': a.damping,
           'peak_shaft_torque_per_nm': a.peak_shaft_torque,
           'peak_shaft_torque_amplitude_nm': peak,
           'peak_shaft_torque_nm': mean + peak,
           'steady_dynamic_factor': (mean + peak) / mean if mean > 0 else None,
           'peak_at': _speeds(scale, a.peak_shaft_torque_frequency),
           'shaft_torque_amplitude_at_target_nm': a.shaft_torque_at_target * amplitude,
           'natural_frequencies_rad_s': list(a.natural_frequencies)}
    if a.inertia > 0.0:
        out.update({'twist_amplitude_rad': a.peak_twist * amplitude,
                    'twist_at': _speeds(scale, a.peak_twist_frequency),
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
            'trace': {k: _json_list(v) for k, v in r.trace.items()}}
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


def tune_text(result):
    """Return the recommendations as readable text."""
    t, b, s = result['target'], result['band'], result['speed_scale']
    lines = [f"drivetrain-sim tune: {result['config'] or 'built-in defaults'}",
             f"  target {t['frequency_rad_s']:.2f} rad/s = {t['engine_rpm']:.0f} rpm = "
             f"{t['vehicle_speed_km_h']:.1f} km/h in engine order {s['order']:g} "
             f"({t['source']})",
             '  band %.1f-%.1f rad/s = %.0f-%.0f rpm = %.1f-%.1f km/h (%s)' % (
                 *b['frequency_rad_s'], *b['engine_rpm'], *b['vehicle_speed_km_h'],
                 b['source']),
             f"  shaft damping d = {result['shaft_damping']['value']:.4g} N*m*s/rad "
             f"({result['shaft_damping']['source']})",
             f"  MB = {result['excitation_amplitude_nm']:g} N*m; steady torque for the dynamic "
             f"factor {result['reference_torque_nm']:g} N*m; mass budget Jn <= "
             f"{result['limits']['max_inertia']:g} kg*m^2 "
             f"({result['limits']['max_inertia_source']}); twist limit "
             + ('none' if result['limits']['max_twist_rad'] is None
                else '%g rad' % result['limits']['max_twist_rad'])]
    lines += ['  note: ' + n for n in result['notes']]
    lines += ['', '  %-22s %10s %10s %10s | %10s %8s %6s | %9s %8s' % (
        '', 'Cn N*m/rad', 'Jn kg*m^2', 'dn N*m*s', 'peak N*m', 'at km/h', 'K', 'twist rad',
        'at km/h')]
    rows = [('before: no absorber', result['before']['without_absorber']),
            ('before: configured', result['before']['configured_absorber'])]
    names = {'paper_criterion': "(a) paper's criterion", 'den_hartog': "(b) Den Hartog",
             'optimised': '(c) optimised'}
    rows += [(names[k], v) for k, v in result['recommendations'].items()]
    for label, f in rows:
        absorber = f['inertia'] > 0.0
        lines.append('  %-22s %10s %10s %10s | %10.1f %8.1f %6.3f | %9s %8s' % (
            label, '%.4g' % f['stiffness'] if absorber else '-',
            '%.4g' % f['inertia'] if absorber else '-',
            '%.4g' % f['damping'] if absorber else '-',
            f['peak_shaft_torque_amplitude_nm'], f['peak_at']['vehicle_speed_km_h'],
            f['steady_dynamic_factor'] or float('nan'),
            '%.4g' % f['twist_amplitude_rad'] if absorber else '-',
            '%.1f' % f['twist_at']['vehicle_speed_km_h'] if absorber else '-'))
    lines.append('  (peak: largest steady shaft-torque amplitude over the band; K = (steady '
                 'torque + peak)/steady torque; twist: largest absorber twist amplitude)')
    lines.append('')
    for key, r in result['recommendations'].items():
        lines.append(f'{names[key]}: ' + r['why'])
        if r['within_mass_budget'] is False:
            lines.append('  (outside the mass budget)')
        if r['within_twist_limit'] is False:
            lines.append('  (outside the twist limit)')
    if 'runup' in result:
        u = result['runup']
        lines += ['', 'Run-up at %g rpm/s from %.0f to %.0f rpm (%.1f s), Mg = %g N*m:' % (
            u['rate_rpm_per_s'], *u['engine_rpm'], u['duration_s'], u['mean_engine_torque_nm']),
            '  %-22s %10s %8s %8s %8s %8s %10s' % (
                '', 'peak N*m', 'steady', 'K', 'at rpm', 'km/h', 'twist rad')]
        for name, c in u['cases'].items():
            lines.append('  %-22s %10.1f %8.1f %8.3f %8.0f %8.1f %10s' % (
                name.replace('_', ' '), c['peak_shaft_torque_nm'], c['steady_shaft_torque_nm'],
                c['dynamic_factor'], c['peak_at']['engine_rpm'],
                c['peak_at']['vehicle_speed_km_h'],
                '-' if c['peak_twist_rad'] is None else '%.4g' % c['peak_twist_rad']))
    return '\n'.join(lines)


def plot_tuning(result, directory):
    """Write tuning_response.png (each candidate over the band) and runup.png if run."""
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    p = result['parameters']
    params = Drivetrain(**{k: p[k] for k in (
        'engine_inertia', 'vehicle_inertia', 'shaft_stiffness', 'absorber_stiffness',
        'absorber_inertia', 'absorber_damping')}, shaft_damping=result['shaft_damping']['value'])
    s = result['speed_scale']
    low, high = result['band']['frequency_rad_s']
    grid = frequency_grid(low, high, 1001)
    kmh = grid / s['order'] * s['wheel_radius_m'] / s['final_drive_ratio'] * 3.6
    amplitude = result['excitation_amplitude_nm']
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    bare = response(params.with_changes(absorber_enabled=False), grid)
    top.semilogy(kmh, amplitude * np.abs(bare.shaft_torque), 'k:', label='no absorber')
    cases = [('configured', result['before']['configured_absorber'])]
    cases += list(result['recommendations'].items())
    for name, f in cases:
        r = response(params, grid, f['stiffness'], f['inertia'], f['damping'])
        label = '%s: Cn %.4g, Jn %.4g, dn %.3g' % (
            name, f['stiffness'], f['inertia'], f['damping'])
        top.semilogy(kmh, amplitude * np.abs(r.shaft_torque), label=label)
        bottom.semilogy(kmh, amplitude * np.abs(r.absorber_twist), label=name)
    # The undamped antiresonance dips to ~0: show four decades below the top only.
    for ax in (top, bottom):
        high = max(line.get_ydata().max() for line in ax.get_lines())
        ax.set_ylim(high * 1e-4, high * 2.0)
    top.set_ylabel('shaft torque amplitude [N·m]')
    bottom.set_ylabel('absorber twist amplitude [rad]')
    bottom.set_xlabel(f"vehicle speed [km/h] (engine order {s['order']:g}, direct gear)")
    if result['limits']['max_twist_rad'] is not None:
        bottom.axhline(result['limits']['max_twist_rad'], color='k', lw=0.8, ls='--',
                       label='twist limit')
    for ax in (top, bottom):
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    paths = [os.path.join(directory, 'tuning_response.png')]
    fig.savefig(paths[0], dpi=120)
    plt.close(fig)
    if 'runup' in result:
        u = result['runup']
        fig, ax = plt.subplots(figsize=(9, 5))
        for name, c in u['cases'].items():
            rpm = np.array(c['trace']['envelope_ramp_engine_speed_rad_s']) * _RPM
            ax.fill_between(rpm, c['trace']['envelope_min_shaft_torque_nm'],
                            c['trace']['envelope_max_shaft_torque_nm'], alpha=0.35,
                            label='%s: K = %.2f' % (name.replace('_', ' '), c['dynamic_factor']))
        ax.set_xlabel('engine speed [rpm] (ramp)')
        ax.set_ylabel('shaft torque, envelope over one period [N·m]')
        ax.set_title('run-up at %g rpm/s' % u['rate_rpm_per_s'])
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        paths.append(os.path.join(directory, 'runup.png'))
        fig.savefig(paths[1], dpi=120)
        plt.close(fig)
    return paths


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    return plt

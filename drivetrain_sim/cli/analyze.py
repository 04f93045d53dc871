"""`drivetrain-sim analyze`: natural frequencies, mode shapes and the shaft-torque response."""

import json
import sys

import os

from . import _checks, _output
from ._sizing_options import add_sizing_options, check_sizing_options


def add_arguments(parser):
    """Add analyze's arguments to its subparser."""
    add_sizing_options(parser)
    parser.add_argument('--rpm-range', type=float, nargs=2, metavar=('LO', 'HI'),
                        help='engine speeds of the response curves (default: around the '
                             'natural frequencies)')
    parser.add_argument('--plot', metavar='DIR', help='write response.png and modes.png')
    _output.add_force(parser, 'the plots in --plot DIR')


def main(args):
    """Run `drivetrain-sim analyze`; return the exit code."""
    from ._json import finite_json
    from ._sizing_plots import ANALYSIS_FILES, plot_analysis
    from ..files.config import read_config
    from ..sizing.analyze import analyze
    check_sizing_options(args)
    _checks.increasing_pair('--rpm-range', args.rpm_range, 'engine rpm', '500 3000')
    if args.plot:
        _output.refuse_existing([os.path.join(args.plot, f) for f in ANALYSIS_FILES],
                                args.force)
    config = read_config(args.config, args.set)
    if config.description is not None:
        return _main_chain(args, config)
    analysis = analyze(config.params, config.values, order=args.order,
                       damping_ratio=args.damping_ratio, rpm_range=args.rpm_range)
    # ignored_parameters stays in the JSON for its readers: empty, unknown names are refused.
    result = finite_json({'command': 'analyze', 'config': args.config,
                          'ignored_parameters': [], **analysis.as_json()})
    print(json.dumps(result, indent=2) if args.json else text(result))
    if args.plot:
        for path in plot_analysis(result, args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0


def _main_chain(args, config):
    """`analyze` of a described drivetrain (model.file): modes and the Campbell diagram."""
    from ._campbell_plot import plot_chain
    from ._json import finite_json
    from ..sizing.chain_report import analyze_chain
    analysis = analyze_chain(config.description, rpm_range=args.rpm_range)
    result = finite_json({'command': 'analyze', 'config': args.config,
                          'model_file': config.values.get('model.file', ''),
                          'operating_point': operating_point(config.description),
                          **analysis.as_json()})
    print(json.dumps(result, indent=2) if args.json else chain_text(result))
    if args.plot:
        for path in plot_chain(result, args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0


def operating_point(description):
    """
    Return what the linearization holds each switching element at, a line each.

    A clutch is stuck (a rigid coupling), backlash in contact (its spring),
    a gearbox in its `gear` (docs/model.md, "Clutch, backlash, gearbox"); a
    pendulum swings small about its centre (its order line).
    """
    lines = []
    for e in description.elements:
        kind = e.piecewise()
        if kind == 'clutch':
            lines.append(f'{e.name}: stuck')
        elif kind == 'lash':
            lines.append(f'{e.name}: in contact (lash {e.lash:g} rad taken up)')
        elif kind == 'gearbox':
            lines.append(f'{e.name}: gear {e.gear}'
                         + (f' (ratio {e.ratios[e.gear - 1]:g})' if e.gear > 0 else ' (neutral)'))
    return lines


def chain_text(result):
    """Return the analysis of a described drivetrain as readable text."""
    lines = [f"drivetrain-sim analyze: {result['model_file'] or result['config']} "
             f"({len(result['inertias'])} inertias, {len(result['coordinates'])} "
             'coordinates once the gears are eliminated)']
    if result.get('operating_point'):
        lines.append('linearized about: ' + '; '.join(result['operating_point']))
    lines += ['',
              'Natural frequencies (undamped) and mode shapes (angle at each inertia, '
              'largest 1):',
              '  mode     rad/s      Hz  shape (' + ', '.join(result['inertias']) + ')']
    for m in result['modes']:
        lines.append('  %4d %9.2f %7.2f  (%s)' % (
            m['mode'], m['frequency_rad_s'], m['frequency_hz'],
            ', '.join('%.3g' % v for v in m['shape'].values())))
    c = result['campbell']
    lines += ['', 'Campbell diagram, %.0f..%.0f rpm: engine speeds where an order crosses a '
              'natural frequency:' % (c['engine_rpm'][0], c['engine_rpm'][-1]),
              '  order  mode  engine rpm      Hz']
    for x in c['crossings']:
        lines.append('  %5g %5d %11.0f %7.2f' % (x['order'], x['mode'], x['engine_rpm'],
                                                 x['frequency_hz']))
    if not c['crossings']:
        lines.append('  (none in the range)')
    for p in c.get('pendulum_orders') or []:
        lines.append(f"  pendulum absorber {p['name']}: tuned to engine order {p['order']:g} "
                     '(the crossings above are those of the chain linearized with it, at '
                     'each speed)')
    return '\n'.join(lines)


def text(result, rows=16):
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

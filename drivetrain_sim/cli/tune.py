"""`drivetrain-sim tune`: recommend Cn, Jn, dn (paper's criterion, Den Hartog, optimised)."""

import argparse
import os
import json
import sys

from . import _checks, _output
from ._sizing_options import add_sizing_options, check_sizing_options


def add_arguments(parser):
    """Add tune's arguments to its subparser."""
    add_sizing_options(parser)
    target = parser.add_mutually_exclusive_group()
    target.add_argument('--frequency', type=float, metavar='W',
                        help='target excitation frequency, rad/s (default: the shaft '
                             'resonance without the absorber); band W/2..2W')
    target.add_argument('--speed-band', type=float, nargs=2, metavar=('LO', 'HI'),
                        help='vehicle speeds, km/h, over which (c) minimises the worst shaft '
                             'torque (default: 1/2..2 x the target)')
    parser.add_argument('--max-inertia', type=float, metavar='JN',
                        help="mass budget: largest Jn, kg*m^2 (default: the file's Jn)")
    parser.add_argument('--max-twist', type=float, metavar='RAD',
                        help='spring travel: largest absorber twist amplitude, rad (default: '
                             'no limit)')
    parser.add_argument('--runup', action='store_true',
                        help='also run up through the band in the time domain: no absorber, '
                             "the file's absorber and the optimised one")
    parser.add_argument('--runup-rate', type=float, default=200.0, metavar='RPM_PER_S',
                        help='engine acceleration of the run-up, rpm/s (default 200)')
    parser.add_argument('--runup-step', type=float, default=5e-4, metavar='S',
                        help='physics step of the run-up, s (default 5e-4)')
    parser.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                        help='progress bar on stderr (default: when stderr is a terminal)')
    parser.add_argument('--plot', metavar='DIR',
                        help='write tuning_response.png (and runup.png with --runup)')
    _output.add_force(parser, 'the plots in --plot DIR')
    chain = parser.add_argument_group('a described drivetrain (model.file)')
    chain.add_argument('--absorber', metavar='NAME', default='',
                       help='the absorber element to tune (default: the only one)')
    chain.add_argument('--spring', metavar='NAME', default='',
                       help="the spring whose worst torque is minimised (default: the first)")
    chain.add_argument('--rpm-band', type=float, nargs=2, metavar=('LO', 'HI'),
                       help='engine speeds, rpm, of the minimax (default 800 3000)')


def main(args):
    """Run `drivetrain-sim tune`; return the exit code."""
    from ._json import finite_json
    from ._progress import Progress
    from ._sizing_plots import plot_tuning, tuning_files
    from ..files.config import read_config
    from ..sizing.recommend import progress_units, recommend
    check(args)
    if args.plot:
        _output.refuse_existing([os.path.join(args.plot, f) for f in tuning_files(args.runup)],
                                args.force)
    config = read_config(args.config, args.set)
    if config.description is not None or args.absorber or args.spring or args.rpm_band:
        return _main_chain(args, config)
    bar = Progress(progress_units(args.runup), 'tune', enabled=args.progress)
    recommendation = recommend(
        config.params, config.values, frequency=args.frequency, speed_band=args.speed_band,
        order=args.order, max_inertia=args.max_inertia, max_twist=args.max_twist,
        damping_ratio=args.damping_ratio, runup=args.runup, runup_rate=args.runup_rate,
        runup_step=args.runup_step, progress=bar)
    bar.close()
    # ignored_parameters stays in the JSON for its readers: empty, unknown names are refused.
    result = finite_json({'command': 'tune', 'config': args.config,
                          'ignored_parameters': [],
                          **recommendation.as_json()})
    print(json.dumps(result, indent=2) if args.json else text(result))
    if args.plot:
        for path in plot_tuning(result, args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0


def check(args):
    """Refuse an option's value that is not allowed, in the option's terms (one line)."""
    check_sizing_options(args)
    _checks.positive('--frequency', args.frequency, 'rad/s', '196')
    _checks.increasing_pair('--speed-band', args.speed_band, 'km/h', '20 40')
    _checks.positive('--max-inertia', args.max_inertia, 'kg*m^2', '0.01')
    _checks.positive('--max-twist', args.max_twist, 'rad', '0.2')
    _checks.positive('--runup-rate', args.runup_rate, 'rpm/s', '200')
    _checks.positive('--runup-step', args.runup_step, 's', '5e-4')


def text(result):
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


def _pendulum(args, config, order):
    """`tune` of a pendulum absorber of a described drivetrain (sizing.chain_tuning)."""
    from ._json import finite_json
    from ..core.errors import UserError
    from ..sizing.chain_tuning import tune_pendulum
    paper_only = [name for name, given in (
        ('--frequency', args.frequency), ('--speed-band', args.speed_band),
        ('--max-inertia', args.max_inertia), ('--max-twist', args.max_twist)) if given]
    if paper_only or (args.plot and not args.runup):
        raise UserError(f"{', '.join(paper_only) or '--plot without --runup'}: a pendulum "
                        'absorber takes --absorber, --spring, --order, --rpm-band and --runup '
                        '(with --plot DIR for its figure)')
    if args.plot:
        _output.refuse_existing([os.path.join(args.plot, 'runup_absorbers.png')], args.force)
    tuning = tune_pendulum(config.description, order, args.rpm_band or (800.0, 6000.0),
                           absorber=args.absorber, spring=args.spring,
                           mean_torque=config.values.get('engine.mean_torque', 0.0) or 0.0)
    result = finite_json({'command': 'tune', 'config': args.config, **tuning.as_json()})
    if args.runup:
        from ..sizing.absorber_runup import compare_runup
        comparison = compare_runup(config.description, order, tuning.rpm_band,
                                   spring=tuning.spring, step=args.runup_step)
        result['runup'] = finite_json(comparison.as_json())
        if args.plot:
            from ._runup_plot import plot_absorbers
            print(f'wrote {plot_absorbers(result["runup"], args.plot)}', file=sys.stderr)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    w, n = result['worst_torque_per_nm'], result['needed_torque_nm']
    print('\n'.join([
        f"drivetrain-sim tune: pendulum absorber {result['absorber']} against order "
        f"{result['order']:g} over {result['rpm_band'][0]:g}..{result['rpm_band'][1]:g} rpm "
        f"(excitation up to {result['excitation_amplitude_nm']:.4g} N*m)",
        '  recommended: ' + ', '.join(f'{k} = {v:.6g}' for k, v in
                                      result['recommended'].items())
        + f" (length {result['length_m']:g} m, pivot radius {result['pivot_radius_m']:.4g} m; "
        f"the order raised for the path's softening at the design swing "
        f"{result['design_swing_rad']:g} rad)",
        f"  the torque it must cancel at its host: up to {n['largest']:.4g} N*m, the most "
        f"mass at {n['at_rpm']:.0f} rpm",
        f"  worst torque in {result['spring']} per N*m (linearized): without it "
        f"{w['without_absorber']:.4g}, recommended {w['recommended']:.4g}"]
        + (runup_text(result['runup']) if 'runup' in result else [])))
    return 0


def runup_text(r):
    """Return the lines of the side-by-side run-up (sizing.absorber_runup)."""
    s, p = r['spring_absorber'], r['pendulum_absorber']
    lines = ['', f"Run-up at full throttle, {r['seconds']:g} s, engine order {r['order']:g} "
             f"alone: its amplitude in {r['spring']}, N*m (order tracking)",
             f"  spring absorber (the paper's kind): J = {s['inertia']:.4g} kg*m^2 (the "
             f"pendulum's), k = {s['stiffness']:.4g} N*m/rad, d = {s['damping']:.4g} "
             f"N*m*s/rad, tuned to {s['frequency_rad_s']:.1f} rad/s",
             f"  pendulum absorber {p['name']}: order {p['order']:g}, {p['mass']:g} kg, "
             f"length {p['length']:g} m, largest swing {p['swing_max_rad']:.3f} rad "
             f"(travel {p['travel']:g})",
             '  %-18s %12s %10s' % ('', 'peak, N*m', 'to rpm')]
    for variant, peak in r['peak_amplitude_nm'].items():
        lines.append('  %-18s %12.3f %10.0f' % (variant, peak, r['end_rpm'][variant]))
    return lines


def _main_chain(args, config):
    """`tune` of an absorber of a described drivetrain against one order (sizing.chain_tuning)."""
    from ._json import finite_json
    from ..core.errors import UserError
    from ..sizing.chain_tuning import tune_chain
    if config.description is None:
        raise UserError('--absorber, --spring and --rpm-band tune a described drivetrain: '
                        'give model.file (--set model.file=FILE.yaml)')
    orders = [o.order for o in config.description.orders]
    order = args.order or (orders[0] if orders else 2.0)
    pendulums = [e.name for e in config.description.absorbers
                 if e.KIND == 'pendulum_absorber']
    if args.absorber in pendulums or (not args.absorber and pendulums
                                      and len(config.description.absorbers) == 1):
        return _pendulum(args, config, order)
    paper_only = [name for name, given in (
        ('--frequency', args.frequency), ('--speed-band', args.speed_band),
        ('--max-inertia', args.max_inertia), ('--max-twist', args.max_twist),
        ('--runup', args.runup), ('--plot', args.plot)) if given]
    if paper_only:
        raise UserError(f"{', '.join(paper_only)}: for the paper's car; a described "
                        'drivetrain takes --absorber, --spring, --order and --rpm-band')
    tuning = tune_chain(config.description, order, args.rpm_band or (800.0, 3000.0),
                        absorber=args.absorber, spring=args.spring)
    result = finite_json({'command': 'tune', 'config': args.config, **tuning.as_json()})
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    w = result['worst_torque_per_nm']
    lines = [f"drivetrain-sim tune: absorber {result['absorber']} against order "
             f"{result['order']:g}, the worst torque in {result['spring']} over "
             f"{result['rpm_band'][0]:g}..{result['rpm_band'][1]:g} rpm", '  recommended: '
             + ', '.join(f'{k} = {v:.6g}' for k, v in result['recommended'].items())
             + f" (sqrt(k/J) = {result['absorber_frequency_rad_s']:.2f} rad/s)",
             f"  worst torque per N*m of excitation: without the absorber "
             f"{w['without_absorber']:.4g}, as described {w['description']:.4g}, "
             f"recommended {w['recommended']:.4g}"]
    print('\n'.join(lines))
    return 0

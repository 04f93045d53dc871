"""`drivetrain-sim tune`: recommend Cn, Jn, dn (paper's criterion, Den Hartog, optimised)."""

import argparse
import json
import sys

from ._sizing_options import add_sizing_options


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


def main(args):
    """Run `drivetrain-sim tune`; return the exit code."""
    from .sizing_report import plot_tuning, tune, tune_text
    result = tune(args.config, args.set, frequency=args.frequency,
                  speed_band=args.speed_band, order=args.order,
                  max_inertia=args.max_inertia, max_twist=args.max_twist,
                  damping_ratio=args.damping_ratio, runup=args.runup,
                  runup_rate=args.runup_rate, runup_step=args.runup_step,
                  progress=args.progress)
    print(json.dumps(result, indent=2) if args.json else tune_text(result))
    if args.plot:
        for path in plot_tuning(result, args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0

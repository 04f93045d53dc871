"""`drivetrain-sim analyze`: natural frequencies, mode shapes and the shaft-torque response."""

import json
import sys

from ._sizing_options import add_sizing_options


def add_arguments(parser):
    """Add analyze's arguments to its subparser."""
    add_sizing_options(parser)
    parser.add_argument('--rpm-range', type=float, nargs=2, metavar=('LO', 'HI'),
                        help='engine speeds of the response curves (default: around the '
                             'natural frequencies)')
    parser.add_argument('--plot', metavar='DIR', help='write response.png and modes.png')


def main(args):
    """Run `drivetrain-sim analyze`; return the exit code."""
    from .sizing_report import analyze, analyze_text, plot_analysis
    result = analyze(args.config, args.set, order=args.order,
                     damping_ratio=args.damping_ratio, rpm_range=args.rpm_range)
    print(json.dumps(result, indent=2) if args.json else analyze_text(result))
    if args.plot:
        for path in plot_analysis(result, args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0

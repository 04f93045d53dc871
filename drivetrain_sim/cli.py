"""`drivetrain-sim`: the command-line tools (a thin shell over the core)."""

import argparse
import json
import sys


def _paper(args):
    from .paper import reproduce
    from .paper_report import plot, table
    result = reproduce()
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(table(result))
    if args.plot:
        for path in plot(args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0


def build_parser():
    """Build the argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog='drivetrain-sim',
        description='Torsional vibrations of a car drivetrain with a tuned absorber.')
    sub = parser.add_subparsers(dest='command', required=True)
    paper = sub.add_parser('paper', help="run the paper's Figure 4 program beside the exact "
                                         'solution and compare with what the paper states')
    paper.add_argument('--json', action='store_true', help='print one JSON object')
    paper.add_argument('--plot', metavar='DIR', help='write Figures 5 and 6 as PNG into DIR')
    paper.set_defaults(func=_paper)
    return parser


def main(argv=None):
    """Entry point of the `drivetrain-sim` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:
        return 0


if __name__ == '__main__':
    sys.exit(main())

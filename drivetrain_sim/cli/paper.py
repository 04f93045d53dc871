"""`drivetrain-sim paper`: the paper's Figure 4 program beside the exact solution."""

import json
import os
import sys

from . import _output


def add_arguments(parser):
    """Add paper's arguments to its subparser."""
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plot', metavar='DIR', help='write Figures 5 and 6 as PNG into DIR')
    _output.add_force(parser, 'the plots in --plot DIR')


def main(args):
    """Run `drivetrain-sim paper`; return the exit code."""
    from ..sizing.paper import reproduce
    from ._paper_report import FILES, plot, table
    if args.plot:
        _output.refuse_existing([os.path.join(args.plot, f) for f in FILES], args.force)
    result = reproduce()
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(table(result))
    if args.plot:
        for path in plot(args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0

"""`drivetrain-sim recover`: a complete MCAP from what a killed recorder flushed."""

import os

from . import _output


def add_arguments(parser):
    """Add recover's arguments to its subparser."""
    parser.add_argument('file', help='the .mcap.part (or any truncated .mcap)')
    parser.add_argument('--out', metavar='FILE.mcap', help='default: the name without .part')
    _output.add_force(parser, '--out (or the name without .part)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def main(args):
    """Run `drivetrain-sim recover`; return the exit code."""
    from ._json import dumps
    from ..files.recover import recover
    from ..core.errors import FAILED, UserError
    from ..files.recover import default_destination
    out = default_destination(args.file) if args.out is None else args.out
    if os.path.abspath(out) != os.path.abspath(args.file):
        _output.refuse_existing([out], args.force)
    result = recover(args.file, out, overwrite=args.force)
    if not result['messages']:
        # An empty copy would look like a rescue: remove it and say why it failed.
        os.remove(result['dst'])
        raise UserError(f"{args.file}: nothing to recover: no message in it is whole "
                        f"(reading stopped at: {result['end']}); nothing written", FAILED)
    print(dumps(result) if args.json else
          f"recovered {result['messages']} messages on {len(result['topics'])} topics "
          f"into {result['dst']}")
    return 0

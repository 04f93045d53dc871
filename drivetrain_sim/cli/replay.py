"""`drivetrain-sim replay`: a recording's inputs (and /clock) published to a running node."""

import argparse
import sys


def add_arguments(parser):
    """Add replay's arguments to its subparser."""
    parser.add_argument('file',
                        help='a recording (.mcap) with engine/torque or engine/throttle')
    parser.add_argument('--namespace', default='', help='namespace of the target node')
    parser.add_argument('--source', metavar='NS', help="the recording's namespace to read "
                                                       '(default: the only one)')
    parser.add_argument('--clock', action='store_true',
                        help='also publish the recorded ticks as /clock (for use_sim_time)')
    parser.add_argument('--parameters', action='store_true',
                        help="also replay the recorded parameter changes (the node's "
                             'set_parameters service, at their times)')
    parser.add_argument('--rate', type=positive, default=1.0,
                        help='speed factor of the replay (default 1: the original timing)')


def positive(text):
    """Argparse type of a speed factor: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not (value > 0 and value < float('inf')):
        raise argparse.ArgumentTypeError(f'{text} is not allowed: it must be a number > 0 '
                                         '(1: the original timing, 2: twice as fast)')
    return value


def main(args):
    """Run `drivetrain-sim replay`; return the exit code."""
    from ..ros.replay import replay
    counts = replay(args.file, namespace=args.namespace, source_namespace=args.source,
                    clock=args.clock, rate=args.rate, parameters=args.parameters)
    skipped = counts.pop('parameter changes not replayed', 0)
    print('published ' + ', '.join(f'{n} {k}' for k, n in counts.items()))
    if skipped:
        print(f'drivetrain-sim replay: note: {skipped} recorded parameter changes were not '
              'replayed (--parameters replays them)', file=sys.stderr)
    return 0

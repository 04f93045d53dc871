"""`drivetrain-sim simulate`: the model offline from a scenario or a recording, to an MCAP."""

import argparse

from . import _output


def add_arguments(parser):
    """Add simulate's arguments to its subparser."""
    parser.add_argument('source',
                        help='scenario YAML (config/scenario_runup.yaml) or node MCAP')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='override a parameter, e.g. absorber.inertia=0.006 (repeatable)')
    parser.add_argument('--out', metavar='FILE.mcap',
                        help='output recording (default: SOURCE-simulated.mcap here)')
    _output.add_force(parser, '--out')
    parser.add_argument('--namespace', help="the recording's namespace to read, or the "
                                            "output's for a scenario")
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                        help='progress bar on stderr (default: when stderr is a terminal)')


def main(args):
    """Run `drivetrain-sim simulate`; 0 when the recording was closed, else 1."""
    from ._json import dumps
    from ._progress import Progress
    from ..ros.simulate import default_output, simulate, text
    out = default_output(args.source) if args.out is None else args.out
    _output.refuse_existing([out], args.force)
    bar = None

    def progress(done, total):
        nonlocal bar
        if bar is None:
            bar = Progress(total, 'simulate', enabled=args.progress)
        bar.update(done)
    try:
        result = simulate(args.source, out=out, assignments=args.set,
                          namespace=args.namespace, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    if result.get('model') == 'described':
        from ..ros.simulate_chain import text as chain_text
        print(dumps(result) if args.json else chain_text(result))
        return 0
    print(dumps(result) if args.json else text(result))
    return 0 if result['recorder']['state'] == 'closed' else 1

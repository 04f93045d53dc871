"""
`drivetrain-sim`: the command-line tools (a thin shell over the core).

Each subcommand is a module of this package with add_arguments(parser) and
main(args) (after ros2bag's verbs); here are only the parser built from
SUBCOMMANDS, --version, and the shared rule every subcommand runs under:
one line and an exit code for an error (core/errors.py), SIGTERM taken
like Ctrl-C.
"""

import argparse
import importlib
import os
import signal
import sys

from .. import single_threaded_blas

#: (name, help) of each subcommand, in the order of the help; its module is cli/NAME.py,
#: imported when the parser is built, inside main's Ctrl-C rule (sweep's loads numpy).
SUBCOMMANDS = (
    ('paper', "run the paper's Figure 4 program beside the exact solution and compare "
     'with what the paper states'),
    ('analyze', 'natural frequencies, mode shapes and shaft-torque response over '
     'engine and vehicle speed, with and without the absorber'),
    ('tune', "recommend Cn, Jn, dn: the paper's criterion, Den Hartog's optimum and a "
     'numerical optimum over a band'),
    ('simulate', 'run the model offline from a scenario (.yaml) or the inputs of a '
     'recording (.mcap); write an MCAP'),
    ('recover', 'write a complete MCAP from what a killed recorder flushed '
     '(NAME.mcap.part)'),
    ('replay', "publish a recording's inputs (and /clock) with their original timing "
     'to a running node'),
    ('view', 'show a recording in rerun with the live blueprint, its envelope, dynamic '
     'factor and order view; saves an .rrd where there is no display'),
    ('demo', 'what `make run` runs: two drivetrain_node processes (with and without an '
     'absorber) on a launch from standstill, or --paper: the paper\'s run-up'),
    ('sweep', 'many designs over many drives (scenarios, recordings) to a Parquet '
     'table, locally or on a Dask cluster'),
    ('info', "a recording's parameters, duration, message counts and peaks"),
    ('export', 'a recording as a table: CSV or Parquet, a row per published sample'),
    ('fmu', "the run's drivetrain as a co-simulation FMU (FMI 2.0 or 3.0; a binary that "
     'needs no Python) for rigs that do not speak ROS'),
)
#: The subcommands that step the model: they say so when the compiled kernel is missing.
_STEPPING = ('simulate', 'tune', 'demo', 'view', 'sweep')
#: Stopped by a signal, these exit at once after their line: a sweep has its rows on disk
#: and its workers killed, and Dask's threads and exit hooks took 1-2 s more under load.
_EXIT_AT_ONCE = ('sweep',)


def build_parser():
    """Build the argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog='drivetrain-sim',
        description='Torsional vibrations of a car drivetrain with a tuned absorber.')
    from .. import version
    parser.add_argument('--version', action='version',
                        version=f'drivetrain-sim (drivetrain_sim) {version()}')
    sub = parser.add_subparsers(dest='command', required=True)
    for name, text in SUBCOMMANDS:
        module = importlib.import_module(f'{__package__}.{name}')
        command = sub.add_parser(name, help=text)
        module.add_arguments(command)
        command.set_defaults(func=module.main)
    return parser


def main(argv=None):
    """Entry point of the `drivetrain-sim` console script."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        # Ctrl-C before a subcommand runs (numpy and scipy still loading): one line too.
        from ..core.errors import INTERRUPTED
        print('drivetrain-sim: interrupted (Ctrl-C) while starting: nothing was run',
              file=sys.stderr)
        return INTERRUPTED


def _main(argv):
    args = build_parser().parse_args(argv)
    from ..core import kernel          # numpy: after the parser, so --help stays quick
    single_threaded_blas()
    if not kernel.available() and args.command in _STEPPING:
        # Slower, not wrong: say so once, on stderr, so that --json output stays clean.
        print(f'drivetrain-sim {args.command}: note: {kernel.status()}', file=sys.stderr)
    code = run(args.command, args.func, args, getattr(args, 'file', None) or
               getattr(args, 'source', None) or getattr(args, 'config', None))
    from ..core.errors import INTERRUPTED, TERMINATED
    if code in (INTERRUPTED, TERMINATED) and args.command in _EXIT_AT_ONCE:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def run(command, func, args, path=None):
    """
    Run one subcommand under the shared rule (errors.py): one line, an exit code.

    SIGTERM is turned into errors.Interrupted like Ctrl-C, so that a command's
    cleanup (a .part kept, a node destroyed) runs for both.
    """
    from ..core.errors import describe, Interrupted, TERMINATED

    def terminated(*_):
        raise Interrupted(TERMINATED)
    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        return func(args)
    except BrokenPipeError:
        return 0
    except (Exception, KeyboardInterrupt) as error:  # noqa: B902 - one line, never a traceback
        described = describe(error, path)
        if isinstance(error, FileExistsError) and hasattr(args, 'force'):
            # An output found only while running (view's REC.rrd): the same rule, the same line.
            from ._output import refused
            described = refused(error.filename), described[1]
        if described is None:
            raise
        line, code = described
        print(f'drivetrain-sim {command}: {line}', file=sys.stderr)
        return code
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == '__main__':
    sys.exit(main())

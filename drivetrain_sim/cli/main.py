"""`drivetrain-sim`: the command-line tools (a thin shell over the core)."""

import argparse
import json
import os
import signal
import sys

from ..core import kernel
from .. import single_threaded_blas


def _paper(args):
    from ..sizing.paper import reproduce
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


def _analyze(args):
    from .sizing_report import analyze, analyze_text, plot_analysis
    result = analyze(args.config, args.set, order=args.order,
                     damping_ratio=args.damping_ratio, rpm_range=args.rpm_range)
    print(json.dumps(result, indent=2) if args.json else analyze_text(result))
    if args.plot:
        for path in plot_analysis(result, args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 0


def _tune(args):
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


def _add_sizing_options(command):
    """Add the options analyze and tune share."""
    command.add_argument('--config', metavar='FILE',
                         help='ROS 2 parameter YAML file, or a recording (.mcap): the '
                              'parameters its node started with (default: the built-in car)')
    command.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                         help='override a parameter of the file (repeatable)')
    command.add_argument('--order', type=float, metavar='K',
                         help="engine order of the excitation, ωe = K·engine speed (default: "
                              "the file's excitation.order if > 0, else 2)")
    command.add_argument('--damping-ratio', type=float, default=0.02, metavar='Z',
                         help='damping ratio put on a link the file leaves undamped, for the '
                              'damped curves (default 0.02)')
    command.add_argument('--json', action='store_true', help='print one JSON object')


def _demo(args):
    from .demo import run
    if not (args.duration > 0 and args.repeat >= 1):
        raise ValueError(f'--duration {args.duration:g} --repeat {args.repeat} is not allowed: '
                         'the duration must be > 0 s and the repeat count >= 1')
    runs = run(args.duration, args.directory, repeat=args.repeat, view_files=args.view)
    return 0 if all(len(summaries) == 2 for summaries in runs) else 1


def _simulate(args):
    from ._json import dumps
    from ._progress import Progress
    from ..ros.simulate import simulate, text
    bar = None

    def progress(done, total):
        nonlocal bar
        if bar is None:
            bar = Progress(total, 'simulate', enabled=args.progress)
        bar.update(done)
    try:
        result = simulate(args.source, out=args.out, assignments=args.set,
                          namespace=args.namespace, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    print(dumps(result) if args.json else text(result))
    return 0 if result['recorder']['state'] == 'closed' else 1


def _recover(args):
    from ._json import dumps
    from ..files.recover import recover
    from ..core.errors import FAILED, UserError
    result = recover(args.file, args.out, overwrite=args.force)
    if not result['messages']:
        # An empty copy would look like a rescue: remove it and say why it failed.
        os.remove(result['dst'])
        raise UserError(f"{args.file}: nothing to recover: no message in it is whole "
                        f"(reading stopped at: {result['end']}); nothing written", FAILED)
    print(dumps(result) if args.json else
          f"recovered {result['messages']} messages on {len(result['topics'])} topics "
          f"into {result['dst']}")
    return 0


def _replay(args):
    from ..ros.replay import replay
    counts = replay(args.file, namespace=args.namespace, source_namespace=args.source,
                    clock=args.clock, rate=args.rate, parameters=args.parameters)
    skipped = counts.pop('parameter changes not replayed', 0)
    print('published ' + ', '.join(f'{n} {k}' for k, n in counts.items()))
    if skipped:
        print(f'drivetrain-sim replay: note: {skipped} recorded parameter changes were not '
              'replayed (--parameters replays them)', file=sys.stderr)
    return 0


def _view(args):
    from ..viz.view import view
    result = view(args.file, save=args.save, namespace=args.namespace)
    print(result.message)
    return 0


def build_parser():
    """Build the argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog='drivetrain-sim',
        description='Torsional vibrations of a car drivetrain with a tuned absorber.')
    from .. import version
    parser.add_argument('--version', action='version',
                        version=f'drivetrain-sim (drivetrain_sim) {version()}')
    sub = parser.add_subparsers(dest='command', required=True)
    paper = sub.add_parser('paper', help="run the paper's Figure 4 program beside the exact "
                                         'solution and compare with what the paper states')
    paper.add_argument('--json', action='store_true', help='print one JSON object')
    paper.add_argument('--plot', metavar='DIR', help='write Figures 5 and 6 as PNG into DIR')
    paper.set_defaults(func=_paper)
    analyze = sub.add_parser('analyze', help='natural frequencies, mode shapes and shaft-torque '
                                             'response over engine and vehicle speed, with '
                                             'and without the absorber')
    _add_sizing_options(analyze)
    analyze.add_argument('--rpm-range', type=float, nargs=2, metavar=('LO', 'HI'),
                         help='engine speeds of the response curves (default: around the '
                              'natural frequencies)')
    analyze.add_argument('--plot', metavar='DIR', help='write response.png and modes.png')
    analyze.set_defaults(func=_analyze)
    tune = sub.add_parser('tune', help="recommend Cn, Jn, dn: the paper's criterion, Den "
                                       "Hartog's optimum and a numerical optimum over a band")
    _add_sizing_options(tune)
    target = tune.add_mutually_exclusive_group()
    target.add_argument('--frequency', type=float, metavar='W',
                        help='target excitation frequency, rad/s (default: the shaft '
                             'resonance without the absorber); band W/2..2W')
    target.add_argument('--speed-band', type=float, nargs=2, metavar=('LO', 'HI'),
                        help='vehicle speeds, km/h, over which (c) minimises the worst shaft '
                             'torque (default: 1/2..2 x the target)')
    tune.add_argument('--max-inertia', type=float, metavar='JN',
                      help="mass budget: largest Jn, kg*m^2 (default: the file's Jn)")
    tune.add_argument('--max-twist', type=float, metavar='RAD',
                      help='spring travel: largest absorber twist amplitude, rad (default: '
                           'no limit)')
    tune.add_argument('--runup', action='store_true',
                      help='also run up through the band in the time domain: no absorber, '
                           "the file's absorber and the optimised one")
    tune.add_argument('--runup-rate', type=float, default=200.0, metavar='RPM_PER_S',
                      help='engine acceleration of the run-up, rpm/s (default 200)')
    tune.add_argument('--runup-step', type=float, default=5e-4, metavar='S',
                      help='physics step of the run-up, s (default 5e-4)')
    tune.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                      help='progress bar on stderr (default: when stderr is a terminal)')
    tune.add_argument('--plot', metavar='DIR',
                      help='write tuning_response.png (and runup.png with --runup)')
    tune.set_defaults(func=_tune)
    sim = sub.add_parser('simulate', help='run the model offline from a scenario (.yaml) or '
                                          'the inputs of a recording (.mcap); write an MCAP')
    sim.add_argument('source', help='scenario YAML (config/scenario_runup.yaml) or node MCAP')
    sim.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                     help='override a parameter, e.g. absorber.inertia=0.006 (repeatable)')
    sim.add_argument('--out', metavar='FILE.mcap',
                     help='output recording (default: SOURCE-simulated.mcap here)')
    sim.add_argument('--namespace', help="the recording's namespace to read, or the "
                                         "output's for a scenario")
    sim.add_argument('--json', action='store_true', help='print one JSON object')
    sim.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                     help='progress bar on stderr (default: when stderr is a terminal)')
    sim.set_defaults(func=_simulate)
    rec = sub.add_parser('recover', help='write a complete MCAP from what a killed recorder '
                                         'flushed (NAME.mcap.part)')
    rec.add_argument('file', help='the .mcap.part (or any truncated .mcap)')
    rec.add_argument('--out', metavar='FILE.mcap', help='default: the name without .part')
    rec.add_argument('--force', action='store_true', help='overwrite --out if it exists')
    rec.add_argument('--json', action='store_true', help='print one JSON object')
    rec.set_defaults(func=_recover)
    rep = sub.add_parser('replay', help="publish a recording's inputs (and /clock) with their "
                                        'original timing to a running node')
    rep.add_argument('file', help='a recording (.mcap) with engine/torque or engine/throttle')
    rep.add_argument('--namespace', default='', help='namespace of the target node')
    rep.add_argument('--source', metavar='NS', help="the recording's namespace to read "
                                                    '(default: the only one)')
    rep.add_argument('--clock', action='store_true',
                     help='also publish the recorded ticks as /clock (for use_sim_time)')
    rep.add_argument('--parameters', action='store_true',
                     help="also replay the recorded parameter changes (the node's "
                          'set_parameters service, at their times)')
    rep.add_argument('--rate', type=_positive, default=1.0,
                     help='speed factor of the replay (default 1: the original timing)')
    rep.set_defaults(func=_replay)
    view = sub.add_parser('view', help='show a recording in rerun with the live blueprint, '
                                       'its envelope, dynamic factor and order view; saves '
                                       'an .rrd where there is no display')
    view.add_argument('file', help='a recording (.mcap) with our topics, any namespace')
    view.add_argument('--save', metavar='OUT.rrd', help='write this .rrd and open no viewer')
    view.add_argument('--namespace', help='which run, if the file holds several')
    view.set_defaults(func=_view)
    demo = sub.add_parser('demo', help='what `make run` runs: two drivetrain_node processes '
                                       '(with and without the absorber) on a throttle run-up')
    demo.add_argument('--duration', type=float, default=20.0, metavar='S',
                      help='simulated (and real) seconds of the run-up (default 20)')
    demo.add_argument('--directory', default='runs',
                      help='where the recordings go (default: runs/ here)')
    demo.add_argument('--repeat', type=int, default=1, metavar='N',
                      help='run N times and print the spread of the numbers (default 1)')
    demo.add_argument('--view', action=argparse.BooleanOptionalAction, default=True,
                      help='write the rerun views (.rrd) of the last run (default: yes)')
    demo.set_defaults(func=_demo)
    from . import sweep as sweep_cli
    sweep = sub.add_parser('sweep', help='many designs over many drives (scenarios, '
                                         'recordings) to a Parquet table, locally or on '
                                         'a Dask cluster')
    sweep_cli.add_arguments(sweep)
    sweep.set_defaults(func=sweep_cli.main)
    from . import export as export_cli
    from . import info as info_cli
    info = sub.add_parser('info', help="a recording's parameters, duration, message counts "
                                       'and peaks')
    info_cli.add_arguments(info)
    info.set_defaults(func=info_cli.main)
    export = sub.add_parser('export', help='a recording as a table: CSV or Parquet, a row per '
                                           'published sample')
    export_cli.add_arguments(export)
    export.set_defaults(func=export_cli.main)
    return parser


def _positive(text):
    """Argparse type of a speed factor: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not (value > 0 and value < float('inf')):
        raise argparse.ArgumentTypeError(f'{text} is not allowed: it must be a number > 0 '
                                         '(1: the original timing, 2: twice as fast)')
    return value


def main(argv=None):
    """Entry point of the `drivetrain-sim` console script."""
    args = build_parser().parse_args(argv)
    single_threaded_blas()
    if not kernel.available() and args.command in ('simulate', 'tune', 'demo', 'view', 'sweep'):
        # Slower, not wrong: say so once, on stderr, so that --json output stays clean.
        print(f'drivetrain-sim {args.command}: note: {kernel.status()}', file=sys.stderr)
    return run(args.command, args.func, args, getattr(args, 'file', None) or
               getattr(args, 'source', None) or getattr(args, 'config', None))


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
        if described is None:
            raise
        line, code = described
        print(f'drivetrain-sim {command}: {line}', file=sys.stderr)
        return code
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == '__main__':
    sys.exit(main())

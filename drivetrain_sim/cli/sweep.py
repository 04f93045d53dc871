"""`drivetrain-sim sweep`: many designs over many drives, to a Parquet table (docs/sweep.md)."""

import argparse
import logging
import os
import sys
import time

from . import _output

#: Above this estimated time a sweep starts only with --yes, s (docs/sweep.md).
LARGE_SECONDS = 1800.0


def add_arguments(parser):
    """Add the sweep subcommand's arguments to its parser."""
    parser.add_argument('spec', help='sweep spec YAML (config/sweep_example.yaml)')
    parser.add_argument('--out', required=True, metavar='TABLE.parquet',
                        help='the table; finished rows go to TABLE.parquet.parts/ as they '
                             'come, and a rerun computes only the rows not there')
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 '
                            '(default: a local cluster on 127.0.0.1)')
    where.add_argument('--workers', type=int, metavar='N',
                       help='worker processes of the local cluster (default: one per core)')
    where.add_argument('--serial', action='store_true',
                       help='run in this process, one run after another (no Dask)')
    parser.add_argument('--plot', metavar='DIR', help='write sweep_METRIC.png into DIR')
    parser.add_argument('--force', action='store_true',
                        help='start afresh: replace what is at --out (and its parts) and the '
                             'plots; without it an existing file is never replaced: a table '
                             'of this spec is completed (its rows kept), any other file is '
                             'refused, before any run')
    parser.add_argument('--top', type=int, default=3, metavar='K',
                        help='best designs printed per metric (default 3)')
    parser.add_argument('--yes', action='store_true',
                        help='start a sweep estimated at more than %d minutes (without it '
                             'such a sweep prints its plan and stops)' % (LARGE_SECONDS // 60))
    parser.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                        help='progress line on stderr (default: when stderr is a terminal)')


def _design_text(values):
    return ', '.join(f'{k}={v:.6g}' if isinstance(v, float) else f'{k}={v}'
                     for k, v in values.items())


def duration_text(seconds):
    """Return a duration as a person reads it: 12 s, 4.5 min, 35 h."""
    if seconds < 90:
        return f'{seconds:.0f} s'
    if seconds < 5400:
        return f'{seconds / 60:.1f} min'
    return f'{seconds / 3600:.1f} h'


def plan_text(spec, to_compute, on_disk, per_run, workers, where):
    """Return the plan a sweep prints before it starts: runs, and an estimated time."""
    runs = len(spec.designs) * len(spec.drives)
    estimate = to_compute * per_run / max(workers, 1)
    return (f'sweep plan: {len(spec.designs)} designs x {len(spec.drives)} drives = {runs} '
            f'runs, {on_disk} on disk, {to_compute} to compute {where}: about '
            f'{duration_text(estimate)} (a run measured here: {per_run:.3g} s; plus the '
            "cluster's start); Ctrl-C stops it, the finished rows are kept")


def _where(args):
    """Return (workers, text) of where the runs go, for the estimate."""
    if args.serial:
        return 1, 'in this process'
    if args.scheduler:
        return 1, f'on the cluster at {args.scheduler} (the time for one worker)'
    workers = args.workers or os.cpu_count() or 1
    return workers, f"on {workers} local worker{'s' if workers != 1 else ''}"


def report(spec, result, ranked):
    """Format the sweep's outcome and its best designs for a person."""
    runs = len(spec.designs) * len(spec.drives)
    rate = result.computed / result.seconds if result.seconds > 0 else float('nan')
    workers = f"{result.workers} worker{'s' if result.workers != 1 else ''}"
    lines = [f'sweep: {len(spec.designs)} designs x {len(spec.drives)} drives = {runs} runs: '
             f'{result.computed} computed ({result.engine}, {workers}) in '
             f'{result.seconds:.1f} s ({rate:.1f} runs/s), {result.resumed} already on disk, '
             f'{result.errors} failed']
    failed = [r for r in result.rows if r['error'] is not None]
    for row in failed[:3]:
        lines.append(f"  failed: design {row['design']} on {row['drive']}: {row['error']}")
    if len(failed) > 3:
        lines.append(f'  ... and {len(failed) - 3} more (the error column of the table)')
    if result.lost:
        lines.append(f'  {result.lost} runs lost with their workers: rows so far in '
                     f'{result.path}; rerun the same command to compute the rest')
        lines.append(f'  first loss: {result.lost_reason}')
    else:
        lines.append(f'wrote {result.path} ({len(result.rows)} rows)')
    if any(ranked.values()):
        lines.append('best designs (worst value over the drives; lower is better):')
    elif ranked:
        lines.append('no design ran on every drive without an error: none ranked')
    for name, places in ranked.items():
        if not places:
            continue
        unit = spec.metric(name).unit
        lines.append(f"  {name}{', ' + unit if unit else ''}:")
        for place in places:
            lines.append(f'    {place.worst:12.6g}  design {place.design}: '
                         f'{_design_text(place.values)}')
    return '\n'.join(lines)


def main(args):
    """Run the sweep; 0 done, 1 rows lost with workers, 2 refused input, 130 Ctrl-C."""
    from ..sweep import plan as sweep
    from ..sweep import spec as sweep_spec
    from ..sweep import table as sweep_table
    from ._progress import Progress
    from ..core.errors import INTERRUPTED, UserError
    if args.workers is not None and args.workers < 1:
        raise UserError(f'--workers {args.workers}: must be a whole number >= 1')
    if args.top < 0:
        raise UserError(f'--top {args.top}: must be >= 0')
    spec = sweep_spec.load(args.spec)        # SpecError: one line, exit 2 (cli.main)
    if args.plot:
        from ._sweep_plot import files
        _output.refuse_existing([os.path.join(args.plot, f) for f in files(spec)], args.force)
    workers, where = _where(args)
    try:
        per_run = sweep.seconds_per_run(spec)
        runs = len(spec.designs) * len(spec.drives)
        if runs * per_run / workers > LARGE_SECONDS and not args.yes:
            print(plan_text(spec, runs, 0, per_run, workers, where), flush=True)
            raise UserError(f'{runs} runs, estimated above {LARGE_SECONDS / 60:.0f} min: '
                            'give --yes to start it, or make the spec smaller')
        if args.force:
            sweep_table.discard(args.out)
        the_plan = sweep.plan(spec, args.out)    # hashes the drives: may take a while
    except KeyboardInterrupt:
        raise UserError('interrupted before any run', INTERRUPTED) from None
    foreign = sweep_table.foreign_rows(args.out, {t.key for t in the_plan.tasks})
    if foreign:
        # Completing it would drop those rows: the rule's replacement, so --force.
        raise UserError(f'{args.out} holds {foreign} rows of another sweep: give --force to '
                        'replace it, or another --out')
    print(plan_text(spec, len(the_plan.missing), len(the_plan.done), per_run, workers, where),
          flush=True)
    bar = Progress(len(the_plan.tasks), 'sweep', enabled=args.progress)
    start, resumed = time.perf_counter(), len(the_plan.done)

    def progress(done, total):
        # The rate of this command's runs, the cluster's start included.
        rate = (done - resumed) / max(time.perf_counter() - start, 1e-9)
        bar.update(done, label=f'{done}/{total} runs, {rate:.1f} runs/s')

    # Workers that die are the engine's business; their log lines are not the user's.
    logging.getLogger('distributed').setLevel(logging.CRITICAL)
    engine = 'serial' if args.serial else 'dask'
    try:
        result = sweep.execute(spec, args.out, the_plan, engine=engine,
                               scheduler=args.scheduler, workers=args.workers,
                               on_progress=progress)
    except KeyboardInterrupt:
        bar.close()
        kept = len(sweep_table.kept_keys(args.out, {t.key for t in the_plan.tasks}))
        raise UserError(f'interrupted: {kept} of {len(the_plan.tasks)} rows are on disk '
                        f'({sweep_table.parts_dir(args.out)}); rerun the same command to '
                        'compute the rest', INTERRUPTED) from None
    bar.close()
    print(report(spec, result, sweep.best(spec, result.rows, args.top)))
    if args.plot:
        from ._sweep_plot import plot
        for path in plot(spec, result.rows, args.plot):
            print(f'wrote {path}', file=sys.stderr)
    return 1 if result.lost else 0

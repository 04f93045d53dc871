"""
A sweep from spec to table: plan the runs, skip those on disk, run the rest, write.

plan() turns a SweepSpec into Tasks (each drive hashed once, here);
execute() runs the missing ones on an engine, writing finished rows to part
files as it goes, and writes the whole table in spec order at the end;
best() ranks the designs by each metric. No ROS imports.
"""

from dataclasses import dataclass
import math
import time

from . import engine as sweep_engine
from . import table as sweep_table
from .run import file_sha256, run, Task

#: Drives timed by seconds_per_run (the first ones of the spec).
TIMED_DRIVES = 3


@dataclass(frozen=True)
class Plan:
    """Every task of a spec, and the rows of them already on disk."""

    tasks: tuple
    done: dict          # {key: row}

    @property
    def missing(self):
        """Return the tasks still to compute, in spec order."""
        return [t for t in self.tasks if t.key not in self.done]


def plan(spec, out):
    """Tasks of the spec (design × drive, designs slowest) and the rows already in `out`."""
    sweep_table.check_out(out)
    hashes = {drive: file_sha256(drive) for drive in spec.drives}
    tasks = tuple(Task(i, design, spec.base, drive, hashes[drive], spec.metrics)
                  for i, design in enumerate(spec.designs) for drive in spec.drives)
    done = sweep_table.existing_rows(out, sweep_table.schema(spec), {t.key for t in tasks})
    return Plan(tasks, done)


def seconds_per_run(spec, drives=TIMED_DRIVES):
    """
    Time a run of the spec here: its first design on each of its first drives; return s.

    Each is run twice and the second timed: the first also reads the drive (a
    recording is read once per worker and content, run.py), which a sweep
    pays once per drive, not per run. A drive that fails to run is not timed.
    """
    times = []
    for drive in spec.drives[:drives]:
        task = Task(0, spec.designs[0], spec.base, drive, file_sha256(drive), spec.metrics)
        if run(task)['error'] is not None:
            continue
        start = time.perf_counter()
        run(task)
        times.append(time.perf_counter() - start)
    return sum(times) / len(times) if times else 0.0


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep: the table written, how many rows were computed now, where."""

    path: str
    rows: list
    computed: int
    resumed: int
    lost: int
    lost_reason: str
    errors: int
    engine: str
    workers: int
    seconds: float


def execute(spec, out, the_plan, engine='local', scheduler=None, workers=None,
            on_progress=None, cluster=None):
    """
    Compute the plan's missing rows and write the table; return a SweepResult.

    engine: 'serial', or 'local'/'dask' (Dask; `scheduler` an address, or a
    LocalCluster of `workers`). on_progress(done, total) after each row.
    If interrupted, the finished rows are in the part files before the
    exception leaves.
    """
    wanted = sweep_table.schema(spec)
    writer = sweep_table.PartWriter(out, wanted)
    fresh = {}
    total = len(the_plan.tasks)
    resumed = len(the_plan.done)

    def on_row(row):
        if row['key'] in fresh or row['key'] in the_plan.done:
            return              # a result delivered twice is one row
        fresh[row['key']] = row
        writer.add(row)
        if on_progress is not None:
            on_progress(resumed + len(fresh), total)

    # Computed drive by drive: a worker's cached recording serves the drive's designs.
    missing = sorted(the_plan.missing, key=lambda t: (t.drive, t.design_index))
    start = time.perf_counter()
    try:
        if engine == 'serial':
            outcome = sweep_engine.serial(missing, on_row)
        else:
            outcome = sweep_engine.distributed(missing, on_row, scheduler=scheduler,
                                               workers=workers, cluster=cluster)
    finally:
        writer.flush()
    seconds = time.perf_counter() - start
    rows = [fresh.get(t.key) or the_plan.done.get(t.key) for t in the_plan.tasks]
    if outcome.lost:
        path = sweep_table.parts_dir(out)
    else:
        path = sweep_table.finish(out, rows, wanted).path
    rows = [r for r in rows if r is not None]
    return SweepResult(path=path, rows=rows, computed=len(fresh), resumed=resumed,
                       lost=outcome.lost, lost_reason=outcome.lost_reason,
                       errors=sum(r['error'] is not None for r in rows),
                       engine=outcome.engine, workers=outcome.workers, seconds=seconds)


@dataclass(frozen=True)
class Ranked:
    """A design's place by one metric: its worst value over the drives."""

    metric: str
    design: int
    values: dict        # the design's axis values
    worst: float        # max over the drives of the metric
    drives: int


def best(spec, rows, top=3):
    """Rank the designs by each ranked metric (lower is better), worst over the drives."""
    # A drive no design ran on (a missing file) says nothing about the designs.
    ran = {row['drive'] for row in rows if row['error'] is None}
    by_design = {}
    for row in rows:
        if row['drive'] in ran:
            by_design.setdefault(row['design'], []).append(row)
    ranked = {}
    for name in spec.metrics:
        if spec.metric(name).lower_is_better is None:
            continue
        scores = []
        for design, runs in by_design.items():
            # A design that failed on a drive others ran is not ranked: its worst is unknown.
            if any(r['error'] is not None or not math.isfinite(r[name]) for r in runs):
                continue
            scores.append(Ranked(name, design, spec.designs[design],
                                 max(r[name] for r in runs), len(runs)))
        ranked[name] = sorted(scores, key=lambda r: (r.worst, r.design))[:top]
    return ranked

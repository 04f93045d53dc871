"""
Where a sweep's runs are computed: a serial loop, or Dask distributed.

Both call sweep_run.run on each Task and hand every finished row to
`on_row` exactly once; the rows are the same whichever engine computed them
(run() depends on its task alone). Dask (docs/sweep.md says why Dask):

- local: a LocalCluster of `workers` single-threaded worker processes
  (default: one per core), bound to 127.0.0.1 with no dashboard;
- `scheduler`: the address of a running cluster (`dask scheduler`), whose
  workers have this package installed and the drive files at the same paths.

A task is submitted under the key of its row, and at most a few per worker
thread are in flight, so the client holds little and a Ctrl-C stops soon.
When a worker dies, the scheduler gives its tasks to the others (Dask's own
retry); a task that still fails for the worker's sake (KilledWorker after
`distributed.scheduler.allowed-failures`) is counted as lost, not as a row,
so a rerun computes it. No ROS imports.
"""

from dataclasses import dataclass
import logging
import os

from .sweep_run import run

#: Tasks in flight per worker thread: enough to keep each busy between round trips.
IN_FLIGHT = 4


@dataclass(frozen=True)
class Outcome:
    """What an engine did: rows handed on, tasks lost to workers, where it ran."""

    rows: int
    lost: int
    engine: str
    workers: int


def serial(tasks, on_row):
    """Run the tasks one after another in this process."""
    for task in tasks:
        on_row(run(task))
    return Outcome(len(tasks), 0, 'serial', 1)


def local_cluster(workers=None):
    """Start a LocalCluster of single-threaded worker processes on loopback, no dashboard."""
    from dask.distributed import LocalCluster
    return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, host='127.0.0.1', dashboard_address=None,
                        silence_logs=logging.ERROR)


def distributed(tasks, on_row, scheduler=None, workers=None, cluster=None):
    """Run the tasks on Dask: a running cluster at `scheduler`, else a local one."""
    from dask.distributed import as_completed, Client
    own = None
    if scheduler is None and cluster is None:
        own = cluster = local_cluster(workers)
    client = Client(scheduler if scheduler is not None else cluster, set_as_default=False,
                    timeout=20)
    rows = lost = 0
    try:
        threads = max(1, sum(client.nthreads().values()))
        pending = iter(tasks)
        window = as_completed(loop=client.loop)

        def submit(count):
            for task in (next(pending, None) for _ in range(count)):
                if task is None:
                    return
                window.add(client.submit(run, task, key=f'drivetrain-sweep-{task.key}'))
        submit(IN_FLIGHT * threads)
        for future in window:
            if (rows + lost) % 64 == 63:
                # Workers that joined since (a cluster still starting) get tasks too.
                threads = max(threads, sum(client.nthreads().values()))
            try:
                row = future.result()
            except Exception:  # noqa: B902 - a worker's failure, not the run's: not a row
                lost += 1
            else:
                rows += 1
                on_row(row)
            future.release()
            submit(max(1, IN_FLIGHT * threads - window.count()))
        return Outcome(rows, lost, 'dask' if scheduler is None else f'dask at {scheduler}',
                       threads)
    finally:
        client.close(timeout=10)
        if own is not None:
            own.close(timeout=10)

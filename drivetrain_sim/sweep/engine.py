"""
Where a sweep's runs are computed: a serial loop, or Dask distributed.

Both call sweep_run.run on each Task and hand every finished row to
`on_row` exactly once; the rows are the same whichever engine computed them
(run() depends on its task alone). Dask (docs/sweep.md says why Dask):

- local: a LocalCluster of `workers` single-threaded worker processes
  (default: one per core), bound to 127.0.0.1 with no dashboard;
- `scheduler`: the address of a running cluster (`dask scheduler`), whose
  workers have this package installed and the drive files at the same paths.

Runs go in batches (a Dask task of up to MAX_BATCH runs, at least 8 tasks
a worker thread, so the load still balances), each under a key made of its
rows' keys, and at most a few per worker thread are in flight, so the
client holds little and a Ctrl-C stops soon.
When a worker dies, the scheduler gives its tasks to the others (Dask's own
retry); a task that still fails for the worker's sake (KilledWorker after
`distributed.scheduler.allowed-failures`) is counted as lost, not as a row,
so a rerun computes it. No ROS imports.
"""

from dataclasses import dataclass
import hashlib
import logging
import os

from ..core.errors import FAILED, UserError
from .run import run

#: Engine tasks in flight per worker thread: enough to keep each busy between round trips.
IN_FLIGHT = 4
#: Most runs in one engine task: Dask's few ms a task shared by tiny runs (docs/sweep.md).
MAX_BATCH = 16


@dataclass(frozen=True)
class Outcome:
    """What an engine did: rows handed on, tasks lost to workers, where it ran."""

    rows: int
    lost: int
    engine: str
    workers: int
    lost_reason: str = ''   # the first lost task's failure, as Dask reported it


def serial(tasks, on_row):
    """Run the tasks one after another in this process."""
    for task in tasks:
        on_row(run(task))
    return Outcome(len(tasks), 0, 'serial', 1)


def local_cluster(workers=None):
    """Start a LocalCluster of single-threaded worker processes on loopback, no dashboard."""
    from dask.distributed import LocalCluster
    # The worker processes share the terminal's stderr and set up their logging from the
    # environment as they import distributed, before silence_logs reaches them: at a
    # Ctrl-C to the process group their closing comms logged tracebacks there.
    os.environ['DASK_LOGGING__DISTRIBUTED'] = 'critical'
    # Without a dashboard the scheduler still serves its health routes over HTTP, on
    # port 8787 unless told: a free port on loopback, so two sweeps never collide.
    return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, host='127.0.0.1', dashboard_address=None,
                        scheduler_kwargs={'dashboard': False,
                                          'dashboard_address': '127.0.0.1:0'},
                        preload=['drivetrain_sim.sweep.worker'],
                        silence_logs=logging.CRITICAL)


def _kill_workers(cluster):
    """SIGKILL the worker processes of our own LocalCluster (a stop within the second)."""
    import signal
    for nanny in list(cluster.workers.values()):
        pid = getattr(nanny, 'pid', None)
        if pid:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass                    # gone already


def run_batch(tasks):
    """Run several tasks in one engine task; return their rows."""
    return [run(task) for task in tasks]


def batch_size(runs, threads):
    """Return the runs per engine task: 8+ tasks a worker thread, at most MAX_BATCH runs."""
    return max(1, min(MAX_BATCH, runs // (8 * max(threads, 1))))


def check_reachable(address, timeout=3.0):
    """
    Fail (UserError, exit 1) at a scheduler address where nothing listens, within `timeout` s.

    Dask's Client retries a refused connection until its own timeout (20 s
    here) and then reports a timeout; a plain TCP connect says at once.
    """
    import socket
    from urllib.parse import urlsplit
    parts = urlsplit(address if '://' in address else f'tcp://{address}')
    if parts.scheme not in ('tcp', 'tls') or parts.hostname is None:
        return                  # inproc://, ucx://: Dask's own errors
    try:
        port = parts.port or 8786
    except ValueError:
        raise ValueError(f'scheduler {address}: not an address with a port, e.g. '
                         'tcp://10.0.0.5:8786') from None
    try:
        socket.create_connection((parts.hostname, port), timeout=timeout).close()
    except OSError as error:
        reason = error.strerror or str(error) or type(error).__name__
        raise UserError(f'no Dask scheduler at {address}: {reason} (start one with '
                        '`dask scheduler`, or leave --scheduler out for a local cluster)',
                        FAILED) from None


def check_workers(client):
    """
    Refuse a cluster whose workers cannot import this package (ValueError, one line).

    Such a worker fails to unpickle its first task and closes, and the sweep
    would wait for workers for ever; `eval` is a builtin, so the probe itself
    reaches any worker. Workers that join later are not checked.
    """
    try:
        client.run(eval, "__import__('drivetrain_sim.sweep.run') and None")
    except ImportError as error:
        raise ValueError(f'a worker of the cluster cannot import drivetrain_sim ({error}): '
                         'install the package on every worker (docs/sweep.md)') from None


def distributed(tasks, on_row, scheduler=None, workers=None, cluster=None, batch=None,
                client=None):
    """Run the tasks on Dask: a running cluster at `scheduler`, else a local one."""
    from dask.distributed import as_completed, Client
    own = own_client = quiet = None
    if client is None:
        if scheduler is not None:
            check_reachable(scheduler)
        if scheduler is None and cluster is None:
            own = cluster = local_cluster(workers)
        own_client = client = Client(scheduler if scheduler is not None else cluster,
                                     set_as_default=False, timeout=20)
    rows = lost = 0
    reason = ''
    try:
        check_workers(client)
        threads = max(1, sum(client.nthreads().values()))
        size = batch or batch_size(len(tasks), threads)
        batches = iter([tasks[i:i + size] for i in range(0, len(tasks), size)])
        window = as_completed(loop=client.loop)

        def submit(count):
            for chunk in (next(batches, None) for _ in range(count)):
                if chunk is None:
                    return
                key = hashlib.sha256(''.join(t.key for t in chunk).encode()).hexdigest()[:32]
                future = client.submit(run_batch, chunk, key=f'drivetrain-sweep-{key}')
                future.runs = len(chunk)
                window.add(future)
        submit(IN_FLIGHT * threads)
        for done, future in enumerate(window):
            if done % 64 == 63:
                # Workers that joined since (a cluster still starting) get tasks too.
                threads = max(threads, sum(client.nthreads().values()))
            try:
                finished = future.result()
            except Exception as failure:  # noqa: B902 - the workers' failure, not the runs'
                lost += future.runs
                reason = reason or ' '.join(f'{type(failure).__name__}: {failure}'.split())
            else:
                rows += len(finished)
                for row in finished:
                    on_row(row)
            future.release()
            submit(max(1, IN_FLIGHT * threads - window.count()))
        return Outcome(rows, lost, 'dask' if scheduler is None else f'dask at {scheduler}',
                       threads, reason[:300])
    except BaseException:
        if own is not None:
            # Ctrl-C: the finished rows are written here, not by the workers, so their
            # runs in flight are worth nothing; a graceful close waits ~2 s for them.
            # The in-process scheduler logs each comm the kill closes, a traceback with
            # it (seen on a loaded machine): the one line the user gets says it all.
            quiet = logging.getLogger('distributed')
            level = quiet.level
            quiet.setLevel(logging.CRITICAL + 1)
            _kill_workers(own)
        raise
    finally:
        if own_client is not None:
            own_client.close(timeout=10)
        if own is not None:
            own.close(timeout=10)
        if quiet is not None:
            quiet.setLevel(level)

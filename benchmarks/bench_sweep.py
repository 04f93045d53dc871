"""
Sweep engines against the serial loop, measured in the same run (docs/sweep.md).

- runs/s of the serial loop (sweep_engine.serial, in a process of its own
  as each worker is) and of a Dask LocalCluster
  of 1 and 2 single-threaded workers on the same tasks (cluster start-up
  timed apart), the scaling efficiency rate(k) / (k · serial rate), and the
  engine's overhead per run: (wall time of k workers · k − serial wall time)
  / runs;
- the rows of every engine equal the serial loop's (the cross-check comes
  first: a fast engine that computes something else is no engine);
- `--engines --ray`: Dask against Ray on empty tasks (start-up, per-task
  overhead), with no drivetrain_sim import, for an environment that has
  Ray (it is not in requirements.txt, and listens on every interface even
  when told loopback; docs/sweep.md has the figures).

Goals: 2 workers reach at least 0.7 of twice the serial rate (on a machine
with 2 free cores; this project's VM has 2 cores shared with other work),
and Dask's overhead is under 10 % of a run of the 20-s run-up.
`--smoke`: a few tiny runs, seconds long.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import logging
import multiprocessing
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import _results  # noqa: E402 (benchmarks/, the script's own folder)

DRIVE = """duration: {duration}
parameters: {{absorber: {{enabled: true}}}}
points:
  - {{time: 0.0, throttle: 0.3}}
  - {{time: {duration}, throttle: 0.8}}
"""


def _tasks(folder, designs, duration):
    from drivetrain_sim.sweep.plan import plan
    from drivetrain_sim.sweep.spec import parse
    path = os.path.join(folder, 'drive.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(DRIVE.format(duration=duration))
    spec = parse({'axes': {'absorber.stiffness': {'grid': [150.0, 250.0], 'count': designs}},
                  'drives': [path]}, base_dir=folder)
    return list(plan(spec, os.path.join(folder, 'none.parquet')).tasks)


def _timed(engine, tasks):
    rows = []
    start = time.perf_counter()
    engine(tasks, rows.append)
    return time.perf_counter() - start, sorted(rows, key=lambda r: r['key'])


def _serial_timed(tasks):
    """The serial loop, timed in its own process (run in a worker of a process pool)."""
    from drivetrain_sim import single_threaded_blas
    from drivetrain_sim.sweep import engine as sweep_engine
    single_threaded_blas()
    return _timed(sweep_engine.serial, tasks)


def _same(a, b):
    strip = [{k: v for k, v in r.items() if k != 'wall_time_s'} for r in a]
    return strip == [{k: v for k, v in r.items() if k != 'wall_time_s'} for r in b]


def sweep_engines(designs, duration, repeats, results):
    """Serial against LocalCluster(1) and (2); return True if every goal is MET."""
    from dask.distributed import Client
    from drivetrain_sim import single_threaded_blas
    from drivetrain_sim.sweep import engine as sweep_engine
    single_threaded_blas()
    logging.getLogger('distributed').setLevel(logging.CRITICAL)
    with tempfile.TemporaryDirectory() as folder:
        tasks = _tasks(folder, designs, duration)
        runs = len(tasks)
        clusters, clients, startup = {}, {}, {}
        # The serial loop runs in a process of its own, as each Dask worker does: this
        # process hosts the clusters' schedulers and nannies, whose threads would slow it.
        pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn'))
        pool.submit(_serial_timed, tasks[:2]).result()            # warm the imports
        try:
            for workers in (1, 2):
                start = time.perf_counter()
                clusters[workers] = sweep_engine.local_cluster(workers)
                clients[workers] = Client(clusters[workers], set_as_default=False)
                startup[workers] = time.perf_counter() - start

            def engine(workers):
                def on(t, on_row):
                    return sweep_engine.distributed(t, on_row, client=clients[workers])
                return on
            for workers in (1, 2):                               # workers import the package
                engine(workers)(tasks[:2 * workers], lambda row: None)
            # Taken in turns, best of each: a load that comes and goes hits all alike.
            best = {}
            for _ in range(repeats):
                for name in ('serial', 1, 2):
                    if name == 'serial':
                        wall, rows = pool.submit(_serial_timed, tasks).result()
                    else:
                        wall, rows = _timed(engine(name), tasks)
                    if name != 'serial' and not _same(rows, best['serial'][1]):
                        print(f'  dask x{name}: rows differ from the serial loop: FAILED')
                        return False
                    best[name] = min(best.get(name, (wall, rows)), (wall, rows),
                                     key=lambda x: x[0])
        finally:
            pool.shutdown()
            for client in clients.values():
                client.close()
            for cluster in clusters.values():
                cluster.close()
        serial_s = best['serial'][0]
        print(f'{runs} runs of a {duration:g}-s throttle run-up (1000 ticks/s), '
              f'best of {repeats} taken in turns')
        print(f'  serial loop        {runs / serial_s:8.1f} runs/s   '
              f'{1e3 * serial_s / runs:7.2f} ms/run')
        rates, overheads = {}, {}
        for workers in (1, 2):
            wall = best[workers][0]
            rates[workers] = runs / wall
            overheads[workers] = (wall * workers - serial_s) / runs
            print(f'  dask, {workers} worker{"s" if workers > 1 else " "}   '
                  f'{rates[workers]:8.1f} runs/s   efficiency '
                  f'{rates[workers] / (workers * runs / serial_s):5.2f}   overhead '
                  f'{1e3 * overheads[workers]:6.2f} ms/run   cluster start '
                  f'{startup[workers]:4.1f} s   rows = serial')
        print('  (cluster start: LocalCluster and Client, once a sweep, not in the rates)')
    serial_rate = runs / serial_s
    efficiency = rates[2] / (2 * serial_rate)
    run_s = serial_s / runs
    overhead = max(overheads[1], 0.0)
    runup_s = run_s * 20.0 / duration
    print(f'\nper run {1e3 * run_s:.2f} ms serial; Dask overhead {1e3 * overhead:.2f} ms '
          f'a run at 1 worker')
    # A worker's cost of a run: its compute plus the engine's share (measured at 2).
    cost = runup_s + max(overheads[2], 0.0)
    for n in (2, 16, 64):
        print(f'  1e5 run-ups of 20 s on {n:3d} workers at {1e3 * cost:.1f} ms a worker-run: '
              f'{1e5 * cost / n / 3600:6.2f} h ({n / cost:7.0f} runs/s through the scheduler)')
    goals = [('2 workers >= 0.7 x twice the serial rate', efficiency >= 0.7,
              f'{efficiency:.2f}'),
             ("Dask's overhead < 10 % of a 20-s run-up", overhead < 0.1 * runup_s,
              f'{1e3 * overhead:.2f} ms of {1e3 * runup_s:.1f} ms')]
    print('\nGoals')
    for text, met, value in goals:
        print(f'  {text}: {value} -> ' + results.goal(text, met, value))
    results.figure('serial loop, runs/s', f'{serial_rate:.1f}')
    results.figure('1e5 run-ups of 20 s on 16 workers', f'{1e5 * cost / 16 / 60:.0f} min')
    return True


def _noop(x):
    return x


def engines(tasks, with_ray):
    """Dask against Ray: cluster start-up and per-task overhead of empty tasks, 2 workers."""
    from dask.distributed import Client, LocalCluster
    start = time.perf_counter()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, host='127.0.0.1',
                           dashboard_address=None, silence_logs=logging.CRITICAL,
                           scheduler_kwargs={'dashboard': False,
                                             'dashboard_address': '127.0.0.1:0'})
    client = Client(cluster)
    client.submit(_noop, -1).result()
    startup = time.perf_counter() - start
    start = time.perf_counter()
    client.gather(client.map(_noop, range(tasks)))
    per = (time.perf_counter() - start) / tasks
    client.close()
    cluster.close()
    print(f'dask {__import__("distributed").__version__}: start {startup:5.2f} s, '
          f'{1e3 * per:6.3f} ms a task ({tasks} empty tasks, 2 workers)')
    if not with_ray:
        print('ray: not run (--ray: it listens on every interface, docs/sweep.md)')
        return
    try:
        import ray
    except ImportError:
        print('ray: not installed here')
        return
    start = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address='127.0.0.1',
             log_to_driver=False)
    noop = ray.remote(_noop)
    ray.get(noop.remote(-1))
    startup = time.perf_counter() - start
    start = time.perf_counter()
    ray.get([noop.remote(i) for i in range(tasks)])
    per = (time.perf_counter() - start) / tasks
    ray.shutdown()
    print(f'ray {ray.__version__}: start {startup:5.2f} s, {1e3 * per:6.3f} ms a task '
          f'({tasks} empty tasks, 2 workers)')


def main(argv=None):
    """Run the benchmark; exit 1 if an engine's rows differ from the serial loop's."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    _results.add_arguments(parser)
    parser.add_argument('--engines', action='store_true',
                        help='only Dask (and with --ray, Ray) on empty tasks')
    parser.add_argument('--ray', action='store_true',
                        help='with --engines: start Ray too (if installed); it listens on '
                             'every interface, not only on loopback')
    args = parser.parse_args(argv)
    if args.engines:
        engines(200 if args.smoke else 2000, args.ray)
        return 0
    results = _results.Results('bench_sweep', _results.mode(args, True))
    if args.smoke:
        ok = sweep_engines(designs=8, duration=0.5, repeats=1, results=results)
    else:
        ok = sweep_engines(designs=64, duration=5.0, repeats=3, results=results)
    if ok:
        _results.save(results, args)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())

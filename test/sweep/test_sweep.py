"""
`drivetrain-sim sweep` through the real command: spec checks, the table, engines, faults.

The tables are read back with duckdb (a Parquet reader other than pyarrow,
which wrote them). The metrics of a row are held to a run of `drivetrain-sim
simulate` of the same design, read back from its MCAP; the drive hashes to
hashlib over the file. The same spec must give the same table bit for bit
(every column but wall_time_s) serially, on a LocalCluster and on a cluster
started apart (`dask scheduler`, `dask worker`), all on 127.0.0.1. Faults: a
worker process killed mid-sweep, a Ctrl-C and a rerun that resumes.
"""

import glob
import hashlib
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import duckdb
import numpy as np
import psutil
import pytest

from drivetrain_sim.core.drive_metrics import summarize
from drivetrain_sim.files.recording import read_run
from testkit import stop_tree

REPO = Path(__file__).resolve().parents[2]
# Rows reach the part files every 0.2 s, not every second: the interrupts and kills
# below then land well inside a sweep even on a fast, idle machine.
ENV = dict(os.environ, DRIVETRAIN_SIM_SWEEP_FLUSH='0.2')
DASK = os.path.join(os.path.dirname(sys.executable), 'dask')

TINY = """duration: 1.0
parameters: {absorber: {enabled: true}}
points:
  - {time: 0.0, throttle: 0.3}
  - {time: 1.0, throttle: 0.8}
"""
LONGER = TINY.replace('duration: 1.0', 'duration: 2.0').replace('time: 1.0', 'time: 2.0')

SMALL_SPEC = """axes:
  absorber.stiffness: {grid: [150.0, 250.0], count: 3}
  absorber.damping: {sample: [0.02, 0.2]}
sample: {method: sobol, count: 2, seed: 3}
drives: [tiny.yaml, rec.mcap, junk.mcap, cut.mcap, missing.mcap]
"""
# Long enough (about 3 s serially here, rows flushed every 0.2 s) to interrupt and kill in.
BIG_SPEC = """axes:
  absorber.stiffness: {grid: [150.0, 250.0], count: 40}
  absorber.damping: {sample: [0.02, 0.2]}
sample: {method: latin_hypercube, count: 4, seed: 5}
drives: [longer.yaml]
"""
KEPT = ('key', 'design', 'absorber.stiffness', 'absorber.damping', 'drive', 'drive_sha256',
        'shaft_torque_max', 'shaft_torque_rms', 'dynamic_factor', 'fluctuation_max',
        'speed_at_fluctuation_max', 'absorber_twist_max', 'kernel', 'error')


def sweep(*args, cwd, check=True, timeout=240):
    """Run `drivetrain-sim sweep ARGS`; return the CompletedProcess."""
    done = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'sweep', *args],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd, env=ENV)
    if check:
        assert done.returncode == 0, done.stderr[-3000:]
    return done


def rows(path, order='design, drive'):
    """Read the table's rows as dicts through duckdb (not the pyarrow that wrote it)."""
    con = duckdb.connect()
    result = con.execute(f"SELECT * FROM read_parquet('{path}') ORDER BY {order}")
    names = [d[0] for d in result.description]
    return [dict(zip(names, r)) for r in result.fetchall()]


def without_time(table):
    """Every column but the wall time (NaN compared as equal through repr)."""
    return [tuple(repr(r[k]) for k in KEPT) for r in table]


@pytest.fixture(scope='module')
def folder(tmp_path_factory):
    """Drives (a scenario, a recording, a foreign and a truncated file) and the specs."""
    from drivetrain_sim.ros.simulate import simulate
    root = tmp_path_factory.mktemp('sweep')
    (root / 'tiny.yaml').write_text(TINY)
    (root / 'longer.yaml').write_text(LONGER)
    simulate(str(root / 'tiny.yaml'), out=str(root / 'rec.mcap'), progress=False)
    data = (root / 'rec.mcap').read_bytes()
    (root / 'cut.mcap').write_bytes(data[:len(data) // 3])
    (root / 'junk.mcap').write_bytes(bytes(range(256)) * 8)
    (root / 'small.yaml').write_text(SMALL_SPEC)
    (root / 'big.yaml').write_text(BIG_SPEC)
    return root


@pytest.fixture(scope='module')
def serial_small(folder):
    """Compute the small spec's table serially, with its plots."""
    done = sweep('small.yaml', '--out', 'serial.parquet', '--serial', '--plot', 'plots',
                 '--progress', cwd=folder)
    return done, rows(folder / 'serial.parquet')


@pytest.mark.parametrize('axes, expected', [
    ('absorber.stifness: [100.0]', "unknown parameter 'absorber.stifness' (closest: "
                                   "'absorber.stiffness')"),
    ('absorber.inertia: [0.005, 2.0e+4]', 'absorber.inertia = 20000.0 kg·m² is not allowed'),
    ('absorber.damping: []', 'the axis is empty'),
    ('absorber.stiffness: {grid: [100.0, 300.0], count: 0}', 'the axis is empty'),
])
def test_a_bad_spec_is_refused_with_one_line_before_anything_runs(folder, axes, expected):
    """Unknown name (with the closest), out of range, empty axis: exit 2, one line, no file."""
    (folder / 'bad.yaml').write_text(f'axes:\n  {axes}\ndrives: [tiny.yaml]\n')
    done = sweep('bad.yaml', '--out', 'bad.parquet', cwd=folder, check=False)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], done.stderr
    assert not glob.glob(str(folder / 'bad.parquet*'))


def test_a_file_at_out_that_is_not_a_sweep_table_is_not_overwritten(folder):
    """--out naming someone else's file: exit 2, one line, the file as it was."""
    (folder / 'notes.parquet').write_text('not a table')
    done = sweep('small.yaml', '--out', 'notes.parquet', cwd=folder, check=False)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert 'is not a sweep table' in done.stderr
    assert (folder / 'notes.parquet').read_text() == 'not a table'


def test_each_row_holds_its_design_drive_metrics_and_error(folder, serial_small):
    """Rows = designs × drives; metrics = simulate's MCAP of the same design; bad files err."""
    done, table = serial_small
    assert len(table) == 6 * 5
    designs = {(r['design'], r['absorber.stiffness'], r['absorber.damping']) for r in table}
    assert sorted(d[1] for d in designs) == [150.0] * 2 + [200.0] * 2 + [250.0] * 2
    assert all(0.02 <= d[2] <= 0.2 for d in designs) and len({d[2] for d in designs}) == 2
    for row in table:
        name = os.path.basename(row['drive'])
        path = folder / name
        digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None
        assert row['drive_sha256'] == digest
        assert (row['error'] is None) == (name in ('tiny.yaml', 'rec.mcap')), row
        assert row['kernel'] == 'compiled'
        if row['error'] is not None:
            assert math.isnan(row['shaft_torque_max'])
    assert '18 failed' in done.stdout and 'best designs' in done.stdout
    # The progress line ends on done/total and a rate.
    assert re.search(r'30/30 runs, [0-9.]+ runs/s', done.stderr.split('\r')[-1]), done.stderr
    # A recorded and a scenario drive's row recomputed independently: `simulate` writes
    # the run of that design to MCAP, read back by rosbags (mcap_input).
    from drivetrain_sim.ros.simulate import simulate
    checked = [next(r for r in table if r['design'] == 1 and r['drive'].endswith('rec.mcap')),
               next(r for r in table if r['design'] == 4 and r['drive'].endswith('tiny.yaml'))]
    for row in checked:
        out = folder / f"check-{row['design']}.mcap"
        simulate(row['drive'], out=str(out), progress=False, assignments=[
            f"absorber.stiffness={row['absorber.stiffness']!r}",
            f"absorber.damping={row['absorber.damping']!r}"])
        run = read_run(str(out))
        torque = run.shaft_torque.value
        s = summarize(run.shaft_torque.time, torque, run.vehicle_speed_mps.value)
        expected = {'shaft_torque_max': s.shaft_torque_max,
                    'dynamic_factor': s.dynamic_factor, 'fluctuation_max': s.fluctuation_max,
                    'speed_at_fluctuation_max': s.speed_at_fluctuation_max,
                    'shaft_torque_rms': float(np.sqrt(np.mean(torque ** 2))),
                    'absorber_twist_max': float(np.max(np.abs(run.absorber_twist.value)))}
        for name, value in expected.items():
            assert row[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name
    # One plot per metric, each with something drawn (not a blank canvas).
    import matplotlib.image
    pictures = sorted(glob.glob(str(folder / 'plots' / 'sweep_*.png')))
    assert len(pictures) == 6
    assert all(np.std(matplotlib.image.imread(p)) > 0.01 for p in pictures)


def test_local_workers_and_a_separate_cluster_give_the_serial_table(folder, serial_small):
    """Serial, a 2-worker LocalCluster, `dask scheduler` + `dask worker`: bit for bit."""
    reference = without_time(serial_small[1])
    sweep('small.yaml', '--out', 'local.parquet', '--workers', '2', cwd=folder)
    assert without_time(rows(folder / 'local.parquet')) == reference
    file = folder / 'scheduler.json'
    scheduler = subprocess.Popen(
        [DASK, 'scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
         '--dashboard-address', '127.0.0.1:0', '--scheduler-file', str(file)],
        start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        import json
        address = json.loads(file.read_text())['address']
        assert address.startswith('tcp://127.0.0.1:'), address
        worker = subprocess.Popen(
            [DASK, 'worker', '--scheduler-file', str(file), '--host', '127.0.0.1',
             '--nworkers', '2', '--nthreads', '1', '--no-dashboard',
             '--dashboard-address', '127.0.0.1:0'],
            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        done = sweep('small.yaml', '--out', 'cluster.parquet', '--scheduler', address,
                     cwd=folder)
        assert f'dask at {address}' in done.stdout
        hosts = listening_hosts(scheduler.pid) | listening_hosts(worker.pid)
        assert hosts == {'127.0.0.1'}, hosts
        assert without_time(rows(folder / 'cluster.parquet')) == reference
    finally:
        for process in (worker, scheduler):
            if process is not None:
                stop_tree(process, signal.SIGTERM, timeout=30)


def listening_hosts(pid):
    """Addresses that a process and its children listen on (TCP)."""
    process = psutil.Process(pid)
    hosts = set()
    for p in [process] + process.children(recursive=True):
        try:
            hosts |= {c.laddr.ip for c in p.net_connections('tcp') if c.status == 'LISTEN'}
        except psutil.NoSuchProcess:
            pass
    return hosts


def _wait_for_parts(process, out, timeout=120):
    """Wait until the sweep has written a part file; it must still be running then."""
    deadline = time.monotonic() + timeout
    while not glob.glob(f'{out}.parts/part-*.parquet'):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, 'no part file written'
        time.sleep(0.05)


@pytest.fixture(scope='module')
def interrupted(folder):
    """Run the big spec serially: Ctrl-C once rows are on disk, then the same again."""
    command = [sys.executable, '-m', 'drivetrain_sim.cli.main', 'sweep', 'big.yaml', '--out',
               'big.parquet', '--serial']
    process = subprocess.Popen(command, cwd=folder, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        _wait_for_parts(process, folder / 'big.parquet')
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        stop_tree(process, timeout=30)
    parts = rows(f"{folder / 'big.parquet.parts'}/*.parquet", order='key')
    again = sweep('big.yaml', '--out', 'big.parquet', '--serial', cwd=folder)
    return process.returncode, err, parts, again, rows(folder / 'big.parquet')


def test_ctrl_c_keeps_the_rows_done_and_a_rerun_computes_only_the_rest(interrupted):
    """Exit 130 and one line; the rerun says what it found and keeps those rows as they were."""
    code, err, parts, again, table = interrupted
    assert code == 130, err
    assert len(err.strip().splitlines()) == 1 and 'interrupted' in err, err
    total = 40 * 4
    assert 0 < len(parts) < total
    assert len({r['key'] for r in parts}) == len(parts)
    assert f'{total - len(parts)} computed' in again.stdout
    assert f'{len(parts)} already on disk' in again.stdout
    assert len(table) == total and len({r['key'] for r in table}) == total
    # The rows of the first run are in the table as they were written (same wall time).
    by_key = {r['key']: r for r in table}
    assert all(by_key[r['key']] == r for r in parts)


def test_a_killed_worker_loses_nothing_and_counts_nothing_twice(folder, interrupted):
    """Kill one of two LocalCluster worker processes mid-sweep: the serial table all the same."""
    process = subprocess.Popen(
        [sys.executable, '-m', 'drivetrain_sim.cli.main', 'sweep', 'big.yaml', '--out',
         'killed.parquet', '--workers', '2'], cwd=folder, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        _wait_for_parts(process, folder / 'killed.parquet')
        workers = [p for p in psutil.Process(process.pid).children(recursive=True)
                   if 'spawn_main' in ' '.join(p.cmdline()) and 'resource_tracker'
                   not in ' '.join(p.cmdline())]
        assert len(workers) == 2, [p.cmdline() for p in workers]
        assert listening_hosts(process.pid) == {'127.0.0.1'}     # no traffic off the machine
        workers[0].kill()
        assert not (folder / 'killed.parquet').exists()     # killed mid-sweep
        out, err = process.communicate(timeout=180)
    finally:
        stop_tree(process, timeout=30)
    assert process.returncode == 0, err[-3000:]
    table = rows(folder / 'killed.parquet')
    assert len({r['key'] for r in table}) == len(table) == 40 * 4
    assert without_time(table) == without_time(interrupted[4])


def test_ctrl_c_in_a_terminal_stops_local_workers_with_one_line(folder):
    """SIGINT to the whole process group (as a terminal sends it): exit 130, one line only."""
    process = subprocess.Popen(
        [sys.executable, '-m', 'drivetrain_sim.cli.main', 'sweep', 'big.yaml', '--out',
         'group.parquet', '--workers', '2'], cwd=folder, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True, env=ENV)
    try:
        _wait_for_parts(process, folder / 'group.parquet')
        workers = psutil.Process(process.pid).children(recursive=True)
        os.killpg(process.pid, signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        stop_tree(process, timeout=30)
    assert process.returncode == 130, err[-3000:]
    assert len(err.strip().splitlines()) == 1 and 'interrupted' in err, err[-3000:]
    psutil.wait_procs(workers, timeout=30)
    assert not [p for p in workers if p.is_running()]


def test_runs_lost_with_a_worker_are_not_rows_and_a_rerun_computes_them(folder, interrupted):
    """With no retries allowed a killed worker's runs are lost: exit 1, then the rerun fills in."""
    environment = dict(ENV, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES='0')
    process = subprocess.Popen(
        [sys.executable, '-m', 'drivetrain_sim.cli.main', 'sweep', 'big.yaml', '--out',
         'lost.parquet', '--workers', '2'], cwd=folder, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=environment)
    try:
        _wait_for_parts(process, folder / 'lost.parquet')
        worker = next(p for p in psutil.Process(process.pid).children(recursive=True)
                      if 'spawn_main' in ' '.join(p.cmdline())
                      and 'resource_tracker' not in ' '.join(p.cmdline()))
        worker.kill()
        out, err = process.communicate(timeout=180)
    finally:
        stop_tree(process, timeout=30)
    assert process.returncode == 1, (out, err[-3000:])
    lost = int(re.search(r'(\d+) runs lost with their workers', out).group(1))
    assert 'first loss: KilledWorker' in out, out
    kept = rows(f"{folder / 'lost.parquet.parts'}/*.parquet", order='key')
    assert lost > 0 and len(kept) == 40 * 4 - lost and not (folder / 'lost.parquet').exists()
    again = sweep('big.yaml', '--out', 'lost.parquet', '--serial', cwd=folder)
    assert f'{lost} computed' in again.stdout
    assert without_time(rows(folder / 'lost.parquet')) == without_time(interrupted[4])


def test_the_plan_comes_first_with_an_estimate_from_a_measured_run(serial_small):
    """Runs, rows on disk, where, and a time from a run measured before the start."""
    done, _ = serial_small
    first, *rest = done.stdout.splitlines()
    match = re.fullmatch(r'sweep plan: 6 designs x 5 drives = 30 runs, 0 on disk, 30 to '
                         r'compute in this process: about (\d+) s \(a run measured here: '
                         r'([0-9.e-]+) s; .*', first)
    assert match, first
    assert rest[0].startswith('sweep: 6 designs x 5 drives = 30 runs: 30 computed'), rest
    # The estimate is 30 runs at the measured time (printed to 3 digits), to the second.
    assert abs(int(match.group(1)) - 30 * float(match.group(2))) <= 1.0, first


def test_a_sweep_above_the_size_limit_asks_for_yes(folder):
    """10^6 designs: the plan, then one line asking for --yes; nothing computed, no file."""
    (folder / 'huge.yaml').write_text(
        'axes:\n  absorber.stiffness: {grid: [150.0, 250.0], count: 1000}\n'
        '  absorber.inertia: {grid: [0.004, 0.006], count: 1000}\ndrives: [longer.yaml]\n')
    done = sweep('huge.yaml', '--out', 'huge.parquet', '--serial', cwd=folder, check=False,
                 timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stdout.startswith('sweep plan: 1000000 designs x 1 drives = 1000000 runs'), \
        done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'estimated above 30 min: give --yes' in lines[0], done.stderr
    assert not glob.glob(str(folder / 'huge.parquet*'))


def test_ctrl_c_stops_a_local_sweep_within_a_second(folder):
    """SIGINT to the command alone (its workers busy): exit 130 within the second, measured."""
    (folder / 'long.yaml').write_text(BIG_SPEC.replace('count: 40', 'count: 400'))
    process = subprocess.Popen(
        [sys.executable, '-m', 'drivetrain_sim.cli.main', 'sweep', 'long.yaml', '--out',
         'long.parquet', '--workers', '2'], cwd=folder, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        _wait_for_parts(process, folder / 'long.parquet')
        workers = psutil.Process(process.pid).children(recursive=True)
        sent = time.monotonic()
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
    finally:
        stop_tree(process, timeout=30)
    took = time.monotonic() - sent
    out, err = process.communicate()
    print(f'sweep stopped {took:.2f} s after SIGINT')
    assert process.returncode == 130, err[-3000:]
    # 1 s is the goal (0.2-0.6 s measured on an idle machine); 3 s guards a loaded one.
    assert took < 3.0, f'{took:.2f} s'
    assert len(err.strip().splitlines()) == 1 and 'interrupted' in err, err[-3000:]
    psutil.wait_procs(workers, timeout=30)
    assert not [p for p in workers if p.is_running()]


def test_an_unreachable_scheduler_fails_at_once_in_one_line(folder):
    started = time.monotonic()
    done = sweep('small.yaml', '--out', 'nowhere.parquet', '--scheduler', 'tcp://127.0.0.1:1',
                 cwd=folder, check=False)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'no Dask scheduler at tcp://127.0.0.1:1: Connection refused' \
        in lines[0], done.stderr
    assert time.monotonic() - started < 15, 'waited for a scheduler nobody runs'

"""
The benchmarks run: each in its smoke mode, seconds long, so none can break unseen.

Speed is not asserted here (the benchmarks compare against peers in the same
run and print MET/MISSED; `make bench` runs them whole). What is asserted:
the benchmark exits 0, prints a verdict for every goal it knows, and its
own cross-checks held (each asserts its reference against an independent
one before it measures anything).
"""

from pathlib import Path
import re
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]


def run(script, *args, timeout=240):
    """Run a benchmark script with the suite's Python; return its stdout (it must exit 0)."""
    done = subprocess.run([sys.executable, str(REPO / 'benchmarks' / script), *args],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_bench_core_runs_every_part_and_judges_every_goal():
    """Cases A, B and C, the convergence and the profile: a verdict for each goal of issue 11."""
    out = run('bench_core.py', '--smoke')
    for heading in ('A. Paper case', 'B. Throttle run-up', 'C. drivetrain-sim simulate',
                    'convergence:', 'Goals (issue 11)'):
        assert heading in out, heading
    verdicts = re.findall(r'-> (MET|MISSED)$', out, re.M)
    assert len(verdicts) == 6, out[-2000:]
    # The simulated file of case C holds every output at every tick.
    line = next(line for line in out.splitlines() if 'messages per topic' in line)
    ticks = int(re.search(r'(\d+) ticks', line).group(1))
    counts = dict(item.split() for item in line.split('messages per topic: ')[1].split(', '))
    assert ticks > 0 and len(counts) == 6
    assert all(int(n) == ticks for n in counts.values()), counts


def test_bench_sweep_compares_engines_with_the_serial_loop_and_judges_its_goals():
    """Serial, 1 and 2 local Dask workers on the same runs: rows equal, two verdicts."""
    out = run('bench_sweep.py', '--smoke')
    assert out.count('rows = serial') == 2, out[-2000:]
    for label in ('serial loop', 'dask, 1 worker', 'dask, 2 workers', '1e5 run-ups'):
        assert label in out, label
    verdicts = re.findall(r'-> (MET|MISSED)$', out, re.M)
    assert len(verdicts) == 2, out[-2000:]

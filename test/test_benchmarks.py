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


def test_bench_node_smoke_judges_the_test_rig_goals():
    """bench_node --smoke: part 5's baseline and flood, each goal of issue 12 judged."""
    out = run('bench_node.py', '--smoke')
    assert '5  Test rig (issue 12)' in out
    verdicts = re.findall(r'^  5: .* -> (MET|MISSED)$', out, re.M)
    assert len(verdicts) == 3, out[-2000:]
    rows = {line.split()[0] for line in out.splitlines() if line.startswith('   ')}
    assert {'baseline', 'flood'} <= rows, out[-2000:]

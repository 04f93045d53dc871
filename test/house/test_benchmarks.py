"""
The benchmarks run: each in its smoke mode, seconds long, so none can break unseen.

Speed is not asserted here (the benchmarks compare against peers in the same
run and print MET/MISSED; `make bench` runs them whole). What is asserted:
the benchmark exits 0, prints a verdict for every goal it knows, and its
own cross-checks held (each asserts its reference against an independent
one before it measures anything).
"""

import json
from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / 'benchmarks'))
import report  # noqa: E402 (benchmarks/report.py)


def run(script, *args, timeout=240):
    """Run a benchmark script with the suite's Python; return its stdout (it must exit 0)."""
    done = subprocess.run([sys.executable, str(REPO / 'benchmarks' / script), *args],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def smoke(script, tmp_path):
    """Run a benchmark's smoke mode; check its printed verdicts against its JSON; return both."""
    out = run(script, '--smoke', '--results', str(tmp_path))
    doc = json.loads((tmp_path / f'{Path(script).stem}.json').read_text(encoding='utf-8'))
    assert doc['benchmark'] == Path(script).stem and doc['mode'] == 'smoke'
    assert doc['machine']['cpus'] >= 1 and doc['commit']
    printed = [line for line in out.splitlines() if re.search(r' -> (MET|MISSED)$', line)]
    assert len(printed) == len(doc['goals']), out[-2000:]
    for line, goal in zip(printed, doc['goals']):
        assert line.startswith(f'  {goal["goal"]}: ') and line.endswith(goal['verdict']), line
    assert not list((REPO / 'benchmarks' / 'results').glob('*.smoke*'))
    return out, doc


#: Every benchmark this file runs in its smoke mode: the three of the parametrized test,
#: and bench_core, bench_sweep and bench_node, whose tests also check their parts.
SMOKED = ('bench_tuning.py', 'bench_recorder.py', 'bench_visualization.py',
          'bench_core.py', 'bench_sweep.py', 'bench_node.py', 'bench_fmu.py')


def test_every_benchmark_has_a_smoke_run_here_and_a_place_in_make_bench():
    """A benchmarks/bench_*.py that no test runs (or `make bench` leaves out) would rot."""
    scripts = sorted(p.name for p in (REPO / 'benchmarks').glob('bench_*.py'))
    assert scripts == sorted(SMOKED)
    source = Path(__file__).read_text(encoding='utf-8')
    for script in SMOKED:
        assert f"smoke('{script}'" in source or f"('{script}', " in source, script
    listed = re.search(r'^BENCHMARKS := (.*)$', (REPO / 'Makefile').read_text(encoding='utf-8'),
                       re.M).group(1).split()
    assert sorted(f'{name}.py' for name in listed) == scripts


@pytest.mark.parametrize('script, goals', [('bench_tuning.py', 2), ('bench_recorder.py', 3),
                                           ('bench_visualization.py', 3), ('bench_fmu.py', 2)])
def test_bench_smoke_prints_and_records_every_goal(script, goals, tmp_path):
    """Each benchmark's smoke run judges its goals and writes them, verdict for verdict."""
    _, doc = smoke(script, tmp_path)
    assert len(doc['goals']) == goals


def test_performance_doc_table_is_generated_from_the_committed_results():
    """docs/performance.md's table is what benchmarks/report.py makes of benchmarks/results/."""
    docs = report.load()
    assert {d['benchmark'] for d in docs} >= {'bench_core', 'bench_recorder',
                                              'bench_visualization', 'bench_tuning'}
    assert all(d['mode'] == 'full' for d in docs), [(d['benchmark'], d['mode']) for d in docs]
    text = report.DOC.read_text(encoding='utf-8')
    assert report.updated(text, report.render(docs)) == text, 'run benchmarks/report.py'
    for d in docs:              # every goal's verdict is in the document's table
        for g in d['goals']:
            assert f'| {report.cell(g["goal"])} | {report.cell(g["measured"])} |' in text


def test_bench_core_runs_every_part_and_judges_every_goal(tmp_path):
    """Cases A to H, the convergence and the profile: a verdict for each goal."""
    out, doc = smoke('bench_core.py', tmp_path)
    assert len(doc['goals']) == 19
    for heading in ('A. Paper case', 'B. Throttle run-up', 'C. drivetrain-sim simulate',
                    'D. The described rear-wheel-drive car',
                    "E. Case D's car with a centrifugal pendulum absorber",
                    'F. A clutch launch through backlash',
                    "G. Case F's car with a pendulum absorber",
                    "H. A node's 1-ms cycle of the launch cars", 'convergence:',
                    'Goals (speed and accuracy)'):
        assert heading in out, heading
    # The simulated file of case C holds every output at every tick.
    line = next(line for line in out.splitlines() if 'messages per topic' in line)
    ticks = int(re.search(r'(\d+) ticks', line).group(1))
    counts = dict(item.split() for item in line.split('messages per topic: ')[1].split(', '))
    assert ticks > 0 and len(counts) == 7      # the five outputs, drivetrain/state, the input
    assert all(int(n) == ticks for n in counts.values()), counts


def test_bench_sweep_compares_engines_with_the_serial_loop_and_judges_its_goals(tmp_path):
    """Serial, 1 and 2 local Dask workers on the same runs: rows equal, two verdicts."""
    out, doc = smoke('bench_sweep.py', tmp_path)
    assert out.count('rows = serial') == 2, out[-2000:]
    for label in ('serial loop', 'dask, 1 worker', 'dask, 2 workers', '1e5 run-ups'):
        assert label in out, label
    verdicts = re.findall(r'-> (MET|MISSED)$', out, re.M)
    assert len(verdicts) == 2, out[-2000:]


def test_bench_node_smoke_judges_the_test_rig_goals(tmp_path):
    """
    bench_node --smoke: part 5's baseline, flood and calls, part 6's launch and pendulum car.

    It reads the node's /diagnostics as ros.diagnostics names them: a renamed status
    or value it needs fails here, not in a benchmark nobody runs.
    """
    out, doc = smoke('bench_node.py', tmp_path)
    assert '5  Test rig:' in out
    verdicts = re.findall(r'^  5: .* -> (MET|MISSED)$', out, re.M)
    assert len(verdicts) == 4, out[-2000:]
    rows = {line.split()[0] for line in out.splitlines() if line.startswith('   ')}
    assert {'baseline', 'flood', 'realtime', 'fast'} <= rows, out[-2000:]
    # Part 6's cars with a clutch, lash or a pendulum, each judged in both modes.
    verdicts = re.findall(r'^  6 (launch|pendulum) car (realtime|fast) .* -> (MET|MISSED)$',
                          out, re.M)
    assert len(verdicts) == 4, out[-2000:]


def test_soak_passes_a_short_pass_and_holds_every_cycle_in_its_files():
    """tools/soak.py (`make soak`) over 80 simulated s in fast mode and 3 s in real time."""
    done = subprocess.run([sys.executable, str(REPO / 'tools' / 'soak.py'),
                           '--fast-seconds', '80', '--realtime-seconds', '3', '--warmup', '1',
                           '--rss-interval', '0.5'],
                          capture_output=True, text=True, timeout=240, cwd=REPO)
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    rows = {line[:32].strip(): line[32:].split() for line in done.stdout.splitlines()}
    assert rows['joint_states in file (rosbags)'] == rows['expected (1 per ms)'] \
        == ['80000', '3000'], done.stdout[-2000:]
    assert rows['stamp gaps'] == ['0', '0'] and rows['verdict'] == ['pass', 'pass']
    assert done.stdout.rstrip().endswith('soak: pass')

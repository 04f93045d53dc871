"""
Benchmark: 10 000 candidate absorbers (Cn, Jn) over 500 frequencies, vectorised vs a loop.

Usage: .venv/bin/python benchmarks/bench_tuning.py [--candidates N] [--frequencies F]
[--repeat R] [--smoke] [--results DIR]

Three ways to get the worst shaft torque of every candidate over the band:

- worst_over_band: the closed form evaluated in blocks, reduced on the fly
  (what `drivetrain-sim tune` uses);
- shaft_torque_matrix: the same closed form, keeping the full (N, F) matrix;
- the loop: analysis.forced_response (a batched 3×3 solve over the
  frequencies) once per candidate, with a fresh Drivetrain each.

All three run on the same candidates in the same process; the script checks
that they agree (relative 1e-9) and prints the wall times and the ratios.
Goals: the 10 000 x 500 band under 1 s, and at least 10x the loop.
"""

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import _results  # noqa: E402 (benchmarks/, the script's own folder)
from drivetrain_sim.core.analysis import forced_response  # noqa: E402
from drivetrain_sim.sizing.frequency_response import shaft_damping_for_ratio, \
    shaft_torque_matrix, worst_over_band  # noqa: E402
from drivetrain_sim.core.model import Drivetrain  # noqa: E402
from drivetrain_sim.cli._progress import Progress  # noqa: E402

GOAL_SECONDS = 1.0      # worst_over_band, 10 000 candidates x 500 frequencies
GOAL_RATIO = 10.0       # the loop's time / worst_over_band's


def _timed(function, repeat):
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return result, times


def main(argv=None):
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--candidates', type=int, default=10_000)
    parser.add_argument('--frequencies', type=int, default=500)
    parser.add_argument('--repeat', type=int, default=5,
                        help='repeats of each vectorised timing (the loop runs once)')
    _results.add_arguments(parser)
    args = parser.parse_args(argv)
    if args.smoke:
        args.candidates, args.frequencies, args.repeat = 300, 50, 1
    full = (args.candidates, args.frequencies) == (10_000, 500)
    results = _results.Results('bench_tuning', _results.mode(args, full))
    base = Drivetrain()
    params = base.with_changes(shaft_damping=shaft_damping_for_ratio(base, 0.02))
    rng = np.random.default_rng(1)
    n = args.candidates
    cn = rng.uniform(50.0, 800.0, n)
    jn = rng.uniform(1e-3, 2e-2, n)
    dn = np.full(n, 0.3)
    omega = np.geomspace(98.0, 394.0, args.frequencies)

    worst, t_worst = _timed(lambda: worst_over_band(params, omega, cn, jn, dn), args.repeat)
    matrix, t_matrix = _timed(lambda: shaft_torque_matrix(params, omega, cn, jn, dn),
                              args.repeat)
    loop = np.empty(n)
    start = time.perf_counter()
    with Progress(n, 'loop over candidates') as bar:
        for k in range(n):
            chain = params.with_changes(absorber_stiffness=cn[k], absorber_inertia=jn[k],
                                        absorber_damping=dn[k])
            loop[k] = np.abs(forced_response(chain, omega, 1.0).shaft_torque).max()
            if k % 200 == 0:
                bar.update(k + 1)
        bar.update(n)
    t_loop = time.perf_counter() - start

    np.testing.assert_allclose(worst.shaft_torque, loop, rtol=1e-9)
    np.testing.assert_allclose(np.abs(matrix).max(axis=1), loop, rtol=1e-9)
    print(f'{n} candidates x {omega.size} frequencies = {n * omega.size:,} complex responses '
          f'(numpy {np.__version__}, {os.cpu_count()} CPUs)')
    print('%-44s %10s %10s %10s' % ('method', 'best s', 'median s', 'loop/this'))
    for name, times in (('worst_over_band (vectorised, reduced)', t_worst),
                        ('shaft_torque_matrix (vectorised, full N x F)', t_matrix),
                        ('loop: analysis.forced_response per candidate', [t_loop])):
        best = min(times)
        print('%-44s %10.4f %10.4f %10.1f' % (name, best, statistics.median(times),
                                              t_loop / best))
    print('results agree to 1e-9 relative (worst |shaft torque| per candidate)')
    best, ratio = min(t_worst), t_loop / min(t_worst)
    print('Goals:')
    for what, measured, target, ok in (
            (f'worst_over_band, {n} candidates x {omega.size} frequencies', f'{best:.3f} s',
             f'< {GOAL_SECONDS:g} s', best < GOAL_SECONDS),
            ('worst_over_band against the loop over candidates', f'{ratio:.1f}x faster',
             f'>= {GOAL_RATIO:g}x', ratio >= GOAL_RATIO)):
        print(f'  {what}: {measured} ({target}) -> ' + results.goal(what, ok, measured, target))
    _results.save(results, args)
    return 0


if __name__ == '__main__':
    sys.exit(main())

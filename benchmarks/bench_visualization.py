"""
Benchmark: what live rerun logging costs the real-time loop, batched vs per-sample.

Usage: .venv/bin/python benchmarks/bench_visualization.py [--samples N] [--seconds S]
[--smoke] [--results DIR]

All in one run, on the same simulated order-2 run-up (13 series a sample,
as the node logs them), every sink a file in a temporary directory:

1. LiveLogger.add() in the caller, save mode, its background thread sending
   (per-call cost: mean, p50, p99, max);
2. the SDK cost per sample of log_batch (one send_columns per quantity for
   100 samples, what the background thread does) against the peer: one
   rr.set_time plus one rr.log(rr.Scalars) per quantity per sample;
3. a loop sleeping to absolute 1-ms deadlines for S seconds, bare and with
   a LiveLogger.add() a cycle: period p50/p99/max and late cycles (> 2 ms).

Goals: add() costs the caller under 5 µs a sample on average; the batched
send is at least 10x cheaper a sample than the per-sample peer; the paced
loop with a logger is late (> 2 ms) no more often than 1 % of its cycles
beyond the bare loop's.
"""

import argparse
import os
import sys
import tempfile
import time

import numpy as np
import rerun as rr

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import _results  # noqa: E402 (benchmarks/, the script's own folder)
from drivetrain_sim.viz import live as viz  # noqa: E402
from drivetrain_sim.core.model import Drivetrain  # noqa: E402

GOAL_ADD = 5e-6         # s, LiveLogger.add() in the caller, mean
GOAL_BATCH = 10.0       # per-sample peer / batched, SDK cost a sample
GOAL_LATE = 0.01        # share of late cycles a logger may add to the bare loop's
from drivetrain_sim.core.simulator import ConstantTorque, Simulator  # noqa: E402

KEYS = ('shaft_torque', 'absorber_torque', 'engine_torque', 'engine_angle', 'vehicle_angle',
        'absorber_angle', 'engine_speed', 'vehicle_speed', 'absorber_speed')


def simulate(samples):
    """Return Outputs of an order-2 run-up, 1 kHz, `samples` long."""
    params = Drivetrain().with_changes(excitation_order=2.0, shaft_damping=0.35,
                                       absorber_damping=0.05)
    inertia = params.engine_inertia + params.vehicle_inertia + params.absorber_inertia
    sim = Simulator(params, 5e-4, ConstantTorque(200.0 - 20.0 * inertia))
    sim.steady_start(60.0)
    return sim.run(2 * samples, 2)


def rows(out):
    """Return the per-sample dicts the node would hand to add()."""
    return [{key: float(getattr(out, key)[k]) for key in KEYS} | {'throttle': 0.5,
            'vehicle_speed_mps': float(out.vehicle_speed[k]) * 0.075,
            'torque_input': 200.0} for k in range(out.time.size)]


def bench_add(out, samples, folder):
    """Time add() per call with the background thread sending to a file."""
    logger = viz.LiveLogger('save', path=os.path.join(folder, 'live.rrd'))
    costs = np.empty(len(samples))
    clock = time.perf_counter
    for k, sample in enumerate(samples):
        begin = clock()
        logger.add(float(out.time[k]), sample)
        costs[k] = clock() - begin
        if k % 100 == 99:
            time.sleep(0.0005)     # let the sender run, as a paced loop would
    status = logger.close()
    return costs, status


def bench_batched(out, folder, batch=100):
    """Time log_batch over 100-sample batches; return seconds per sample."""
    rec = rr.RecordingStream(viz.APPLICATION_ID)
    rec.save(os.path.join(folder, 'batched.rrd'))
    arrays = {key: getattr(out, key) for key in KEYS}
    arrays['throttle'] = np.full(out.time.size, 0.5)
    arrays['vehicle_speed_mps'] = out.vehicle_speed * 0.075
    arrays['torque_input'] = np.full(out.time.size, 200.0)
    begin = time.perf_counter()
    for start in range(0, out.time.size, batch):
        part = slice(start, start + batch)
        viz.log_batch(rec, out.time[part], {k: v[part] for k, v in arrays.items()})
    rec.flush(timeout_sec=60)
    elapsed = time.perf_counter() - begin
    rec.disconnect()
    return elapsed / out.time.size


def bench_per_sample(out, samples, folder, count):
    """Time the peer: set_time + one rr.log(rr.Scalars) per quantity per sample."""
    rec = rr.RecordingStream(viz.APPLICATION_ID)
    rec.save(os.path.join(folder, 'per_sample.rrd'))
    paths = {spec.key: (spec.path, spec.scale) for spec in viz.SERIES}
    begin = time.perf_counter()
    for k in range(count):
        rec.set_time(viz.SIM_TIME, duration=float(out.time[k]))
        sample = samples[k]
        for key, value in sample.items():
            path, scale = paths[key]
            rec.log(path, rr.Scalars(value * scale))
        rec.log('absorber/twist',
                rr.Scalars(sample['absorber_angle'] - sample['engine_angle']))
    rec.flush(timeout_sec=60)
    elapsed = time.perf_counter() - begin
    rec.disconnect()
    return elapsed / count


def paced_loop(seconds, logger=None, sample=None):
    """Sleep to absolute 1-ms deadlines; return the periods (s), adding a sample a cycle."""
    period = 1e-3
    count = int(seconds / period)
    stamps = np.empty(count)
    start = time.perf_counter()
    for k in range(count):
        deadline = start + (k + 1) * period
        delay = deadline - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        stamps[k] = time.perf_counter()
        if logger is not None:
            logger.add(k * period, sample)
    return np.diff(stamps)


def stats(values):
    """Return mean, p50, p99, max in µs."""
    v = np.asarray(values) * 1e6
    return v.mean(), np.percentile(v, 50), np.percentile(v, 99), v.max()


def main(argv=None):
    """Run the three measurements and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--samples', type=int, default=20000)
    parser.add_argument('--seconds', type=float, default=8.0)
    parser.add_argument('--peer-samples', type=int, default=3000)
    _results.add_arguments(parser)
    args = parser.parse_args(argv)
    full = (args.samples, args.seconds, args.peer_samples) == (20000, 8.0, 3000)
    if args.smoke:
        args.samples, args.seconds, args.peer_samples = 1000, 0.5, 200
    results = _results.Results('bench_visualization', _results.mode(args, full))
    out = simulate(args.samples)
    samples = rows(out)
    with tempfile.TemporaryDirectory() as folder:
        costs, status = bench_add(out, samples, folder)
        batched = bench_batched(out, folder)
        peer = bench_per_sample(out, samples, folder, min(args.peer_samples, len(samples)))
        loops = []
        for repeat in range(2):     # interleaved: the VM's own noise drifts
            loops.append((f'bare ({repeat + 1})', paced_loop(args.seconds), None))
            logger = viz.LiveLogger('save', path=os.path.join(folder, f'paced{repeat}.rrd'))
            periods = paced_loop(args.seconds, logger, samples[0])
            loops.append((f'with LiveLogger.add() a cycle, save ({repeat + 1})', periods,
                          logger.close()))
    series = len(viz.SERIES)
    print(f'rerun-sdk {rr.__version__}; {series} series a sample; '
          f'{len(samples)} samples (add, batched), {min(args.peer_samples, len(samples))} '
          '(per-sample peer)\n')
    print('| measurement | mean µs | p50 µs | p99 µs | max µs |')
    print('|---|---|---|---|---|')
    mean, p50, p99, peak = stats(costs)
    print(f'| LiveLogger.add() in the caller | {mean:.2f} | {p50:.2f} | {p99:.2f} | '
          f'{peak:.0f} |')
    print(f'| background sender, per sample (send_seconds / samples) | '
          f'{status["send_seconds"] / status["samples_sent"] * 1e6:.2f} | | | |')
    paced = [entry[2] for entry in loops if entry[2] is not None]
    for label, key in (('wall', 'send_seconds'), ('CPU', 'send_cpu_seconds')):
        per_batch = np.mean([p[key] / p['batches'] * 1e3 for p in paced])
        per_sample = np.mean([p[key] / p['samples_sent'] * 1e6 for p in paced])
        print(f'| background sender in the 1-kHz loop, {label}: ms per batch | '
              f'{per_batch:.2f} | | | |')
        print(f'| background sender in the 1-kHz loop, {label}: µs per sample | '
              f'{per_sample:.1f} | | | |')
    print('\n| SDK cost per sample (file sink) | µs | ratio |')
    print('|---|---|---|')
    print(f'| log_batch: send_columns per quantity, 100-sample batches | {batched * 1e6:.2f} '
          '| 1 |')
    print(f'| peer: set_time + rr.log(rr.Scalars) per quantity per sample | {peer * 1e6:.1f} '
          f'| {peer / batched:.0f}× |')
    print(f'| add() in the caller vs the peer in the caller | {costs.mean() * 1e6:.2f} vs '
          f'{peer * 1e6:.1f} | {peer / costs.mean():.0f}× |')
    print(f'\n1-kHz loop for {args.seconds:g} s (periods):\n')
    print('| loop | p50 ms | p99 ms | max ms | late (> 2 ms) |')
    print('|---|---|---|---|---|')
    for name, periods, _ in loops:
        print(f'| {name} | {np.percentile(periods, 50) * 1e3:.3f} | '
              f'{np.percentile(periods, 99) * 1e3:.3f} | {periods.max() * 1e3:.2f} | '
              f'{int(np.sum(periods > 2e-3))} |')
    print(f'\nlogger status: sent {status["samples_sent"]}/{status["samples_added"]} '
          f'in {status["batches"]} batches, errors {status["errors"]}; paced runs sent '
          + ', '.join(f'{p["samples_sent"]}/{p["samples_added"]} in {p["batches"]} batches '
                      f'(errors {p["errors"]})' for p in paced))
    late = {name: float(np.mean(periods > 2e-3)) for name, periods, _ in loops}
    bare = max(v for k, v in late.items() if k.startswith('bare'))
    logged = max(v for k, v in late.items() if not k.startswith('bare'))
    print('\nGoals:')
    for what, measured, target, ok in (
            ('LiveLogger.add() in the caller, mean a sample', f'{costs.mean() * 1e6:.2f} µs',
             '< 5 µs', costs.mean() < GOAL_ADD),
            ('batched send against the per-sample peer, SDK cost a sample',
             f'{peer / batched:.0f}x cheaper', f'>= {GOAL_BATCH:g}x',
             peer / batched >= GOAL_BATCH),
            ('1-kHz loop with a logger, share of late cycles (> 2 ms) beyond the bare loop\'s',
             f'{logged * 100:.2f} % vs {bare * 100:.2f} %', f'<= +{GOAL_LATE * 100:g} %',
             logged - bare <= GOAL_LATE)):
        print(f'  {what}: {measured} ({target}) -> ' + results.goal(what, ok, measured, target))
    _results.save(results, args)


if __name__ == '__main__':
    main()

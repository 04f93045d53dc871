#!/usr/bin/env python3
"""
Start and stop drivetrain_node many times; report how long each stop took.

Usage (from the checkout, with the venv's Python)::

    .venv/bin/python tools/stop_cycles.py                     # 300 cycles
    .venv/bin/python tools/stop_cycles.py --cycles 200 --load 2 --record

Each cycle starts a `drivetrain_node` process (the built-in car, realtime
mode, in its own namespace; --record: recording to MCAP in a temporary
directory, --mode: another timing mode), waits until its start is over (the
line saying its loop is running, or --run seconds after the start line),
lets it run --run s (0.3), sends it SIGINT (or SIGTERM with --signal term)
and measures the wall time from the signal to the process's end. A stop
over --limit s (1.0) is late; one still running after --kill-after s (30)
is killed and counted as hung (its last stderr lines are printed). --load N
runs N busy processes beside it (a spinning Python loop each), as a loaded
rig does.

It prints the worst, p99 and median stop times, the count of late and hung
stops and of exits other than 0, and ends with 'stop_cycles: pass' (exit 0)
when every stop was within the limit and every exit 0, 'stop_cycles: FAIL'
(exit 1) otherwise. DDS stays on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST is forced; ROS_DOMAIN_ID is
--domain-id, else $ROS_DOMAIN_ID, else 1 + pid % 100).
"""

import argparse
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

NODE = Path(sys.executable).parent / 'drivetrain_node'
#: A line the node logs once its loop has started (every mode logs its mode first).
STARTED = ' mode, step '


def parse_args(argv=None):
    """Return the command-line options."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--cycles', type=int, default=300, help='start/stop cycles (300)')
    parser.add_argument('--run', type=float, default=0.3,
                        help='seconds each node runs after its start (0.3)')
    parser.add_argument('--limit', type=float, default=1.0,
                        help='a stop longer than this is late, s (1.0)')
    parser.add_argument('--kill-after', type=float, default=30.0,
                        help='a stop longer than this is hung: the node is killed, s (30)')
    parser.add_argument('--signal', choices=('int', 'term'), default='int',
                        help='the signal that stops it (int)')
    parser.add_argument('--mode', choices=('realtime', 'fast', 'external'), default='realtime',
                        help='timing.mode of the node (realtime)')
    parser.add_argument('--record', action='store_true', help='record each run to MCAP')
    parser.add_argument('--load', type=int, default=0,
                        help='busy processes running beside the node (0)')
    parser.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID to use')
    args = parser.parse_args(argv)
    if args.cycles < 1 or args.run < 0 or args.limit <= 0 or args.kill_after <= args.limit:
        parser.error('--cycles must be >= 1, --run >= 0, 0 < --limit < --kill-after')
    return args


def environment(domain_id):
    """The nodes' environment: DDS on loopback, this venv's ament index."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id if domain_id is not None else
                               env.get('ROS_DOMAIN_ID') or 1 + os.getpid() % 100)
    env.setdefault('AMENT_PREFIX_PATH', str(Path(sys.executable).parents[1]))
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    return env


def busy(count):
    """Start `count` processes that spin a core each; return them."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(count)]


def one_cycle(k, args, env, directory):
    """Start, run and stop one node; return (stop seconds or None if hung, exit code, tail)."""
    params = [f'timing.mode:={args.mode}']
    if args.record:
        params += ['recording.enabled:=true',
                   f'recording.path:={os.path.join(directory, f"run{k}.mcap")}']
    cmd = [str(NODE), '--ros-args', '-r', f'__ns:=/stop_cycles_{os.getpid()}_{k}']
    for param in params:
        cmd += ['-p', param]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env)
    lines, started = [], threading.Event()

    def read():
        for line in proc.stderr:
            lines.append(line.rstrip('\n'))
            if STARTED in line:
                started.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    started.wait(30.0)
    time.sleep(args.run)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT if args.signal == 'int' else signal.SIGTERM)
    try:
        proc.wait(timeout=args.kill_after)
        took = time.monotonic() - sent
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        took = None
    reader.join(5.0)
    return took, proc.returncode, lines[-5:]


def percentile(values, q):
    """Return the q-quantile (0..1) of values by the nearest rank."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q * (len(ordered) - 1))))]


def main(argv=None):
    """Run the cycles; print the summary; return 0 if every stop was in time and clean."""
    args = parse_args(argv)
    env = environment(args.domain_id)
    directory = tempfile.mkdtemp(prefix='stop_cycles-')
    load = busy(args.load)
    times, late, hung, failed = [], 0, 0, 0
    try:
        for k in range(args.cycles):
            took, code, tail = one_cycle(k, args, env, directory)
            if took is None:
                hung += 1
                print(f'cycle {k}: hung (killed after {args.kill_after:g} s); its last lines:')
                print('\n'.join('    ' + line for line in tail))
                continue
            times.append(took)
            if took > args.limit:
                late += 1
                print(f'cycle {k}: stop took {took:.3f} s')
            if code != 0:
                failed += 1
                print(f'cycle {k}: exit {code}; its last lines:')
                print('\n'.join('    ' + line for line in tail))
            if args.record:
                for name in os.listdir(directory):
                    os.unlink(os.path.join(directory, name))
    finally:
        for proc in load:
            proc.kill()
            proc.wait()
        shutil.rmtree(directory, ignore_errors=True)
    print(f'{args.cycles} start/stop cycles ({args.mode}, SIG{args.signal.upper()}, '
          f'load {args.load}{", recording" if args.record else ""}): stop worst '
          f'{max(times, default=float("nan")):.3f} s, p99 '
          f'{percentile(times, 0.99) if times else float("nan"):.3f} s, median '
          f'{percentile(times, 0.5) if times else float("nan"):.3f} s; '
          f'late (> {args.limit:g} s) {late}, hung {hung}, exits other than 0 {failed}')
    ok = late == 0 and hung == 0 and failed == 0
    print('stop_cycles: pass' if ok else 'stop_cycles: FAIL')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())

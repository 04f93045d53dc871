#!/usr/bin/env python3
"""
Soak test of drivetrain_node: long runs with recording, memory and the file checked.

Usage (from the checkout, with the venv's Python)::

    .venv/bin/python tools/soak.py                       # 1 h fast + 10 min realtime
    .venv/bin/python tools/soak.py --fast-seconds 300 --realtime-seconds 60

Two phases, each a `drivetrain_node` process on the built-in car (the
paper's drivetrain, engine-order-2 excitation, road load) recording to MCAP:

- fast: --fast-seconds of simulated time (default 3600) as fast as the
  machine goes (timing.mode fast, about 30x real time on this 2-core VM);
- realtime: --realtime-seconds (default 600) in realtime mode, its late
  cycles, resyncs and period statistics read from /diagnostics.

Each starts paused (simulation.start_paused) and is resumed (drivetrain/
resume) once this process has a /diagnostics report from it: DDS discovery
under load took longer than a short fast phase, which then ran unwatched.
Both stop by themselves at timing.duration. A driver in this process reads
drivetrain/vehicle_speed 20 times a (wall) second and drives up and down
through the resonance band again and again: throttle 0.7 up to 55 km/h, then
engine/torque -60 N·m (engine braking) down to 8 km/h; the shaft-torque
resonances of engine order 2 lie at about 24 and 36 km/h. It stops driving
about 3 wall seconds before the node's end (estimated from /diagnostics), so
no input arrives while the node closes its recording (such an input is
counted as dropped: docs/reliability.md).

Every --rss-interval seconds (10) it samples the node's resident memory. At
the end of a phase it checks:

- memory: growth = largest RSS after the warm-up (the first --warmup
  seconds, 60) minus the first RSS after it; it must stay within
  --max-growth-mib (32 MiB); the least-squares slope is reported in MiB/h;
- the file: the node exited 0 and renamed NAME.mcap.part to NAME.mcap;
  rosbags counts duration x 1000 drivetrain/joint_states (one per 1-ms
  cycle) and as many of every other output; the recorder's own summary
  (metadata drivetrain_sim.recording) says 0 dropped and `written` equals
  the messages in the file's statistics; the joint_states stamps are
  consecutive 1-ms steps; `rerun mcap check` passes;
- the node's own count: /diagnostics 'published' at its last report (it
  reports once a wall second, so up to a wall second's cycles short of the
  file's count: in fast mode, the speed times 1000, with a margin of 1.5).

It prints a final table and exits 1 if any check failed (0 otherwise). DDS
stays on loopback: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST is forced and
ROS_DOMAIN_ID is --domain-id, else $ROS_DOMAIN_ID, else 1 + pid % 100; the
node process gets the same environment. Recordings go to --dir (default: a
new directory under /tmp) and are removed after a passing run unless --keep.
"""

import argparse
import math
import os
import sys


def parse_args(argv=None):
    """Return the command-line options."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--fast-seconds', type=float, default=3600.0,
                        help='simulated seconds in fast mode (0: skip the phase)')
    parser.add_argument('--realtime-seconds', type=float, default=600.0,
                        help='seconds in realtime mode (0: skip the phase)')
    parser.add_argument('--rss-interval', type=float, default=10.0,
                        help='seconds between memory samples')
    parser.add_argument('--warmup', type=float, default=60.0,
                        help='wall seconds of each phase not counted in the memory growth')
    parser.add_argument('--max-growth-mib', type=float, default=32.0,
                        help='largest RSS growth after the warm-up that passes, MiB')
    parser.add_argument('--dir', help='where the recordings go (default: a new /tmp dir)')
    parser.add_argument('--keep', action='store_true', help='keep the recordings of a pass')
    parser.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID for every process')
    return parser.parse_args(argv)


def set_environment(domain_id):
    """Force loopback DDS and pick the domain, before rclpy is imported."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    if domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    else:
        os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    os.environ.setdefault('MPLBACKEND', 'Agg')


ARGS = parse_args() if __name__ == '__main__' else None
if ARGS is not None:
    set_environment(ARGS.domain_id)

# rclpy and everything that imports it come after the environment is set.
import json  # noqa: E402
from pathlib import Path  # noqa: E402
import shutil  # noqa: E402
import struct  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

NAMESPACE = '/soak'
NODE_NAME = f'{NAMESPACE}/drivetrain_sim'
NODE = Path(sys.executable).parent / 'drivetrain_node'
RERUN = Path(sys.executable).parent / 'rerun'
PUBLISH_RATE = 1000.0
#: The driver: throttle up to UP_KMH, engine braking down to DOWN_KMH.
UP_KMH, DOWN_KMH = 55.0, 8.0
UP_THROTTLE, DOWN_TORQUE = 0.7, -60.0
DRIVE_PERIOD = 0.05
#: Longest wait for the paused node's first /diagnostics report and its resume answer, s.
RESUME_TIMEOUT = 30.0
#: Wall seconds before the node's end when the driver stops publishing: inputs
#: still arriving while the node closes its recording are counted as dropped
#: (see docs/reliability.md), and this checks the recording, not that.
QUIET_BEFORE_END = 3.0
OUTPUT_TOPICS = ('joint_states', 'shaft_torque', 'absorber_torque', 'absorber_state',
                 'vehicle_speed')


def rss_mib(pid):
    """Return the resident set size of process pid, MiB (None once it is gone)."""
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class Driver:
    """Drive the node up and down through the resonance; keep its latest /diagnostics."""

    def __init__(self):
        """Create the driver node: speed in, throttle/torque out, /diagnostics in."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64
        from std_srvs.srv import Trigger
        self.rclpy, self.Float64, self.Trigger = rclpy, Float64, Trigger
        self.node = rclpy.create_node('soak_driver', namespace=NAMESPACE)
        self._resume = self.node.create_client(Trigger, 'drivetrain/resume')
        latest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                            reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(Float64, 'drivetrain/vehicle_speed', self._speed, latest)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics, 50)
        self.throttle = self.node.create_publisher(Float64, 'engine/throttle', 10)
        self.torque = self.node.create_publisher(Float64, 'engine/torque', 10)
        self.kmh = None
        self.duration = None      # simulated seconds the node runs (it stops by itself)
        self.quiet = False        # stopped driving: no input while the node shuts down
        self._sim = []            # (wall, simulated time) from /diagnostics
        self.up = True
        self.passes = 0          # times up through 30 km/h
        self._below = True
        self.status = {}         # part -> (level, message, values), the newest

    def _speed(self, msg):
        self.kmh = msg.data * 3.6

    def _diagnostics(self, msg):
        wall = time.monotonic()
        # The node's statuses, read as ros.diagnostics names them.
        from drivetrain_sim.ros.diagnostics import parts_of
        for part, status in parts_of(msg.status, NODE_NAME).items():
            self.status[part] = status
            if part == 'simulation':
                sim_time = float(self.status[part][2]['time_s'])
                self._sim = (self._sim + [(wall, sim_time)])[-2:]

    def remaining_wall(self):
        """Estimate the wall seconds until the node reaches its duration (None: unknown)."""
        if self.duration is None or len(self._sim) < 2:
            return None
        (w0, s0), (w1, s1) = self._sim
        rate = (s1 - s0) / max(w1 - w0, 1e-6)
        if rate <= 0:
            return None
        return (self.duration - (s1 + rate * (time.monotonic() - w1))) / rate

    def step(self):
        """Take what arrived (the newest speed only), then command the next input."""
        for _ in range(20):
            self.rclpy.spin_once(self.node, timeout_sec=0.0)
        remaining = self.remaining_wall()
        if remaining is not None and remaining < QUIET_BEFORE_END:
            self.quiet = True
        if self.kmh is None or self.quiet:
            return
        if self.up and self.kmh > UP_KMH:
            self.up = False
        elif not self.up and self.kmh < DOWN_KMH:
            self.up = True
        if self._below and self.kmh > 30.0:
            self.passes += 1
        self._below = self.kmh < 30.0
        if self.up:
            self.throttle.publish(self.Float64(data=UP_THROTTLE))
        else:
            self.torque.publish(self.Float64(data=DOWN_TORQUE))

    def resume(self, timeout):
        """Wait for the node's first report, then resume it; False if not within timeout s."""
        deadline = time.monotonic() + timeout
        while not self.status and time.monotonic() < deadline:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        if not self.status or not self._resume.wait_for_service(
                timeout_sec=max(0.0, deadline - time.monotonic())):
            return False
        future = self._resume.call_async(self.Trigger.Request())
        self.rclpy.spin_until_future_complete(self.node, future,
                                              timeout_sec=max(0.0, deadline - time.monotonic()))
        return future.done() and future.result().success

    def values(self, part):
        """Return the newest key/values of the node's status PART ({} before any)."""
        return self.status.get(part, (0, '', {}))[2]

    def close(self):
        """Destroy the driver node."""
        self.node.destroy_node()


def memory_summary(samples, warmup):
    """Return start/end/max RSS after the warm-up, the growth and the slope (MiB, MiB/h)."""
    t = np.array([s[0] for s in samples])
    rss = np.array([s[1] for s in samples])
    keep = t >= warmup
    if keep.sum() < 2:              # a short run: use everything after the first sample
        keep = np.arange(t.size) >= min(1, t.size - 1)
    t, rss = t[keep], rss[keep]
    slope = float(np.polyfit(t, rss, 1)[0]) * 3600.0 if t.size >= 2 else 0.0
    return {'first_mib': float(samples[0][1]), 'start_mib': float(rss[0]),
            'end_mib': float(rss[-1]), 'max_mib': float(rss.max()),
            'growth_mib': float(rss.max() - rss[0]), 'slope_mib_per_h': slope,
            'samples': len(samples)}


def joint_stamps(path, topic):
    """Return the joint_states header stamps of an MCAP, ns (parsed from the CDR bytes)."""
    from mcap.reader import make_reader
    stamps = []
    with open(path, 'rb') as file:
        for _, _, message in make_reader(file).iter_messages(topics=[topic],
                                                             log_time_order=False):
            sec, nanosec = struct.unpack_from('<iI', message.data, 4)
            stamps.append(sec * 1_000_000_000 + nanosec)
    return np.array(stamps, dtype=np.int64)


def check_file(path, expected):
    """Check a finished recording; return (dict of findings, [failures])."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    failures, found = [], {'size_mib': path.stat().st_size / 2**20}
    with AnyReader([path]) as reader:
        counts = {}
        for connection in reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
    found['rosbags_counts'] = {k.rsplit('/', 1)[-1]: v for k, v in counts.items()}
    for name in OUTPUT_TOPICS:
        got = counts.get(f'{NAMESPACE}/drivetrain/{name}')
        if got != expected:
            failures.append(f'{name}: {got} messages in the file, expected {expected}')
    with open(path, 'rb') as file:
        reader = make_reader(file)
        statistics = reader.get_summary().statistics
        recording = {}
        for record in reader.iter_metadata():
            if record.name == 'drivetrain_sim.recording':
                recording = {k: json.loads(v) for k, v in record.metadata.items()}
    found['recorder'] = recording
    found['statistics_messages'] = statistics.message_count
    if recording.get('dropped') != 0:
        failures.append(f'the recorder says {recording.get("dropped")} dropped')
    if recording.get('written') != statistics.message_count:
        failures.append(f'the recorder wrote {recording.get("written")}, the file holds '
                        f'{statistics.message_count}')
    stamps = joint_stamps(path, f'{NAMESPACE}/drivetrain/joint_states')
    steps = np.diff(stamps)
    found['stamp_gaps'] = int(np.count_nonzero(steps != 1_000_000))
    if stamps.size != expected or found['stamp_gaps']:
        failures.append(f'joint_states stamps: {stamps.size}, {found["stamp_gaps"]} not 1 ms '
                        'after the one before')
    began = time.monotonic()
    check = subprocess.run(['timeout', '3600', str(RERUN), 'mcap', 'check', str(path)],
                           capture_output=True, text=True)
    found['rerun_check'] = 'pass' if check.returncode == 0 else f'exit {check.returncode}'
    found['rerun_check_s'] = time.monotonic() - began
    if check.returncode != 0:
        failures.append('rerun mcap check failed: ' + (check.stdout + check.stderr)[-500:])
    return found, failures


def run_phase(name, mode, seconds, directory, args):
    """Run one drivetrain_node process for `seconds` of simulated time; return its results."""
    path = directory / f'{name}.mcap'
    log = open(directory / f'{name}.log', 'w')
    command = [str(NODE), '--ros-args', '-r', f'__ns:={NAMESPACE}',
               '-p', f'timing.mode:={mode}', '-p', f'timing.duration:={float(seconds)}',
               '-p', 'recording.enabled:=true', '-p', f'recording.path:={path}',
               '-p', 'simulation.start_paused:=true']
    driver = Driver()
    driver.duration = float(seconds)
    print(f'\n== {name}: {seconds:g} s simulated in {mode} mode, recording to {path}',
          flush=True)
    began = time.monotonic()
    proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                            env=os.environ.copy())
    samples, next_sample = [], began
    try:
        if not driver.resume(RESUME_TIMEOUT):
            raise SystemExit(f'soak: {name}: no /diagnostics report or drivetrain/resume '
                             f'answer from the node within {RESUME_TIMEOUT:g} s (see {log.name})')
        began_run = time.monotonic()
        while proc.poll() is None:
            driver.step()
            now = time.monotonic()
            if now >= next_sample:
                rss = rss_mib(proc.pid)
                if rss is not None:
                    samples.append((now - began, rss))
                    sim = driver.values('simulation').get('time_s', '-')
                    timing = driver.values('timing')
                    print(f'  {now - began:7.0f} s wall  sim {sim:>12} s  RSS {rss:7.1f} MiB  '
                          f'published {timing.get("published", "-"):>8}  '
                          f'late {timing.get("late_cycles", "-")}  '
                          f'speed {driver.kmh or 0.0:5.1f} km/h  passes {driver.passes}',
                          flush=True)
                next_sample += args.rss_interval
            time.sleep(DRIVE_PERIOD)
        wall = time.monotonic() - began_run
        for _ in range(50):          # what was already on the wire
            driver.step()
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        driver_status, passes = dict(driver.status), driver.passes
        driver.close()
        log.close()
    result = {'phase': name, 'mode': mode, 'sim_s': seconds, 'wall_s': wall,
              'exit': proc.returncode, 'passes': passes, 'path': str(path)}
    timing = driver_status.get('timing', (0, '', {}))[2]
    result['diag_published'] = int(timing.get('published', 0))
    for key in ('late_cycles', 'resyncs', 'max_lateness_ms', 'period_p50_ms', 'period_p99_ms',
                'period_max_ms'):
        if key in timing:
            result[key] = timing[key]
    result['recorder_status'] = driver_status.get('recorder', (0, '', {}))[1]
    failures = []
    if proc.returncode != 0:
        failures.append(f'drivetrain_node exited {proc.returncode} (see {log.name})')
    result['memory'] = memory_summary(samples, args.warmup) if samples else {}
    if not samples:
        failures.append('no memory samples')
    elif result['memory']['growth_mib'] > args.max_growth_mib:
        failures.append(f'RSS grew {result["memory"]["growth_mib"]:.1f} MiB after the warm-up '
                        f'(bound {args.max_growth_mib:g} MiB)')
    expected = round(seconds * PUBLISH_RATE)
    result['expected_cycles'] = expected
    if not path.exists() or Path(str(path) + '.part').exists():
        failures.append(f'{path} not finished (is there a .part?)')
    else:
        found, problems = check_file(path, expected)
        result.update(found)
        failures += problems
    # /diagnostics reports once a wall second: its last report may miss what the node
    # published in the second before it stopped, which in fast mode is the speed x 1 s.
    slack = math.ceil(1.5 * PUBLISH_RATE * seconds / max(wall, 1e-9)) + 1000
    if result['diag_published'] > expected or result['diag_published'] < expected - slack:
        failures.append(f'/diagnostics last said {result["diag_published"]} published, '
                        f'expected {expected} - {slack} .. {expected} (a report is up to a '
                        'second old)')
    result['failures'] = failures
    return result


def table(results, bound):
    """Return the final table as text."""
    rows = [('', *[r['phase'] for r in results])]

    def row(label, fn):
        cells = []
        for r in results:
            try:
                cells.append(fn(r))
            except (KeyError, TypeError, ValueError):
                cells.append('-')
        rows.append((label, *cells))
    row('mode', lambda r: r['mode'])
    row('simulated, s', lambda r: f'{r["sim_s"]:g}')
    row('wall, s', lambda r: f'{r["wall_s"]:.0f}')
    row('x real time', lambda r: f'{r["sim_s"] / r["wall_s"]:.2f}')
    row('passes up through 30 km/h', lambda r: str(r['passes']))
    row('node exit code', lambda r: str(r['exit']))
    row('joint_states in file (rosbags)',
        lambda r: str(r['rosbags_counts']['joint_states']))
    row('expected (1 per ms)', lambda r: str(r['expected_cycles']))
    row('/diagnostics published (last)', lambda r: str(r['diag_published']))
    row('stamp gaps', lambda r: str(r['stamp_gaps']))
    row('recorder written / dropped',
        lambda r: f'{r["recorder"]["written"]} / {r["recorder"]["dropped"]}')
    row('file statistics messages', lambda r: str(r['statistics_messages']))
    row('file size, MiB', lambda r: f'{r["size_mib"]:.1f}')
    row('rerun mcap check', lambda r: f'{r["rerun_check"]} ({r["rerun_check_s"]:.0f} s)')
    row('RSS first sample, MiB', lambda r: f'{r["memory"]["first_mib"]:.1f}')
    row('RSS after warm-up, MiB', lambda r: f'{r["memory"]["start_mib"]:.1f}')
    row('RSS end, MiB', lambda r: f'{r["memory"]["end_mib"]:.1f}')
    row('RSS max, MiB', lambda r: f'{r["memory"]["max_mib"]:.1f}')
    row(f'RSS growth, MiB (bound {bound:g})', lambda r: f'{r["memory"]["growth_mib"]:.1f}')
    row('RSS slope, MiB/h', lambda r: f'{r["memory"]["slope_mib_per_h"]:+.2f}')
    row('late cycles', lambda r: r['late_cycles'])
    row('resyncs', lambda r: r['resyncs'])
    row('max lateness, ms', lambda r: r['max_lateness_ms'])
    row('period p50 / p99 / max, ms',
        lambda r: f'{r["period_p50_ms"]} / {r["period_p99_ms"]} / {r["period_max_ms"]}')
    row('verdict', lambda r: 'FAIL' if r['failures'] else 'pass')
    widths = [max(len(str(row[k])) for row in rows) for k in range(len(rows[0]))]
    return '\n'.join('  '.join(str(cell).ljust(w) for cell, w in zip(row, widths)).rstrip()
                     for row in rows)


def main(args):
    """Run the phases asked for; print the table; return the exit code."""
    import rclpy
    directory = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix='drivetrain-soak-'))
    directory.mkdir(parents=True, exist_ok=True)
    print(f'soak: ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, '
          f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}, '
          f'files in {directory}', flush=True)
    rclpy.init()
    results = []
    try:
        for name, mode, seconds in (('fast', 'fast', args.fast_seconds),
                                    ('realtime', 'realtime', args.realtime_seconds)):
            if seconds > 0:
                results.append(run_phase(name, mode, seconds, directory, args))
    finally:
        rclpy.try_shutdown()
    print('\n' + table(results, args.max_growth_mib))
    failures = [f'{r["phase"]}: {f}' for r in results for f in r['failures']]
    for failure in failures:
        print('FAIL', failure)
    with open(directory / 'soak.json', 'w') as out:
        json.dump(results, out, indent=1, default=str)
    if failures or args.keep:
        print(f'recordings and logs kept in {directory}')
    else:
        shutil.rmtree(directory)
    print('soak:', 'FAIL' if failures else 'pass')
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main(ARGS))

"""
`drivetrain-sim demo` (what `make run` runs): a launch from standstill, or the paper's run-up.

Without --paper: the launch of config/scenario_runup.yaml driven live
(cli/_demo_launch.py). With --paper, the paper's direct-gear case as it
always was: two drivetrain_node processes on their built-in default (the paper's car,
engine order 2, road load), one with the absorber and one without, in the
namespaces /with_absorber and /without_absorber, run in real time for the
chosen simulated duration, record themselves to MCAP (runs/ by default) and
stop by themselves. A driver node in this
process feeds both the same throttle ramp (by its own clock, from when it
starts); at the end it reads both recordings and prints the peak shaft
torque and dynamic factor of each, and the vehicle speed at the resonance,
measured and predicted.
"""

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time

CASES = (('with_absorber', True), ('without_absorber', False))


def add_arguments(parser):
    """Add demo's arguments to its subparser."""
    parser.add_argument('--paper', action='store_true',
                        help="the paper's direct-gear run-up (its car with and without its "
                             'absorber, throttle 0.3 -> 0.8) instead of the launch')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='simulated (and real) seconds (default: the launch\'s 8 s, '
                             'its first S s if shorter; 20 with --paper)')
    parser.add_argument('--directory', default='runs',
                        help='where the recordings go (default: runs/ here); the demo never '
                             'replaces a file: each run is named by the time it started')
    parser.add_argument('--repeat', type=int, default=1, metavar='N',
                        help='run N times and print the spread of the numbers (default 1)')
    parser.add_argument('--view', action=argparse.BooleanOptionalAction, default=True,
                        help='write the rerun views (.rrd) of the last run (default: yes)')


def main(args):
    """Run `drivetrain-sim demo`; 0 when both nodes were summarized in every run, else 1."""
    if args.duration is None:
        args.duration = 20.0 if args.paper else float('inf')
    if not args.paper:
        from . import _demo_launch
        if not (args.duration > 0 and args.repeat >= 1):
            raise ValueError(f'--duration {args.duration:g} --repeat {args.repeat} is not '
                             'allowed: the duration must be a number > 0 s and the repeat '
                             'count >= 1')
        runs = _demo_launch.run(args.duration, args.directory, repeat=args.repeat,
                                view_files=args.view)
        return 0 if all(len(summaries) == 2 for summaries in runs) else 1
    if not (0 < args.duration < float('inf') and args.repeat >= 1):
        raise ValueError(f'--duration {args.duration:g} --repeat {args.repeat} is not allowed: '
                         'the duration must be a finite number > 0 s and the repeat count >= 1')
    runs = run(args.duration, args.directory, repeat=args.repeat, view_files=args.view)
    return 0 if all(len(summaries) == 2 for summaries in runs) else 1


def throttle_at(t, duration, start=0.3, end=0.8):
    """Pedal position of the ramp at t seconds into the run."""
    return start + (end - start) * min(max(t / duration, 0.0), 1.0)


def node_command():
    """Return the drivetrain_node beside this Python, else `python -m drivetrain_sim.ros.node`."""
    exe = shutil.which('drivetrain_node', path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, '-m', 'drivetrain_sim.ros.node']


def predicted_resonances(order):
    """Vehicle speeds, km/h, at which engine order `order` meets each natural frequency."""
    from ..core import parameters as P
    from ..core.analysis import undamped_modes
    values = P.defaults()
    road = P.road_load(values)
    out = {}
    for name, enabled in CASES:
        params = P.drivetrain(dict(values, **{'absorber.enabled': enabled}))
        frequencies = undamped_modes(params).elastic_frequencies
        out[name] = [float(road.vehicle_speed(w / order) * 3.6) for w in frequencies]
    return out


def recording_paths(directory, cases=CASES, prefix='runup'):
    """Return {case: directory/PREFIX-CASE-YYYYmmdd-HHMMSS.mcap}, the directory created."""
    os.makedirs(directory, exist_ok=True)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    return {name: os.path.abspath(os.path.join(directory, f'{prefix}-{name}-{stamp}.mcap'))
            for name, _ in cases}


#: How long the demo waits for both nodes to be discovered and publishing, s.
READY_TIMEOUT = 30.0
#: Publish period of the ramp, s (the pedal moves 0.0005 a period over 20 s).
RAMP_PERIOD = 0.02
#: How long the demo waits, after the ramp, for the nodes to put its last pedal in effect, s.
END_TIMEOUT = 10.0


class NotReady(RuntimeError):
    """The nodes were not discovered, publishing and serving within READY_TIMEOUT."""


def _start_nodes(paths, extra_args):
    """Start one drivetrain_node per case; they run until the demo stops them (SIGINT)."""
    from ..core import parameters as P
    values = P.defaults()
    # Until the first throttle arrives (the ms after the reset) the node drives
    # engine.mean_torque: the ramp's first torque, so that gap changes nothing.
    first = P.engine_map(values).mean_torque(throttle_at(0, 1), values['initial.speed'])
    procs = {}
    for name, enabled in CASES:
        procs[name] = subprocess.Popen(
            node_command() + ['--ros-args', '-r', f'__ns:=/{name}',
                              '-p', f'absorber.enabled:={str(enabled).lower()}',
                              '-p', f'engine.mean_torque:={first!r}',
                              '-p', 'recording.enabled:=true',
                              '-p', f'recording.path:={paths[name]}', *extra_args])
    return procs


class _Driver:
    """The demo's own node: a throttle publisher, an output probe and a reset client a case."""

    def __init__(self):
        from std_msgs.msg import Float64
        from std_srvs.srv import Trigger
        import rclpy
        from ..ros.messages import OUTPUT_QOS
        self.rclpy, self.Float64, self.Trigger = rclpy, Float64, Trigger
        self.node = rclpy.create_node('demo_driver')
        self.pubs = {name: self.node.create_publisher(Float64, f'/{name}/engine/throttle', 10)
                     for name, _ in CASES}
        self.heard = {name: 0 for name, _ in CASES}
        self.probes = [self.node.create_subscription(
            Float64, f'/{name}/drivetrain/vehicle_speed', lambda _m, n=name: self._heard(n),
            OUTPUT_QOS) for name, _ in CASES]
        self.resets = {name: self.node.create_client(Trigger, f'/{name}/drivetrain/reset')
                       for name, _ in CASES}

    def _heard(self, name):
        self.heard[name] += 1

    def ready(self):
        """Return the cases not yet ready: throttle matched, outputs heard, reset served."""
        return [name for name, _ in CASES
                if not (self.pubs[name].get_subscription_count() > 0 and self.heard[name] > 0
                        and self.resets[name].service_is_ready())]

    def wait_ready(self, procs, timeout):
        """Spin until every case is ready; raise NotReady (a node exited, or the timeout)."""
        deadline = time.monotonic() + timeout
        while True:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            missing = self.ready()
            if not missing:
                # Heard: a reliable reader nobody spins would only cost the nodes resends.
                for probe in self.probes:
                    self.node.destroy_subscription(probe)
                return
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                raise NotReady(f'node {", ".join(dead)} exited (code '
                               f'{procs[dead[0]].returncode}) before the ramp started')
            if time.monotonic() > deadline:
                raise NotReady(f'{", ".join(missing)} not discovered, publishing and serving '
                               f'reset within {timeout:g} s')

    def reset_all(self, timeout=5.0, again=1.0):
        """
        Reset both nodes to the steady state at initial.speed, back to back.

        A reset not answered within `again` s is asked again: a node drops a
        reply whose reader it has not matched within 100 ms of sending
        (rmw_fastrtps), which discovery on a loaded machine can take, and a
        second reset before the ramp is the first one's state anew.
        """
        clients = list(self.resets.values())
        futures = [c.call_async(self.Trigger.Request()) for c in clients]
        deadline, resend = time.monotonic() + timeout, time.monotonic() + again
        while not all(f.done() for f in futures):
            now = time.monotonic()
            if now > deadline:
                raise NotReady(f'drivetrain/reset not answered within {timeout:g} s')
            if now > resend:
                futures = [f if f.done() else c.call_async(self.Trigger.Request())
                           for c, f in zip(clients, futures)]
                resend = now + again
            self.rclpy.spin_once(self.node, timeout_sec=0.01)

    def ramp(self, duration, procs):
        """
        Publish the ramp to both nodes by this process's clock; False if a node died.

        Returns once both nodes have the ramp's last pedal in effect (their
        drivetrain/state says so), so that stopping them then leaves the
        whole ramp in their recordings: on a loaded machine the last
        message may still be on its way when the clock says the ramp is over.
        """
        start = time.monotonic()
        while True:
            elapsed = time.monotonic() - start
            pedal = throttle_at(elapsed, duration)
            for pub in self.pubs.values():
                pub.publish(self.Float64(data=pedal))
            if elapsed >= duration or any(p.poll() is not None for p in procs.values()):
                break
            time.sleep(RAMP_PERIOD)
        if all(p.poll() is None for p in procs.values()):
            self._wait_in_effect(pedal, procs)
        return all(p.poll() is None for p in procs.values())

    def _wait_in_effect(self, pedal, procs, timeout=END_TIMEOUT):
        """Spin until every node's drivetrain/state shows `pedal` in effect (or `timeout` s)."""
        from drivetrain_sim_interfaces.msg import DrivetrainState
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from ..files.output_encoding import STATE_TOPIC
        effect = {name: None for name, _ in CASES}

        def heard(message, name):
            effect[name] = message.throttle
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        states = [self.node.create_subscription(
            DrivetrainState, f'/{name}/{STATE_TOPIC[0]}', lambda m, n=name: heard(m, n), qos)
            for name, _ in CASES]
        deadline = time.monotonic() + timeout
        try:
            while any(v != pedal for v in effect.values()) and time.monotonic() < deadline:
                if any(p.poll() is not None for p in procs.values()):
                    return
                self.rclpy.spin_once(self.node, timeout_sec=0.05)
        finally:
            for state in states:
                self.node.destroy_subscription(state)

    def close(self):
        """Destroy the node."""
        self.node.destroy_node()


def _stop(procs):
    """SIGINT both nodes (they close their recordings), then wait; kill what hangs."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs.values():
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def run_once(duration=20.0, directory='runs', extra_args=(), view_files=True,
             ready_timeout=READY_TIMEOUT):
    """
    One run-up of both nodes, recorded into `directory`; print and return its summaries.

    The ramp starts only when both nodes are discovered (their throttle
    subscriptions matched to this process's publishers), publishing (an
    output heard) and serving drivetrain/reset; then both are reset to the
    steady state at initial.speed and the ramp runs `duration` s. Each
    summary covers the ramp only: from the first throttle the node recorded
    to the last.
    """
    paths = recording_paths(directory)
    procs = _start_nodes(paths, extra_args)
    import rclpy
    rclpy.init()
    driver = _Driver()
    try:
        driver.wait_ready(procs, ready_timeout)
        driver.reset_all()
        print(f'run-up: throttle {throttle_at(0, 1):.1f} -> {throttle_at(1, 1):.1f} over '
              f'{duration:g} s of real time, with and without the absorber ...', flush=True)
        driver.ramp(duration, procs)
    except NotReady as error:
        print(f'drivetrain-sim demo: {error}', file=sys.stderr)
    finally:
        _stop(procs)
        driver.close()
        rclpy.try_shutdown()
    summaries = report(paths, procs, duration)
    if view_files:
        _views(paths)
    return summaries


#: The last line of the views' note: the same drive offline with another absorber.
AGAIN = ('another absorber on the same drive:\n'
         '  drivetrain-sim simulate FILE.mcap --set absorber.inertia=0.006')


def _views(paths, again=AGAIN):
    from ..viz.view import view        # rerun: only when the views are written
    print('\nrecordings (MCAP, as rosbag2 writes them) and their rerun views (.rrd):')
    for name, path in paths.items():
        if not os.path.exists(path):
            print(f'  {name:18s} {path} MISSING')
            continue
        rrd = os.path.splitext(path)[0] + '.rrd'
        try:
            view(path, save=rrd)
        except (OSError, ValueError) as error:
            rrd = f'(no .rrd: {error})'
        print(f'  {name:18s} {path}\n  {"":18s} {rrd}')
    print('open: `rerun FILE.rrd` (or `rerun FILE.mcap`), Foxglove or `ros2 bag info FILE.mcap`'
          ';\nwith a display `drivetrain-sim view FILE.mcap` opens the viewer; ' + again)


def repeated(once, duration, directory, extra_args, repeat, view_files):
    """Call once(duration, directory, extra_args, view_files=…) `repeat` times; the runs."""
    runs = []
    for index in range(repeat):
        if repeat > 1:
            print(f'\n== run {index + 1} of {repeat}', flush=True)
        runs.append(once(duration, directory, extra_args,
                         view_files=view_files and index == repeat - 1))
        # Recordings are named by the second: keep the next run's names apart.
        if index < repeat - 1:
            time.sleep(1.0)
    return runs


def run(duration=20.0, directory='runs', extra_args=(), repeat=1, view_files=True):
    """Run the demo `repeat` times; print each run and, for several, the spread; return them."""
    runs = repeated(run_once, duration, directory, extra_args, repeat, view_files)
    if repeat > 1:
        print()
        print(spread_text(spread(runs)))
    return runs


def spread(runs):
    """{case: {quantity: (min, max)}} over the runs that summarized every case."""
    out = {}
    for name, _ in CASES:
        got = [r[name] for r in runs if name in r]
        if not got:
            continue
        out[name] = {q: (min(getattr(s, q) for s in got), max(getattr(s, q) for s in got))
                     for q in SPREAD_QUANTITIES}
        out[name]['runs'] = len(got)
    return out


#: What the spread is reported for: DriveSummary fields.
SPREAD_QUANTITIES = ('shaft_torque_max', 'dynamic_factor', 'fluctuation_max',
                     'speed_at_fluctuation_max')


def spread_text(table):
    """Format the spread table: max − min of each quantity over the runs."""
    lines = ['spread over runs (max - min):  peak M N*m   K   max |M-mean| N*m   at km/h']
    for name, values in table.items():
        d = {q: values[q][1] - values[q][0] for q in SPREAD_QUANTITIES}
        lines.append(f'  {name:18s} {values["runs"]} runs  {d["shaft_torque_max"]:8.2f} '
                     f'{d["dynamic_factor"]:7.3f} {d["fluctuation_max"]:10.2f} '
                     f'{d["speed_at_fluctuation_max"]:10.2f}')
    return '\n'.join(lines)


def ramp_window(run):
    """
    Mask of the shaft-torque samples within the ramp: first to last recorded throttle.

    Before the ramp the node ran on its own (starting up, waiting for the
    demo); those samples depend on how long discovery took, so they are left
    out. Raises ValueError when the recording holds no throttle.
    """
    if len(run.throttle) < 2 or len(run.shaft_torque) < 2:
        raise ValueError(f'{run.path}: no throttle ramp recorded')
    t = run.shaft_torque.time
    if len(run.vehicle_speed) != len(run.shaft_torque):
        raise ValueError(f'{run.path}: shaft_torque and joint_states differ in length')
    return (t >= run.throttle.time[0]) & (t <= run.throttle.time[-1])


def stall_note(stalled, stall):
    """Return the lines that explain the nodes' stall WARNs: {case: (lowest φ1', at t)}."""
    where = ', '.join(f'{n} {w:.1f} rad/s at t = {t:.1f} s' for n, (w, t) in stalled.items())
    return (f"the engine speed fell below engine.stall_speed ({stall:g} rad/s): {where}.\n"
            'Expected in this run-up, and what the nodes\' stall WARNs above say: at the '
            'resonance the\nshaft torque swings the engine by more than its mean speed, and '
            'the paper\'s model\n(eq. 1: no clutch, no stall, no idle control) lets it '
            'turn slowly or backwards\nwhere a real engine would stall (docs/model.md, '
            '"What the model does not include").')


def report(paths, procs, duration):
    """Summarize each case from its recording and print it; return {case: DriveSummary}."""
    import numpy as np
    from ..core import parameters as P
    from ..core.drive_metrics import summarize
    from ..files.recording import read_run
    road = P.road_load(P.defaults())
    order = P.defaults()['excitation.order']
    predicted = predicted_resonances(order)
    summaries = {}
    print()
    print(f'{"":18s} {"samples":>8s} {"peak M N*m":>11s} {"K (M/mean)":>11s} '
          f'{"max |M-mean|":>13s} {"at km/h":>8s}  predicted resonances, km/h')
    received, lowest = {}, {}
    for name, _ in CASES:
        try:
            run = read_run(paths[name])
            window = ramp_window(run)
        except (OSError, ValueError) as error:
            print(f'{name:18s} no recording ({error}; exit code {procs[name].returncode})')
            continue
        s = summarize(run.shaft_torque.time[window], run.shaft_torque.value[window],
                      road.vehicle_speed(run.vehicle_speed.value[window]))
        summaries[name] = s
        received[name] = (run.throttle.value[0], run.throttle.value[-1])
        speeds = run.engine_speed.value[window]
        if len(speeds):
            i = int(np.argmin(speeds))
            lowest[name] = (float(speeds[i]), float(run.engine_speed.time[window][i]))
        print(f'{name:18s} {int(window.sum()):8d} {s.shaft_torque_max:11.1f} '
              f'{s.dynamic_factor:11.3f} {s.fluctuation_max:13.1f} '
              f'{s.speed_at_fluctuation_max:8.1f}  '
              + ', '.join(f'{v:.1f}' for v in predicted[name]))
    if received:
        print('throttle as the nodes received it: ' + ', '.join(
            f'{n} {a:.3f} -> {b:.3f}' for n, (a, b) in received.items()))
    stall = P.defaults()['engine.stall_speed']
    stalled = {n: v for n, v in lowest.items() if v[0] < stall}
    if stalled:
        print(stall_note(stalled, stall))
    print(f'\n(order {order:g} excitation; K is the peak over the moving mean of M; '
          f'{duration:g} s each, node exit codes '
          + ', '.join(f'{n}={p.returncode}' for n, p in procs.items()) + ')')
    return summaries

"""
`drivetrain-sim demo` without --paper: the launch from standstill of the shipped run-up, live.

config/scenario_runup.yaml drives the launch car (config/drivetrain_rwd_launch.yaml:
dry clutch, five-speed gearbox, lash) with its paper-style spring absorber
on the crank (config/drivetrain_rwd_launch_absorber.yaml) and without it: two
drivetrain_node processes in /with_absorber and /without_absorber, in real
time, each recording itself to MCAP. The engine idles under its idle
governor with the clutch released in first gear; a driver node in this
process publishes the scenario's points to each at that node's own simulated
time (its newest joint_states stamp),
engine/throttle, driver/clutch (the pedal ramp) and driver/gear. At the end
each recording is read back and the demo prints, per node, the lowest
engine speed against the stall speed, the clutch's slip time (from the
recorded speeds of its two sides and the recorded pedal) and slip energy
(the node's own count, its drivetrain/clutch_slip_energy at the ramp's last
recorded tick; its last /diagnostics report where a recording lacks the
topic) and the peak spring torques. Only the ramp is summarized: from the first
throttle the node recorded to the last.
"""

from dataclasses import dataclass
from pathlib import Path
import sys
import time

from . import demo as D

#: The two nodes: (namespace, description file in config/).
CASES = (('with_absorber', 'drivetrain_rwd_launch_absorber.yaml'),
         ('without_absorber', 'drivetrain_rwd_launch.yaml'))
RUNUP = 'scenario_runup.yaml'
#: The driver gives the nodes at most this many times the run's duration of wall time.
WALL_FACTOR = 3.0
#: The springs whose peak torque the demo prints, as (label, element name).
PEAKS = (('DMF', 'dual_mass_flywheel'), ('propshaft', 'propshaft'),
         ('half-shaft', 'half_shaft_left'))
#: A slip speed below this counts as stuck, rad/s (a stuck clutch's two sides are one
#: coordinate of the mode: their recorded speeds are equal, to rounding).
STUCK = 1e-6
CLUTCH_TOPIC, GEAR_TOPIC, THROTTLE_TOPIC = 'driver/clutch', 'driver/gear', 'engine/throttle'


def config_dir():
    """Return the package's config/ (the checkout's beside it, else the installed share)."""
    here = Path(__file__).resolve().parents[2] / 'config'
    if (here / RUNUP).exists():
        return here
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('drivetrain_sim')) / 'config'


def scenario():
    """Return the shipped run-up (files.scenario.Scenario)."""
    from ..files import scenario as S
    return S.load(config_dir() / RUNUP)


def inputs_at(run, t):
    """Return {topic: value} the driver publishes at t s: throttle, clutch pedal, gear."""
    return {THROTTLE_TOPIC: run.value_at(t), CLUTCH_TOPIC: float(run.clutch_at([t])[0]),
            GEAR_TOPIC: int(run.gear_at([t])[0])}


def node_parameters(run, model_file, path):
    """Return a node's `-p name:=value` arguments: the scenario's, its car, its recording."""
    values = dict(run.parameters, **{'model.file': str(model_file)})
    # Until the first throttle (the ms after the reset) the node drives engine.mean_torque:
    # 0, what holds the idling engine with the clutch released.
    # input_timeout 2 s, not 0.5: the two nodes run SCHED_FIFO and, on a loaded machine,
    # held this (normal) process's publisher back by more than 0.5 s once, so the stale
    # pedal fell back to clutch.engagement 0 and the clutch slipped for 2 ms at 6.9 s.
    values.update({'engine.mean_torque': 0.0, 'input_timeout': 2.0,
                   'recording.enabled': True, 'recording.path': path})
    args = []
    for name, value in values.items():
        text = str(value).lower() if isinstance(value, bool) else (
            repr(value) if isinstance(value, float) else str(value))
        args += ['-p', f'{name}:={text}']
    return args


def _start_nodes(run, paths, extra_args):
    import subprocess
    procs = {}
    for name, model in CASES:
        procs[name] = subprocess.Popen(
            D.node_command() + ['--ros-args', '-r', f'__ns:=/{name}',
                                *node_parameters(run, config_dir() / model, paths[name]),
                                *extra_args])
    return procs


class _Driver(D._Driver):
    """The paper demo's driver with the launch's publishers: throttle, clutch, gear."""

    def __init__(self):
        from std_msgs.msg import Float64, Int32
        import rclpy
        from std_srvs.srv import Trigger
        from ..ros.messages import OUTPUT_QOS
        self.rclpy, self.Float64, self.Int32, self.Trigger = rclpy, Float64, Int32, Trigger
        self.node = rclpy.create_node('demo_driver')
        types = {THROTTLE_TOPIC: Float64, CLUTCH_TOPIC: Float64, GEAR_TOPIC: Int32}
        self.topic_pubs = {name: {topic: self.node.create_publisher(kind, f'/{name}/{topic}', 10)
                                  for topic, kind in types.items()} for name, _ in CASES}
        self.heard = {name: 0 for name, _ in CASES}
        self.probes = [self.node.create_subscription(
            Float64, f'/{name}/drivetrain/vehicle_speed', lambda _m, n=name: self._heard(n),
            OUTPUT_QOS) for name, _ in CASES]
        self.resets = {name: self.node.create_client(Trigger, f'/{name}/drivetrain/reset')
                       for name, _ in CASES}

    def ready(self):
        """Return the cases not yet ready: every input matched, outputs heard, reset served."""
        return [name for name, _ in CASES
                if not (all(p.get_subscription_count() > 0
                            for p in self.topic_pubs[name].values())
                        and self.heard[name] > 0 and self.resets[name].service_is_ready())]

    def drive(self, run, duration, procs):
        """
        Publish each node the scenario's inputs at its own time; False if a node died.

        Each node's time is the stamp of its newest joint_states since the
        reset (a depth-1 subscription: the newest a RAMP_PERIOD, never the
        1-kHz stream through Python): a node that falls behind real time on
        a loaded machine still gets the pedal and throttle at its own
        simulated times, as a driver in the car would give them, rather than
        the clutch let in faster than the scenario says. Ends when every node
        has run `duration` s, or after WALL_FACTOR times that of this clock.
        """
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        origin, now = {}, {name: 0.0 for name, _ in CASES}

        def heard(message, name):
            stamp = message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec
            now[name] = stamp - origin.setdefault(name, stamp)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        clocks = [self.node.create_subscription(
            JointState, f'/{name}/drivetrain/joint_states',
            lambda m, n=name: heard(m, n), qos) for name, _ in CASES]
        start = time.monotonic()
        try:
            while True:
                for name, pubs in self.topic_pubs.items():
                    values = inputs_at(run, now[name])
                    # The pedal first: a gear is taken only with the clutch released.
                    pubs[CLUTCH_TOPIC].publish(self.Float64(data=values[CLUTCH_TOPIC]))
                    pubs[GEAR_TOPIC].publish(self.Int32(data=values[GEAR_TOPIC]))
                    pubs[THROTTLE_TOPIC].publish(self.Float64(data=values[THROTTLE_TOPIC]))
                done = all(t >= duration for t in now.values()) or (
                    time.monotonic() - start > WALL_FACTOR * duration)
                if done or any(p.poll() is not None for p in procs.values()):
                    return all(p.poll() is None for p in procs.values())
                end = time.monotonic() + D.RAMP_PERIOD
                while time.monotonic() < end:
                    self.rclpy.spin_once(self.node, timeout_sec=max(0.0, end - time.monotonic()))
        finally:
            for clock in clocks:
                self.node.destroy_subscription(clock)


def run_once(duration=float('inf'), directory='runs', extra_args=(), view_files=True,
             ready_timeout=D.READY_TIMEOUT):
    """One launch of both nodes, recorded into `directory`; print and return the summaries."""
    run = scenario()
    duration = min(duration, run.duration)
    paths = D.recording_paths(directory, CASES, prefix='launch')
    procs = _start_nodes(run, paths, extra_args)
    import rclpy
    rclpy.init()
    driver = _Driver()
    try:
        driver.wait_ready(procs, ready_timeout)
        driver.reset_all()
        print(f'launch from standstill ({RUNUP}): idle, clutch in, first gear, throttle '
              f'{run.values[0]:g} -> {run.value_at(duration):.2f} over {duration:g} s, live, '
              'with and without the spring absorber ...', flush=True)
        driver.drive(run, duration, procs)
    except D.NotReady as error:
        print(f'drivetrain-sim demo: {error}', file=sys.stderr)
    finally:
        D._stop(procs)
        driver.close()
        rclpy.try_shutdown()
    summaries = report(paths, procs, duration)
    if view_files:
        # A node recording's re-run does not take its driver/clutch and driver/gear yet:
        # the scenario is the same drive offline.
        D._views(paths, f'the same launch offline, another absorber:\n  drivetrain-sim '
                        f'simulate config/{RUNUP} --set absorber.inertia=0.006')
    return summaries


def run(duration=float('inf'), directory='runs', extra_args=(), repeat=1, view_files=True):
    """Run the launch `repeat` times; print each and, for several, the spread; return them."""
    runs = D.repeated(run_once, duration, directory, extra_args, repeat, view_files)
    if repeat > 1:
        print()
        print(spread_text(runs))
    return runs


@dataclass(frozen=True)
class LaunchSummary:
    """What one node's recording shows of the launch (the ramp's ticks only)."""

    samples: int                 # ticks recorded within the ramp
    ticks: int                   # ticks the node ran within it (the rest dropped)
    engine_min: float            # lowest engine speed, rad/s
    engine_min_time: float       # s into the ramp
    stall_speed: float           # engine.stall_speed of the run, rad/s
    slip_time: float             # s from the pedal's first engagement to stuck_from
    stuck_from: float            # s into the ramp from which it stayed stuck (nan: never)
    slip_energy: float           # J, the node's count at the ramp's last recorded tick
    slip_energy_time: float      # s into the ramp of that count
    peaks: dict                  # {spring: max |torque| N·m}
    speed_end: float             # vehicle speed at the end, km/h


def _float64s(path, suffix):
    """Return (log times ns, values) of the Float64 topic ending in `suffix`."""
    import numpy as np
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64
    from ..files.recording import read_records
    _, messages = read_records(path, lambda topic: topic.endswith('/' + suffix))
    return (np.array([m.log_time for _, _, m in messages], dtype=np.int64),
            np.array([deserialize_message(m.data, Float64).data for _, _, m in messages]))


def _slip_energy(path, clutch):
    """Return (log time ns, J) of the last /diagnostics 'driver' report with the slip energy."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    from ..files.recording import read_records
    _, messages = read_records(path, lambda topic: topic.endswith('diagnostics'))
    found = None
    for _, _, m in messages:
        for status in deserialize_message(m.data, DiagnosticArray).status:
            if status.name.endswith(': driver'):
                for kv in status.values:
                    if kv.key == f'{clutch}.slip_energy_j':
                        found = (m.log_time, float(kv.value))
    return found


def summarize(path):
    """Read one node's recording; return its LaunchSummary (ValueError: no ramp in it)."""
    import numpy as np
    from ..core.elements.clutch import Clutch
    from ..files.chain_recording import read_chain
    from ..files.description import from_values
    rec = read_chain(path)
    thr_times, _ = rec.received.get(THROTTLE_TOPIC, (np.array([]), None))
    if len(thr_times) < 2:
        raise ValueError(f'{path}: no throttle ramp recorded')
    window = (rec.stamps >= thr_times[0]) & (rec.stamps <= thr_times[-1])
    if window.sum() < 2:
        raise ValueError(f'{path}: no ticks within the ramp')
    t = (rec.stamps[window] - thr_times[0]) / 1e9
    speeds = rec.speeds[window]
    engine = speeds[:, rec.names.index('engine')]
    k = int(np.argmin(engine))
    car = from_values(rec.parameters)
    clutch = next(c for c in car.couplings if isinstance(c, Clutch))
    a, b = (rec.names.index(n) for n in clutch.between)
    slipping = np.abs(speeds[:, a] - speeds[:, b]) > STUCK
    pedal_times, pedal = _float64s(path, CLUTCH_TOPIC)
    held = np.searchsorted(pedal_times, rec.stamps[window], side='right') - 1
    engaged = np.where(held >= 0, pedal[np.maximum(held, 0)], 0.0) > 0.0
    period = 1.0 / float(rec.parameters.get('publish_rate', 1000.0))
    # In real time the recorder drops rather than hold the loop back (under load): the
    # ticks it kept are what is judged, and the count says how many it did not.
    ticks = int(round(t[-1] / period)) + 1
    moving = np.flatnonzero(slipping)
    stuck_from = float(t[moving[-1] + 1]) if moving.size and moving[-1] + 1 < t.size else (
        float('nan') if moving.size else float(t[0]))
    first = np.flatnonzero(engaged)
    slip_time = stuck_from - float(t[first[0]]) if first.size else 0.0
    # The node's count at the window's last tick: the same ticks as the rest of the
    # summary (a /diagnostics report is timed by the wall clock, which a node that lags
    # under load runs ahead of).
    energy_times, energies = _float64s(path, 'drivetrain/clutch_slip_energy')
    last = np.searchsorted(energy_times, rec.stamps[window][-1], side='right') - 1
    energy = ((energy_times[last], energies[last]) if last >= 0
              else _slip_energy(path, clutch.name))
    springs = rec.torques[window]
    radius = float(rec.parameters.get('load.wheel_radius', 0.31))
    return LaunchSummary(
        samples=int(window.sum()), engine_min=float(engine[k]), engine_min_time=float(t[k]),
        stall_speed=float(rec.parameters['engine.stall_speed']),
        ticks=ticks, slip_time=slip_time, stuck_from=stuck_from,
        slip_energy=energy[1] if energy else float('nan'),
        slip_energy_time=float(energy[0] - thr_times[0]) / 1e9 if energy else float('nan'),
        peaks={name: float(np.max(np.abs(springs[:, rec.spring_names.index(name)])))
               for _, name in PEAKS if name in rec.spring_names},
        speed_end=float(speeds[-1, rec.names.index(car.load_inertia)] * radius * 3.6))


def report(paths, procs, duration):
    """Summarize each case from its recording and print it; return {case: LaunchSummary}."""
    summaries = {}
    print()
    print(f'{"":18s} {"recorded ticks":>14s} {"engine min rad/s":>16s} {"stall":>6s} '
          f'{"clutch slips":>12s} {"sticks at":>9s} {"slip energy":>11s}  peak |torque| N*m: '
          + '  '.join(label for label, _ in PEAKS) + '   km/h')
    for name, _ in CASES:
        try:
            s = summarize(paths[name])
        except (OSError, ValueError, StopIteration) as error:
            print(f'{name:18s} no recording ({error}; exit code {procs[name].returncode})')
            continue
        summaries[name] = s
        print(f'{name:18s} {s.samples:6d} of {s.ticks:5d} {s.engine_min:7.1f} at '
              f'{s.engine_min_time:4.2f} s '
              f'{s.stall_speed:6.1f} {s.slip_time:10.2f} s {s.stuck_from:7.2f} s '
              f'{s.slip_energy / 1e3:8.2f} kJ  '
              + '  '.join(f'{s.peaks.get(n, float("nan")):.1f}' for _, n in PEAKS)
              + f'   {s.speed_end:.1f}')
    for name, s in summaries.items():
        if s.engine_min < s.stall_speed or s.engine_min < 0:
            print(f'{name}: the engine fell to {s.engine_min:.1f} rad/s, below its stall speed '
                  f'{s.stall_speed:g} rad/s')
    if summaries and all(s.engine_min >= s.stall_speed > 0 for s in summaries.values()):
        print('the engine stayed above its stall speed in both, in every recorded tick (never '
              "backwards); the slip energy is the node's count at the ramp's last tick")
    print(f'\n(the launch of config/{RUNUP}, {duration:g} s each, node exit codes '
          + ', '.join(f'{n}={p.returncode}' for n, p in procs.items()) + ')')
    return summaries


#: What the spread is reported for: LaunchSummary fields.
SPREAD = ('engine_min', 'slip_time', 'slip_energy')


def spread_text(runs):
    """Format max - min of the engine minimum, slip time and energy, and each peak."""
    lines = ['spread over runs (max - min):  engine min rad/s  slip s  slip J  peaks N*m']
    for name, _ in CASES:
        got = [r[name] for r in runs if name in r]
        if not got:
            continue

        def d(values):
            return max(values) - min(values)
        lines.append(f'  {name:18s} {len(got)} runs  '
                     + '  '.join(f'{d([getattr(s, q) for s in got]):.3g}' for q in SPREAD)
                     + '  ' + '  '.join(f'{d([s.peaks.get(n, 0.0) for s in got]):.3g}'
                                        for _, n in PEAKS))
    return '\n'.join(lines)

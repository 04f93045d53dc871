"""
Benchmark: the node's loop in real time, its speed in fast mode, its memory (parts 2-4), the test rig (part 5).

Usage: .venv/bin/python benchmarks/bench_node.py [--quick] [--profile | --no-profile]
       .venv/bin/python benchmarks/bench_node.py --rig | --smoke   (part 5 alone)

Everything runs in this one invocation, on this machine, and every ratio is
between figures measured in it. The node is `drivetrain_node` (.venv/bin) in
a subprocess; this process listens and drives it.

2  Node loop, realtime mode, 1 kHz publishing, measured for 30 s (8 s with
   --quick) after 2 s (0.5 s) of output, once with recording on and once off
   (both in one run, so the cost of recording is a ratio of one run). The built-in car with load.model
   constant (200 N·m), excitation.amplitude 0 and engine.mean_torque 200, so
   the JointState effort[0] of joint 'engine' is exactly the mean torque Mg;
   this process publishes engine/torque steps alternating 150 and 250 N·m
   every 90-110 ms (random, so a step falls anywhere in the node's 1-ms
   cycle) and subscribes drivetrain/joint_states (best effort, deep queue)
   and the node's /diagnostics. Measured:
   - the output rate: joint_states stamps advance 1 ms a cycle, so the growth
     of (arrival - stamp) between on-time outputs at both ends of the window
     (the least lag of the first and of the last 200) gives the long-run rate:
     resyncs lower it, a stall the loop catches up on does not; also the cycles
     published per wall second, and the node's own count in /diagnostics;
   - the period jitter: the node's wake-to-wake statistics from /diagnostics
     (p50, p99, max over its last 4096 cycles), taken from disjoint
     4096-cycle windows inside the measurement, summarised by their median
     (max: the largest of all); independently, the spacing of the arrivals
     here (callback times) and of the node's publish times (DDS source
     timestamps) over the whole window;
   - late cycles (woken more than half a period late) and resyncs (more than
     100 periods behind: the schedule restarts, those cycles are never run);
   - CPU: the node's psutil cpu_times() (user + system) delta / wall, per
     thread too (Python threads named by creation order); this process's; the
     other processes' on the machine (a lower bound, see Machine) and steal;
   - the latency from an engine/torque message to the first joint_states
     whose effort[0] equals its value (publish call here to the callback here,
     p50/p99), and its parts by the DDS timestamps.
   The floor: a bare Python loop in its own process that only sleeps to
   absolute 1-ms deadlines (time.sleep to the next one; the node's catch-up,
   late and resync rules), for the same duration, alone before the node
   runs; the node's jitter is reported as a ratio to it. The same loop also
   runs beside each node run ("floor beside": the same moment's noise).
3  Fast mode: simulated seconds per wall second over a 300-s drive (60 s with
   --quick) at engine.mean_torque 80 N·m (no input needed; road load, engine
   order 2), publishing at 1 kHz of simulated time: recording on and off,
   with this process listening to joint_states and alone. "loop" is
   timing.duration over the time between the node's start and stop log
   lines; "steady" comes from /diagnostics (simulation.time_s against the
   stamps); "end to end" is over the process's life. The recording-on run
   alone is part 4's run.
4  Memory: fast mode, recording on, 30 simulated minutes (5 with --quick):
   psutil memory_info().rss of the node every 1 s (0.25 s); start (loop
   running), warm (after 10 % of the drive), end and max, the slope over the
   second half, the hour extrapolated from it; what the imports alone cost
   (not with --quick). `make soak` runs the real hour.

5  The test rig: a realtime node (part 2's parameters, recording
   off) under engine/torque steps every 9-11 ms, 15 s a run (4 s with
   --quick), once as shipped and once with each real-time setting
   (realtime.priority, cpu_affinity, lock_memory, switch_interval), then
   under a 10-kHz engine/torque flood (bursts of 10 a millisecond, from its
   own process). Beside each run, the bare 1-ms loop (the floor) in another
   process at the same moment. Latency: the publish call here to the first
   joint_states taken here with that effort (p50/p99/max; a thread that
   waits on that subscription alone, not an executor callback); the node's
   late cycles and resyncs over the window by its /diagnostics; the loop's
   wake lateness p50/p99, late and resyncs. Goals: p50 <= 1.0 ms, p99 <=
   1.2 ms + the loop's lateness p99, and under the flood no resync the loop
   did not also have. Then drivetrain/get_state is called every 20 ms of
   a run of each a realtime and a fast-mode node: the reply time is how
   long a control call (pause, step) waits for the node's executor thread
   while the loop runs; goal: fast mode's p99 <= the realtime node's + 5 ms,
   none unanswered. --rig runs part 5 alone; --smoke runs its baseline, the
   flood and the calls for 1 s each (test_benchmarks.py), and part 6 of the
   launch and the pendulum car for 2.5 s (real time) and 3 simulated s (fast).
6  Described cars (CHAIN_CARS: the RWD car, the launch car with its clutch in
   and in fourth gear, the pendulum car): each in real time at 1 kHz with
   recording for 20 s (8 s with --quick) after 2 s, orders off (the latency
   match), its period p99 against the floor beside it (goal <= 1.5x); and in
   fast mode with recording over 120 simulated s (30 s), orders on (goal >=
   10 simulated s per wall s). --chain runs part 6 alone.

When a goal of part 2 or 3 is missed (not with --quick unless --profile;
never with --no-profile), the node runs once more in-process
(--profile-child: a DrivetrainNode spun as main() spins it), with
perf_counter_ns around each part of its cycle, per-thread CPU by native id,
and its input callbacks and joint_states publishes time-stamped: in realtime
under part 2's steps (also with sys.setswitchinterval(0.5 ms), an experiment
on the GIL's hand-over, and then under cProfile on the loop and executor
threads), and in fast mode as shipped and with the recorder blocking instead
of dropping (an experiment: what a lossless recording costs). The table says
where a cycle's time goes.

Every process that starts rclpy here runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_DOMAIN_ID = 90 + pid % 10 of
this process (children inherit it); every name the node uses, /diagnostics
and /clock included, is remapped under a namespace of this run.
"""

import argparse
import datetime
import json
import os
import platform
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

# -- ROS environment: before anything imports rclpy --------------------------------
_CHILD = any(arg.startswith('--profile-child') or arg.startswith('--floor-child')
             or arg.startswith('--flood-child') for arg in sys.argv[1:])
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
if not _CHILD:                    # a child keeps the domain of the run that started it
    os.environ['ROS_DOMAIN_ID'] = str(90 + os.getpid() % 10)
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
# Without a sourced ROS, the venv holding the ROS wheels is the ament prefix.
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

import numpy as np  # noqa: E402

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
sys.path.insert(0, REPO)

import _results  # noqa: E402 (benchmarks/, the script's own folder)
NODE = os.path.join(os.path.dirname(sys.executable), 'drivetrain_node')
PERIOD_NS = 1_000_000            # 1 kHz
WINDOW = 4096                    # cycles in the node's period statistics (timing.Pacer)
EDGE = 200                       # outputs at each end of a window searched for an on-time one
WARMUP = 2.0                     # s after the first output before measuring (--quick: 0.5)
STEP_VALUES = (150.0, 250.0)     # engine/torque steps, N·m
STEP_EVERY = (0.090, 0.110)      # s between steps, uniformly random
GOAL_RATE_TOLERANCE = 0.005      # within 0.5 % of 1 kHz
GOAL_JITTER_RATIO = 1.5          # node p99 / floor p99
GOAL_LATENCY_P99 = 2.0e-3        # s
GOAL_FAST = 20.0                 # simulated s per wall s, with recording
GOAL_STARTUP = 2.0               # s from the node's process start to its first output
SWITCH_INTERVAL = 0.0005         # the profile's GIL experiment: sys.setswitchinterval, s
MEMORY_ALLOWANCE = (5 * 2**20, 0.05)   # constant memory: the hour within 5 MiB or 5 %

REALTIME_PARAMS = ['load.model:=constant', 'load.torque:=200.0',
                   'engine.mean_torque:=200.0', 'excitation.amplitude:=0.0']
FAST_PARAMS = ['timing.mode:=fast', 'engine.mean_torque:=80.0']


def log(text):
    """Progress on stderr: the table on stdout stays clean."""
    print(text, file=sys.stderr, flush=True)


def percentiles(values, qs=(50, 99)):
    """Return the percentiles (numpy's linear rule, as timing.Pacer) and the max."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return [float('nan')] * (len(qs) + 1)
    return [float(np.percentile(a, q)) for q in qs] + [float(a.max())]


def window_summary(periods, size=WINDOW):
    """p50, p99 (medians over disjoint windows of `size`), max, worst window p99."""
    periods = np.asarray(periods, dtype=float)
    chunks = [periods[i:i + size] for i in range(0, len(periods) - size + 1, size)] \
        or [periods]
    stats = np.array([percentiles(c) for c in chunks])
    return {'p50': float(np.median(stats[:, 0])), 'p99': float(np.median(stats[:, 1])),
            'max': float(stats[:, 2].max()), 'p99_worst': float(stats[:, 1].max()),
            'windows': len(chunks)}


# ======================================================================================
# Child processes
# ======================================================================================

def floor_child(seconds):
    """The floor: a loop that only sleeps to absolute 1-ms deadlines; JSON on stdout."""
    late = resyncs = 0
    max_lateness = 0
    periods, lateness_all = [], []
    start = time.monotonic_ns()
    end = start + int(seconds * 1e9)
    deadline = start + PERIOD_NS
    last = None
    cpu0 = time.process_time()
    while True:
        remaining = deadline - time.monotonic_ns()
        if remaining > 0:
            time.sleep(remaining / 1e9)
        wake = time.monotonic_ns()
        lateness = wake - deadline
        lateness_all.append(lateness)
        if lateness > PERIOD_NS // 2:
            late += 1
        max_lateness = max(max_lateness, lateness)
        if last is not None:
            periods.append(wake - last)
        last = wake
        deadline += PERIOD_NS
        if wake - deadline > 100 * PERIOD_NS:        # the node's resync rule
            resyncs += 1
            deadline = wake + PERIOD_NS
        if wake >= end:
            break
    wall = (time.monotonic_ns() - start) / 1e9
    json.dump({'periods_ns': periods, 'lateness_ns': percentiles(lateness_all),
               'late': late, 'resyncs': resyncs,
               'max_lateness_ns': max_lateness, 'cycles': len(periods) + 1, 'wall': wall,
               'cpu': time.process_time() - cpu0}, sys.stdout)
    return 0


class Section:
    """Per-call wall times (ns) of one wrapped function, and its calls per cycle."""

    def __init__(self):
        self.times = []
        self.enabled = True

    def wrap(self, function):
        clock = time.perf_counter_ns

        def timed(*args, **kwargs):
            if not self.enabled:
                return function(*args, **kwargs)
            start = clock()
            try:
                return function(*args, **kwargs)
            finally:
                self.times.append(clock() - start)
        return timed


def profile_child(spec):
    """
    Run a DrivetrainNode in this process as main() does, timed part by part, then profiled.

    spec: JSON {"ros_args": [...], "phases": [[name, seconds, what], ...], "out": path}
    with what one of 'timed' (perf_counter_ns around Runtime.cycle, the message
    building, each publish and each recorder write; per-thread CPU from psutil
    by native id; the node's input callbacks and joint_states publishes with
    their monotonic times), 'blocking' (the same with the recorder switched to
    Recorder(blocking=True)'s behaviour: write() waits for room instead of
    dropping) and 'cprofile' (cProfile on the loop and executor threads).
    """
    import cProfile
    import pstats

    import psutil
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    import drivetrain_sim
    from drivetrain_sim.ros import node as node_module
    from drivetrain_sim.core import timing
    from drivetrain_sim.ros.spinning import BackgroundSpin
    from drivetrain_sim.ros.take import float64

    spec = json.loads(spec)
    drivetrain_sim.single_threaded_blas()
    rclpy.init(args=['bench_profile', '--ros-args'] + spec['ros_args'],
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    node = node_module.DrivetrainNode(stop_event=stop)

    names = ('cycle total', 'Runtime.cycle', 'publish: build + send + record',
             'rclpy publish() x5', 'Recorder.write() x5', 'pacer wait (sleep)',
             'loop: inputs offered', 'executor: diagnostics')
    sections = {name: Section() for name in names}
    wake_lateness, inputs, joint_pubs, cycle_starts = [], [], [], []
    clock = time.monotonic_ns
    node.runtime.cycle = sections['Runtime.cycle'].wrap(node.runtime.cycle)
    node._publish = sections['publish: build + send + record'].wrap(node._publish)
    for publisher in (node.pub_joints, node.pub_shaft, node.pub_absorber,
                      node.pub_absorber_state, node.pub_speed):
        publisher.publish = sections['rclpy publish() x5'].wrap(publisher.publish)
    publish_joints = node.pub_joints.publish

    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    def joints_publish(msg):
        if sections['cycle total'].enabled:
            # The node publishes CDR bytes (output_encoding): read effort[0] back.
            effort = (deserialize_message(msg, JointState) if isinstance(msg, bytes)
                      else msg).effort[0]
            joint_pubs.append((clock(), effort))
        publish_joints(msg)
    node.pub_joints.publish = joints_publish
    if node.recorder is not None:
        node.recorder.write = sections['Recorder.write() x5'].wrap(node.recorder.write)
    # Inputs are taken by the loop thread: time its offer of each take.
    on_input = sections['loop: inputs offered'].wrap(node._offer)

    def input_callback(taken, now):
        entry = clock()
        on_input(taken, now)
        if sections['cycle total'].enabled:
            for item in taken:
                inputs.append((entry, clock(), float64(item[3])))
    node._offer = input_callback
    # The diagnostics timer holds a bound method taken in __init__: wrap the timer's callback.
    for timer in node.timers:
        timer.callback = sections['executor: diagnostics'].wrap(timer.callback)
    run_cycle = sections['cycle total'].wrap(node._run_cycle)

    original_wait = timing.Pacer.wait
    wait_section = sections['pacer wait (sleep)']

    def wait(pacer):
        due = pacer.deadline_ns
        start = time.perf_counter_ns()
        original_wait(pacer)
        if wait_section.enabled:
            wait_section.times.append(time.perf_counter_ns() - start)
            wake_lateness.append(clock() - due)
    timing.Pacer.wait = wait

    ids = {}
    loop_profile, executor_profile = cProfile.Profile(), cProfile.Profile()
    state = {'profile': False, 'loop_on': False, 'cycles_profiled': 0}
    original_loop = node._loop

    def loop():
        ids['loop'] = threading.get_native_id()
        original_loop()
    node._loop = loop

    def cycle(now):
        if state['profile'] and not state['loop_on']:
            loop_profile.enable()
            state['loop_on'] = True
        if state['loop_on']:
            state['cycles_profiled'] += 1
        if sections['cycle total'].enabled:
            cycle_starts.append(clock())
        run_cycle(now)
    node._run_cycle = cycle

    for section in sections.values():
        section.enabled = False
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = BackgroundSpin(executor, name='drivetrain_executor')
    spinner.start()
    node.start()
    process = psutil.Process()
    time.sleep(1.0)
    ids['executor'] = spinner.thread.native_id
    if node.recorder is not None:
        ids['recorder'] = node.recorder._thread.native_id
    ids['main'] = threading.main_thread().native_id

    def thread_cpu():
        return {t.id: t.user_time + t.system_time for t in process.threads()}

    def comm(tid):
        try:
            with open(f'/proc/{process.pid}/task/{tid}/comm') as f:
                return f.read().strip()
        except OSError:
            return '?'

    def recorder_counts():
        if node.recorder is None:
            return (0, 0)
        status = node.recorder.status()
        return status['written'], status['dropped']

    def timed_phase(seconds):
        for section in sections.values():
            section.times.clear()
            section.enabled = True
        for store in (wake_lateness, inputs, joint_pubs, cycle_starts):
            store.clear()
        cpu0, wall0, proc0 = thread_cpu(), time.monotonic(), process.cpu_times()
        sim0, rec0 = node.runtime.sim.time, recorder_counts()
        stop.wait(seconds)
        cpu1, wall1, proc1 = thread_cpu(), time.monotonic(), process.cpu_times()
        sim1, rec1 = node.runtime.sim.time, recorder_counts()
        for section in sections.values():
            section.enabled = False
        wall = wall1 - wall0
        threads = []
        for tid in sorted(cpu1, key=lambda t: -(cpu1[t] - cpu0.get(t, 0.0))):
            role = next((r for r, i in ids.items() if i == tid), comm(tid))
            threads.append((role, tid, (cpu1[tid] - cpu0.get(tid, 0.0)) / wall))
        timed = {name: list(section.times) for name, section in sections.items()}
        return {
            'cycles': len(timed['cycle total']), 'wall': wall, 'sim': sim1 - sim0,
            'process_cpu': ((proc1.user + proc1.system) - (proc0.user + proc0.system)) / wall,
            'threads': threads[:8],
            'recorder': [rec1[0] - rec0[0], rec1[1] - rec0[1]],
            'sections': {name: {'calls': len(v), 'sum_ns': int(sum(v)),
                                'p50_ns': percentiles(v)[0] if v else None,
                                'p99_ns': percentiles(v)[1] if v else None,
                                'max_ns': percentiles(v)[2] if v else None}
                         for name, v in timed.items()},
            'wake_lateness_ns': percentiles(wake_lateness, (50, 99)) if wake_lateness else None,
            'inputs': list(inputs), 'joint_pubs': list(joint_pubs),
            'cycle_starts': list(cycle_starts)}

    def profiled_phase(seconds):
        def enable_executor_profile():
            executor_profile.enable()
            once.cancel()
        once = node.create_timer(0.001, enable_executor_profile)
        state['profile'] = True
        stop.wait(seconds)
        state['profile'] = False

        def disable_executor_profile():
            executor_profile.disable()
            twice.cancel()
        twice = node.create_timer(0.001, disable_executor_profile)
        time.sleep(0.2)
        return state['cycles_profiled']

    result = {'switch_interval': sys.getswitchinterval(), 'mode': node.mode,
              'recording': node.recorder is not None, 'phases': {}}
    for name, seconds, what in spec['phases']:
        if stop.is_set():
            break
        if what == 'cprofile':
            result['cycles_profiled'] = profiled_phase(seconds)
            continue
        # An experiment on the GIL's hand-over: the node itself keeps Python's default.
        sys.setswitchinterval(SWITCH_INTERVAL if what == 'switch' else result['switch_interval'])
        if what == 'blocking' and node.recorder is not None:
            node.recorder._blocking = True      # an experiment here, not the node's setting
        result['phases'][name] = timed_phase(seconds)
    stop.set()
    node.stop()
    if state['loop_on']:
        loop_profile.disable()
    spinner.stop()
    node.destroy_node()
    rclpy.try_shutdown()

    idle = ('<built-in method time.sleep>', "<method 'wait' of '_thread.lock' objects>",
            '<built-in method rclpy._rclpy_pybind11.wait>')

    def top(profile, n, per):
        stats = pstats.Stats(profile)
        files, rows, waiting = {}, [], 0.0
        for (filename, line, name), (cc, nc, tt, ct, callers) in stats.stats.items():
            short = os.path.basename(filename) if filename != '~' else 'builtins'
            if '/rclpy/' in filename:
                short = 'rclpy/' + short
            label = f'{short}:{line}({name})' if filename != '~' else name
            if label in idle:
                waiting += tt
                continue
            files[short] = files.get(short, 0.0) + tt
            rows.append((tt, nc, label))
        total = sum(tt for tt, _, _ in rows) or 1e-12
        rows.sort(reverse=True)
        return {'busy_s': total, 'idle_s': waiting, 'per': per,
                'files': sorted(((v / total, k) for k, v in files.items()), reverse=True)[:8],
                'functions': [(tt / total, nc / max(per, 1), label)
                              for tt, nc, label in rows[:n]]}

    if 'cycles_profiled' in result:
        result['loop_profile'] = top(loop_profile, 14, result['cycles_profiled'])
        result['executor_profile'] = top(executor_profile, 6, result['cycles_profiled'])
    with open(spec['out'], 'w') as f:
        json.dump(result, f)
    return 0


# ======================================================================================
# The measuring side (this process)
# ======================================================================================

def ros():
    """Import rclpy and the messages once, in the measuring process."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    rclpy.init()
    return rclpy, QoSProfile, HistoryPolicy, ReliabilityPolicy


class Listener:
    """
    A node here: joint_states, /diagnostics, and engine/torque steps (optional).

    With take=True joint_states is taken by a thread of its own that waits on
    it alone (ros.take.Taker, as the node takes its inputs), not by an executor
    callback: part 5's client, whose own overhead should not be the node's.
    """

    def __init__(self, ns, joints=True, steps=False, take=False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64
        from drivetrain_sim.ros.spinning import BackgroundSpin
        self.Float64 = Float64
        self.node = rclpy.create_node('bench_listener', namespace=ns)
        self.joints = []           # (callback mono ns, stamp ns, source ns, received ns,
        self.diagnostics = []      # effort[0], callback system ns); (mono ns, values)
        self.steps = []            # (mono ns, system ns, value)
        self.first_joint = threading.Event()
        best_effort = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                                 reliability=ReliabilityPolicy.BEST_EFFORT)
        self._taker = self._take_thread = None
        if joints and take:
            from drivetrain_sim.ros.take import Taker
            self._taker = Taker(self.node)
            sub = self._taker.subscribe(JointState, 'drivetrain/joint_states', best_effort)
            self._closing = threading.Event()
            self._take_thread = threading.Thread(target=self._take_joints, args=(sub,),
                                                 daemon=True)
        elif joints:
            self.node.create_subscription(JointState, 'drivetrain/joint_states',
                                          self._on_joints, best_effort)
        self.node.create_subscription(DiagnosticArray, 'diagnostics', self._on_diag, 50)
        input_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                               reliability=ReliabilityPolicy.BEST_EFFORT)
        self.torque = (self.node.create_publisher(Float64, 'engine/torque', input_qos)
                       if steps else None)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.spinner = BackgroundSpin(self.executor)
        self.spinner.start()
        if self._take_thread is not None:
            self._take_thread.start()
        self._stepping = threading.Event()
        self._step_thread = None

    def _take_joints(self, sub):
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        while not self._closing.is_set():
            self._taker.wait(0.1)
            with sub.handle:
                while (got := sub.handle.take_message(sub.msg_type, True)) is not None:
                    now, wall = time.monotonic_ns(), time.time_ns()
                    data, info = got
                    self._on_joints(deserialize_message(data, JointState), info, now, wall)

    def _on_joints(self, msg, info, now=None, wall=None):
        now = time.monotonic_ns() if now is None else now
        wall = time.time_ns() if wall is None else wall
        self.joints.append((now, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                            info['source_timestamp'], info['received_timestamp'],
                            msg.effort[0], wall))
        self.first_joint.set()

    def _on_diag(self, msg):
        now = time.monotonic_ns()
        values = {'stamp_ns': msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec}
        # Read as the node names its statuses (ros.diagnostics), so a rename there is
        # followed here, and a key this benchmark needs that goes missing fails its smoke
        # run in the test suite.
        from drivetrain_sim.ros.diagnostics import parts_of
        for part, (level, _, items) in parts_of(msg.status).items():
            values[part + '.level'] = level
            values.update({f'{part}.{key}': value for key, value in items.items()})
        self.diagnostics.append((now, values))

    def start_steps(self, seed=7, every=STEP_EVERY):
        """Publish engine/torque steps (alternating values, random spacing) from a thread."""
        rng = random.Random(seed)

        def run():
            k = 0
            while not self._stepping.wait(rng.uniform(*every)):
                value = STEP_VALUES[k % 2]
                k += 1
                self.steps.append((time.monotonic_ns(), time.time_ns(), value))
                self.torque.publish(self.Float64(data=value))
        self._step_thread = threading.Thread(target=run, daemon=True)
        self._step_thread.start()

    def stop_steps(self):
        self._stepping.set()
        if self._step_thread is not None:
            self._step_thread.join()

    def close(self):
        self.stop_steps()
        if self._take_thread is not None:
            self._closing.set()
            self._taker.wake()
            self._take_thread.join()
            self._taker.destroy()
        self.spinner.stop()
        self.node.destroy_node()


def start_node(ns, params, log_path, profile_spec=None):
    """Start drivetrain_node (or the profile child) in namespace ns; return the Popen."""
    ros_args = ['-r', f'__ns:={ns}', '-r', f'/diagnostics:={ns}/diagnostics',
                '-r', f'/clock:={ns}/clock']
    for p in params:
        ros_args += ['-p', p]
    if profile_spec is not None:
        profile_spec = dict(profile_spec, ros_args=ros_args)
        command = [sys.executable, os.path.abspath(__file__),
                   '--profile-child=' + json.dumps(profile_spec)]
    else:
        command = [NODE, '--ros-args'] + ros_args
    out = open(log_path, 'w')
    proc = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, env=dict(os.environ))
    proc.log_file, proc.log_path = out, log_path
    return proc


def stop_node(proc, timeout=30.0):
    """SIGINT the node and wait; return (exit code, seconds to exit, its log text)."""
    start = time.monotonic()
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = f'killed after {timeout:g} s'
        proc.wait()
    took = time.monotonic() - start
    proc.log_file.close()
    with open(proc.log_path) as f:
        return code, took, f.read()


def start_floor(seconds):
    return subprocess.Popen([sys.executable, os.path.abspath(__file__),
                             f'--floor-child={seconds}'], stdout=subprocess.PIPE,
                            env=dict(os.environ))


def finish_floor(proc):
    out, _ = proc.communicate(timeout=120)
    result = json.loads(out)
    periods = np.asarray(result['periods_ns'], dtype=float) / 1e9
    result['window'] = window_summary(periods)
    result['full'] = percentiles(periods)
    result['rate'] = result['cycles'] / result['wall']
    result['cpu_frac'] = result['cpu'] / result['wall']
    del result['periods_ns']
    return result


def wait_for(event, timeout, proc, what):
    if not event.wait(timeout):
        code, _, text = stop_node(proc)
        raise SystemExit(f'{what}: no output within {timeout:g} s (exit {code}):\n{text[-2000:]}')


def mcap_counts(path):
    """Messages per topic in a closed MCAP file, by its summary (None if unreadable)."""
    try:
        from mcap.reader import make_reader
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
        counts = summary.statistics.channel_message_counts
        return {summary.channels[cid].topic: n for cid, n in counts.items()}
    except Exception:  # noqa: B902 - a bad file is a figure in the table, not a crash
        return None


def mcap_log_times(path, topic):
    """Log times (ns) of one topic's messages in an MCAP file, in file order."""
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        return np.array([m.log_time for _, _, m in make_reader(f).iter_messages(topics=[topic])],
                        dtype=np.int64)


def parse_recorder(text):
    """The node's last 'recording closed: PATH, N messages, D dropped' log line."""
    import re
    found = re.findall(r'recording (\w+): (\S+), (\d+) messages, (\d+) dropped', text)
    if not found:
        return None
    state, path, written, dropped = found[-1]
    return {'state': state, 'path': path.rstrip(','), 'written': int(written),
            'dropped': int(dropped)}


class Machine:
    """
    CPU of the other processes on the machine, and this one's, between two points.

    Others: every process but this one and its children that is alive at the
    end, by its own cpu_times (user + system) since the start (all of it for
    one started since), as a fraction of one core: a lower bound, as a process
    that ended in between is not counted (counting reaped children's times
    instead would add whole lifetimes). /proc/stat's busy time is not used:
    here it reported less busy time than this run's own processes used. Steal
    is /proc/stat's: time the hypervisor gave to other guests.
    """

    def __init__(self):
        import psutil
        self.psutil = psutil
        self.me = psutil.Process()
        self.t0 = self._read()

    def _read(self):
        times = {}
        for proc in self.psutil.process_iter(['cpu_times']):
            t = proc.info['cpu_times']
            if t is not None:
                times[proc.pid] = t.user + t.system
        mine = self.me.cpu_times()
        return time.monotonic(), times, self.psutil.cpu_times().steal, mine.user + mine.system

    def done(self):
        """Return (others, steal, this process) as fractions of one core over the interval."""
        t1 = self._read()
        wall = t1[0] - self.t0[0]
        ours = {self.me.pid} | {c.pid for c in self.me.children(recursive=True)}
        before = self.t0[1]
        others = sum(v - before.get(pid, 0.0) for pid, v in t1[1].items() if pid not in ours
                     and v >= before.get(pid, 0.0))
        return others / wall, (t1[2] - self.t0[2]) / wall, (t1[3] - self.t0[3]) / wall


def thread_roles(pid, cpu0, cpu1, wall, recording):
    """
    Per-thread CPU of the node; Python threads named by creation order.

    The node's Python threads carry the process name; the last ones created
    are, in order, the recorder (recording on), the executor and the loop
    (node.main); the profile section checks this by native id.
    """
    names = {}
    for tid in cpu1:
        try:
            with open(f'/proc/{pid}/task/{tid}/comm') as f:
                names[tid] = f.read().strip()
        except OSError:
            names[tid] = '?'
    python = sorted(t for t, n in names.items() if n == names.get(pid))
    roles = ['loop', 'executor'] + (['recorder'] if recording else [])
    label = {tid: role for tid, role in zip(python[::-1], roles)}
    label[pid] = 'main'
    use = {}
    for tid in cpu1:
        role = label.get(tid, 'DDS' if names[tid].startswith('dds.') else 'other')
        use[role] = use.get(role, 0.0) + (cpu1[tid] - cpu0.get(tid, 0.0)) / wall
    return use


# -- part 2 -------------------------------------------------------------------------

def match_steps(steps, arrivals, efforts, end_ns):
    """For each step (mono ns, ..., value): the index of the first arrival with its value."""
    found = []
    for k, step in enumerate(steps):
        mono, value = step[0], step[-1]
        limit = steps[k + 1][0] if k + 1 < len(steps) else end_ns
        i = int(np.searchsorted(arrivals, mono, side='right'))
        hits = np.nonzero(efforts[i:] == value)[0]
        j = i + int(hits[0]) if hits.size else None
        found.append(None if j is None or arrivals[j] > limit else j)
    return found


def realtime_run(tag, seconds, recording, directory, warmup=WARMUP, extra=()):
    """One realtime node run, measured for `seconds` after `warmup`; return its figures."""
    import psutil
    ns = f'/bench{os.getpid()}_{tag}'
    path = os.path.join(directory, f'{tag}.mcap')
    params = list(REALTIME_PARAMS) + list(extra) + (['recording.enabled:=true', f'recording.path:={path}']
                                      if recording else [])
    listener = Listener(ns, steps=True)
    started_ns = time.monotonic_ns()
    proc = start_node(ns, params, os.path.join(directory, f'{tag}.log'))
    wait_for(listener.first_joint, 30.0, proc, tag)
    startup = (listener.joints[0][0] - started_ns) / 1e9
    time.sleep(warmup)
    ps = psutil.Process(proc.pid)
    floor = start_floor(seconds)
    machine = Machine()
    cpu0, w0 = ps.cpu_times(), time.monotonic_ns()
    threads0 = {t.id: t.user_time + t.system_time for t in ps.threads()}
    listener.start_steps()
    time.sleep(seconds)
    cpu1, w1 = ps.cpu_times(), time.monotonic_ns()
    threads1 = {t.id: t.user_time + t.system_time for t in ps.threads()}
    others, steal, mine = machine.done()
    wall = (w1 - w0) / 1e9
    roles = thread_roles(proc.pid, threads0, threads1, wall, recording)
    listener.stop_steps()
    time.sleep(0.1)                       # the last outputs arrive
    code, exit_s, text = stop_node(proc)
    listener.close()
    floor_result = finish_floor(floor)

    # Outputs in the window.
    joints = [j for j in listener.joints if w0 <= j[0] <= w1]
    arrival = np.array([j[0] for j in joints], dtype=np.int64)
    stamps = np.array([j[1] for j in joints], dtype=np.int64)
    source = np.array([j[2] for j in joints], dtype=np.int64)
    span_wall = (arrival[-1] - arrival[0]) / 1e9
    cycles_published = round((stamps[-1] - stamps[0]) / PERIOD_NS)
    r = {'tag': tag, 'recording': recording, 'wall': wall, 'code': code, 'exit_s': exit_s,
         'startup': startup}
    r['rate_count'] = cycles_published / span_wall
    # The long-run rate: how far the outputs fell behind the wall clock, from the lag
    # (arrival - stamp) of on-schedule outputs at both ends of the window. A stall the
    # loop catches up on is an excursion above that lag (cleared within ~50 ms, as a
    # stall of more than 100 periods is a resync); a resync raises it for good. The
    # least lag over the first and last EDGE outputs is the on-schedule one.
    lag = (arrival - arrival[0]) - (stamps - stamps[0])
    a, b = int(np.argmin(lag[:EDGE])), len(lag) - EDGE + int(np.argmin(lag[-EDGE:]))
    drift = (lag[b] - lag[a]) / (arrival[b] - arrival[a])
    r['rate_stamps'] = 1e9 / PERIOD_NS / (1.0 + drift)
    r['rate_received'] = (len(stamps) - 1) / span_wall
    r['received'], r['lost'] = len(stamps), cycles_published + 1 - len(stamps)
    r['arrival'] = percentiles(np.diff(arrival) / 1e9)
    r['source'] = percentiles(np.diff(source) / 1e9)

    # The node's own figures from /diagnostics.
    diags = [(t, v) for t, v in listener.diagnostics if w0 <= t <= w1 + 2e8]
    first, last = diags[0][1], diags[-1][1]
    r['rate_node'] = ((int(last['timing.published']) - int(first['timing.published']))
                      / ((last['stamp_ns'] - first['stamp_ns']) / 1e9))
    r['late'] = int(last['timing.late_cycles']) - int(first['timing.late_cycles'])
    r['resyncs'] = int(last['timing.resyncs']) - int(first['timing.resyncs'])
    r['max_lateness_ms'] = float(last['timing.max_lateness_ms'])
    # Disjoint windows: a diagnostics message every WINDOW+100 cycles, the first one
    # whose 4096 periods all lie inside the measurement.
    chosen, next_ok = [], w0 + (WINDOW + 100) * PERIOD_NS
    for t, v in diags:
        if t >= next_ok:
            chosen.append(v)
            next_ok = t + (WINDOW + 100) * PERIOD_NS
    chosen = chosen or [last]
    win = np.array([[float(v['timing.period_p50_ms']), float(v['timing.period_p99_ms']),
                     float(v['timing.period_max_ms'])] for v in chosen]) / 1e3
    r['node_period'] = {'p50': float(np.median(win[:, 0])), 'p99': float(np.median(win[:, 1])),
                        'max': max(float(v['timing.period_max_ms']) for _, v in diags) / 1e3,
                        'p99_worst': float(win[:, 1].max()), 'windows': len(chosen)}

    # CPU: the node, its threads, and the rest of the machine.
    r['cpu'] = ((cpu1.user + cpu1.system) - (cpu0.user + cpu0.system)) / wall
    r['roles'] = roles
    r['others'] = others
    r['steal'], r['bench_cpu'] = steal, mine

    # Latency: each step to the first joint_states (callback) with effort[0] == its value.
    all_arrival = np.array([j[0] for j in listener.joints], dtype=np.int64)
    all_effort = np.array([j[4] for j in listener.joints], dtype=float)
    steps = [s for s in listener.steps if w0 <= s[0] <= w1]
    lat, node_part, dds_part, exec_part = [], [], [], []
    matched = match_steps(steps, all_arrival, all_effort, w1 + int(3e8))
    for (mono, sys_ns, value), j in zip(steps, matched):
        if j is None:
            continue
        item = listener.joints[j]
        lat.append((item[0] - mono) / 1e9)
        node_part.append((item[2] - sys_ns) / 1e9)
        dds_part.append((item[3] - item[2]) / 1e9)
        exec_part.append((item[5] - item[3]) / 1e9)
    r['latency'] = percentiles(lat)
    r['latency_n'], r['latency_missed'] = len(lat), matched.count(None)
    r['latency_parts'] = [percentiles(x) for x in (node_part, dds_part, exec_part)]

    # Recording: what the node says and what the file holds, against what was sent here.
    if recording:
        r['recorder'] = parse_recorder(text)
        counts = mcap_counts(path) if os.path.exists(path) else None
        r['file_counts'] = counts
        if counts:
            r['file_joints'] = counts.get(f'{ns}/drivetrain/joint_states')
            r['file_torque'] = counts.get(f'{ns}/engine/torque')
            r['file_total'] = sum(counts.values())
        r['received_total'] = len(listener.joints)
        r['steps_total'] = len(listener.steps)
        try:
            logged = np.sort(mcap_log_times(path, f'{ns}/drivetrain/joint_states'))
            here = np.array([j[1] for j in listener.joints], dtype=np.int64)
            r['file_gaps'] = int(np.count_nonzero(np.diff(logged) != PERIOD_NS))
            r['file_missing'] = int(np.count_nonzero(~np.isin(here, logged)))
        except Exception as error:  # noqa: B902 - reported, not fatal
            r['file_gaps'] = r['file_missing'] = f"unreadable: {error!r}"
        try:
            os.remove(path)
        except OSError:
            pass
    r['floor'] = floor_result
    return r


def profile_realtime(timed, profiled, directory):
    """The profile child in realtime mode, recording on, under part 2's torque steps."""
    ns = f'/bench{os.getpid()}_prt'
    out = os.path.join(directory, 'profile_rt.json')
    path = os.path.join(directory, 'profile_rt.mcap')
    params = list(REALTIME_PARAMS) + ['recording.enabled:=true', f'recording.path:={path}']
    phases = [['realtime', timed, 'timed'],
              [f'realtime, switch {SWITCH_INTERVAL * 1e3:g} ms', timed, 'switch']] + (
        [['cprofile', profiled, 'cprofile']] if profiled else [])
    listener = Listener(ns, steps=True)
    proc = start_node(ns, params, os.path.join(directory, 'profile_rt.log'),
                      {'phases': phases, 'out': out})
    wait_for(listener.first_joint, 30.0, proc, 'profile (realtime)')
    listener.start_steps()
    try:
        proc.wait(2 * timed + profiled + 30.0)
    except subprocess.TimeoutExpired:
        pass
    code, _, text = stop_node(proc)
    listener.close()
    if not os.path.exists(out):
        log(f'profile child wrote nothing (exit {code}):\n' + text[-2000:])
        return None
    with open(out) as f:
        result = json.load(f)
    arrivals = np.array([j[0] for j in listener.joints], dtype=np.int64)
    efforts = np.array([j[4] for j in listener.joints], dtype=float)
    for phase in result['phases'].values():
        phase.update(latency_decomposition(phase, listener.steps, arrivals, efforts))
    return result


def latency_decomposition(phase, steps, arrivals, efforts):
    """Step -> node input callback -> the cycle applying it -> its publish -> here (s)."""
    inputs = phase.pop('inputs')
    pubs = np.array([t for t, _ in phase['joint_pubs']], dtype=np.int64)
    pub_effort = np.array([e for _, e in phase.pop('joint_pubs')], dtype=float)
    starts = np.array(phase.pop('cycle_starts'), dtype=np.int64)
    entries = np.array([i[0] for i in inputs], dtype=np.int64)
    parts = [[] for _ in range(6)]
    window = [s for s in steps if len(pubs) and pubs[0] <= s[0] <= pubs[-1]]
    for mono, _, value in window:
        k = int(np.searchsorted(entries, mono))
        while k < len(inputs) and inputs[k][2] != value:
            k += 1
        if k >= len(inputs):
            continue
        entry, done, _ = inputs[k]
        i = int(np.searchsorted(pubs, entry))
        hits = np.nonzero(pub_effort[i:] == value)[0]
        if not hits.size:
            continue
        pub = int(pubs[i + int(hits[0])])
        start = int(starts[max(0, int(np.searchsorted(starts, pub, side='right')) - 1)])
        a = int(np.searchsorted(arrivals, pub))
        hits = np.nonzero(efforts[a:] == value)[0]
        if not hits.size:
            continue
        here = int(arrivals[a + int(hits[0])])
        for store, x in zip(parts, (entry - mono, done - entry, start - done, pub - start,
                                    here - pub, here - mono)):
            store.append(x / 1e9)
    return {'latency_parts': [percentiles(x) for x in parts], 'latency_n': len(parts[0]),
            'cycle_spacing': percentiles(np.diff(starts) / 1e9) if len(starts) > 1 else None}


def profile_fast(seconds, directory):
    """The profile child in fast mode, recording on: as shipped, then a blocking recorder."""
    ns = f'/bench{os.getpid()}_pfast'
    out = os.path.join(directory, 'profile_fast.json')
    path = os.path.join(directory, 'profile_fast.mcap')
    params = list(FAST_PARAMS) + ['recording.enabled:=true', f'recording.path:={path}']
    phases = [['fast, as shipped', seconds, 'timed'], ['fast, blocking recorder', seconds,
                                                       'blocking']]
    proc = start_node(ns, params, os.path.join(directory, 'profile_fast.log'),
                      {'phases': phases, 'out': out})
    try:
        proc.wait(2 * seconds + 30.0)
    except subprocess.TimeoutExpired:
        pass
    code, _, text = stop_node(proc)
    try:
        os.remove(path)
    except OSError:
        pass
    if not os.path.exists(out):
        log(f'profile child wrote nothing (exit {code}):\n' + text[-2000:])
        return None
    with open(out) as f:
        result = json.load(f)
    for phase in result['phases'].values():
        for key in ('inputs', 'joint_pubs', 'cycle_starts'):
            del phase[key]
    return result


# -- part 3 and 4 ----------------------------------------------------------------------

def steady_rate(diags, limit=None):
    """Simulated s per wall s between the first and the last /diagnostics (time_s <= limit)."""
    sim = [(v['stamp_ns'] / 1e9, float(v['simulation.time_s'])) for _, v in diags]
    sim = [x for x in sim if x[1] > 0.0 and (limit is None or x[1] <= limit)]
    if len(sim) < 2:
        return float('nan')
    return (sim[-1][1] - sim[0][1]) / (sim[-1][0] - sim[0][0])


def loop_rate(text, duration):
    """Simulated s per wall s between the node's start and stop log lines (ROS time stamps)."""
    import re
    start = re.search(r'\[INFO\] \[(\d+\.\d+)\] \[[^]]*\]: fast mode', text)
    stop = re.search(r'\[INFO\] \[(\d+\.\d+)\] \[[^]]*\]: timing.duration .* reached', text)
    if not (start and stop):
        return float('nan')
    return duration / (float(stop.group(1)) - float(start.group(1)))


def fast_run(tag, duration, recording, directory, joints=True, rss_every=None, extra=()):
    """One fast-mode node run to timing.duration; return its figures (and RSS samples)."""
    import psutil
    ns = f'/bench{os.getpid()}_{tag}'
    path = os.path.join(directory, f'{tag}.mcap')
    params = list(FAST_PARAMS) + list(extra) + [f'timing.duration:={duration}']
    if recording:
        params += ['recording.enabled:=true', f'recording.path:={path}']
    listener = Listener(ns, joints=joints)
    time.sleep(0.1)                      # the listener exists before the node publishes
    machine = Machine()
    t_start = time.monotonic()
    proc = start_node(ns, params, os.path.join(directory, f'{tag}.log'))
    ps = psutil.Process(proc.pid)
    rss, cpu_last = [], None
    while proc.poll() is None:
        try:
            mem = ps.memory_info().rss
            cpu_last = ps.cpu_times()
        except psutil.Error:
            break
        rss.append((time.monotonic_ns(), mem))
        time.sleep(rss_every or 0.1)
    code = proc.wait()
    t_end = time.monotonic()
    others, steal, mine = machine.done()
    time.sleep(0.2)
    listener.close()
    proc.log_file.close()
    with open(proc.log_path) as f:
        text = f.read()
    diags = [(t, v) for t, v in listener.diagnostics if 'simulation.time_s' in v]
    r = {'tag': tag, 'recording': recording, 'listener': joints, 'duration': duration,
         'code': code, 'life': t_end - t_start}
    r['end_to_end'] = duration / r['life']
    r['loop'] = loop_rate(text, duration)
    # After the listener's first output, if any: then it is matched and receiving.
    after = listener.joints[0][0] if listener.joints else 0
    r['steady'] = steady_rate([(t, v) for t, v in diags if t >= after])
    r['diags'] = diags
    r['cpu'] = ((cpu_last.user + cpu_last.system) / r['life']) if cpu_last else float('nan')
    r['others'] = others
    r['steal'], r['bench_cpu'] = steal, mine
    if joints:
        r['received'] = len(listener.joints)
        r['published'] = round(duration * 1000)
    if recording:
        r['recorder'] = parse_recorder(text)
        counts = mcap_counts(path) if os.path.exists(path) else None
        r['file_total'] = sum(counts.values()) if counts else None
        r['file_bytes'] = os.path.getsize(path) if os.path.exists(path) else None
        try:
            os.remove(path)
        except OSError:
            pass
    if rss_every:
        # Simulated time at each RSS sample, interpolated from /diagnostics (mono, time_s).
        dm = np.array([t for t, v in diags], dtype=float)
        ds = np.array([float(v['simulation.time_s']) for _, v in diags])
        # Samples after the last /diagnostics are the node shutting down: left out.
        end = dm[-1] if len(dm) else float('inf')
        r['rss'] = [(float(np.interp(t, dm, ds, left=0.0, right=duration)) if len(dm)
                     else 0.0, mem) for t, mem in rss if t <= end]
    return r


def memory_summary(samples, duration):
    """Start (loop running), warm, end, max RSS; slope after warm-up; the hour extrapolated."""
    running = [(s, m) for s, m in samples if s > 0.0]
    warm = [(s, m) for s, m in running if s >= 0.1 * duration] or running
    half = [(s, m) for s, m in running if s >= 0.5 * duration]
    if len(half) < 3:
        half = running[len(running) // 2:]

    def fit(points):
        s = np.array([x for x, _ in points])
        m = np.array([y for _, y in points], dtype=float)
        return float(np.polyfit(s, m, 1)[0]) if len(s) >= 2 and np.ptp(s) > 0 else 0.0
    slope = fit(half)
    first_half = [(s, m) for s, m in warm if s <= 0.5 * duration]
    end_s, end_m = running[-1]
    # A few points of the curve, at tenths of the drive.
    marks = []
    for k in range(0, 11):
        target = k * duration / 10
        best = min(running, key=lambda x: abs(x[0] - target))
        if not marks or best != marks[-1]:
            marks.append(best)
    return {'first': samples[0][1], 'start': running[0][1], 'warm': warm[0][1],
            'warm_s': warm[0][0], 'end': end_m, 'end_s': end_s,
            'max': max(mm for _, mm in samples), 'slope': slope,
            'slope_first': fit(first_half) if len(first_half) >= 2 else float('nan'),
            'hour': end_m + slope * (3600.0 - end_s), 'samples': len(samples), 'marks': marks}


# ======================================================================================
# Report
# ======================================================================================

def machine_lines():
    import importlib.metadata as md
    try:
        with open('/proc/cpuinfo') as f:
            model = next(line.split(':', 1)[1].strip() for line in f
                         if line.startswith('model name'))
    except (OSError, StopIteration):
        model = platform.processor()

    def v(name):
        try:
            return md.version(name)
        except md.PackageNotFoundError:
            return '?'
    load = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    return [
        f'date      {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC',
        f'machine   {platform.platform()}; {model}; {os.cpu_count()} CPUs '
        f'({len(os.sched_getaffinity(0))} usable); load average at start {load}',
        f'python    {platform.python_version()}; rclpy {v("ros-rclpy")} (ROS 2 Kilted '
        f'wheels); rmw_fastrtps_cpp {v("ros-rmw-fastrtps-cpp")}; psutil {v("psutil")}; '
        f'mcap {v("mcap")}',
        f'ROS       {os.environ["RMW_IMPLEMENTATION"]}, ROS_DOMAIN_ID '
        f'{os.environ["ROS_DOMAIN_ID"]}, ROS_AUTOMATIC_DISCOVERY_RANGE LOCALHOST, '
        f'namespaces /bench{os.getpid()}_*',
    ]


def ms(x, digits=3):
    return f'{x * 1e3:.{digits}f}'


def pct(x):
    return f'{x * 100:.1f}'


class Table:
    """Rows of a label and right-aligned cells."""

    def __init__(self, out, label_width, cell_width):
        self.out, self.lw, self.cw = out, label_width, cell_width

    def header(self, *cells):
        self.out.append(f'{"":{self.lw}}' + ''.join(f'{c:>{self.cw}}' for c in cells))

    def row(self, label, *cells):
        self.out.append(f'{label:{self.lw}}' + ''.join(f'{c:>{self.cw}}' for c in cells))


def part2_lines(out, seconds, floor, runs, warmup):
    on, off = runs
    fl_on, fl_off = on['floor'], off['floor']
    out += ['', f'2. Node loop, realtime mode, 1 kHz publishing: {seconds:g} s measured per run, '
            f'after {warmup:g} s of output.',
            '   The node: built-in car, load.model constant 200 N·m, excitation.amplitude 0, '
            'engine/torque steps',
            f'   {STEP_VALUES[0]:g}/{STEP_VALUES[1]:g} N·m every {STEP_EVERY[0] * 1e3:g}-'
            f'{STEP_EVERY[1] * 1e3:g} ms from this process, which subscribes joint_states '
            '(best effort).',
            '   Floor: a bare Python loop sleeping to absolute 1-ms deadlines in its own process, '
            'alone before',
            '   the node runs, and beside each node run. Period p50/p99: median over disjoint '
            '4096-cycle windows',
            "   (the node's /diagnostics; the floor's periods cut the same way); max: over all "
            'of them.', '']
    t = Table(out, 40, 17)
    na = '-'
    t.header('recording on', 'recording off', 'floor alone', 'floor beside on',
             'floor beside off')
    floors = (floor, fl_on, fl_off)
    t.row('output rate, Hz (stamps vs arrivals)', f'{on["rate_stamps"]:.2f}',
          f'{off["rate_stamps"]:.2f}', *(f'{f["rate"]:.2f}' for f in floors))
    t.row('  cycles published / wall, Hz', f'{on["rate_count"]:.2f}', f'{off["rate_count"]:.2f}',
          na, na, na)
    t.row('  received here, Hz (lost)', f'{on["rate_received"]:.2f} ({on["lost"]})',
          f'{off["rate_received"]:.2f} ({off["lost"]})', na, na, na)
    t.row("  node's own count, Hz", f'{on["rate_node"]:.2f}', f'{off["rate_node"]:.2f}',
          na, na, na)
    for key, label in (('p50', 'p50'), ('p99', 'p99'), ('max', 'max'),
                       ('p99_worst', 'p99, worst window')):
        t.row(f'period {label}, ms', ms(on['node_period'][key]), ms(off['node_period'][key]),
              *(ms(f['window'][key]) for f in floors))
    t.row('  windows', str(on['node_period']['windows']), str(off['node_period']['windows']),
          *(str(f['window']['windows']) for f in floors))
    t.row('period p99 / max over the whole run, ms', na, na,
          *(f'{ms(f["full"][1])} / {ms(f["full"][2], 1)}' for f in floors))
    for i, label in enumerate(('p50', 'p99', 'max')):
        t.row(f'arrivals here, spacing {label}, ms', ms(on['arrival'][i]), ms(off['arrival'][i]),
              na, na, na)
    for i, label in enumerate(('p50', 'p99', 'max')):
        t.row(f'node publish times, spacing {label}', ms(on['source'][i]), ms(off['source'][i]),
              na, na, na)
    t.row('late cycles (> 0.5 ms late)', str(on['late']), str(off['late']),
          *(str(f['late']) for f in floors))
    t.row('resyncs (> 100 periods behind)', str(on['resyncs']), str(off['resyncs']),
          *(str(f['resyncs']) for f in floors))
    t.row('wake-up lateness p50 / p99, ms', na, na,
          *(f'{ms(f["lateness_ns"][0] / 1e9)} / {ms(f["lateness_ns"][1] / 1e9)}' for f in floors))
    t.row('max lateness, ms (since start)', f'{on["max_lateness_ms"]:.2f}',
          f'{off["max_lateness_ms"]:.2f}', *(f'{f["max_lateness_ns"] / 1e6:.2f}' for f in floors))
    t.row('CPU, % of one core', pct(on['cpu']), pct(off['cpu']),
          *(pct(f['cpu_frac']) for f in floors))
    for role in ('loop', 'recorder', 'executor', 'DDS'):
        t.row(f'  {role} thread(s)', pct(on['roles'].get(role, 0.0)),
              pct(off['roles'].get(role, 0.0)) if role != 'recorder' else 'off', na, na, na)
    t.row('this process (listener, steps), %', pct(on['bench_cpu']), pct(off['bench_cpu']),
          na, na, na)
    t.row('other processes (at least), % of a core', pct(on['others']), pct(off['others']),
          pct(floor['others']), na, na)
    t.row('  steal (hypervisor), % of a core', pct(on['steal']), pct(off['steal']),
          pct(floor['steal']), na, na)
    for i, label in enumerate(('p50', 'p99', 'max')):
        t.row(f'latency torque -> output {label}, ms', ms(on['latency'][i]),
              ms(off['latency'][i]), na, na, na)
    t.row('  steps measured (missed)', f'{on["latency_n"]} ({on["latency_missed"]})',
          f'{off["latency_n"]} ({off["latency_missed"]})', na, na, na)
    for k, label in enumerate(('input -> node publish', 'node publish -> DDS here',
                               'DDS here -> callback')):
        t.row(f'  {label} p50/p99', *(f'{ms(r["latency_parts"][k][0], 2)} / '
                                      f'{ms(r["latency_parts"][k][1], 2)}' for r in runs),
              na, na, na)
    rec = on.get('recorder') or {}
    t.row('recorder written / dropped', f'{rec.get("written", "?")} / {rec.get("dropped", "?")}',
          'off', na, na, na)
    t.row('node exit code, s to exit', f'{on["code"]}, {on["exit_s"]:.1f}',
          f'{off["code"]}, {off["exit_s"]:.1f}', na, na, na)
    out += ['', '   ratios (same run):']
    for r in runs:
        name = 'recording on ' if r['recording'] else 'recording off'
        p99 = r['node_period']['p99']
        out.append(
            f'     {name}: period p99 / floor alone {p99 / floor["window"]["p99"]:.2f}'
            f', / floor beside {r["node_period"]["p99"] / r["floor"]["window"]["p99"]:.2f}; '
            f'arrivals p99 / floor alone (whole run) {r["arrival"][1] / floor["full"][1]:.2f}; '
            f'rate / 1 kHz {r["rate_stamps"] / 1000:.5f}')
    out.append(f'     recording on / off: CPU {on["cpu"] / off["cpu"]:.2f}x, period p99 '
               f'{on["node_period"]["p99"] / off["node_period"]["p99"]:.2f}x, latency p50 '
               f'{on["latency"][0] / off["latency"][0]:.2f}x, p99 '
               f'{on["latency"][1] / off["latency"][1]:.2f}x')
    if rec:
        out.append(f'   recording on, the whole run: the file holds {on.get("file_joints")} '
                   f'joint_states, {on.get("file_gaps")} gaps in their 1-ms stamps, '
                   f'{on.get("file_missing")} of the {on["received_total"]} received here '
                   'missing;')
        out.append(f'   engine/torque {on["steps_total"]} sent, {on.get("file_torque")} in the '
                   f'file; the node wrote {rec.get("written")} messages, the file holds '
                   f'{on.get("file_total")}, {rec.get("dropped")} dropped.')


def part3_lines(out, fast, memory_run, fast_duration):
    on_sub, off_sub, off_alone = fast
    on_alone = {'steady': steady_rate(memory_run['diags'], fast_duration),
                'loop': memory_run['loop'], 'recorder': memory_run.get('recorder'),
                'others': memory_run['others'], 'code': memory_run['code']}
    out += ['', f'3. Fast mode: a {fast_duration:g}-s drive at engine.mean_torque 80 N·m '
            '(road load, engine order 2), publishing at',
            '   1 kHz of simulated time (5 topics and /clock). "listener": this process '
            'subscribes joint_states',
            '   (best effort). "loop": timing.duration over the time between the node\'s '
            '"fast mode" and',
            '   "duration reached" log lines; "steady": /diagnostics simulation.time_s against '
            'its stamps (after',
            '   the listener\'s first message); "end to end": the duration over the process\'s '
            'life. Recording on',
            f'   alone is part 4\'s run (steady: its first {fast_duration:g} s; loop: all of it).',
            '']
    t = Table(out, 40, 19)
    na = '-'
    t.header('rec on, listener', 'rec off, listener', 'rec on, alone', 'rec off, alone')
    all4 = (on_sub, off_sub, on_alone, off_alone)

    def cells(key, form, runs=all4):
        return [na if r is None or key not in r else form(r[key]) for r in runs]
    t.row('sim s per wall s, loop', *cells('loop', lambda v: f'{v:.2f}'))
    t.row('  per 1-ms cycle, us', *cells('loop', lambda v: f'{1e3 / v:.0f}'))
    t.row('sim s per wall s, steady', *cells('steady', lambda v: f'{v:.2f}'))
    t.row('sim s per wall s, end to end', *cells('end_to_end', lambda v: f'{v:.2f}'))
    t.row('process life, s', *cells('life', lambda v: f'{v:.2f}'))
    t.row('node CPU over its life, % of a core', *cells('cpu', pct))
    t.row('this process (listener), % of a core', *cells('bench_cpu', pct))
    t.row('other processes (at least), % of core', *cells('others', pct))

    def received(r):
        late = ' !' if r['received'] < 0.5 * r['published'] else ''
        return f'{r["received"]} / {r["published"]}{late}'
    t.row('joint_states received / published',
          *[na if r is None or 'received' not in r else received(r) for r in all4])

    def recorder(r):
        if r is None:
            return na
        rec = r.get('recorder')
        text = 'off' if rec is None else f'{rec.get("written")} / {rec.get("dropped")}'
        return f'({text})' if r is on_alone else text
    t.row('recorder written / dropped', *[recorder(r) for r in all4])
    t.row('exit code', *cells('code', str))
    listened = [r for r in (on_sub, off_sub) if r is not None]
    if any(r['received'] < 0.5 * r['published'] for r in listened):
        out.append('   !: the listener matched late (DDS discovery) and missed most of the run: '
                   'that column ran mostly alone')
    out.append('   (best effort: what the listener did not receive it could not keep up with, '
               'or got before it matched)')
    ratios = [f'recording on / off alone {on_alone["loop"] / off_alone["loop"]:.2f}']
    if off_sub is not None:
        ratios += [f'with the listener {on_sub["loop"] / off_sub["loop"]:.2f}',
                   f'listener / alone, recording off {off_sub["loop"] / off_alone["loop"]:.2f}']
    out += ['', '   ratios (loop): ' + '; '.join(ratios)]
    out.append(f'   (in brackets: the whole of part 4\'s {memory_run["duration"]:g}-s run)')
    if off_sub is None:
        out.append('   (--quick leaves out recording off with the listener)')
    return on_alone


def import_rss(module):
    """RSS (bytes) of a fresh interpreter after importing module, and the import's seconds."""
    code = ('import time, psutil; t = time.perf_counter(); import ' + module +
            '; print(psutil.Process().memory_info().rss, time.perf_counter() - t)')
    try:
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             env=dict(os.environ), timeout=60, check=True).stdout.split()
        return int(out[0]), float(out[1])
    except (subprocess.SubprocessError, IndexError, ValueError):
        return None


def part4_lines(out, memory, memory_run, mem_duration, rss_every, imports):
    m, mib = memory, 2 ** 20
    out += ['', f'4. Memory: fast mode, recording on, a {mem_duration:g}-s drive, no listener; '
            f'RSS of the node every {rss_every:g} s ({m["samples"]} samples).', '',
            f'   RSS at the first sample {m["first"] / mib:.1f} MiB; loop running '
            f'{m["start"] / mib:.1f} MiB; warm ({m["warm_s"]:.0f} s simulated) '
            f'{m["warm"] / mib:.1f} MiB; end ({m["end_s"]:.0f} s) {m["end"] / mib:.1f} MiB; '
            f'max {m["max"] / mib:.1f} MiB',
            '   the curve, simulated s: MiB  ' + ',  '.join(
                f'{s:.0f}: {v / mib:.1f}' for s, v in m['marks']),
            f'   slope over the second half {m["slope"] * 60 / 1024:.0f} KiB per simulated minute '
            f'(from warm to half way: {m["slope_first"] * 60 / 1024:.0f}); the hour '
            f'extrapolated from the end: {m["hour"] / mib:.1f} MiB '
            f'({(m["hour"] - m["warm"]) / mib:+.1f} MiB over warm)']
    fb = memory_run.get('file_bytes')
    rec = memory_run.get('recorder') or {}
    rate = memory_run['loop']
    if imports:
        parts = [f'{name} {v[0] / mib:.0f} MiB ({v[1]:.2f} s)' for name, v in imports.items()
                 if v]
        out.append('   a fresh interpreter after importing (RSS, import time): ' +
                   '; '.join(parts))
    out.append(f'   the recording: {rec.get("written")} messages written, {rec.get("dropped")} '
               f'dropped, {(fb or 0) / mib:.1f} MiB; run at {rate:.2f} sim s per wall s, an '
               f'hour takes {3600 / rate / 60:.0f} min: `make soak` runs the real hour.')


def profile_lines(out, rt, fast):
    out += ['', 'Where a cycle goes: the node in-process (benchmarks/bench_node.py '
            '--profile-child: a DrivetrainNode spun',
            '   as main() does, recording on), perf_counter_ns around each part of the cycle; '
            'realtime under the',
            '   torque steps of part 2; fast alone, first as shipped, then with the recorder '
            'blocking (write() waits',
            '   for room, as Recorder(blocking=True) does; an experiment here, not the node\'s '
            'setting).', '']
    phases = []
    if rt:
        phases += list(rt['phases'].items())
    if fast:
        phases += list(fast['phases'].items())
    if not phases:
        return
    t = Table(out, 40, 25)
    t.header(*(name for name, _ in phases))
    t.row('', *('us/cycle (p50 / p99)' for _ in phases))
    rows = ['cycle total', 'Runtime.cycle', 'rclpy publish() x5', 'Recorder.write() x5',
            'pacer wait (sleep)']

    def cell(ph, name, per_call=False, tail=None):
        sec = ph['sections'][name]
        if not sec['calls']:
            return '-'
        n = sec['calls'] if per_call else max(ph['cycles'], 1)
        calls = sec['calls'] / max(ph['cycles'], 1)
        mean = sec['sum_ns'] / n / 1e3
        if tail is None:
            tail = per_call or calls <= 1.01
        quantiles = f' ({sec["p50_ns"] / 1e3:.0f} / {sec["p99_ns"] / 1e3:.0f})' if tail else ''
        return f'{mean:.1f}{quantiles}'
    for name in rows:
        t.row(name, *(cell(ph, name) for _, ph in phases))

    def derived(ph):
        sec = ph['sections']
        cycles = max(ph['cycles'], 1)
        build = (sec['publish: build + send + record']['sum_ns'] -
                 sec['rclpy publish() x5']['sum_ns'] - sec['Recorder.write() x5']['sum_ns'])
        rest = (sec['cycle total']['sum_ns'] - sec['Runtime.cycle']['sum_ns'] -
                sec['publish: build + send + record']['sum_ns'])
        return build / cycles / 1e3, rest / cycles / 1e3
    t.row('messages built (derived)', *(f'{derived(ph)[0]:.1f}' for _, ph in phases))
    t.row('rest: stamps, checks (derived)', *(f'{derived(ph)[1]:.1f}' for _, ph in phases))
    t.row('  rclpy publish(), us/call', *(cell(ph, 'rclpy publish() x5', True, True)
                                          for _, ph in phases))
    t.row('loop: inputs offered, us/call', *(cell(ph, 'loop: inputs offered', True)
                                             for _, ph in phases))
    t.row('executor: diagnostics, us/call', *(cell(ph, 'executor: diagnostics', True)
                                              for _, ph in phases))
    t.row('cycles timed', *(str(ph['cycles']) for _, ph in phases))
    t.row('simulated s per wall s', *(f'{ph["sim"] / ph["wall"]:.2f}' for _, ph in phases))
    t.row('recorder written / dropped', *(f'{ph["recorder"][0]} / {ph["recorder"][1]}'
                                          for _, ph in phases))
    t.row('process CPU, % of one core', *(pct(ph['process_cpu']) for _, ph in phases))
    for role in ('loop', 'recorder', 'executor'):
        t.row(f'  {role} thread', *(pct(next((c for r, _, c in ph['threads'] if r == role), 0.0))
                                    for _, ph in phases))
    if rt:
        labels = ('step published -> the loop offers it', 'the offer runs',
                  'offer done -> start of the cycle applying it',
                  'cycle start -> its joint_states published',
                  'joint_states published -> callback here', 'total')
        for name, ph in rt['phases'].items():
            wl, sp = ph['wake_lateness_ns'], ph['cycle_spacing']
            if wl is None or sp is None:
                out += ['', f'   {name}: no cycle was timed (see the profile child log)']
                continue
            out += ['', f'   {name}: wake-up after the deadline p50 {wl[0] / 1e3:.0f} us, p99 '
                    f'{wl[1] / 1e3:.0f} us, max {wl[2] / 1e3:.0f} us; cycle-start spacing p50 '
                    f'{ms(sp[0])} ms, p99 {ms(sp[1])} ms, max {ms(sp[2], 1)} ms']
            if ph.get('latency_n'):
                out.append(f'   latency, {ph["latency_n"]} steps, p50 / p99 / max ms (monotonic '
                           'clock, both processes):')
                for label, q in zip(labels, ph['latency_parts']):
                    out.append(f'     {label:50} {ms(q[0], 2):>7} / {ms(q[1], 2):>7} / '
                               f'{ms(q[2], 2):>7}')
        for key, label in (('loop_profile', 'loop thread'),
                           ('executor_profile', 'executor thread')):
            prof = rt.get(key)
            if not prof:
                continue
            out.append(f'   cProfile, {label}, {rt["cycles_profiled"]} realtime cycles: '
                       f'{prof["busy_s"] / max(prof["per"], 1) * 1e6:.0f} us busy per cycle '
                       'under the profiler (sleep/wait left out); by file: ' +
                       ', '.join(f'{name} {share * 100:.0f} %' for share, name in
                                 prof['files'][:6]))
            for share, calls, name in prof['functions']:
                out.append(f'     {share * 100:5.1f} %  {calls:6.2f} calls/cycle  {name}')


def goal_lines(out, floor, runs, on_alone, fast, memory, quick):
    mib = 2 ** 20
    goals = []
    for r in runs:
        name = 'recording on' if r['recording'] else 'recording off'
        dev = abs(r['rate_stamps'] / 1000 - 1)
        goals.append((f'2, {name}: output rate within 0.5 % of 1 kHz: '
                      f'{r["rate_stamps"]:.2f} Hz ({dev * 100:.3f} % off)',
                      dev <= GOAL_RATE_TOLERANCE))
        beside = r['floor']
        goals.append((f'      (the floor beside it, same moment: {beside["rate"]:.2f} Hz, '
                      f'{r["resyncs"]} resyncs in the node, {beside["resyncs"]} in that floor)',
                      None))
        ratio = r['node_period']['p99'] / floor['window']['p99']
        goals.append((f'2, {name}: period p99 within 1.5x the floor: '
                      f'{ms(r["node_period"]["p99"])} / {ms(floor["window"]["p99"])} ms = '
                      f'{ratio:.2f}x', ratio <= GOAL_JITTER_RATIO))
        goals.append((f'      (against the floor beside it, same moment: '
                      f'{ms(r["node_period"]["p99"])} / {ms(beside["window"]["p99"])} ms = '
                      f'{r["node_period"]["p99"] / beside["window"]["p99"]:.2f}x)', None))
        goals.append((f'2, {name}: latency p99 <= 2 ms: {ms(r["latency"][1])} ms '
                      f'(p50 {ms(r["latency"][0])} ms)', r['latency'][1] <= GOAL_LATENCY_P99))
    on_sub = fast[0]

    def dropped(r):
        rec = r.get('recorder') or {}
        total = (rec.get('written') or 0) + (rec.get('dropped') or 0)
        return f'{100 * (rec.get("dropped") or 0) / total:.0f}' if total else '?'
    for r in runs:
        goals.append((f'11: process start to the first joint_states under {GOAL_STARTUP:g} s '
                      f'(recording {"on" if r["recording"] else "off"}): {r["startup"]:.2f} s',
                      r['startup'] < GOAL_STARTUP))
    goals.append((f'3: >= {GOAL_FAST:g} simulated s per wall s with recording, alone: '
                  f'{on_alone["loop"]:.2f} (the recorder dropping {dropped(on_alone)} % of the '
                  'messages)', on_alone['loop'] >= GOAL_FAST))
    goals.append((f'3: >= {GOAL_FAST:g} simulated s per wall s with recording, with a listener: '
                  f'{on_sub["loop"]:.2f} (dropping {dropped(on_sub)} %)',
                  on_sub['loop'] >= GOAL_FAST))
    allowance = max(MEMORY_ALLOWANCE[0], MEMORY_ALLOWANCE[1] * memory['warm'])
    growth = memory['hour'] - memory['warm']
    goals.append((f'4: constant memory over an hour (extrapolated growth within max(5 MiB, 5 %) '
                  f'of warm): {growth / mib:+.1f} MiB, allowance {allowance / mib:.1f} MiB',
                  growth <= allowance))
    out += ['', 'Goals (parts 2-4: the loop timing with recording on and off, fast mode, '
            'start-up, memory):']
    for text, ok in goals:
        out.append(f'  {text}' if ok is None else f'  {text} -> {"MET" if ok else "MISSED"}')
    if quick:
        out.append('  (--quick: short runs; only the full run decides)')
    return goals


# ======================================================================================
# Part 5: the test rig
# ======================================================================================

RIG_STEP_EVERY = (0.009, 0.011)    # s between torque steps: ~100 latency samples a second
RIG_FLOOD_RATE = 10_000            # Hz of the input flood, in bursts of 10 a millisecond
GOAL_RIG_P50 = 1.0e-3              # s
GOAL_RIG_P99_MARGIN = 1.2e-3       # s, over the bare loop's lateness p99 beside the run
RIG_CALL_EVERY = 0.02             # s between two drivetrain/get_state calls
RIG_CALL_TIMEOUT = 5.0            # s: a call unanswered by then counts as this long
GOAL_FAST_CALL_MARGIN = 5e-3      # s, fast mode's reply p99 over the realtime node's
#: The real-time settings, one run each: what the node does with each here.
RIG_SETTINGS = (('baseline', []),
                ('priority 10', ['realtime.priority:=10.0']),
                ('affinity CPU 1', ['realtime.cpu_affinity:=1']),
                ('lock memory', ['realtime.lock_memory:=true']),
                ('switch 0.5 ms', ['realtime.switch_interval:=0.0005']))


def flood_child(spec):
    """Publish engine/torque = 200 N·m (the node's Mg) at RIG_FLOOD_RATE for a while."""
    ns, seconds = spec.split(',')
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node('bench_flood', namespace=ns)
    pub = node.create_publisher(Float64, 'engine/torque', QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    msg, burst = Float64(data=200.0), RIG_FLOOD_RATE // 1000
    start = time.monotonic_ns()
    end, due, sent = start + int(float(seconds) * 1e9), start, 0
    while due < end:
        for _ in range(burst):
            pub.publish(msg)
        sent += burst
        due += PERIOD_NS
        remaining = due - time.monotonic_ns()
        if remaining > 0:
            time.sleep(remaining / 1e9)
    print(sent, (time.monotonic_ns() - start) / 1e9, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def diag_between(listener, w0, w1, wait=1.5):
    """The node's timing figures from the last report before w0 and the first after w1."""
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline and not any(t > w1 for t, _ in listener.diagnostics):
        time.sleep(0.02)
    diags = list(listener.diagnostics)
    before = [v for t, v in diags if t <= w0] or [diags[0][1]]
    after = [v for t, v in diags if t > w1] or [diags[-1][1]]
    first, last = before[-1], after[0]
    return {key: int(last[f'timing.{key}']) - int(first[f'timing.{key}'])
            for key in ('late_cycles', 'resyncs', 'published')}


def rig_run(tag, seconds, extra, directory, flood=False):
    """A realtime node under torque steps (or a flood), the bare loop beside it."""
    ns = f'/bench{os.getpid()}_{tag}'
    listener = Listener(ns, steps=not flood, take=True)
    proc = start_node(ns, list(REALTIME_PARAMS) + list(extra),
                      os.path.join(directory, f'{tag}.log'))
    wait_for(listener.first_joint, 30.0, proc, tag)
    time.sleep(1.2)                  # a /diagnostics report before the window
    flooder = None
    if flood:
        flooder = subprocess.Popen([sys.executable, os.path.abspath(__file__),
                                    f'--flood-child={ns},{seconds + 0.5}'],
                                   stdout=subprocess.PIPE, text=True, env=dict(os.environ))
        time.sleep(0.5)
    floor = start_floor(seconds)
    w0 = time.monotonic_ns()
    if not flood:
        listener.start_steps(every=RIG_STEP_EVERY)
    time.sleep(seconds)
    w1 = time.monotonic_ns()
    listener.stop_steps()
    sent = flooder.communicate(timeout=60)[0].split() if flooder else None
    time.sleep(0.1)
    node = diag_between(listener, w0, w1)
    code, _, text = stop_node(proc)
    listener.close()
    r = {'tag': tag, 'code': code, 'node': node, 'floor': finish_floor(floor),
         'settings': [line.split(': ', 2)[-1] for line in text.splitlines()
                      if 'realtime.' in line and ('[WARN]' in line or '[INFO]' in line)],
         'flood_sent': int(sent[0]) if sent else None}
    if not flood:
        arrival = np.array([j[0] for j in listener.joints], dtype=np.int64)
        effort = np.array([j[4] for j in listener.joints], dtype=float)
        steps = [x for x in listener.steps if w0 <= x[0] <= w1]
        matched = match_steps(steps, arrival, effort, w1 + int(3e8))
        lat = [(listener.joints[j][0] - x[0]) / 1e9 for x, j in zip(steps, matched)
               if j is not None]
        r['latency'], r['latency_n'] = percentiles(lat), len(lat)
        r['latency_missed'] = matched.count(None)
    return r


def call_run(tag, seconds, params, directory):
    """
    Call drivetrain/get_state every RIG_CALL_EVERY for `seconds`; return the reply times.

    A control call (pause, step) waits for the node's executor thread as this
    one does, while the loop runs: in fast mode flat out, in realtime asleep
    most of each period (the peer).
    """
    from std_srvs.srv import Trigger
    ns = f'/bench{os.getpid()}_{tag}'
    listener = Listener(ns, joints=False)
    proc = start_node(ns, params, os.path.join(directory, f'{tag}.log'))
    client = listener.node.create_client(Trigger, 'drivetrain/get_state')

    def call():
        done = threading.Event()
        start = time.monotonic()
        client.call_async(Trigger.Request()).add_done_callback(lambda _: done.set())
        return time.monotonic() - start if done.wait(RIG_CALL_TIMEOUT) else None

    if not client.wait_for_service(timeout_sec=30.0) or call() is None:
        code, _, text = stop_node(proc)
        raise SystemExit(f'{tag}: drivetrain/get_state unanswered (exit {code}):\n'
                         f'{text[-2000:]}')
    replies, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        replies.append(call())
        time.sleep(RIG_CALL_EVERY)
    code, _, _ = stop_node(proc)
    listener.node.destroy_client(client)
    listener.close()
    return {'tag': tag, 'code': code, 'n': len(replies),
            'unanswered': replies.count(None),
            'reply': percentiles([RIG_CALL_TIMEOUT if r is None else r for r in replies])}


def rig_part(seconds, directory, smoke=False):
    """Part 5's runs: each real-time setting under steps, the flood, the calls; return them."""
    runs = []
    for name, extra in RIG_SETTINGS[:1] if smoke else RIG_SETTINGS:
        log(f'part 5: {name}, {seconds:g} s')
        runs.append((name, rig_run(f'rig{len(runs)}', seconds, extra, directory)))
    log(f'part 5: 10-kHz flood, {seconds:g} s')
    runs.append(('flood 10 kHz', rig_run('flood', seconds, [], directory, flood=True)))
    calls = {}
    for mode, params in (('realtime', REALTIME_PARAMS), ('fast', FAST_PARAMS)):
        log(f'part 5: get_state calls, {mode} mode, {seconds:g} s')
        calls[mode] = call_run(f'calls_{mode}', seconds, params, directory)
    return runs, calls


def rig_lines(out, part, seconds, smoke):
    """Part 5's tables and their goals; return the goals [(text, ok)]."""
    runs, calls = part
    out += ['', f'5  Test rig: realtime node, engine/torque steps every '
            f'{RIG_STEP_EVERY[0] * 1e3:g}-{RIG_STEP_EVERY[1] * 1e3:g} ms, latency from the '
            'publish call here to the joint_states taken here (its own thread) with that '
            'effort; a bare '
            f'1-ms loop in its own process beside each {seconds:g}-s run (same moment)',
            f'   {"run":<16}{"latency p50/p99/max ms":>26}{"n":>6}{"node late/resyncs":>20}'
            f'{"loop lateness p50/p99 ms":>27}{"loop late/resyncs":>19}  setting']
    for name, r in runs:
        f = r['floor']
        lat = (f'{ms(r["latency"][0])} / {ms(r["latency"][1])} / {ms(r["latency"][2])}'
               if 'latency' in r else '-')
        note = '; '.join(r['settings']) or ('-' if 'flood_sent' not in r or not
                                            r['flood_sent'] else f'{r["flood_sent"]} sent')
        out.append(f'   {name:<16}{lat:>26}{r.get("latency_n", "-"):>6}'
                   f'{r["node"]["late_cycles"]:>12} / {r["node"]["resyncs"]:<5}'
                   f'{ms(f["lateness_ns"][0] / 1e9):>15} / {ms(f["lateness_ns"][1] / 1e9):<9}'
                   f'{f["late"]:>10} / {f["resyncs"]:<6}  {note}')
    base, flood = runs[0][1], runs[-1][1]
    allowed = GOAL_RIG_P99_MARGIN + base['floor']['lateness_ns'][1] / 1e9
    goals = [(f'5: latency p50 <= 1.0 ms: {ms(base["latency"][0])} ms', base['latency'][0]
              <= GOAL_RIG_P50),
             (f'5: latency p99 <= 1.2 ms + the loop\'s lateness p99 beside it '
              f'({ms(base["floor"]["lateness_ns"][1] / 1e9)} ms) = {ms(allowed)} ms: '
              f'{ms(base["latency"][1])} ms', base['latency'][1] <= allowed),
             (f'5: under a 10-kHz flood, no resync the loop beside it did not have: node '
              f'{flood["node"]["resyncs"]}, loop {flood["floor"]["resyncs"]}',
              flood['node']['resyncs'] <= flood['floor']['resyncs'])]
    out += ['', f'   drivetrain/get_state every {RIG_CALL_EVERY * 1e3:g} ms for {seconds:g} s '
            '(the executor thread answers while the loop runs; realtime: the peer)',
            f'   {"mode":<16}{"reply p50/p99/max ms":>26}{"n":>6}{"unanswered":>12}']
    for mode, c in calls.items():
        reply = ' / '.join(ms(x) for x in c['reply'])
        out.append(f'   {mode:<16}{reply:>26}{c["n"]:>6}{c["unanswered"]:>12}')
    rt, fast = calls['realtime']['reply'], calls['fast']['reply']
    goals.append((f'5: fast mode answers a call as a realtime node does: reply p99 <= the '
                  f'realtime node\'s ({ms(rt[1])} ms) + 5 ms: {ms(fast[1])} ms',
                  fast[1] <= rt[1] + GOAL_FAST_CALL_MARGIN
                  and not calls['fast']['unanswered']))
    out += ['', 'Goals (the test rig):']
    for text, ok in goals:
        out.append(f'  {text} -> {"MET" if ok else "MISSED"}')
    if smoke:
        out.append('  (--smoke: 1-s runs, no real-time settings; only the full run decides)')
    return goals


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--quick', action='store_true',
                        help='short runs, under a minute; no profile unless --profile')
    parser.add_argument('--profile', action='store_true',
                        help='profile the node even if every goal is met')
    parser.add_argument('--no-profile', action='store_true',
                        help='never profile (even if a goal is missed)')
    parser.add_argument('--smoke', action='store_true',
                        help='part 5 (the test rig) only: baseline and flood, 1-s runs')
    parser.add_argument('--rig', action='store_true', help='part 5 (the test rig) only')
    parser.add_argument('--chain', action='store_true',
                        help='part 6 alone: the described RWD car (model.file), realtime '
                             'and fast with recording, against the floor')
    parser.add_argument('--results', metavar='DIR', default=None,
                        help='where to write bench_node.json (default: benchmarks/results/ '
                             'for a whole run, nowhere for --quick, --rig or --smoke)')
    parser.add_argument('--floor-child', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--flood-child', help=argparse.SUPPRESS)
    parser.add_argument('--profile-child', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.floor_child is not None:
        return floor_child(args.floor_child)
    if args.profile_child is not None:
        return profile_child(args.profile_child)
    if args.flood_child is not None:
        return flood_child(args.flood_child)
    if args.smoke or args.rig:
        return rig_main(args.smoke, args)
    if args.chain:
        return chain_main(args)

    import drivetrain_sim
    drivetrain_sim.single_threaded_blas()
    begin = time.monotonic()
    seconds = 8.0 if args.quick else 30.0
    # Sized in simulated time for a fast mode of 20-30x real time.
    fast_duration = 60.0 if args.quick else 300.0
    mem_duration = 300.0 if args.quick else 1800.0
    rss_every = 0.25 if args.quick else 1.0
    warmup = 0.5 if args.quick else WARMUP
    header = machine_lines()              # the load average before this benchmark's load
    rclpy = ros()[0]
    with tempfile.TemporaryDirectory(prefix='bench_node_') as directory:
        log(f'part 2: floor alone, {seconds:g} s')
        machine = Machine()
        floor = finish_floor(start_floor(seconds))
        floor['others'], floor['steal'], _ = machine.done()
        runs = []
        for tag, recording in (('rt_on', True), ('rt_off', False)):
            log(f'part 2: realtime, recording {"on" if recording else "off"}, {seconds:g} s')
            runs.append(realtime_run(tag, seconds, recording, directory, warmup))
        fast = []
        for tag, recording, joints in (('fast_on_sub', True, True),
                                       ('fast_off_sub', False, True),
                                       ('fast_off', False, False)):
            if args.quick and tag == 'fast_off_sub':
                fast.append(None)          # the minute's budget
                continue
            log(f'part 3: fast, recording {"on" if recording else "off"}, '
                f'{"listener" if joints else "alone"}, {fast_duration:g} s simulated')
            fast.append(fast_run(tag, fast_duration, recording, directory, joints=joints))
        log(f'part 4: fast, recording on, {mem_duration:g} s simulated')
        memory_run = fast_run('memory', mem_duration, True, directory, joints=False,
                              rss_every=rss_every)
        memory = memory_summary(memory_run['rss'], mem_duration)

        out = ['drivetrain_sim node benchmark (benchmarks/bench_node.py'
               + (' --quick)' if args.quick else ')')] + header
        part2_lines(out, seconds, floor, runs, warmup)
        on_alone = part3_lines(out, fast, memory_run, fast_duration)
        imports = {} if args.quick else {
            name: import_rss(name) for name in ('rclpy', 'drivetrain_sim.core.runtime',
                                                'drivetrain_sim.viz.live',
                                                'drivetrain_sim.ros.node')}
        part4_lines(out, memory, memory_run, mem_duration, rss_every, imports)
        goals = goal_lines(out, floor, runs, on_alone, fast, memory, args.quick)
        rig_seconds = 4.0 if args.quick else 15.0
        rig_goals = rig_lines(out, rig_part(rig_seconds, directory), rig_seconds, False)
        rig_goals += chain_lines(out, chain_part(8.0 if args.quick else 20.0,
                                                 30.0 if args.quick else 120.0, warmup,
                                                 directory))
        results = _results.Results('bench_node', 'quick' if args.quick else 'full')
        record(results, goals + rig_goals)
        missed = not all(ok for text, ok in goals if ok is not None
                         and not text.startswith('4'))            # parts 2 and 3
        if not args.no_profile and (args.profile or (missed and not args.quick)):
            timed, profiled, fast_s = (4.0, 3.0, 3.0) if args.quick else (10.0, 5.0, 5.0)
            log(f'profile: realtime in-process node, {timed:g} s timed + {profiled:g} s '
                f'cProfile; fast, {fast_s:g} s as shipped + {fast_s:g} s blocking recorder')
            rt = profile_realtime(timed, profiled, directory)
            fp = profile_fast(fast_s, directory)
            profile_lines(out, rt, fp)
    rclpy.try_shutdown()
    out.append(f'(whole benchmark: {time.monotonic() - begin:.0f} s)')
    print('\n'.join(out), flush=True)
    _results.save(results, args)
    return 0


def record(results, goals):
    """Record goal_lines' and rig_lines' (text, ok): 'goal: measured' split at the last ': '."""
    for text, ok in goals:
        if ok is None:
            results.figure(text.strip(), '')
            continue
        goal, measured = text.rsplit(': ', 1)
        results.goal(goal, ok, measured)


#: Part 6's described cars: (label, config file, parameters of both runs). The launch
#: car runs with its clutch in and fourth gear (released, its engine would race alone;
#: in first, the torque steps would take it past any engine speed in 20 s).
CHAIN_CARS = (('RWD car', 'drivetrain_rwd.yaml', []),
              ('launch car', 'drivetrain_rwd_launch.yaml',
               ['clutch.engagement:=1.0', 'gearbox.gear:=4']),
              ('pendulum car', 'drivetrain_rwd_pendulum.yaml', []))
#: In real time the orders are off, so that joint_states' effort[0] is the engine/torque
#: step (the latency match); fast mode keeps them (the pendulum swings, the lash rattles).
CHAIN_QUIET = [f'order_{k}.{q}:=0.0' for k in (1, 2, 4, 6)
               for q in ('amplitude', 'per_mean_torque')]
GOAL_CHAIN_FAST = 10.0           # simulated s per wall s, with recording


def chain_part(seconds, duration, warmup, directory, cars=CHAIN_CARS):
    """Part 6's runs: each car at 1 kHz realtime and in fast mode, recording on."""
    runs = []
    for label, config, extra in cars:
        model = ['model.file:=' + os.path.join(REPO, 'config', config)] + extra
        tag = config.split('.')[0].replace('drivetrain_', '')
        log(f'part 6: realtime {label}, recording on, {seconds:g} s')
        rt = realtime_run(f'{tag}_rt', seconds, True, directory, warmup, model + CHAIN_QUIET)
        log(f'part 6: fast {label}, recording on, {duration:g} s simulated')
        fast = fast_run(f'{tag}_fast', duration, True, directory, joints=False, extra=model)
        runs.append((label, config, rt, fast))
    return runs


def chain_lines(out, runs, note=''):
    """Part 6's lines and goals [(text, ok)]: the floor is the one beside each run."""
    out += ['', '6. Described cars at 1 kHz realtime and in fast mode, recording on'
            f' (the floor: the bare loop beside each realtime run){note}:']
    goals = []
    for label, config, rt, fast in runs:
        floor_p99 = rt['floor']['window']['p99']
        ratio = rt['node_period']['p99'] / floor_p99
        out += [f'   {label} (config/{config}):',
                f"     realtime: node period p50 {rt['node_period']['p50'] * 1e3:.3f} ms, "
                f"p99 {rt['node_period']['p99'] * 1e3:.3f} ms; floor p99 "
                f"{floor_p99 * 1e3:.3f} ms (ratio {ratio:.2f}); late cycles {rt['late']}, "
                f"resyncs {rt['resyncs']}, lost {rt['lost']}, latency p99 "
                f"{rt['latency'][1] * 1e3:.3f} ms ({rt['latency_n']} steps), "
                f"CPU {rt['cpu'] * 100:.0f} %, exit {rt['code']}",
                f"     fast: {fast['loop']:.1f} simulated s per wall s "
                f"(end to end {fast['end_to_end']:.1f}), exit {fast['code']}"]
        goals += [(f'6 {label} realtime period p99 <= {GOAL_JITTER_RATIO:g} x floor: '
                   f'{ratio:.2f}', bool(ratio <= GOAL_JITTER_RATIO)),
                  (f'6 {label} fast mode with recording >= {GOAL_CHAIN_FAST:g}x real time: '
                   f'{fast["loop"]:.1f}', bool(fast['loop'] >= GOAL_CHAIN_FAST))]
    out += ['', 'Goals (part 6):'] + [f'  {text} -> {"MET" if ok else "MISSED"}'
                                      for text, ok in goals]
    return goals


def chain_main(args):
    """Part 6 alone: the described cars at 1 kHz realtime against the floor, fast mode."""
    import drivetrain_sim
    drivetrain_sim.single_threaded_blas()
    begin = time.monotonic()
    seconds = 8.0 if args.quick else 20.0
    duration = 30.0 if args.quick else 120.0
    out = ['drivetrain_sim node benchmark, part 6 (benchmarks/bench_node.py --chain'
           + (' --quick)' if args.quick else ')')] + machine_lines()
    rclpy = ros()[0]
    with tempfile.TemporaryDirectory(prefix='bench_node_') as directory:
        runs = chain_part(seconds, duration, 0.5 if args.quick else WARMUP, directory)
    rclpy.try_shutdown()
    goals = chain_lines(out, runs)
    out.append(f'(whole benchmark: {time.monotonic() - begin:.0f} s)')
    print('\n'.join(out), flush=True)
    results = _results.Results('bench_node', 'chain')
    record(results, goals)
    _results.save(results, args)
    return 0


def rig_main(smoke, args):
    """Part 5 alone (--rig, 15-s runs; --smoke, 1-s runs and a short part 6)."""
    import drivetrain_sim
    drivetrain_sim.single_threaded_blas()
    begin = time.monotonic()
    seconds = 1.0 if smoke else 15.0
    out = ['drivetrain_sim node benchmark (benchmarks/bench_node.py '
           + ('--smoke)' if smoke else '--rig)')] + machine_lines()
    rclpy = ros()[0]
    with tempfile.TemporaryDirectory(prefix='bench_node_') as directory:
        goals = rig_lines(out, rig_part(seconds, directory, smoke), seconds, smoke)
        if smoke:
            # Part 6's cars with a clutch, lash or pendulum: a run each, seconds long.
            runs = chain_part(2.5, 3.0, 0.3, directory, CHAIN_CARS[1:])
            goals += chain_lines(out, runs, ' (--smoke: 2.5-s and 3-s runs; only the full '
                                 'run decides)')
    rclpy.try_shutdown()
    out.append(f'(whole benchmark: {time.monotonic() - begin:.0f} s)')
    print('\n'.join(out), flush=True)
    results = _results.Results('bench_node', 'smoke' if smoke else 'rig')
    record(results, goals)
    _results.save(results, args)
    return 0


if __name__ == '__main__':
    sys.exit(main())

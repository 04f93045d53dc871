"""
The drivetrain_sim node: the three-mass model streaming over ROS 2.

A thin shell around runtime.Runtime: it declares the parameters, turns
messages into inputs and outputs into messages, and paces the cycles:

- realtime: a dedicated thread sleeps to absolute deadlines on the steady
  clock (timing.Pacer), then runs one cycle; simulation time t is stamped as
  the ROS time at start + t;
- fast: the same thread without sleeping, publishing /clock = t;
- external (use_sim_time or timing.mode external): each /clock message
  advances the physics to its time (whole steps) and the outputs carry it;
  one further ahead than timing.max_catch_up makes the node jump instead
  (state held, time moved, WARN), so one bad /clock cannot hang it.

In every mode the loop thread takes the inputs itself (ros_take.Taker: the
executor never sees engine/torque, engine/throttle or /clock), just before
each cycle, all that is waiting, the latest winning; the executor keeps the
services, the parameters and the diagnostics timer. drivetrain/pause,
resume, step, get_state and get_features control the run as
simulation_interfaces' services would (docs/test_rig.md).

With recording.enabled every input received and every output published is
written to MCAP (recording.Recorder, on its own thread) with the message's
stamp as its log time, and the parameters and their changes with them. With
rerun.mode the outputs also stream to rerun (visualization.LiveLogger,
batched on its own thread); neither can stop the loop when it fails.

The SingleThreadedExecutor spins in its own thread (docs/environment.md:
the EventsExecutor does not shut down cleanly); a lock keeps the executor's
callbacks and the loop thread from touching the Runtime at once.
"""

import array
import math
import os
import signal
import struct
import sys
import threading
import time

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, \
    SetParametersResult
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.exceptions import InvalidHandle, InvalidParameterTypeException, \
    InvalidParameterValueException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray

from . import diagnostics as D
from ..core import kernel
from ..core import parameters as P
from .. import single_threaded_blas
from ..files import output_encoding as E
from . import realtime_settings
from . import messages as M
from ..core.errors import unknown_name
from .take import clock_ns, Taker
from ..core.inputs import STALE, THROTTLE, TORQUE
from ..core.model import ParameterError
from .recorder import default_path, Recorder
from .simulation_services import SimulationServices
from ..core.runtime import Runtime
from ..core.chain_runtime import ChainRuntime
from . import node_chain
from . import node_driver
from ..core.timing import Pacer

DIAGNOSTICS_PERIOD = 1.0
#: Physics steps integrated between two looks at the stop flag in a catch-up:
#: 0.1 s of simulated time at the default step, a few ms of wall time.
CATCH_UP_CHUNK = 200
#: Publish periods a step request runs between two looks at the stop flag.
STEP_CHUNK = 1000
#: Longest the lockstep loop blocks without looking at the stop flag and /clock's age, s.
WAIT_SLICE = 0.1
#: Longest the executor thread waits before it looks at the stop flag, s.
SPIN_SLICE = 0.05
#: A lockstep node with no /clock yet says so again every this many timing.clock_timeout.
CLOCK_WAIT_REPEAT = 10
#: What a failed publish raises: rcl's error ('Failed to publish: cannot publish data',
#: seen under load as a subscriber joined) or a publisher no longer there.
PUBLISH_ERRORS = (_rclpy.RCLError, InvalidHandle)
#: Shortest time between two WARNs of failed publishes, s (each is counted).
PUBLISH_WARN_PERIOD = 5.0
#: Python's thread switch interval in fast mode when realtime.switch_interval is 0, s.
#: At the default 5 ms the flat-out loop starved the executor thread: a get_state call
#: took 35-190 ms at p50 and up to 5 s; at 0.1 ms it is answered in about 1 ms, at no
#: cost in speed (docs/test_rig.md).
FAST_SWITCH_INTERVAL = 1e-4
#: What drivetrain/get_features reports, as simulation_interfaces' SimulatorFeatures would.
FEATURES = ('get_features (GetSimulatorFeatures)', 'get_state (GetSimulationState)',
            'pause, resume (SetSimulationState PAUSED, PLAYING)',
            'step (StepSimulation: simulation.step_cycles periods, reply once published)',
            'reset (ResetSimulation: state only, time kept)', 'start paused',
            'lockstep with /clock (/clock wins: the node never runs ahead of it)')
#: The Outputs fields a rerun sample takes.
OUTPUT_FIELDS = ('time', 'engine_angle', 'engine_speed', 'vehicle_angle', 'vehicle_speed',
                 'absorber_angle', 'absorber_speed', 'shaft_torque', 'absorber_torque',
                 'engine_torque', 'load_torque')


def descriptor(spec):
    """Return the ParameterDescriptor of a ParameterSpec: meaning, unit, range, read-only."""
    d = ParameterDescriptor(description=spec.full_description, read_only=not spec.live)
    if spec.low is not None and isinstance(spec.default, float):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.low is not None and spec.kind == 'whole number':
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    if spec.name in P.CHOICES:
        d.additional_constraints = 'one of: ' + ', '.join(P.CHOICES[spec.name])
    if spec.name == 'realtime.cpu_affinity':
        d.dynamic_typing = True     # `-p realtime.cpu_affinity:=1` arrives as an integer
    if not spec.live:
        d.additional_constraints = (d.additional_constraints + '; ' if
                                    d.additional_constraints else '') + \
            'read-only: set it at start (--ros-args -p NAME:=VALUE or a params file)'
    return d


def _plain(value):
    return list(value) if isinstance(value, (array.array, tuple)) else value


#: Parameters whose type follows the value given (descriptor's dynamic_typing).
DYNAMIC = ('realtime.cpu_affinity',)


def as_declared(name, parameter, specs=None):
    """
    Return `parameter` with the type its spec declares, or raise ParameterError (one line).

    A number is a number (docs/usage.md): 1 for a double is 1.0, 5.0 for a
    whole number is 5; anything else of another type (2.5 for a whole number,
    a string for a number) is refused in the spec's own words, not rclpy's
    "expected '3' got '4'". Parameters without a spec are returned as they are.
    """
    spec = (P.SPECS if specs is None else specs).get(name)
    if spec is None or name in DYNAMIC:
        return parameter
    declared = Parameter.Type.from_parameter_value(spec.default)
    if parameter.type_ == declared:
        return parameter
    value = spec.check(None if parameter.type_ == Parameter.Type.NOT_SET
                       else _plain(parameter.value))
    return Parameter(name, declared, value)


class DrivetrainNode(Node):
    """The drivetrain_sim node (see the module docstring and README)."""

    def __init__(self, stop_event=None, **kwargs):
        """Declare the interface; raise ParameterError if the start parameters are refused."""
        super().__init__('drivetrain_sim', **kwargs)
        self.stop_event = stop_event or threading.Event()
        # A described drivetrain (model.file): its element quantities are parameters too.
        description, text = node_chain.start_description(
            {k: self._parameter_overrides[k].value for k in ('model.file', 'model.description')
             if k in self._parameter_overrides})
        self.specs = P.SPECS if description is None else P.model_specs(description)
        self._widen_integer_overrides()
        for spec in self.specs.values():
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        self._refuse_unknown_overrides()
        values = {name: _plain(self.get_parameter(name).value) for name in self.specs}
        if isinstance(values['realtime.cpu_affinity'], int):
            values['realtime.cpu_affinity'] = str(values['realtime.cpu_affinity'])
        if description is None:
            self.runtime = Runtime(values)
            self.chain = None
        else:
            if values['rerun.mode'] != 'off':
                raise ParameterError(
                    f"rerun.mode = '{values['rerun.mode']}' is not allowed with model.file: "
                    "the viewer shows the paper's three-mass car only; use rerun.mode off")
            values['model.description'] = text      # the recording carries the description
            self.runtime = ChainRuntime(description, values)
            self.chain = node_chain.ChainOutputs(self.runtime.assembly)
        self.mode = self._mode(values['timing.mode'])
        self.duration = values['timing.duration']
        self.lock = threading.Lock()
        try:
            self._cpus = realtime_settings.parse_cpus(values['realtime.cpu_affinity'])
        except ValueError as error:
            raise ParameterError(str(error)) from None
        self._paused = values['simulation.start_paused']
        self._resumed = False
        self._wake = threading.Event()
        self._control = threading.Condition()
        self._step_request = 0
        self._step_result = None
        self._clock_started = False
        self._clock_wall = None       # steady time of the latest /clock, s
        self._clock_silent = False
        # Steady time silence is counted from: the start, the latest /clock or resume.
        self._silence_from = time.monotonic()
        self._waiting_note = None     # steady time of the latest 'waiting for /clock' WARN
        self.clock_jumps = 0
        self.clock_silences = 0
        self.realtime_results = []
        # Realtime stamps are epoch + simulated time; the epoch is set again at the
        # first cycle (_anchor), so that the first output carries the wall clock.
        self._epoch_ns = self.get_clock().now().nanoseconds if self.mode == 'realtime' else 0
        self._anchored = self.mode != 'realtime'
        self._clock_now = None       # the latest /clock time in external mode, s
        self._fault_time = None
        self._published = 0
        self.publish_failures = 0     # messages a publisher refused (each one counted)
        self._publish_error = ''      # the latest refusal: 'topic: error'
        # wall time, published, late, failures, pacer cycles: at the last report
        self._last_diag = (time.monotonic(), 0, 0, 0, 0)
        self.pacer = None
        self.duplicates = 0     # other nodes of this full name in the graph, at the last look

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)

        self.pub_joints = self.create_publisher(JointState, 'drivetrain/joint_states',
                                                M.OUTPUT_QOS)
        self.pub_shaft = self.create_publisher(Float64, 'drivetrain/shaft_torque', M.OUTPUT_QOS)
        self.pub_absorber = self.create_publisher(Float64, 'drivetrain/absorber_torque',
                                                  M.OUTPUT_QOS)
        self.pub_absorber_state = self.create_publisher(JointState, 'drivetrain/absorber_state',
                                                        M.OUTPUT_QOS)
        self.pub_speed = self.create_publisher(Float64, 'drivetrain/vehicle_speed', M.OUTPUT_QOS)
        self.pub_springs = (None if self.chain is None else self.create_publisher(
            JointState, 'drivetrain/spring_torques', M.OUTPUT_QOS))
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics',
                                              M.DIAGNOSTICS_QOS)
        self.pub_clock = (self.create_publisher(Clock, '/clock', M.CLOCK_OUT_QOS)
                          if self.mode == 'fast' else None)
        # Taken by the loop thread, never the executor (ros_take.py).
        self.taker = Taker(self)
        self.sub_torque = self.taker.subscribe(Float64, 'engine/torque', M.INPUT_QOS)
        self.sub_throttle = self.taker.subscribe(Float64, 'engine/throttle', M.INPUT_QOS)
        self.sub_clock = (self.taker.subscribe(Clock, '/clock', M.CLOCK_IN_QOS)
                          if self.mode == 'external' else None)
        self._inputs = ((TORQUE, self.sub_torque), (THROTTLE, self.sub_throttle)) + \
            node_driver.subscribe(self)
        self.create_service(Trigger, 'drivetrain/reset', self._on_reset)
        self.create_service(Trigger, 'drivetrain/pause', self._on_pause)
        self.create_service(Trigger, 'drivetrain/resume', self._on_resume)
        self.create_service(Trigger, 'drivetrain/step', self._on_step)
        self.create_service(Trigger, 'drivetrain/get_state', self._on_get_state)
        self.create_service(Trigger, 'drivetrain/get_features', self._on_get_features)
        self.simulation = SimulationServices(self)      # simulation_interfaces' own types
        self._recording_open = True
        self._chain_publishers = self._chain_roles() if self.chain is not None else {}
        # A chain without an absorber publishes no absorber topics (nor records them).
        self._silent = () if self.chain is None else tuple(
            p for p in (self.pub_absorber, self.pub_absorber_state)
            if p not in self._chain_publishers.values())
        self.recorder = self._start_recorder(values) if values['recording.enabled'] else None
        self.viewer = self._start_viewer(values) if values['rerun.mode'] != 'off' else None
        # On the steady clock: diagnostics go on when /clock stops or runs fast.
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._thread = None
        self.failed = None          # the exception that ended the loop, if one did
        self._outputs = (self.pub_joints, self.pub_shaft, self.pub_absorber,
                         self.pub_absorber_state, self.pub_speed)
        # A fast-mode batch's messages, a row a cycle (output_encoding.Rows).
        self._rows = E.Rows(with_clock=self.pub_clock is not None)
        self._row_publishers = ((self.pub_clock,) if self.pub_clock is not None else ()) \
            + self._outputs
        self._row_topics = [p.topic_name for p in self._row_publishers]
        self._topic_of = {p: p.topic_name for p in self._row_publishers + (self.pub_diag,)}
        self.get_logger().info(
            f'{self.mode} mode, step {self.runtime.step:g} s, '
            f'{1.0 / self.runtime.period:g} Hz publishing, load {values["load.model"]}')
        defaults = P.defaults()
        self.get_logger().debug('parameters other than the defaults: ' + (', '.join(
            f'{k}={v}' for k, v in self.runtime.values.items() if v != defaults.get(k))
            or 'none'))
        if kernel.available():
            self.get_logger().info(kernel.status())
        else:
            self.get_logger().warning(kernel.status())

    def _widen_integer_overrides(self):
        """
        Give each start value its declared type: `-p absorber.inertia:=1` is 1.0.

        rcl types `1` as INTEGER and rclpy would refuse it for a DOUBLE
        parameter (and 5.0 for an INTEGER one); a number is a number
        (docs/usage.md), so the start value is made the type it means before
        it is declared, and one of the wrong kind is refused in our words.
        """
        for name, override in list(self._parameter_overrides.items()):
            self._parameter_overrides[name] = as_declared(name, override, self.specs)

    def _mode(self, mode):
        """
        Return the timing mode, with use_sim_time never in silent conflict with it.

        use_sim_time:=true means following /clock: it implies external mode
        when timing.mode is not given, and is refused beside a timing.mode
        of realtime or fast (which own their time).
        """
        if not self.get_parameter('use_sim_time').value:
            return mode
        if mode != 'external' and 'timing.mode' in self._parameter_overrides:
            raise ParameterError(
                f"use_sim_time:=true with timing.mode = '{mode}' is not allowed: use_sim_time "
                "follows /clock, which is timing.mode 'external' (lockstep); drop one of them")
        if mode != 'external':
            self.get_logger().info("use_sim_time:=true: timing.mode 'external' (lockstep with "
                                   '/clock)')
        return 'external'

    def _anchor(self):
        """
        Realtime: set the epoch so that the simulated time now is the ROS time now.

        Called as the pacer's schedule starts, before the first cycle (or the
        first drivetrain/step of a node started paused): each output is then
        stamped with the ROS time of its cycle's deadline, from the first on
        (the duplicate-name wait and the start of the threads are not in the
        stamps), and the recording is told the epoch. Time paused later is not
        simulated and not stamped: after a resume the stamps go on from where
        they stood.
        """
        self._anchored = True
        rt = self.runtime
        self._epoch_ns = self.get_clock().now().nanoseconds - round(rt.sim.time * 1e9)
        if self.recorder is not None:
            self.recorder.parameter_change({'run.epoch_ns': self._epoch_ns},
                                           self._epoch_ns + round(rt.sim.time * 1e9))

    def _refuse_unknown_overrides(self):
        """
        Refuse a start parameter (-p, --params-file) that names no declared parameter.

        rclpy keeps every override rcl matched to this node (its name and
        namespace, '/**' too) in Node._parameter_overrides and uses only those
        that get declared: a misspelt name would be ignored without a word.
        qos_overrides.* are declared by publishers that opt in (none here).
        """
        declared = set(self._parameters)
        unknown = sorted(n for n in self._parameter_overrides
                         if n not in declared and not n.startswith('qos_overrides.'))
        if unknown:
            raise ParameterError('; '.join(unknown_name(n, self.specs) for n in unknown))

    # -- recording -----------------------------------------------------------
    def _start_recorder(self, values):
        """Record every input and output, and the parameters (recording.py)."""
        run = dict(values, **{'use_sim_time': self.mode == 'external',
                              'run.mode': self.mode, 'run.epoch_ns': self._epoch_ns,
                              'run.node': self.get_fully_qualified_name()})
        # Where the node owns time (fast) or follows a clock, the recorder may hold the
        # loop back rather than drop; in real time it never blocks, and counts drops.
        recorder = Recorder(values['recording.path'] or None, parameters=run,
                            node_name=self.get_fully_qualified_name(),
                            blocking=self.mode != 'realtime')
        for endpoint, type_name, qos in (
                (self.pub_joints, 'sensor_msgs/msg/JointState', M.OUTPUT_QOS),
                (self.pub_shaft, 'std_msgs/msg/Float64', M.OUTPUT_QOS),
                (self.pub_absorber, 'std_msgs/msg/Float64', M.OUTPUT_QOS),
                (self.pub_absorber_state, 'sensor_msgs/msg/JointState', M.OUTPUT_QOS),
                (self.pub_speed, 'std_msgs/msg/Float64', M.OUTPUT_QOS),
                (self.pub_springs, 'sensor_msgs/msg/JointState', M.OUTPUT_QOS),
                (self.sub_torque, 'std_msgs/msg/Float64', M.INPUT_QOS),
                (self.sub_throttle, 'std_msgs/msg/Float64', M.INPUT_QOS),
                (self.pub_clock, 'rosgraph_msgs/msg/Clock', M.CLOCK_OUT_QOS),
                (self.sub_clock, 'rosgraph_msgs/msg/Clock', M.CLOCK_IN_QOS),
                (self.pub_diag, 'diagnostic_msgs/msg/DiagnosticArray', M.DIAGNOSTICS_QOS),
                *node_driver.recorded(self)):
            if endpoint is not None and endpoint not in self._silent:
                recorder.add_topic(endpoint.topic_name, type_name, qos)
        status = recorder.status()
        if status['error']:
            self.get_logger().error(f'recording to {status["path"]} failed: '
                                    f'{status["error"]}; the simulation goes on without it')
        else:
            self.get_logger().info(f'recording to {status["path"]}')
        return recorder

    def _start_viewer(self, values):
        """Stream to rerun (visualization.LiveLogger: batched on its own thread)."""
        path = values['rerun.path'] or None
        if path is None and values['rerun.mode'] == 'save':
            base = self.recorder.status()['path'] if self.recorder is not None else None
            path = os.path.splitext(base)[0] + '.rrd' if base else \
                os.path.splitext(default_path())[0] + '.rrd'
        # Imported here: rerun costs ~150 MiB and 1.4 s, which a node without it need not pay.
        from ..viz.live import LiveLogger
        try:
            viewer = LiveLogger(values['rerun.mode'], url=values['rerun.url'] or None,
                                path=path)
        except ValueError as error:
            raise ParameterError(f'rerun: {error}') from None
        status = viewer.status()
        self.get_logger().info(f'rerun: {status["mode"]} {status["url"] or status["path"]}'
                               + (f' ({status["warning"]})' if status['warning'] else ''))
        return viewer

    def _record(self, endpoint, msg, stamp_ns):
        if self.recorder is not None and self._recording_open:
            self.recorder.write(endpoint.topic_name, msg, stamp_ns)

    def _stamp_ns(self):
        """Return the present simulation time in the stamp domain (see the module docstring)."""
        if self.mode == 'external':
            return round((self._clock_now or 0.0) * 1e9)
        return self._epoch_ns + round(self.runtime.sim.time * 1e9)

    # -- loop ----------------------------------------------------------------
    def start(self):
        """Start the loop thread (every mode: it takes the inputs)."""
        self._thread = threading.Thread(target=self._loop, name='drivetrain_loop', daemon=True)
        self._thread.start()

    def stop(self):
        """Stop the loop thread and wait for it, then finish the recording."""
        self.stop_event.set()
        self._wake.set()
        self.taker.wake()
        with self._control:
            self._control.notify_all()
        if self._thread is not None:
            self._thread.join()
        with self.lock:
            # What arrives from now on comes after the run: it is not recorded (nor dropped).
            self._recording_open = False
        if self.viewer is not None:
            self.viewer.close()
        if self.recorder is not None:
            status = self.recorder.close()
            self.get_logger().info(
                f'recording {status["state"]}: {status["path"]}, {status["written"]} '
                f'messages, {status["dropped"]} dropped')
        self.taker.destroy()

    def _loop(self):
        switch_interval = sys.getswitchinterval()
        try:
            self._apply_realtime_settings()
            if self._paused:
                self.get_logger().info('started paused: drivetrain/resume or drivetrain/step')
            {'realtime': self._realtime_loop, 'fast': self._fast_loop,
             'external': self._external_loop}[self.mode]()
        except Exception as error:          # the loop must never die silently
            self.get_logger().fatal(f'simulation loop failed: {error!r}')
            self.failed = error
            self.stop_event.set()
            raise
        finally:
            sys.setswitchinterval(switch_interval)     # process-wide: an in-process node's host

    def _apply_realtime_settings(self):
        """realtime.* parameters, on this (the loop) thread; one WARN for each refused."""
        v = self.runtime.values
        switch_interval = v['realtime.switch_interval']
        implied = not switch_interval and self.mode == 'fast'
        # A SCHED_FIFO thread that never sleeps (fast, or a lockstep catch-up) would
        # starve the machine: the priority is for the paced realtime loop only.
        priority = v['realtime.priority'] if self.mode == 'realtime' else 0
        self.realtime_results = realtime_settings.apply(
            priority, self._cpus, v['realtime.lock_memory'],
            FAST_SWITCH_INTERVAL if implied else switch_interval)
        if implied:
            name, applied, text = self.realtime_results.pop()
            self.realtime_results.append((name, applied, text + " (fast mode's default: the "
                                          'services answer while the loop runs flat out)'))
        for name, applied, text in self.realtime_results:
            if applied:
                self.get_logger().info(f'{name}: {text}')
            else:
                self.get_logger().warning(f'{name}: {text}')

    def _realtime_loop(self):
        self.pacer = Pacer(self.runtime.period)
        while not self.stop_event.is_set():
            if self._paused:
                self._paused_wait()
                continue
            if self._resumed:
                # Paused time is not owed: the schedule restarts from now (no burst).
                self._resumed = False
                self.pacer.reanchor()
            if not self._anchored:
                self.pacer.reanchor()
                self._anchor()
            self.pacer.wait()
            now = time.monotonic()
            self._take_inputs(now)
            self._run_cycle(now)

    def _fast_loop(self):
        while not self.stop_event.is_set():
            if self._paused:
                self._paused_wait()
                continue
            self._resumed = False
            now = time.monotonic()
            self._take_inputs(now)
            self._run_batch(now)

    def _paused_wait(self):
        """Realtime and fast while paused: take the inputs every period, serve a step."""
        self._wake.wait(self.runtime.period)
        self._wake.clear()
        self._take_inputs(time.monotonic())
        self._serve_step()

    # -- inputs taken by the loop -------------------------------------------
    def _taken(self):
        """Return what waits on the two input topics: (source_ns, topic, sub, data) each."""
        taken = []
        for topic, sub in self._inputs:
            taken.extend((source_ns, topic, sub, data)
                         for data, source_ns in self.taker.take(sub, M.INPUT_QOS.depth))
        return taken

    def _take_inputs(self, now):
        """Take all that waits on engine/torque and engine/throttle, oldest first; offer it."""
        taken = self._taken()
        if taken:
            self._offer(taken, now)

    def _offer(self, taken, now):
        """
        Offer inputs in their publishers' order: the latest wins; refusals are counted.

        Each is offered at `now` less 1 ns per newer one, so that of two
        arriving in one take the later wins whatever its topic, and the same
        order gives the same times (lockstep stays deterministic).
        """
        taken.sort(key=lambda item: item[0])
        count = len(taken)
        with self.lock:
            stamp_ns = self._stamp_ns()
            for k, (_, topic, sub, data) in enumerate(taken):
                try:
                    value = node_driver.decode(topic, data)
                except (struct.error, IndexError):
                    value = None
                try:
                    self.runtime.offer(topic, value, now - (count - 1 - k) * 1e-9)
                except ParameterError as error:
                    self.get_logger().warning(f'refused {topic}: {error}',
                                              throttle_duration_sec=1.0)
                # Refused inputs are recorded too: the file says what arrived.
                self._record(sub, data, stamp_ns)
        self.get_logger().debug(f'inputs taken: {count}, the latest {topic} = {value}',
                                throttle_duration_sec=1.0)

    # -- lockstep -----------------------------------------------------------
    def _external_loop(self):
        """Wait on /clock and the inputs; follow each /clock in turn (/clock wins)."""
        while not self.stop_event.is_set():
            self.taker.wait(WAIT_SLICE)
            self._take_external()
            if self._paused:
                self._serve_step()
            elif self._resumed:
                self._resumed = False
                rt = self.runtime
                if self._clock_started and self._clock_now > rt.sim.time + 0.5 * rt.step:
                    self._follow_clock(round(self._clock_now * 1e9))
            self._check_clock_silence()

    def _take_external(self):
        """Take inputs and /clock; inputs published before a tick apply to that tick."""
        inputs = sorted(self._taken(), key=lambda item: item[0])
        clocks = self.taker.take(self.sub_clock, M.CLOCK_IN_QOS.depth)
        first = 0
        for data, source_ns in clocks:
            last = first
            while last < len(inputs) and inputs[last][0] <= source_ns:
                last += 1
            if last > first:
                self._offer(inputs[first:last], self._clock_now or 0.0)
            first = last
            t_ns = clock_ns(data)
            self._record(self.sub_clock, data, t_ns)
            self._clock_heard()
            if self._paused:
                # Held, not integrated: a step or the resume goes up to it.
                self._clock_now = t_ns / 1e9
                if not self._clock_started:
                    with self.lock:
                        self._start_clock(self._clock_now)
                continue
            self._follow_clock(t_ns)
            if self.stop_event.is_set():
                return
        if first < len(inputs):
            self._offer(inputs[first:], self._clock_now or 0.0)

    def _clock_heard(self):
        wall = time.monotonic()
        if self._clock_silent:
            self._clock_silent = False
            self.get_logger().info(f'/clock is back after {wall - self._clock_wall:.3f} s')
        self._clock_wall = wall

    def _check_clock_silence(self):
        """
        WARN once when /clock stops (after timing.clock_timeout), or while none came yet.

        Paused time is not silence: it is counted from the resume on. Before a
        first /clock the node says what it waits for after clock_timeout and
        again every CLOCK_WAIT_REPEAT timeouts, since nothing else shows it is alive.
        """
        if self._clock_silent or self._paused:
            return
        timeout = self.runtime.values['timing.clock_timeout']
        now = time.monotonic()
        silent = now - max(self._silence_from, self._clock_wall or 0.0)
        if self._clock_wall is None:
            if silent > timeout and (self._waiting_note is None or
                                     now - self._waiting_note > CLOCK_WAIT_REPEAT * timeout):
                self._waiting_note = now
                self.get_logger().warning(
                    f'waiting for /clock: none came in {silent:.1f} s '
                    f'({self.count_publishers("/clock")} publishers of it seen); in '
                    'lockstep (use_sim_time or timing.mode external) the simulation '
                    'runs only as /clock moves: start the clock (a simulator, '
                    '`drivetrain-sim replay --clock`) or set timing.mode realtime')
            return
        if silent > timeout:
            self._clock_silent = True
            self.clock_silences += 1
            self.get_logger().warning(
                f'/clock silent for {silent:.3f} s (timing.clock_timeout {timeout:g} s): '
                'the simulation waits for it')

    def _follow_clock(self, t_ns):
        """
        Advance to /clock time t_ns: from scratch if it went back, by a jump if too far ahead.

        The catch-up runs CATCH_UP_CHUNK steps at a time, looking at the stop
        flag in between and letting the executor have the lock.
        """
        t = t_ns / 1e9
        rt = self.runtime
        jumped, cycle = False, None
        self.get_logger().debug(f'/clock {t:.6f} s (the model at {rt.sim.time:.6f} s)',
                                throttle_duration_sec=1.0)
        with self.lock:
            sim = rt.sim
            went_back = self._clock_started and t < sim.time - 0.5 * rt.step
            if not self._clock_started or went_back:
                if went_back:
                    self.get_logger().warning(
                        f'/clock went back from {sim.time:.6f} s to {t:.6f} s: '
                        'resetting the simulation to its initial state')
                if went_back:
                    rt.inputs.shift(t - sim.time)   # their age is simulated time run
                self._clock_now = t
                self._start_clock(t)
                cycle = rt.advance(0, t)
                steps = 0
            else:
                self._clock_now = t
                steps = rt.steps_until(t)
                limit = rt.values['timing.max_catch_up']
                if steps * rt.step > limit + 0.5 * rt.step:
                    self._jump(t, limit)
                    jumped = True
                    cycle, steps = rt.advance(0, t), 0
        while steps > 0:
            if self.stop_event.is_set():
                return
            chunk = min(steps, CATCH_UP_CHUNK)
            with self.lock:
                cycle = rt.advance(chunk, t)
            steps -= chunk
            if cycle.fault:
                break
        if steps == 0 and cycle is None:        # a /clock repeated: its output again
            with self.lock:
                cycle = rt.advance(0, t)
        self._after_cycle(cycle, t_ns)
        if jumped:
            self._publish_diagnostics()     # at once, and recorded: the file says it jumped

    def _start_clock(self, t):
        """Start from the initial state at /clock time t (the first /clock, or one gone back)."""
        self._clock_started = True
        self.runtime.reset()
        sim = self.runtime.sim
        sim.set_state(sim.y, phase=0.0, time=t)

    def _jump(self, t, limit):
        """Hold the state, move the time to t (with the lock held); WARN and count it."""
        sim = self.runtime.sim
        before = sim.time
        sim.set_state(sim.y, phase=sim.phase, time=t)
        # Not run, so not aged: an input that came before the jump is as fresh after it.
        self.runtime.inputs.shift(t - before)
        self.clock_jumps += 1
        self.get_logger().warning(
            f'/clock jumped {t - before:.6g} s ahead (from {before:.6f} s to {t:.6f} s), '
            f'beyond timing.max_catch_up {limit:g} s: the state is held and the time moved '
            f'(jump {self.clock_jumps})')

    # -- simulation control ---------------------------------------------------
    def _serve_step(self):
        """Run a pending drivetrain/step request (loop thread) and hand its result back."""
        with self._control:
            requested = self._step_request
        if not requested:
            return
        done = self._run_steps(requested)
        with self._control:
            self._step_request = 0
            self._step_result = done
            self._control.notify_all()

    def _run_steps(self, count):
        """Run up to `count` publish periods back to back and publish them; return how many."""
        rt = self.runtime
        if self.mode == 'external':
            # /clock wins: the node never runs ahead of the latest /clock.
            if not self._clock_started:
                return 0
            count = min(count, max(0, math.floor(
                (self._clock_now - rt.sim.time) / rt.period + 1e-6)))
        if not self._anchored:
            self._anchor()          # realtime started paused: its first outputs are these
        epoch = self._epoch_ns
        done = 0
        while done < count and not self.stop_event.is_set():
            chunk = min(count - done, STEP_CHUNK)
            now = self._input_time() or 0.0
            with self.lock:
                out, cycle = rt.cycles(chunk, now)
            self._report(cycle)
            if len(out.time):
                self._publish_rows(out, epoch + np.round(out.time * 1e9).astype(np.int64))
            done += chunk
        return done

    def _run_cycle(self, now):
        with self.lock:
            cycle = self.runtime.cycle(now)
            sim_time = self.runtime.sim.time
        stamp_ns = self._epoch_ns + round(sim_time * 1e9)
        self._after_cycle(cycle, stamp_ns)
        self._stop_at_duration(sim_time)

    def _stop_at_duration(self, sim_time):
        """Stop the node once timing.duration (if set) is reached."""
        if self.duration and sim_time >= self.duration - 0.5 * self.runtime.step:
            self.get_logger().info(f'timing.duration {self.duration:g} s reached: stopping')
            self.stop_event.set()

    def _run_batch(self, now):
        """
        Fast mode: timing.fast_batch periods in one kernel call, then their outputs.

        The inputs are taken once a batch (at `now`): a batch of 20 periods
        is 20 ms of simulated time, under a millisecond of wall time here.
        """
        runtime = self.runtime
        count = runtime.fast_batch
        if self.duration:
            left = round((self.duration - runtime.sim.time) / runtime.period)
            count = max(1, min(count, left))
        with self.lock:
            out, cycle = runtime.cycles(count, now)
            sim_time = runtime.sim.time
        self._report(cycle)
        if len(out.time):
            stamps = self._epoch_ns + np.round(out.time * 1e9).astype(np.int64)
            self._publish_rows(out, stamps)
        self._stop_at_duration(sim_time)

    def _publish_rows(self, out, stamps):
        """
        Publish and record the outputs of a batch: one numpy pass encodes them all.

        The publishers' handles are held for the batch and given the bytes
        directly (what Publisher.publish does with bytes, less its per-call
        checks: 2.5 µs a message here).
        """
        if self.chain is not None:
            return self._publish_chain(out, stamps)
        speeds = self.runtime.vehicle_speed(out.vehicle_speed)
        rows = self._rows.encode(out, stamps, speeds)
        blob, width = rows.tobytes(), rows.shape[1]
        for publisher, (start, end) in zip(self._row_publishers, self._rows.parts):
            try:
                handle = publisher.handle
                with handle:
                    publish = handle.publish_raw
                    for base in range(0, len(blob), width):
                        try:
                            publish(blob[base + start:base + end])
                        except _rclpy.RCLError as error:
                            self._publish_failed(publisher, error)
            except InvalidHandle as error:
                self._publish_failed(publisher, error, len(stamps))
        if self.recorder is not None and self._recording_open:
            self.recorder.write_block(self._row_topics, stamps,
                                      [rows[:, a:b] for a, b in self._rows.parts])
        self._published += len(stamps)
        if self.viewer is not None:
            inputs = self.runtime.inputs
            for r in range(len(stamps)):
                row = {name: float(getattr(out, name)[r]) for name in OUTPUT_FIELDS}
                self.viewer.add(float(out.time[r]), row, vehicle_speed_mps=float(speeds[r]),
                                throttle=inputs.throttle if inputs.throttle is not None
                                else 0.0, torque_input=self.runtime.sim.mean_torque)

    def _after_cycle(self, cycle, stamp_ns):
        if self._report(cycle):
            self._publish(cycle.outputs, stamp_ns)

    def _report(self, cycle):
        """Log what a cycle changed (stale inputs, a reset); True if it has outputs."""
        if cycle.stale_changed:
            if cycle.source == STALE:
                self.get_logger().warning(
                    'engine inputs are stale (older than input_timeout '
                    f'{self.runtime.values["input_timeout"]:g} s): zero mean torque, '
                    'zero throttle until they return')
            else:
                self.get_logger().info(f'engine inputs are back: {cycle.source}')
        if cycle.fault:
            self._fault_time = time.monotonic()
            self.get_logger().error('the state became non-finite: reset to the initial '
                                    'state; the simulation goes on')
            return False
        return True

    def _publish(self, out, stamp_ns):
        # The messages as CDR bytes (output_encoding): rclpy publishes them as they
        # are, and the recorder writes them, with no message objects in between.
        if self.chain is not None:
            return self._publish_chain(out, np.array([stamp_ns], np.int64))
        speed = self.runtime.vehicle_speed(out.vehicle_speed)
        if self.pub_clock is not None:
            clock = E.clock(stamp_ns)
            self._send(self.pub_clock, clock)
            self._record(self.pub_clock, clock, stamp_ns)
        for publisher, data in zip(self._outputs, E.cycle(out, stamp_ns, speed)):
            self._send(publisher, data)
            self._record(publisher, data, stamp_ns)
        self._published += 1
        if self.viewer is not None:
            inputs = self.runtime.inputs
            self.viewer.add(out.time, out, vehicle_speed_mps=speed,
                            throttle=inputs.throttle if inputs.throttle is not None else 0.0,
                            torque_input=self.runtime.sim.mean_torque)

    def _chain_roles(self):
        """Return {role: publisher} of a described chain's outputs (node_chain.py)."""
        roles = {'joints': self.pub_joints, 'springs': self.pub_springs,
                 'shaft': self.pub_shaft, 'speed': self.pub_speed}
        if self.chain.absorber is not None:
            roles.update(absorber=self.pub_absorber, absorber_state=self.pub_absorber_state)
        if self.pub_clock is not None:
            roles['clock'] = self.pub_clock
        return roles

    def _publish_chain(self, out, stamps):
        """Publish and record a described chain's cycles (rows of ChainOutputs)."""
        a = self.runtime.assembly
        speeds = self.runtime.vehicle_speed(out.speeds[:, a.load])
        datas = self.chain.encode(out, stamps, speeds, self.pub_clock is not None)
        roles = [r for r in ('clock', 'joints', 'springs', 'shaft', 'absorber',
                             'absorber_state', 'speed') if r in datas]
        for role in roles:
            # As _publish_rows: the handle held, the bytes given as they are.
            publisher = self._chain_publishers[role]
            rows = datas[role]
            try:
                handle = publisher.handle
                with handle:
                    for r in range(len(stamps)):
                        try:
                            handle.publish_raw(rows[r].tobytes())
                        except _rclpy.RCLError as error:
                            self._publish_failed(publisher, error)
            except InvalidHandle as error:
                self._publish_failed(publisher, error, len(stamps))
        if self.recorder is not None and self._recording_open:
            self.recorder.write_block([self._chain_publishers[r].topic_name for r in roles],
                                      stamps, [datas[r] for r in roles])
        self._published += len(stamps)

    def _send(self, publisher, data):
        """Publish one message; a refusal is counted and reported, never raised."""
        try:
            publisher.publish(data)
        except PUBLISH_ERRORS as error:
            self._publish_failed(publisher, error)

    def _publish_failed(self, publisher, error, count=1):
        """
        Count `count` messages a publisher refused; WARN at most every PUBLISH_WARN_PERIOD s.

        One lost message must not end a run: the loop goes on, /diagnostics
        says how many were lost and the latest reason (timing part), and the
        recording still holds the message (it is the run's outputs).
        """
        self.publish_failures += count
        self._publish_error = f'{self._topic_of.get(publisher, "?")}: {_rcl_error_text(error)}'
        self.get_logger().warning(
            f'publishing failed ({self._publish_error}); {self.publish_failures} messages '
            'lost so far; the simulation goes on', throttle_duration_sec=PUBLISH_WARN_PERIOD)

    # -- inputs, parameters, services ---------------------------------------
    def _input_time(self):
        return self._clock_now if self.mode == 'external' else time.monotonic()

    def set_parameters(self, parameter_list):
        """Set each parameter on its own (set_parameters_atomically): a result each, no raise."""
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def set_parameters_atomically(self, parameter_list):
        """
        Set parameters at runtime, refusing in one line what rclpy would refuse in its own.

        An unknown name (with did-you-mean), a value of the wrong type or out
        of range, a read-only parameter and use_sim_time are refused here,
        before rclpy's checks and callbacks (its TimeSource would switch the
        clock on use_sim_time before any callback could refuse it); the rest
        goes on to rclpy and _on_set_parameters, which checks the whole model.
        """
        checked = []
        try:
            for parameter in parameter_list:
                checked.append(self._checked(parameter))
        except ParameterError as error:
            self.get_logger().warning(f'refused parameters: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return super().set_parameters_atomically(checked)

    def _checked(self, parameter):
        """Return a runtime parameter in its declared type; raise ParameterError if refused."""
        name = parameter.name
        if not self.has_parameter(name):
            raise ParameterError(unknown_name(name, self.specs))
        if name == 'use_sim_time':
            if parameter.value != self.get_parameter(name).value:
                raise ParameterError(
                    f'use_sim_time = {parameter.value!r} cannot change while the node runs '
                    f'(it runs in {self.mode} mode): set it at start (--ros-args -p '
                    'use_sim_time:=true for lockstep with /clock)')
            return parameter
        parameter = as_declared(name, parameter, self.specs)
        spec = self.specs.get(name)
        if spec is not None:
            value = spec.check(_plain(parameter.value)) if name not in DYNAMIC else \
                _plain(parameter.value)
            if not spec.live and value != _plain(self.get_parameter(name).value):
                raise ParameterError(f'{name} cannot change while the node runs: set it at '
                                     'start (--ros-args -p NAME:=VALUE or a params file)')
        return parameter

    def _on_set_parameters(self, params):
        changes = {p.name: _plain(p.value) for p in params if p.name in self.specs}
        try:
            with self.lock:
                self.runtime.propose(changes)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, params):
        changes = {p.name: _plain(p.value) for p in params if p.name in self.specs}
        if changes:
            with self.lock:
                self.runtime.apply(changes)
                stamp_ns = self._stamp_ns()
            if self.recorder is not None:
                self.recorder.parameter_change(changes, stamp_ns)
            self.get_logger().info('parameters changed: ' + ', '.join(
                f'{k}={v}' for k, v in changes.items()))

    def _on_pause(self, request, response):
        """Pause (SetSimulationState PAUSED): only /diagnostics goes on; inputs are still taken."""
        was = self._paused
        self._paused = True
        self._wake.set()
        self.taker.wake()
        response.success = True
        response.message = 'paused' + (' (already)' if was else
                                       f' at t = {self.runtime.sim.time:.6f} s')
        if not was:
            self.get_logger().info(response.message)
        return response

    def _on_resume(self, request, response):
        """Play (SetSimulationState PLAYING): realtime restarts its schedule (no burst)."""
        was = self._paused
        if was:
            self._resumed = True
            self._silence_from = time.monotonic()    # paused time is not /clock's silence
        self._paused = False
        self._wake.set()
        self.taker.wake()
        response.success = True
        response.message = 'playing' + ('' if was else ' (already)')
        if was:
            self.get_logger().info(f'resumed at t = {self.runtime.sim.time:.6f} s')
        return response

    def run_steps(self, count):
        """
        Have the loop thread run `count` publish periods; return how many ran, None if stopping.

        The executor thread waits here (drivetrain/step, StepSimulation and
        SimulateSteps all do): the loop runs the steps and publishes their
        outputs before it hands the count back.
        """
        with self._control:
            self._step_result = None
            self._step_request = int(count)
            self._wake.set()
            self.taker.wake()
            while self._step_result is None and not self.stop_event.is_set():
                self._control.wait(WAIT_SLICE)
            return self._step_result

    def _on_step(self, request, response):
        """StepSimulation: simulation.step_cycles periods; replies once they are published."""
        cycles = self.runtime.values['simulation.step_cycles']
        if not self._paused:
            response.success = False
            response.message = 'refused: drivetrain/step runs only while paused ' \
                               '(call drivetrain/pause first)'
            return response
        done = self.run_steps(cycles)
        if done is None:
            response.success, response.message = False, 'the node is stopping'
            return response
        response.success = done == int(cycles)
        response.message = f'stepped {done} of {int(cycles)} cycles to t = ' \
                           f'{self.runtime.sim.time:.6f} s'
        if not response.success and self.mode == 'external':
            response.message += ': in lockstep the node does not run ahead of /clock' \
                                f' ({self._clock_now if self._clock_now is not None else 0:.6f} s)'
        return response

    def _on_get_state(self, request, response):
        """GetSimulationState: 'paused' or 'playing', with the mode and the time."""
        response.success = True
        response.message = (f'{"paused" if self._paused else "playing"}; {self.mode} mode; '
                            f't = {self.runtime.sim.time:.6f} s')
        return response

    def _on_get_features(self, request, response):
        """GetSimulatorFeatures: what this node supports, one feature a line."""
        response.success = True
        response.message = '\n'.join(FEATURES)
        return response

    def _on_reset(self, request, response):
        with self.lock:
            self.runtime.reset()
            t = self.runtime.sim.time
        response.success = True
        response.message = (f'reset at t = {t:.6f} s to the steady state at '
                            f'{self.runtime.values["initial.speed"]:g} rad/s')
        self.get_logger().info(response.message)
        return response

    # -- diagnostics ---------------------------------------------------------
    def _check_duplicates(self):
        """
        Look again for another node of this name (each report): discovery can be slow.

        The start check waits node.discovery_wait; under load discovery took
        over 3 s, and a node started after that wait missed its twin. Both
        then say so here, once (ERROR), and /diagnostics' control part stays
        ERROR while both run: a rig must not talk to the wrong car unawares.
        """
        if self.runtime.values['node.allow_duplicate_name']:
            return
        name, namespace = self.get_name(), self.get_namespace()
        others = sum(1 for n, ns in self.get_node_names_and_namespaces()
                     if n == name and ns == namespace) - 1
        if others > 0 and not self.duplicates:
            self.get_logger().error(
                f'another node named {self.get_fully_qualified_name()} is running on '
                f'ROS_DOMAIN_ID {self.context.get_domain_id()} (seen after this one started: '
                'discovery was slow): services, parameters and inputs by this name may reach '
                'either; stop one of them')
        elif self.duplicates and others <= 0:
            self.get_logger().info(f'the other node named {self.get_fully_qualified_name()} '
                                   'is gone')
        self.duplicates = max(others, 0)

    def _publish_diagnostics(self):
        self._check_duplicates()
        with self.lock:
            rt = self.runtime
            inputs = D.inputs_status(rt.inputs, self._input_time() or 0.0, rt.sim.mean_torque)
            simulation = D.simulation_status(
                rt.sim.time, rt.faults,
                None if self._fault_time is None else time.monotonic() - self._fault_time)
            verdict = rt.plausible()
            plausibility = D.plausibility_status(verdict)
            driver = node_driver.status(rt)
        wall, count = time.monotonic(), self._published
        rate = (count - self._last_diag[1]) / max(wall - self._last_diag[0], 1e-9)
        late = self.pacer.late if self.pacer is not None else 0
        failures = self.publish_failures
        cycles = self.pacer.cycles if self.pacer is not None else 0
        timing = D.timing_status(self.mode, rate, count, self.pacer, self._last_diag[2],
                                 failures, self._last_diag[3], self._publish_error,
                                 self._last_diag[4])
        self._last_diag = (wall, count, late, failures, cycles)
        waiting = self.mode == 'external' and self._clock_wall is None and not self._paused
        control = D.control_status(self._paused, self.mode, self.clock_jumps,
                                   self.clock_silences, self._clock_silent or waiting,
                                   None if self._clock_wall is None
                                   else time.monotonic() - self._clock_wall, self.duplicates)
        parts = [timing, control, inputs, simulation, plausibility,
                 D.recorder_status(self.recorder.status() if self.recorder else None),
                 D.viewer_status(self.viewer.status() if self.viewer else None)] + driver
        if verdict.warnings:
            self.get_logger().warning('; '.join(verdict.warnings), throttle_duration_sec=10.0)
        self.get_logger().debug(
            f'report: t = {rt.sim.time:.3f} s, {count} published ({rate:.1f} Hz), '
            f'{late} late cycles, {failures} failed publishes, inputs {inputs[2]}, '
            f'{"paused" if self._paused else "playing"}')
        statuses = D.array_of(self.get_fully_qualified_name(), parts)
        # In the outputs' time base (_stamp_ns), in every mode: a reader lines them up.
        stamp_ns = self._stamp_ns()
        array = M.diagnostic_array(M.stamp(stamp_ns), statuses)
        self._send(self.pub_diag, array)
        self._record(self.pub_diag, array, stamp_ns)


def duplicate_of(node, stop):
    """
    After discovery settles, return the full name if another node has it, else None.

    The graph lists this node too: a second entry of its name and namespace
    is another node. Waits node.discovery_wait s unless one shows up sooner.
    """
    name, namespace = node.get_name(), node.get_namespace()
    deadline = time.monotonic() + node.runtime.values['node.discovery_wait']
    while not stop.is_set():
        count = sum(1 for n, ns in node.get_node_names_and_namespaces()
                    if n == name and ns == namespace)
        if count > 1:
            return node.get_fully_qualified_name()
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.02)
    return None


def params_files(argv):
    """Return the --params-file paths of a command line's --ros-args sections."""
    files, ros = [], False
    for k, arg in enumerate(argv):
        if arg == '--ros-args':
            ros = True
        elif arg == '--':
            ros = False
        elif ros and arg == '--params-file' and k + 1 < len(argv):
            files.append(argv[k + 1])
    return files


def check_params_files(argv):
    """
    Refuse, in one line, a --params-file that is missing, unreadable or not YAML.

    rcl would refuse it too, as an RCLError traceback naming its C sources;
    here it is the path and the OS error (or YAML's line), before rcl starts.
    """
    from ..core.errors import os_error_text, UserError
    from ..files.yamlfile import load
    for path in params_files(argv):
        try:
            load(path, 'ROS 2 parameter file')
        except OSError as error:
            raise UserError(f'--params-file {os_error_text(error, path)}') from None


def params_file_refusal(node, argv):
    """
    Return the line refusing a --params-file of which nothing applies to `node`, or None.

    rcl hands a node only the sections that match it (its name, its full
    name, '/**' and other wildcards) and drops the rest without a word: a
    file for `my_drivetrain:` would leave this node on its defaults. A file
    with sections for several nodes is fine as long as one of them matched;
    rcl matched none when no name of the file is among the node's overrides.
    """
    from ..files.yamlfile import load
    for path in params_files(argv):
        tree = load(path, 'ROS 2 parameter file')
        if not isinstance(tree, dict):
            continue
        sections = {key: value['ros__parameters'] for key, value in tree.items()
                    if isinstance(value, dict) and isinstance(value.get('ros__parameters'),
                                                              dict)}
        names = set()
        for values in sections.values():
            names.update(P.flatten(values))
        if sections and names and not names & set(node._parameter_overrides):
            full = node.get_fully_qualified_name()
            return (f'--params-file {path}: nothing in it applies to this node {full}: its '
                    f'sections are {", ".join(repr(str(k)) for k in sections)}; name the '
                    f"node ('{node.get_name()}:' or '{full}:') or use '/**:'")
    return None


def _rcl_error_text(error):
    """Return the message of an RCLError without its C source locations."""
    return str(error).split(', at /')[0]


def _spin(executor, spinning):
    """Spin `executor` in slices of SPIN_SLICE s while `spinning` is set."""
    while spinning.is_set():
        executor.spin_once(timeout_sec=SPIN_SLICE)


def main(args=None):
    """Run the node until SIGINT, SIGTERM or timing.duration: 0 on a clean stop, 1 on a fault."""
    from .node_usage import early_exit
    text = early_exit(sys.argv[1:] if args is None else list(args))
    if text is not None:
        print(text)
        return 0
    from ..core.errors import UserError
    # First: a SIGINT during the start (rclpy, the node, the duplicate wait) stops it too.
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    single_threaded_blas()
    argv = sys.argv if args is None else args
    try:
        check_params_files(argv)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except UserError as error:
        print(f'drivetrain_node: {error}', file=sys.stderr)
        return error.code
    except _rclpy.RCLError as error:
        print(f'drivetrain_node: refused arguments: {_rcl_error_text(error)}', file=sys.stderr)
        return 2
    try:
        node = DrivetrainNode(stop_event=stop)
    except (ParameterError, InvalidParameterValueException,
            InvalidParameterTypeException) as error:
        print(f'drivetrain_node: refused parameters: {error}; nothing ran', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    refusal = params_file_refusal(node, argv)
    if refusal:
        print(f'drivetrain_node: refused parameters: {refusal}; nothing ran', file=sys.stderr)
        node.stop()
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    # Before the executor spins: a refused node answers no service and reports nothing.
    if not node.runtime.values['node.allow_duplicate_name']:
        other = duplicate_of(node, stop)
        if other:
            print(f'drivetrain_node: refused to start: a node named {other} is already '
                  f'running on ROS_DOMAIN_ID {node.context.get_domain_id()}; stop it, start '
                  'this one under another name or namespace (--ros-args -r __ns:=/rig2), '
                  'or set node.allow_duplicate_name:=true', file=sys.stderr)
            node.stop()                     # closes a recording it opened
            node.destroy_node()
            rclpy.try_shutdown()
            return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinning = threading.Event()
    spinning.set()
    spinner = threading.Thread(target=_spin, args=(executor, spinning),
                               name='drivetrain_executor', daemon=True)
    spinner.start()
    node.start()
    while not stop.wait(0.1):
        pass
    node.stop()
    # The spinner ends first, then the executor: shutdown() under a spin() still in
    # its wait destroyed the guard condition it waited on, and left the process hanging
    # for over 20 s in about one stop in 20 (tools/stop_cycles.py counts them).
    spinning.clear()
    spinner.join(SPIN_SLICE + 1.0)
    executor.shutdown(timeout_sec=1.0)
    failed = node.failed
    node.destroy_node()
    rclpy.try_shutdown()
    code = 1 if failed is not None else 0
    if args is None:
        # The run is closed (recording, viewer, rclpy): the interpreter's own teardown
        # (numpy, scipy, Fast DDS's globals) took 0.3 s idle and over 1 s under load,
        # beyond the 1 s a stop may take. A caller passing args gets the code back.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(main())

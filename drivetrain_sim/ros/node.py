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

The node is this class and one module a job, each a mixin of its methods:

- node_parameters: descriptors, declared types, checks of a change;
- node_inputs: the subscriptions (a Taker), taking and offering inputs;
- node_loop: the loop thread, realtime and fast, steps on request;
- node_lockstep: external mode, following /clock;
- node_publishing: the publishers, each cycle's messages published;
- node_recording: the MCAP recorder and the rerun viewer;
- node_services: the Trigger control services (simulation_services.py
  serves simulation_interfaces' on the same handlers);
- node_diagnostics: /diagnostics and the duplicate-name watch;
- node_main: `drivetrain_node`'s arguments, start, executor and stop;
- node_lifecycle: the same node managed (`drivetrain_lifecycle_node`),
  which builds at configure what __init__ builds here (_build).
"""

import threading

from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node

from ..core import kernel
from ..core import parameters as P
from ..core.chain_runtime import ChainRuntime
from ..core.model import ParameterError
from ..core.runtime import Runtime
from . import node_chain
from . import realtime_settings
from .node_diagnostics import DIAGNOSTICS_PERIOD, DiagnosticsMixin, duplicate_of  # noqa: F401
from .node_inputs import InputsMixin
from .node_lockstep import CLOCK_WAIT_REPEAT, LockstepMixin  # noqa: F401
from .node_loop import FAST_SWITCH_INTERVAL, LoopMixin  # noqa: F401
from .node_main import main, params_file_refusal, params_files  # noqa: F401
from .node_parameters import as_declared, descriptor, ParametersMixin  # noqa: F401
from .node_publishing import PublishingMixin
from .node_recording import RecordingMixin
from .node_services import ControlServicesMixin, FEATURES  # noqa: F401
from .simulation_services import SimulationServices


class DrivetrainNode(ParametersMixin, InputsMixin, LoopMixin, LockstepMixin, PublishingMixin,
                     RecordingMixin, ControlServicesMixin, DiagnosticsMixin, Node):
    """The drivetrain_sim node (see the module docstring and README)."""

    #: The loop starts with the process (node_main); a managed node starts it at activate.
    starts_at_once = True

    def __init__(self, stop_event=None, **kwargs):
        """Declare the interface; raise ParameterError if the start parameters are refused."""
        super().__init__('drivetrain_sim', **kwargs)
        self.stop_event = stop_event or threading.Event()
        self._build(self._declare_interface())

    def _declare_interface(self):
        """Declare every parameter (a described drivetrain's too); return their values."""
        # A described drivetrain (model.file): its element quantities are parameters too.
        self._description = node_chain.start_description(
            {k: self._parameter_overrides[k].value for k in ('model.file', 'model.description')
             if k in self._parameter_overrides})
        description = self._description[0]
        self.specs = P.SPECS if description is None else P.model_specs(description)
        values = self.declare_specs()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        return values

    def _build(self, values):
        """Build the model, the publishers, inputs, services, recorder, viewer and timer."""
        description, text = self._description
        if description is None:
            self.runtime = Runtime(values)
            self.chain = None
        else:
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
        self._init_loop()
        self._init_lockstep()
        self._init_publishing()
        self._init_diagnostics()

        self._create_publishers()
        self._subscribe_inputs()
        self._create_control_services()
        self.simulation = SimulationServices(self)      # simulation_interfaces' own types
        self._recording_open = True
        self.recorder = self._start_recorder(values) if values['recording.enabled'] else None
        self.viewer = self._start_viewer(values) if values['rerun.mode'] != 'off' else None
        # On the steady clock: diagnostics go on when /clock stops or runs fast.
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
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


if __name__ == '__main__':
    import sys
    sys.exit(main())

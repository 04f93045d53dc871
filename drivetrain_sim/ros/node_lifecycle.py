"""
`drivetrain_lifecycle_node`: the drivetrain_sim node as a managed (lifecycle) node.

The same node (node.DrivetrainNode's modules, topics, services, parameters)
brought up by the standard lifecycle_msgs services (~/change_state,
~/get_state, ~/get_available_transitions, ...), as a rig's launch brings its
components up in order:

- unconfigured (at start): the parameters are declared, and can be set
  (those marked read-only only at start, with --ros-args);
- configure: the parameters are checked as one model and the model is
  built, the publishers, inputs and services created, the recorder opened;
  a refused model fails the transition with one ERROR line naming it and
  leaves the node unconfigured;
- activate: the loop runs and the outputs are published (paused instead
  when simulation.start_paused is set, as the plain node starts);
- deactivate: paused: no outputs, the inputs still taken, the services
  answer; resuming or stepping is refused (StepSimulation and SimulateSteps
  with RESULT_INCORRECT_STATE) until the next activate;
- cleanup: the loop stopped, the recorder closed, the publishers, inputs,
  services and timer destroyed: unconfigured again;
- shutdown (from any state): as cleanup, then the process ends (exit 0).

A second executable rather than a parameter: a managed node is another
class (rclpy.lifecycle.LifecycleNode) with services of its own, and a rig
that launches one expects it to wait unconfigured; the plain node keeps
starting at once for everyone else.
"""

import sys
import threading

from lifecycle_msgs.msg import State
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from rclpy.node import Node

from ..core.model import ParameterError
from .node import DrivetrainNode
from .node_main import main as node_main

#: What a refused resume or step says while the node is not active.
INACTIVE = 'refused: the node is {state} (lifecycle): activate it first (~/change_state)'


class DrivetrainLifecycleNode(LifecycleNodeMixin, DrivetrainNode):
    """The drivetrain_sim node, managed (see the module docstring)."""

    starts_at_once = False

    def __init__(self, stop_event=None, **kwargs):
        """Declare the parameters and the lifecycle services; build nothing yet."""
        Node.__init__(self, 'drivetrain_sim', **kwargs)
        LifecycleNodeMixin.__init__(self)
        self.process_stop = stop_event or threading.Event()
        self.stop_event = threading.Event()     # the loop's, one per configuration
        self.runtime = None
        self.failed = None
        self._thread = None
        self._cleaning = False
        self._active = False
        values = self._declare_interface()
        self.mode = self._mode(values['timing.mode'])
        # What exists before configure stays through cleanup; the rest is destroyed.
        self._kept = self._entities()

    def _entities(self):
        return {kind: set(getattr(self, kind)) for kind in (
            'publishers', 'subscriptions', 'services', 'timers', 'clients')}

    def _state_label(self):
        return 'inactive' if self.runtime is not None else 'unconfigured'

    # -- transitions ---------------------------------------------------------
    def on_configure(self, state):
        """Check the parameters as one model and build it; open the recorder."""
        try:
            self._build(self.parameter_values())
        except ParameterError as error:
            self.get_logger().error(f'configure refused: {error}; the node stays unconfigured')
            self._destroy_built()
            return TransitionCallbackReturn.FAILURE
        self._paused = True
        self.get_logger().info('configured: ~/change_state activate runs the simulation')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        """Run the loop and publish (paused if simulation.start_paused)."""
        self._active = True
        paused = self.runtime.values['simulation.start_paused'] and self._thread is None
        if self._thread is None:
            self._paused = paused
            self.start()
        elif self._paused:
            DrivetrainNode._on_resume(self, None, _Reply())
        self.get_logger().info('active' + (' (started paused: drivetrain/resume or step)'
                                           if paused else ''))
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        """Pause: the outputs stop; the inputs are still taken."""
        self._active = False
        DrivetrainNode._on_pause(self, None, _Reply())
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        """Stop the loop, close the recorder, destroy what configure made."""
        self._destroy_built()
        self.get_logger().info('cleaned up: unconfigured')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        """Clean up whatever state the node is in, then end the process."""
        self._destroy_built()
        self.process_stop.set()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        """Clean up after a transition that raised: back to unconfigured."""
        self._destroy_built()
        return TransitionCallbackReturn.SUCCESS

    def _destroy_built(self):
        """Stop and destroy everything configure built (nothing if it built nothing)."""
        self._cleaning = True
        try:
            self._active = False
            if getattr(self, 'taker', None) is not None:
                DrivetrainNode.stop(self)
            simulation = getattr(self, 'simulation', None)
            if simulation is not None:
                simulation.action.destroy()
                self.simulation = None
            now = self._entities()
            for kind, destroy in (('publishers', self.destroy_publisher),
                                  ('subscriptions', self.destroy_subscription),
                                  ('services', self.destroy_service),
                                  ('timers', self.destroy_timer),
                                  ('clients', self.destroy_client)):
                for entity in now[kind] - self._kept[kind]:
                    destroy(entity)
            self.runtime, self.taker, self.recorder, self.viewer = None, None, None, None
            self._thread = None
            self.stop_event = threading.Event()
        finally:
            self._cleaning = False

    # -- what the plain node does differently --------------------------------
    def stop(self):
        """Stop the loop and close the recording, if configured (the process ends)."""
        self._destroy_built()

    def finished(self):
        """Return True once the loop ended on its own (timing.duration, a fault)."""
        thread = self._thread
        return (not self._cleaning and thread is not None and not thread.is_alive()
                and self.stop_event.is_set())

    def _on_resume(self, request, response):
        if not self._active:
            response.success = False
            response.message = INACTIVE.format(state=self._state_label())
            return response
        return DrivetrainNode._on_resume(self, request, response)

    def step_refusal(self):
        """Refuse a step (Trigger, StepSimulation, SimulateSteps) unless active."""
        return None if self._active else INACTIVE.format(state=self._state_label())

    def run_steps(self, count):
        """Run `count` periods as the plain node does, none while not active."""
        if not self._active:
            return 0
        return DrivetrainNode.run_steps(self, count)

    def lifecycle_state(self):
        """Return the lifecycle state's label ('unconfigured', 'inactive', 'active', ...)."""
        return self._state_machine.current_state[1]


class _Reply:
    """The response object of a Trigger handler called from a transition."""

    success = False
    message = ''


#: The primary states by id, for messages and tests.
PRIMARY_STATES = {State.PRIMARY_STATE_UNCONFIGURED: 'unconfigured',
                  State.PRIMARY_STATE_INACTIVE: 'inactive',
                  State.PRIMARY_STATE_ACTIVE: 'active',
                  State.PRIMARY_STATE_FINALIZED: 'finalized'}


def main(args=None):
    """Run the managed node until its shutdown transition, SIGINT or SIGTERM."""
    return node_main(args, node_class=DrivetrainLifecycleNode)


if __name__ == '__main__':
    sys.exit(main())

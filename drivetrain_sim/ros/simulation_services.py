"""
simulation_interfaces, served with the standard's own types, on the node's pause/step/reset.

The services and the action are the node's private names (as Gazebo serves them
under its node's name): with the node /rig1/drivetrain_sim they are
/rig1/drivetrain_sim/get_simulator_features, get_simulation_state,
set_simulation_state, step_simulation, reset_simulation and the action
simulate_steps. Their types are simulation_interfaces' (interfaces/, or an
installed upstream package): same names, fields and RIHS01 hashes, so a client
built against upstream's package calls them unchanged. docs/test_rig.md maps
each onto what the node does.

One step is one publish period (the node's cycle: `timing.publish_rate`), as
the drivetrain/step Trigger counts them. A step runs only while paused; in
lockstep it never runs ahead of the latest /clock (the reply says how many
ran). The Trigger services of the node stay as they were.

This module drives the node through what it already has: its Trigger
handlers for pause, resume and reset (node_services.py), and the step
hand-over between the executor and the loop thread (node_loop.run_steps),
which the Trigger step uses the same way.
"""

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import Result, SimulationState, SimulatorFeatures
from simulation_interfaces.srv import (GetSimulationState, GetSimulatorFeatures,
                                       ResetSimulation, SetSimulationState, StepSimulation)
from std_srvs.srv import Trigger

#: What the node supports, by the standard's feature ids.
#: s of the steady clock from a QUITTING reply to the stop (the reply goes out first).
QUIT_DELAY = 0.05

FEATURES = (SimulatorFeatures.SIMULATION_RESET, SimulatorFeatures.SIMULATION_RESET_STATE,
            SimulatorFeatures.SIMULATION_STATE_GETTING,
            SimulatorFeatures.SIMULATION_STATE_SETTING,
            SimulatorFeatures.SIMULATION_STATE_PAUSE, SimulatorFeatures.STEP_SIMULATION_SINGLE,
            SimulatorFeatures.STEP_SIMULATION_MULTIPLE,
            SimulatorFeatures.STEP_SIMULATION_ACTION)
#: The states SetSimulationState takes here, by number.
STATES = {SimulationState.STATE_STOPPED: 'STOPPED', SimulationState.STATE_PLAYING: 'PLAYING',
          SimulationState.STATE_PAUSED: 'PAUSED', SimulationState.STATE_QUITTING: 'QUITTING'}
#: The standard's states this node has no use for (it has no worlds).
WORLD_STATES = {SimulationState.STATE_NO_WORLD: 'NO_WORLD',
                SimulationState.STATE_LOADING_WORLD: 'LOADING_WORLD'}


def result(code, message=''):
    """Return a simulation_interfaces/Result."""
    return Result(result=code, error_message=message)


class SimulationServices:
    """The simulation_interfaces services and action of one DrivetrainNode."""

    def __init__(self, node):
        """Create the five services and the SimulateSteps action on `node`."""
        self.node = node
        # STOPPED is paused at the initial state: it holds until anything is published.
        self._stopped_at = None
        node.create_service(GetSimulatorFeatures, '~/get_simulator_features', self._features)
        node.create_service(GetSimulationState, '~/get_simulation_state', self._get_state)
        node.create_service(SetSimulationState, '~/set_simulation_state', self._set_state)
        node.create_service(StepSimulation, '~/step_simulation', self._step)
        node.create_service(ResetSimulation, '~/reset_simulation', self._reset)
        self.action = ActionServer(node, SimulateSteps, '~/simulate_steps', self._simulate,
                                   goal_callback=lambda goal: GoalResponse.ACCEPT,
                                   cancel_callback=lambda goal: CancelResponse.REJECT)

    # -- state ---------------------------------------------------------------
    def state(self):
        """Return the SimulationState number the node is in now."""
        node = self.node
        if not node._paused:
            return SimulationState.STATE_PLAYING
        if self._stopped_at is not None and self._stopped_at == node._published:
            return SimulationState.STATE_STOPPED
        return SimulationState.STATE_PAUSED

    def _features(self, request, response):
        node = self.node
        response.features.features = list(FEATURES)
        response.features.custom_info = (
            f'drivetrain_sim in {node.mode} mode: one step is one publish period '
            f'({node.runtime.period:g} s); steps only while paused; in lockstep a step never '
            'runs ahead of /clock; reset takes SCOPE_STATE only (the time goes on); '
            'SimulateSteps cannot be cancelled')
        return response

    def _get_state(self, request, response):
        response.state.state = self.state()
        response.result = result(Result.RESULT_OK)
        return response

    def _set_state(self, request, response):
        target, now = request.state.state, self.state()
        if target in WORLD_STATES:
            response.result = result(Result.RESULT_FEATURE_UNSUPPORTED, (
                f'state {WORLD_STATES[target]} ({target}) is not supported: the node has no '
                'worlds; allowed: ' + self._allowed()))
        elif target not in STATES:
            response.result = result(Result.RESULT_OPERATION_FAILED, (
                f'state {target} is no SimulationState; allowed: ' + self._allowed()))
        elif target == now:
            response.result = result(SetSimulationState.Response.ALREADY_IN_TARGET_STATE,
                                     f'already {STATES[target]}')
        else:
            response.result = self._go(target)
        return response

    @staticmethod
    def _allowed():
        return ', '.join(f'{name} ({number})' for number, name in STATES.items())

    def _go(self, target):
        node, trigger = self.node, (Trigger.Request(), Trigger.Response())
        if target == SimulationState.STATE_PLAYING:
            self._stopped_at = None
            return result(Result.RESULT_OK, node._on_resume(*trigger).message)
        if target == SimulationState.STATE_PAUSED:
            self._stopped_at = None
            return result(Result.RESULT_OK, node._on_pause(*trigger).message)
        if target == SimulationState.STATE_STOPPED:
            node._on_pause(*trigger)
            message = node._on_reset(Trigger.Request(), Trigger.Response()).message
            self._stopped_at = node._published
            return result(Result.RESULT_OK, f'stopped: {message}')
        node.get_logger().info('SetSimulationState QUITTING: stopping the node')
        # The stop from a timer of the executor, not here: the executor sends this reply
        # as the callback returns, and a stop begun now could shut rclpy down before
        # (a loaded machine lost the reply so). A timer callback runs after it.
        timer = None

        def stop():
            timer.cancel()
            node.stop_event.set()
            node._wake.set()
            node.taker.wake()
        timer = node.create_timer(QUIT_DELAY, stop,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        return result(Result.RESULT_OK, 'quitting: the node stops')

    def _reset(self, request, response):
        if request.scope != ResetSimulation.Request.SCOPE_STATE:
            response.result = result(Result.RESULT_FEATURE_UNSUPPORTED, (
                f'scope {request.scope} is not supported: only SCOPE_STATE (2) resets here, '
                'to the steady state; the time goes on (stamps and /clock never go back)'))
            return response
        message = self.node._on_reset(Trigger.Request(), Trigger.Response()).message
        response.result = result(Result.RESULT_OK, message)
        return response

    # -- steps ---------------------------------------------------------------
    def _refusal(self, steps):
        """Return the Result refusing `steps` steps now, or None when they may run."""
        inactive = self.node.step_refusal()
        if inactive is not None:
            return result(Result.RESULT_INCORRECT_STATE, inactive)
        if steps < 1:
            return result(Result.RESULT_OPERATION_FAILED,
                          f'steps = {steps}: at least 1 step is needed')
        if not self.node._paused:
            return result(Result.RESULT_OPERATION_FAILED,
                          'the simulation is playing: steps run only while paused '
                          '(SetSimulationState PAUSED first)')
        return None

    def run_steps(self, count):
        """Run `count` publish periods through the node (node.run_steps); forget a stop seen."""
        self._stopped_at = None
        return self.node.run_steps(count)

    def _short(self, done, count):
        node = self.node
        text = f'stepped {done} of {count} steps to t = {node.runtime.sim.time:.6f} s'
        if node.mode == 'external':
            clock = node._clock_now if node._clock_now is not None else 0.0
            text += f': in lockstep the node does not run ahead of /clock ({clock:.6f} s)'
        return text

    def _step(self, request, response):
        refusal = self._refusal(request.steps)
        if refusal is not None:
            response.result = refusal
            return response
        done = self.run_steps(request.steps)
        if done is None:
            response.result = result(Result.RESULT_OPERATION_FAILED, 'the node is stopping')
        elif done < request.steps:
            response.result = result(Result.RESULT_OPERATION_FAILED,
                                     self._short(done, request.steps))
        else:
            response.result = result(Result.RESULT_OK, self._short(done, request.steps))
        return response

    def _simulate(self, goal):
        """SimulateSteps: one step at a time, feedback after each once it is published."""
        count = goal.request.steps
        answer = SimulateSteps.Result()
        answer.result = self._refusal(count)
        if answer.result is not None:
            goal.abort()
            return answer
        feedback = SimulateSteps.Feedback()
        completed = 0
        while completed < count:
            done = self.run_steps(1)
            if not done:
                break
            completed += 1
            feedback.completed_steps, feedback.remaining_steps = completed, count - completed
            goal.publish_feedback(feedback)
        if completed == count:
            answer.result = result(Result.RESULT_OK, self._short(completed, count))
            goal.succeed()
        else:
            answer.result = result(Result.RESULT_OPERATION_FAILED,
                                   'the node is stopping' if self.node.stop_event.is_set()
                                   else self._short(completed, count))
            goal.abort()
        return answer

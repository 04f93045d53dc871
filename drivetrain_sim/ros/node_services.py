"""
The node's control services, std_srvs/Trigger, kept for existing rigs (docs/test_rig.md).

drivetrain/pause, resume, step, get_state, get_features and reset; the
simulation_interfaces services (simulation_services.py) drive the node
through the same handlers.
"""

import time

from std_srvs.srv import Trigger

#: What drivetrain/get_features reports, as simulation_interfaces' SimulatorFeatures would.
FEATURES = ('get_features (GetSimulatorFeatures)', 'get_state (GetSimulationState)',
            'pause, resume (SetSimulationState PAUSED, PLAYING)',
            'step (StepSimulation: simulation.step_cycles periods, reply once published)',
            'reset (ResetSimulation: state only, time kept)', 'start paused',
            'lockstep with /clock (/clock wins: the node never runs ahead of it)')


class ControlServicesMixin:
    """DrivetrainNode's Trigger services: pause, resume, step, state, features, reset."""

    def _create_control_services(self):
        """Serve the Trigger services under drivetrain/."""
        self.create_service(Trigger, 'drivetrain/reset', self._on_reset)
        self.create_service(Trigger, 'drivetrain/pause', self._on_pause)
        self.create_service(Trigger, 'drivetrain/resume', self._on_resume)
        self.create_service(Trigger, 'drivetrain/step', self._on_step)
        self.create_service(Trigger, 'drivetrain/get_state', self._on_get_state)
        self.create_service(Trigger, 'drivetrain/get_features', self._on_get_features)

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

    def step_refusal(self):
        """Return why no step may run in this node's state (a managed node's), else None."""
        return None

    def _on_step(self, request, response):
        """StepSimulation: simulation.step_cycles periods; replies once they are published."""
        cycles = self.runtime.values['simulation.step_cycles']
        refusal = self.step_refusal()
        if refusal is not None:
            response.success, response.message = False, refusal
            return response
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

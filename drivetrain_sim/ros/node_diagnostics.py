"""
The node's /diagnostics report (once a second, on the steady clock) and its name check.

The parts are built by diagnostics.py; this module gathers what they show
from the node and the Runtime, and looks for another node of this name.
"""

import time

from . import diagnostics as D
from . import messages as M
from . import node_driver

DIAGNOSTICS_PERIOD = 1.0


class DiagnosticsMixin:
    """DrivetrainNode's /diagnostics and its duplicate-name watch."""

    def _init_diagnostics(self):
        # wall time, published, late, failures, pacer cycles: at the last report
        self._last_diag = (time.monotonic(), 0, 0, 0, 0)
        self.duplicates = 0     # other nodes of this full name in the graph, at the last look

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
    deadline = time.monotonic() + node.get_parameter('node.discovery_wait').value
    while not stop.is_set():
        count = sum(1 for n, ns in node.get_node_names_and_namespaces()
                    if n == name and ns == namespace)
        if count > 1:
            return node.get_fully_qualified_name()
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.02)
    return None

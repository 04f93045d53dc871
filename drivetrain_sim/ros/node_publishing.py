"""
The node's outputs: its publishers, and each cycle's messages published and recorded.

The messages are CDR bytes (files/output_encoding, node_chain.ChainOutputs
for a described drivetrain): rclpy publishes them as they are and the
recorder writes the same bytes, with no message objects in between. A
refused publish is counted and WARNed, never raised.
"""

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from drivetrain_sim_interfaces.msg import DrivetrainState
from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from . import messages as M
from ..core.inputs import PARAMETER, STALE, THROTTLE
from ..files import output_encoding as E

#: What a failed publish raises: rcl's error ('Failed to publish: cannot publish data',
#: seen under load as a subscriber joined) or a publisher no longer there.
PUBLISH_ERRORS = (_rclpy.RCLError, InvalidHandle)
#: Shortest time between two WARNs of failed publishes, s (each is counted).
PUBLISH_WARN_PERIOD = 5.0
#: The Outputs fields a rerun sample takes.
OUTPUT_FIELDS = ('time', 'engine_angle', 'engine_speed', 'vehicle_angle', 'vehicle_speed',
                 'absorber_angle', 'absorber_speed', 'shaft_torque', 'absorber_torque',
                 'engine_torque', 'load_torque')


def rcl_error_text(error):
    """Return the message of an RCLError without its C source locations."""
    return str(error).split(', at /')[0]


class PublishingMixin:
    """DrivetrainNode's outputs: created, encoded a batch at a time, published, recorded."""

    def _init_publishing(self):
        self._published = 0
        self.publish_failures = 0     # messages a publisher refused (each one counted)
        self._publish_error = ''      # the latest refusal: 'topic: error'

    def _create_publishers(self):
        """Create the output publishers (docs/interface.md), /clock in fast mode."""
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
        clutch = self.chain is not None and bool(self.chain.clutches)
        self.pub_clutch = (self.create_publisher(JointState, 'drivetrain/clutch', M.OUTPUT_QOS)
                           if clutch else None)
        self.pub_slip_energy = (self.create_publisher(
            Float64, 'drivetrain/clutch_slip_energy', M.OUTPUT_QOS) if clutch else None)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics',
                                              M.DIAGNOSTICS_QOS)
        self.pub_clock = (self.create_publisher(Clock, '/clock', M.CLOCK_OUT_QOS)
                          if self.mode == 'fast' else None)
        # The whole state a cycle, stamped (drivetrain_sim_interfaces/DrivetrainState).
        self.pub_state = self.create_publisher(DrivetrainState, E.STATE_TOPIC[0],
                                               M.OUTPUT_QOS)
        self._state = E.StateEncoder() if self.chain is None else self.chain.state
        self._source = PARAMETER      # the torque source of the latest cycle (_report)
        self._chain_publishers = self._chain_roles() if self.chain is not None else {}
        # A chain without an absorber publishes no absorber topics (nor records them).
        self._silent = () if self.chain is None else tuple(
            p for p in (self.pub_absorber, self.pub_absorber_state)
            if p not in self._chain_publishers.values())
        self._outputs = (self.pub_joints, self.pub_shaft, self.pub_absorber,
                         self.pub_absorber_state, self.pub_speed)
        # A fast-mode batch's messages, a row a cycle (output_encoding.Rows).
        self._rows = E.Rows(with_clock=self.pub_clock is not None)
        self._row_publishers = ((self.pub_clock,) if self.pub_clock is not None else ()) \
            + self._outputs
        self._row_topics = [p.topic_name for p in self._row_publishers]
        self._topic_of = {p: p.topic_name for p in self._row_publishers + (
            self.pub_diag, self.pub_state)}

    def _stamp_ns(self):
        """Return the present simulation time in the stamp domain (see the module docstring)."""
        if self.mode == 'external':
            return round((self._clock_now or 0.0) * 1e9)
        return self._epoch_ns + round(self.runtime.sim.time * 1e9)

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
        states = self._state.paper(out, stamps, speeds, self._inputs_in_effect())
        self._publish_block(self.pub_state, states)
        if self.recorder is not None and self._recording_open:
            self.recorder.write_block(self._row_topics + [self.pub_state.topic_name], stamps,
                                      [rows[:, a:b] for a, b in self._rows.parts] + [states])
        self._published += len(stamps)
        if self.viewer is not None:
            inputs = self.runtime.inputs
            for r in range(len(stamps)):
                row = {name: float(getattr(out, name)[r]) for name in OUTPUT_FIELDS}
                self.viewer.add(float(out.time[r]), row, vehicle_speed_mps=float(speeds[r]),
                                throttle=inputs.throttle if inputs.throttle is not None
                                else 0.0, torque_input=self.runtime.sim.mean_torque)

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
        state = self._state.paper_cycle(out, stamp_ns, speed, self._inputs_in_effect())
        self._send(self.pub_state, state)
        self._record(self.pub_state, state, stamp_ns)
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
        if self.pub_clutch is not None:
            roles.update(clutch=self.pub_clutch, clutch_slip_energy=self.pub_slip_energy)
        if self.pub_clock is not None:
            roles['clock'] = self.pub_clock
        roles['state'] = self.pub_state
        return roles

    def _publish_chain(self, out, stamps):
        """Publish and record a described chain's cycles (rows of ChainOutputs)."""
        a = self.runtime.assembly
        speeds = self.runtime.vehicle_speed(out.speeds[:, a.load])
        datas = self.chain.encode(out, stamps, speeds, self.pub_clock is not None,
                                  self._inputs_in_effect())
        roles = [r for r in ('clock', 'joints', 'springs', 'shaft', 'absorber',
                             'absorber_state', 'speed', 'clutch', 'clutch_slip_energy',
                             'state') if r in datas]
        for role in roles:
            self._publish_block(self._chain_publishers[role], datas[role])
        if self.recorder is not None and self._recording_open:
            self.recorder.write_block([self._chain_publishers[r].topic_name for r in roles],
                                      stamps, [datas[r] for r in roles])
        self._published += len(stamps)
        if self.viewer is not None:
            self.chain.show(self.viewer, out, speeds, self.runtime)

    def _publish_block(self, publisher, rows):
        """Publish each row of an (n, size) uint8 array: the handle held, the bytes as they are."""
        try:
            handle = publisher.handle
            with handle:
                for r in range(len(rows)):
                    try:
                        handle.publish_raw(rows[r].tobytes())
                    except _rclpy.RCLError as error:
                        self._publish_failed(publisher, error)
        except InvalidHandle as error:
            self._publish_failed(publisher, error, len(rows))

    def _inputs_in_effect(self):
        """
        Return drivetrain/state's inputs: the latest cycle's source, Mg, pedal and input age.

        The age is taken as the messages are published, on the clock the
        inputs are timed by (steady in realtime and fast, /clock in lockstep);
        a fast batch's cycles share the inputs chosen at its start.
        """
        rt, source = self.runtime, self._source
        throttle = {THROTTLE: rt.inputs.throttle, STALE: 0.0}.get(source)
        age = None if source == PARAMETER else rt.inputs.age(self._input_time() or 0.0)
        return E.InputsInEffect(source, rt.sim.mean_torque, throttle, age)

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
        self._publish_error = f'{self._topic_of.get(publisher, "?")}: {rcl_error_text(error)}'
        self.get_logger().warning(
            f'publishing failed ({self._publish_error}); {self.publish_failures} messages '
            'lost so far; the simulation goes on', throttle_duration_sec=PUBLISH_WARN_PERIOD)

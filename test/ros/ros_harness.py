"""
A test harness around a real DrivetrainNode and a real probe node over DDS (loopback).

Both nodes spin in one SingleThreadedExecutor on a background thread; the
probe subscribes to every output, publishes inputs and /clock, and calls the
node's services. Nothing here is a mock: messages go through Fast DDS.
"""

import os
from pathlib import Path
import subprocess
import sys
import threading

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from drivetrain_sim_interfaces.msg import DrivetrainState
import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from drivetrain_sim.ros.diagnostics import named
from drivetrain_sim.ros.node import DrivetrainNode
from drivetrain_sim.ros.spinning import BackgroundSpin
from drivetrain_sim.files.config import load_parameter_file
from testkit import wait_for

#: The installed node script of this venv.
NODE = Path(sys.executable).parent / 'drivetrain_node'

DEEP_BEST_EFFORT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                              reliability=ReliabilityPolicy.BEST_EFFORT)


def to_ns(stamp):
    """Return integer nanoseconds of a Time message."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def params_from_file(path):
    """Return rclpy Parameters for every entry of a parameter YAML file."""
    return [Parameter(name, value=value) for name, value in load_parameter_file(path).items()]


class Spinner(BackgroundSpin):
    """Nodes spun by one SingleThreadedExecutor on a background thread, from creation."""

    def __init__(self, *nodes):
        """Add `nodes` to a new executor and start spinning it."""
        super().__init__(SingleThreadedExecutor())
        for node in nodes:
            self.executor.add_node(node)
        self.start()

    def close(self):
        """Stop spinning, then shut the executor down."""
        self.stop()


class Harness:
    """A DrivetrainNode in namespace `ns` and a probe node, spinning in the background."""

    def __init__(self, ns, overrides=(), start=True, states=False):
        """
        Create both nodes; `overrides` are rclpy Parameters for the node under test.

        states: the probe also keeps drivetrain/state (its Python deserialization
        a cycle slows the probe, which the other tests need not pay).
        """
        self.ns = ns
        self.stop_event = threading.Event()
        self.node = DrivetrainNode(stop_event=self.stop_event, namespace=ns,
                                   parameter_overrides=list(overrides))
        self.probe = rclpy.create_node('probe', namespace=ns)
        self.joints, self.shaft, self.absorber, self.absorber_state = [], [], [], []
        self.speed, self.clocks, self.diagnostics, self.states = [], [], [], []
        self._lock = threading.Lock()
        sub = self.probe.create_subscription
        sub(JointState, 'drivetrain/joint_states', self._keep(self.joints), DEEP_BEST_EFFORT)
        sub(Float64, 'drivetrain/shaft_torque', self._keep(self.shaft), DEEP_BEST_EFFORT)
        sub(Float64, 'drivetrain/absorber_torque', self._keep(self.absorber), DEEP_BEST_EFFORT)
        sub(JointState, 'drivetrain/absorber_state', self._keep(self.absorber_state),
            DEEP_BEST_EFFORT)
        sub(Float64, 'drivetrain/vehicle_speed', self._keep(self.speed), DEEP_BEST_EFFORT)
        sub(DiagnosticArray, '/diagnostics', self._keep(self.diagnostics), 50)
        if states:
            sub(DrivetrainState, 'drivetrain/state', self._keep(self.states), DEEP_BEST_EFFORT)
        self.torque_pub = self.probe.create_publisher(Float64, 'engine/torque', 10)
        self.throttle_pub = self.probe.create_publisher(Float64, 'engine/throttle', 10)
        self.clock_pub = self.probe.create_publisher(Clock, '/clock', 100)
        self.spinner = Spinner(self.node, self.probe)
        # The probe's outputs matched before the loop starts, so it receives the run from
        # its first cycle (discovery took 3 s under load; a realtime run is 3000 cycles on).
        self.wait_for(lambda: (self.clock_pub.get_subscription_count() > 0
                               or self.node.mode != 'external')
                      and self.node.pub_joints.get_subscription_count() > 0, 30.0, 'discovery')
        if start:
            self.node.start()

    def _keep(self, store):
        def callback(msg):
            with self._lock:
                store.append(msg)
        return callback

    def close(self):
        """Stop the loop, the executor and both nodes."""
        self.node.stop()
        self.spinner.close()
        self.node.destroy_node()
        self.probe.destroy_node()

    # -- waiting -------------------------------------------------------------
    def wait_for(self, predicate, timeout=10.0, what='condition'):
        """Poll predicate until true; fail with `what` after timeout seconds (testkit's)."""
        wait_for(predicate, timeout, what)

    def wait_inputs(self, count, timeout=10.0):
        """Wait until the node has taken `count` inputs (accepted or refused) in all."""
        inputs = self.node.runtime.inputs
        self.wait_for(lambda: inputs.received + inputs.refused >= count, timeout,
                      f'{count} inputs taken by the node')

    def wait_connected(self, count=1):
        """Wait until the node's inputs see the probe's publishers."""
        self.wait_for(lambda: self.torque_pub.get_subscription_count() >= count
                      and self.throttle_pub.get_subscription_count() >= count
                      and self.probe.count_publishers(f'{self.ns}/drivetrain/joint_states')
                      >= 1, 10.0, 'input and output connections')

    # -- lockstep ------------------------------------------------------------
    def tick(self, t_ns, timeout=5.0):
        """Publish /clock = t_ns and wait for the joint_states stamped with it."""
        self.clock_pub.publish(Clock(clock=Time(sec=t_ns // 1_000_000_000,
                                                nanosec=t_ns % 1_000_000_000)))
        self.wait_for(lambda: any(to_ns(m.header.stamp) == t_ns for m in self.joints[-5:]),
                      timeout, f'output at t = {t_ns} ns')
        return next(m for m in reversed(self.joints) if to_ns(m.header.stamp) == t_ns)

    # -- inputs and services -------------------------------------------------
    def publish(self, topic, value):
        """Publish a Float64 on engine/torque or engine/throttle."""
        pub = self.torque_pub if topic == 'engine/torque' else self.throttle_pub
        pub.publish(Float64(data=float(value)))

    def _call(self, srv_type, name, request, timeout=5.0):
        client = self.probe.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f'no service {name}'
            future = client.call_async(request)
            self.wait_for(future.done, timeout, f'reply of {name}')
            return future.result()
        finally:
            self.probe.destroy_client(client)

    def set_parameters(self, **values):
        """Set node parameters through its set_parameters service; return the results."""
        request = SetParameters.Request()
        request.parameters = [Parameter(name.replace('__', '.'), value=value).to_parameter_msg()
                              for name, value in values.items()]
        return self._call(SetParameters, f'{self.ns}/drivetrain_sim/set_parameters',
                          request).results

    def get_parameter(self, name):
        """Read one parameter through the get_parameters service (python value)."""
        request = GetParameters.Request(names=[name])
        (value,) = self._call(GetParameters, f'{self.ns}/drivetrain_sim/get_parameters',
                              request).values
        return Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value

    def describe(self, name):
        """Return the ParameterDescriptor the node gives for name, through its service."""
        request = DescribeParameters.Request(names=[name])
        (descriptor,) = self._call(DescribeParameters,
                                   f'{self.ns}/drivetrain_sim/describe_parameters',
                                   request).descriptors
        return descriptor

    def reset(self):
        """Call drivetrain/reset; return the response."""
        return self._call(Trigger, f'{self.ns}/drivetrain/reset', Trigger.Request())

    def diagnostic(self, name, after=0.0):
        """Return this node's newest status 'drivetrain_sim: PART' as (level, message, values)."""
        part = name.split(': ', 1)[1]
        full, hardware_id = named(self.node.get_fully_qualified_name(), part)
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == full and status.hardware_id == hardware_id:
                    return (status.level[0] if isinstance(status.level, bytes) else status.level,
                            status.message, {kv.key: kv.value for kv in status.values})
        return None


def node_process(ns, *params):
    """Start drivetrain_node (built-in defaults) in namespace ns with `-p` params."""
    args = [str(NODE), '--ros-args', '-r', f'__ns:={ns}']
    for param in params:
        args += ['-p', param]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy())


def help_misses(node, text):
    """Return the topics and services of a running `node` that its --help `text` leaves out."""
    name, ns = node.get_name(), node.get_namespace()
    prefix = '' if ns == '/' else ns
    topics = [t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)] + \
        [t for t, _ in node.get_subscriber_names_and_types_by_node(name, ns)]
    services = [s for s, _ in node.get_service_names_and_types_by_node(name, ns)]
    private = f'{prefix}/{name}/'
    missing = []
    for full in topics + services:
        if '/_' in full:        # an action's own parts (_action/...): its name is listed
            continue
        if full.startswith(private):
            short = '~/' + full[len(private):]
        elif full.startswith(prefix + '/') and prefix:
            short = full[len(prefix) + 1:]
        else:
            short = full
        if not any(f'{short}{end}' in text for end in (' ', ',', '\n', ';')):
            missing.append(short)
    return missing

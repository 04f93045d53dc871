"""drivetrain_node as a process: started with a params file, driven, stopped by signals."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ros_harness import DEEP_BEST_EFFORT

CONFIG = Path(__file__).resolve().parent.parent / 'config' / 'gaz_paper.yaml'
NODE = Path(sys.executable).parent / 'drivetrain_node'


@pytest.fixture(scope='module', autouse=True)
def ros():
    """Initialise rclpy once for the module."""
    rclpy.init()
    yield
    rclpy.try_shutdown()


def start(*ros_args):
    """
    Start drivetrain_node with the paper's params file and ros_args.

    In the root namespace: the file's `drivetrain_sim:` key names the node
    /drivetrain_sim, as rcl matches it (test_node.py uses namespaces instead).
    """
    return subprocess.Popen(
        [str(NODE), '--ros-args', '--params-file', str(CONFIG), *ros_args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ.copy())


def spin_until(node, predicate, timeout, what):
    """Spin node until predicate() is true; fail after timeout seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
        if predicate():
            return
    raise AssertionError(f'timed out waiting for {what}')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_process_serves_and_stops_cleanly_on_signal(sig):
    """Outputs flow, inputs act, reset answers, and the signal ends it with code 0."""
    proc = start()
    probe = rclpy.create_node('process_probe')
    try:
        joints, shaft = [], []
        probe.create_subscription(JointState, 'drivetrain/joint_states', joints.append,
                                  DEEP_BEST_EFFORT)
        probe.create_subscription(Float64, 'drivetrain/shaft_torque', shaft.append,
                                  DEEP_BEST_EFFORT)
        torque = probe.create_publisher(Float64, 'engine/torque', 10)
        spin_until(probe, lambda: len(joints) > 200, 30.0, 'joint_states from the process')
        assert joints[-1].velocity[1] == pytest.approx(196.0, abs=1.0)   # free running
        # A mean torque above the constant resistance Mc = 200 N·m accelerates the car.
        spin_until(probe, lambda: torque.get_subscription_count() > 0, 10.0, 'subscriber')
        speed_before = joints[-1].velocity[1]
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            torque.publish(Float64(data=400.0))
            rclpy.spin_once(probe, timeout_sec=0.01)
        assert joints[-1].velocity[1] > speed_before + 5.0
        assert joints[-1].effort[0] != pytest.approx(200.0, abs=60.0)
        client = probe.create_client(Trigger, 'drivetrain/reset')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        spin_until(probe, future.done, 10.0, 'reset reply')
        assert future.result().success
    finally:
        probe.destroy_node()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'Traceback' not in out


def test_refused_start_parameter_exits_with_a_clear_message():
    """A negative absorber inertia in the start parameters: exit code 2 and the reason."""
    proc = start('-p', 'absorber.inertia:=-1.0')
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert 'absorber.inertia' in err and 'Traceback' not in err

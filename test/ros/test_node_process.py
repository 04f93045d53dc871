"""drivetrain_node as a process: started with a params file, driven, stopped by signals."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ros_harness import DEEP_BEST_EFFORT
from testkit import joint_states_in, PAPER_CONFIG as CONFIG, spin_until, stop_process

NODE = Path(sys.executable).parent / 'drivetrain_node'


pytestmark = pytest.mark.usefixtures('ros')


def start(*ros_args):
    """
    Start drivetrain_node with the paper's params file and ros_args.

    In the root namespace (the file's `/**:` key applies under any; a namespace
    is tested in test_careless_user.py).
    """
    return subprocess.Popen(
        [str(NODE), '--ros-args', '--params-file', str(CONFIG), *ros_args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ.copy())


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_process_serves_and_stops_cleanly_on_signal(sig):
    """Outputs flow, inputs act, reset answers, and the signal ends it with code 0."""
    probe = rclpy.create_node('process_probe')
    proc = start()                  # last before `try`: nothing between can leave it running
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
        # Until the car gained 5 rad/s (about 1 s of it here), 30 s only as a guard.
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and joints[-1].velocity[1] <= speed_before + 5.0:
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
        code, out, err = stop_process(proc, sig, timeout=20)
    assert code == 0, err
    assert 'Traceback' not in err and 'Traceback' not in out


def test_refused_start_parameter_exits_with_a_clear_message():
    """A negative absorber inertia in the start parameters: exit code 2 and the reason."""
    proc = start('-p', 'absorber.inertia:=-1.0')
    try:
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 2
    assert 'absorber.inertia' in err and 'Traceback' not in err


def test_sigint_finishes_the_recording(tmp_path):
    """SIGINT mid-recording: exit 0, NAME.mcap complete, holding every sample the probe saw."""
    path = tmp_path / 'run.mcap'
    probe = rclpy.create_node('recording_probe')
    joints = []
    proc = start('-p', 'recording.enabled:=true', '-p', f'recording.path:={path}')
    try:
        probe.create_subscription(JointState, 'drivetrain/joint_states', joints.append,
                                  DEEP_BEST_EFFORT)
        spin_until(probe, lambda: len(joints) > 1500, 30.0, 'joint_states')
    finally:
        probe.destroy_node()
        code, out, err = stop_process(proc, signal.SIGINT, timeout=20)
    assert code == 0, err
    assert path.exists() and not Path(str(path) + '.part').exists()
    recorded = set(joint_states_in(path))
    seen = {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in joints}
    assert seen <= recorded and len(recorded) >= len(seen)


def flushed_joint_states(part):
    """Count the joint_states of a growing .part up to its last whole record (mcap's reader)."""
    from mcap.reader import NonSeekingReader
    count = 0
    try:
        with open(part, 'rb') as file:
            for _, channel, _ in NonSeekingReader(file).iter_messages(log_time_order=False):
                count += channel.topic.endswith('joint_states')
    except Exception:  # noqa: B902 - the end still being written
        pass
    return count


def test_sigkill_leaves_what_was_flushed_and_recover_completes_it(tmp_path):
    """SIGKILL once the .part holds >= 1 s of flushed samples; `recover` mends it."""
    path = tmp_path / 'killed.mcap'
    proc = start('-p', 'recording.enabled:=true', '-p', f'recording.path:={path}')
    part = Path(str(path) + '.part')
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not (
                part.exists() and flushed_joint_states(part) >= 1000):
            time.sleep(0.2)
    finally:
        proc.kill()
        proc.communicate(timeout=20)
    assert part.exists() and not path.exists()
    cli = Path(sys.executable).parent / 'drivetrain-sim'
    fixed = subprocess.run([str(cli), 'recover', str(part), '--json'], capture_output=True,
                           text=True, timeout=60)
    assert fixed.returncode == 0, fixed.stderr
    stamps = joint_states_in(path)
    # Flushed once a second: at least a second of 1-kHz samples, consecutive.
    assert len(stamps) >= 1000
    assert np.all(np.diff(stamps) == 1_000_000)

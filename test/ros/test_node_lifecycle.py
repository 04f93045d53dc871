"""
The managed node (drivetrain_lifecycle_node) through the real lifecycle_msgs services.

A probe node calls ~/change_state and ~/get_state over loopback DDS, as a
rig's launch or nav2's lifecycle manager would: the transitions in order,
refused out of order, each doing what it says (configure builds and opens
the recording, activate publishes, deactivate stops the outputs, cleanup
closes the recording and removes the topics, shutdown ends the process).
"""

import os
from pathlib import Path
import subprocess
import time

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
import rclpy
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from simulation_interfaces.msg import Result
from simulation_interfaces.srv import StepSimulation
from std_srvs.srv import Trigger

from drivetrain_sim.ros.node_lifecycle import DrivetrainLifecycleNode
from drivetrain_sim.ros.node_usage import usage
from ros_harness import DEEP_BEST_EFFORT, help_misses, NODE, Spinner
from testkit import read_back, wait_for

pytestmark = pytest.mark.usefixtures('ros')


class Rig:
    """A managed node and a probe calling its lifecycle services, spun in the background."""

    def __init__(self, ns, overrides=()):
        """Create both nodes in namespace `ns`."""
        self.ns = ns
        self.node = DrivetrainLifecycleNode(namespace=ns, parameter_overrides=list(overrides))
        self.probe = rclpy.create_node('rig_probe', namespace=ns)
        self.joints = []
        self.probe.create_subscription(JointState, 'drivetrain/joint_states',
                                       self.joints.append, DEEP_BEST_EFFORT)
        self.spinner = Spinner(self.node, self.probe)

    def call(self, srv_type, name, request, timeout=10.0):
        client = self.probe.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), name
            future = client.call_async(request)
            wait_for(future.done, timeout, name)
            return future.result()
        finally:
            self.probe.destroy_client(client)

    def transition(self, transition_id):
        """Ask for a transition; return whether it succeeded."""
        request = ChangeState.Request()
        request.transition.id = transition_id
        return self.call(ChangeState, f'{self.ns}/drivetrain_sim/change_state', request).success

    def state(self):
        return self.call(GetState, f'{self.ns}/drivetrain_sim/get_state',
                         GetState.Request()).current_state.id

    def publishes(self):
        return bool(self.probe.count_publishers(f'{self.ns}/drivetrain/joint_states'))

    def close(self):
        self.node.stop()
        self.spinner.close()
        self.node.destroy_node()
        self.probe.destroy_node()


def test_transitions_in_order_do_what_a_rig_expects(tmp_path):
    rec = tmp_path / 'managed.mcap'
    rig = Rig(f'/lifecycle_{os.getpid()}', [
        Parameter('recording.enabled', value=True), Parameter('recording.path', value=str(rec))])
    try:
        # Unconfigured: parameters only; activate is not a transition from here.
        assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert not rig.publishes() and not rec.exists()
        assert not rig.transition(Transition.TRANSITION_ACTIVATE)
        assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED
        (result,) = rig.node.set_parameters([Parameter('absorber.inertia', value=0.006)])
        assert result.successful
        # configure: the model built of the parameters set, the recorder open, no outputs.
        assert rig.transition(Transition.TRANSITION_CONFIGURE)
        assert rig.state() == State.PRIMARY_STATE_INACTIVE
        assert rig.node.runtime.values['absorber.inertia'] == 0.006
        assert Path(str(rec) + '.part').exists()
        wait_for(rig.publishes, 10.0, 'the publishers created')
        assert help_misses(rig.node, usage()) == []     # --help names each of them
        time.sleep(0.3)
        assert rig.joints == [] and rig.node._published == 0
        resume = rig.call(Trigger, f'{rig.ns}/drivetrain/resume', Trigger.Request())
        assert not resume.success and 'inactive' in resume.message
        step = rig.call(StepSimulation, f'{rig.ns}/drivetrain_sim/step_simulation',
                        StepSimulation.Request(steps=5))
        assert step.result.result == Result.RESULT_INCORRECT_STATE
        assert 'activate it first' in step.result.error_message and rig.node._published == 0
        # activate: the loop runs and publishes.
        assert rig.transition(Transition.TRANSITION_ACTIVATE)
        assert rig.state() == State.PRIMARY_STATE_ACTIVE
        wait_for(lambda: len(rig.joints) > 50, 10.0, 'outputs while active')
        # deactivate: the outputs stop (what was under way arrives, then nothing).
        assert rig.transition(Transition.TRANSITION_DEACTIVATE)
        assert rig.state() == State.PRIMARY_STATE_INACTIVE
        published = rig.node._published
        wait_for(lambda: len(rig.joints) == published, 10.0, 'what was published, received')
        time.sleep(0.5)
        assert rig.node._paused and len(rig.joints) == rig.node._published == published
        # activate again: the outputs go on from where they stood (no jump back in time).
        published = rig.node._published
        assert rig.transition(Transition.TRANSITION_ACTIVATE)
        wait_for(lambda: rig.node._published > published + 50, 10.0, 'outputs again')
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in rig.joints]
        assert stamps == sorted(stamps)
        # cleanup straight from active is not a transition; deactivate, then cleanup.
        assert not rig.transition(Transition.TRANSITION_CLEANUP)
        assert rig.transition(Transition.TRANSITION_DEACTIVATE)
        assert rig.transition(Transition.TRANSITION_CLEANUP)
        assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert rig.node.runtime is None
        wait_for(lambda: not rig.publishes(), 10.0, 'the publishers gone')
        # The recording is closed and complete: every published cycle, with its state.
        assert rec.exists() and not Path(str(rec) + '.part').exists()
        data = read_back(rec)
        assert len(data[f'{rig.ns}/drivetrain/joint_states']) == rig.node._published
        assert len(data[f'{rig.ns}/drivetrain/state']) == rig.node._published
        # A refused model fails configure in one line and stays unconfigured.
        (result,) = rig.node.set_parameters([Parameter('absorber.stiffness', value=1e8)])
        assert result.successful           # in range on its own; the model decides
        assert not rig.transition(Transition.TRANSITION_CONFIGURE)
        assert rig.state() == State.PRIMARY_STATE_UNCONFIGURED and rig.node.runtime is None
        (result,) = rig.node.set_parameters([Parameter('absorber.stiffness', value=2000.0)])
        assert rig.transition(Transition.TRANSITION_CONFIGURE)
        assert rig.state() == State.PRIMARY_STATE_INACTIVE
        # shutdown from inactive: finalized, and the process is told to end.
        assert rig.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
        assert rig.state() == State.PRIMARY_STATE_FINALIZED
        assert rig.node.process_stop.is_set() and rig.node.runtime is None
    finally:
        rig.close()


def test_the_executable_waits_unconfigured_and_a_shutdown_ends_it():
    """drivetrain_lifecycle_node: nothing runs until configured; shutdown exits 0."""
    ns = f'/lifecycle_exe_{os.getpid()}'
    exe = NODE.with_name('drivetrain_lifecycle_node')
    probe = rclpy.create_node('exe_probe', namespace=ns)
    spinner = Spinner(probe)
    # Started last before `try`: nothing between can fail and leave it running.
    process = subprocess.Popen([str(exe), '--ros-args', '-r', f'__ns:={ns}'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        client = probe.create_client(ChangeState, f'{ns}/drivetrain_sim/change_state')
        assert client.wait_for_service(timeout_sec=30.0)
        assert not probe.count_publishers(f'{ns}/drivetrain/joint_states')
        for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE,
                           Transition.TRANSITION_ACTIVE_SHUTDOWN):
            request = ChangeState.Request()
            request.transition.id = transition
            future = client.call_async(request)
            wait_for(future.done, 10.0, f'transition {transition}')
            assert future.result().success, transition
        assert process.wait(timeout=20) == 0
    finally:
        if process.poll() is None:
            process.kill()
        spinner.close()
        probe.destroy_node()
    err = process.stderr.read()
    assert 'Traceback' not in err, err
    assert 'configured' in err and 'active' in err

"""
simulation_interfaces over loopback DDS: a real rclpy client with the standard's types.

The client (the harness's probe node) uses the types of the simulation_interfaces
package built from interfaces/, whose hashes test_interfaces.py holds to upstream's;
here the running node must advertise the same hashes, step, pause, play, stop, reset
and report features, refuse with the standard's result codes, and run the
SimulateSteps action with feedback after every step, never ahead of /clock in lockstep.
"""

import os
import time

from builtin_interfaces.msg import Time
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import Result, SimulationState, SimulatorFeatures
from simulation_interfaces.srv import (GetSimulationState, GetSimulatorFeatures,
                                       ResetSimulation, SetSimulationState, StepSimulation)

from ros_harness import node_process, Spinner, to_ns
from upstream_hashes import UPSTREAM_HASHES

pytestmark = pytest.mark.usefixtures('ros')

MS = 1_000_000
PAUSED, PLAYING, STOPPED = (SimulationState.STATE_PAUSED, SimulationState.STATE_PLAYING,
                            SimulationState.STATE_STOPPED)


def start(harness, *extra):
    """Start a node paused, excitation off, its outputs connected to the probe."""
    h = harness([Parameter('simulation.start_paused', value=True),
                 Parameter('excitation.amplitude', value=0.0), *extra])
    h.wait_connected()
    return h


def settled(h, quiet=0.3, timeout=10.0):
    """Wait until no joint_states has arrived for `quiet` s; return how many arrived."""
    deadline = time.monotonic() + timeout
    count = -1
    while count != len(h.joints) and time.monotonic() < deadline:
        count = len(h.joints)
        time.sleep(quiet)
    return count


def call(h, srv_type, name, **fields):
    return h._call(srv_type, f'{h.ns}/drivetrain_sim/{name}', srv_type.Request(**fields))


def state(h):
    reply = call(h, GetSimulationState, 'get_simulation_state')
    assert reply.result.result == Result.RESULT_OK
    return reply.state.state


def set_state(h, target):
    return call(h, SetSimulationState, 'set_simulation_state',
                state=SimulationState(state=target)).result


def test_services_step_pause_play_stop_reset_and_refuse(harness):
    h = start(harness)
    features = call(h, GetSimulatorFeatures, 'get_simulator_features').features
    assert set(features.features) == {
        SimulatorFeatures.SIMULATION_RESET, SimulatorFeatures.SIMULATION_RESET_STATE,
        SimulatorFeatures.SIMULATION_STATE_GETTING, SimulatorFeatures.SIMULATION_STATE_SETTING,
        SimulatorFeatures.SIMULATION_STATE_PAUSE, SimulatorFeatures.STEP_SIMULATION_SINGLE,
        SimulatorFeatures.STEP_SIMULATION_MULTIPLE, SimulatorFeatures.STEP_SIMULATION_ACTION}
    assert 'one step is one publish period' in features.custom_info
    assert state(h) == PAUSED

    reply = call(h, StepSimulation, 'step_simulation', steps=3)
    assert reply.result.result == Result.RESULT_OK, reply.result.error_message
    # The reply comes once the steps are published; over DDS they may still be on the way.
    h.wait_for(lambda: len(h.joints) >= 3, 5.0, 'the stepped outputs')
    time.sleep(0.2)
    stamps = [to_ns(m.header.stamp) for m in h.joints]
    assert len(stamps) == 3 and stamps[1] - stamps[0] == stamps[2] - stamps[1] == MS
    assert call(h, StepSimulation, 'step_simulation').result.result == Result.RESULT_OK
    h.wait_for(lambda: len(h.joints) >= 4, 5.0, 'the default single step')

    refused = call(h, StepSimulation, 'step_simulation', steps=0).result
    assert refused.result == Result.RESULT_OPERATION_FAILED
    assert 'at least 1 step' in refused.error_message
    again = set_state(h, PAUSED)
    assert again.result == SetSimulationState.Response.ALREADY_IN_TARGET_STATE

    assert set_state(h, PLAYING).result == Result.RESULT_OK
    assert state(h) == PLAYING
    h.wait_for(lambda: len(h.joints) > 50, 10.0, 'outputs while playing')
    refused = call(h, StepSimulation, 'step_simulation', steps=2).result
    assert refused.result == Result.RESULT_OPERATION_FAILED
    assert 'playing' in refused.error_message

    unsupported = call(h, ResetSimulation, 'reset_simulation').result     # SCOPE_DEFAULT
    assert unsupported.result == Result.RESULT_FEATURE_UNSUPPORTED
    assert 'SCOPE_STATE' in unsupported.error_message
    reset = call(h, ResetSimulation, 'reset_simulation',
                 scope=ResetSimulation.Request.SCOPE_STATE).result
    assert reset.result == Result.RESULT_OK and 'steady state' in reset.error_message

    assert set_state(h, PAUSED).result == Result.RESULT_OK
    assert state(h) == PAUSED
    stopped = set_state(h, STOPPED)
    assert stopped.result == Result.RESULT_OK and state(h) == STOPPED
    published = h.node._published
    count = settled(h)                              # what was on the way has arrived
    time.sleep(0.3)
    assert len(h.joints) == count and h.node._published == published   # stopped: nothing
    assert call(h, StepSimulation, 'step_simulation', steps=1).result.result == \
        Result.RESULT_OK
    assert state(h) == PAUSED                       # it ran: paused, no longer stopped

    world = set_state(h, SimulationState.STATE_NO_WORLD)
    assert world.result == Result.RESULT_FEATURE_UNSUPPORTED
    unknown = set_state(h, 9)
    assert unknown.result == Result.RESULT_OPERATION_FAILED
    assert 'PLAYING (1)' in unknown.error_message


@pytest.fixture
def action_client():
    """
    Make a SimulateSteps client of harness h on a node and executor of its own.

    The client must not share the node's executor: while a goal runs that
    executor is busy, and rclpy's ActionClient drops feedback it takes after the
    goal's final status. It is made before its executor spins (rclpy 9.1.2's
    ActionClient is added to its node before its lock exists).
    """
    made = []

    def make(h):
        node = rclpy.create_node('action_client')
        client = ActionClient(node, SimulateSteps, f'{h.ns}/drivetrain_sim/simulate_steps')
        made.append((node, client, Spinner(node)))
        return client
    yield make
    for node, client, spinner in made:
        spinner.close()
        client.destroy()
        node.destroy_node()


def _simulate(h, client, steps, feedback_count, timeout=10.0):
    """Send a SimulateSteps goal; return (accepted, feedback list, result, status)."""
    assert client.wait_for_server(timeout_sec=5.0), 'no simulate_steps action'
    # The server's feedback publisher must have matched this client's subscription.
    topic = f'{h.ns}/drivetrain_sim/simulate_steps/_action/feedback'
    h.wait_for(lambda: h.node.count_subscribers(topic) >= 1, 5.0, 'feedback matched')
    feedback = []
    sent = client.send_goal_async(SimulateSteps.Goal(steps=steps),
                                  feedback_callback=lambda m: feedback.append(m.feedback))
    h.wait_for(sent.done, timeout, 'the goal response')
    handle = sent.result()
    # The result is asked for once the feedback came: rclpy's ActionClient forgets a goal's
    # feedback callback when its result arrives, so feedback still queued behind the result
    # (the client's executor takes one a turn; seen on a loaded machine) would be dropped.
    h.wait_for(lambda: len(feedback) >= feedback_count, timeout, 'the feedback')
    got = handle.get_result_async()
    h.wait_for(got.done, timeout, 'the action result')
    time.sleep(0.1)
    return handle.accepted, feedback, got.result().result.result, got.result().status


def test_simulate_steps_reports_every_step_and_refuses_while_playing(harness, action_client):
    h = start(harness)
    client = action_client(h)
    accepted, feedback, outcome, status = _simulate(h, client, 5, 5)
    assert accepted and outcome.result == Result.RESULT_OK, outcome.error_message
    assert status == 4                              # action_msgs GoalStatus SUCCEEDED
    assert [(f.completed_steps, f.remaining_steps) for f in feedback] == \
        [(1, 4), (2, 3), (3, 2), (4, 1), (5, 0)]
    h.wait_for(lambda: len(h.joints) >= 5, 5.0, 'the five steps')
    time.sleep(0.2)
    assert len(h.joints) == 5

    assert set_state(h, PLAYING).result == Result.RESULT_OK
    accepted, feedback, outcome, status = _simulate(h, client, 3, 0)
    assert outcome.result == Result.RESULT_OPERATION_FAILED and feedback == []
    assert status == 6                              # ABORTED


def test_lockstep_steps_stop_at_the_latest_clock(harness, action_client):
    h = start(harness, Parameter('use_sim_time', value=True))
    client = action_client(h)
    for t_ns in (5 * MS, 10 * MS):                  # the start, then held: paused
        h.clock_pub.publish(Clock(clock=Time(sec=0, nanosec=t_ns)))
        time.sleep(0.05)
    h.wait_for(lambda: h.node._clock_now == 0.010, 5.0, 'the held /clock')
    reply = call(h, StepSimulation, 'step_simulation', steps=3).result
    assert reply.result == Result.RESULT_OK, reply.error_message
    accepted, feedback, outcome, status = _simulate(h, client, 10, 2)
    # From 8 ms, /clock at 10 ms lets two more run: 9 and 10 ms.
    assert [f.completed_steps for f in feedback] == [1, 2]
    assert outcome.result == Result.RESULT_OPERATION_FAILED and status == 6
    assert 'stepped 2 of 10' in outcome.error_message and '/clock' in outcome.error_message
    h.wait_for(lambda: len(h.joints) >= 5, 5.0, 'the stepped outputs')
    assert to_ns(h.joints[-1].header.stamp) == 10 * MS


def test_the_node_advertises_upstreams_type_hashes(harness, action_client):
    h = start(harness)
    client = action_client(h)
    assert client.wait_for_server(timeout_sec=5.0)
    topic = f'{h.ns}/drivetrain_sim/simulate_steps/_action/feedback'
    # Discovery of a new endpoint took seconds under load: the deadline is only a guard.
    h.wait_for(lambda: h.probe.get_publishers_info_by_topic(topic), 30.0, 'the feedback')
    (info,) = h.probe.get_publishers_info_by_topic(topic)
    assert info.topic_type == 'simulation_interfaces/action/SimulateSteps_FeedbackMessage'
    assert str(info.topic_type_hash) == \
        UPSTREAM_HASHES[info.topic_type]


def test_quitting_ends_the_node_process_cleanly():
    """Quit through SetSimulationState QUITTING: the reply comes, then the process exits 0."""
    ns = f'/simulation_quit_{os.getpid()}'
    probe = rclpy.create_node('quit_probe', namespace=ns)
    client = probe.create_client(SetSimulationState, f'{ns}/drivetrain_sim/set_simulation_state')
    proc = node_process(ns)         # last before `try`: nothing between can leave it running
    try:
        assert client.wait_for_service(timeout_sec=30.0), 'the node never served the state'
        # A served request is not yet a reply path: rmw_fastrtps sends a reply only once
        # its writer has matched this client's reader, waiting 100 ms for that (ros2/
        # rmw_fastrtps pull requests 390 and 467), and discovery took longer under load.
        # A reply to PLAYING (what it is in) shows the path is there, so the one to
        # QUITTING, the node's last, is not lost to discovery.
        deadline = time.monotonic() + 30.0
        while True:
            warm = client.call_async(SetSimulationState.Request(
                state=SimulationState(state=SimulationState.STATE_PLAYING)))
            rclpy.spin_until_future_complete(probe, warm, timeout_sec=2.0)
            if warm.done() or time.monotonic() > deadline:
                break
        assert warm.done(), 'no reply to PLAYING within 30 s'
        future = client.call_async(SetSimulationState.Request(
            state=SimulationState(state=SimulationState.STATE_QUITTING)))
        rclpy.spin_until_future_complete(probe, future, timeout_sec=10.0)
        assert future.done(), 'no reply to QUITTING'
        assert future.result().result.result == Result.RESULT_OK
        out, err = proc.communicate(timeout=10.0)
    finally:
        probe.destroy_node()
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert 'QUITTING' in err and 'Traceback' not in err + out

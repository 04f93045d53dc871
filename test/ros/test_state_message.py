"""
drivetrain/state (DrivetrainState) from a real node over loopback, live and recorded.

Each cycle's state message carries the stamp of that cycle's joint_states and
the values the Float64 topics and JointStates carry, and says which input is
in effect and how old it is; a recording holds it, read back by rosbags and by
mcap's own ROS 2 decoder (not our reader), as many as joint_states.
"""

import math
import os

import numpy as np
import pytest
from rclpy.parameter import Parameter

from drivetrain_sim.files import output_encoding as E
from ros_harness import Harness, params_from_file, to_ns
from testkit import PAPER_CONFIG, read_back

MS = 1_000_000
PAPER = params_from_file(PAPER_CONFIG)

pytestmark = pytest.mark.usefixtures('ros')


def test_each_cycle_s_state_is_stamped_and_valued_as_the_other_outputs():
    """Lockstep: stamps equal joint_states'; values equal the Float64s'; the input's age."""
    from drivetrain_sim_interfaces.msg import DrivetrainState
    h = Harness(f'/state_lockstep_{os.getpid()}', PAPER + [Parameter('use_sim_time', value=True)],
                states=True)
    try:
        _check_states(h, DrivetrainState)
    finally:
        h.close()


def _check_states(h, DrivetrainState):
    h.wait_connected()
    for k in range(1, 6):
        h.tick(k * MS)
    h.publish('engine/torque', 150.0)
    h.wait_inputs(1)
    for k in range(6, 31):
        h.tick(k * MS)
    h.wait_for(lambda: len(h.states) >= 30 and len(h.speed) >= 30, 5.0, 'the states')
    states = {to_ns(m.header.stamp): m for m in h.states}
    joints = {to_ns(m.header.stamp): m for m in h.joints}
    assert sorted(states) == sorted(joints) == [k * MS for k in range(1, 31)]
    # Float64 topics have no stamp: they come in the cycle's order, one each a cycle.
    topics = (h.shaft, h.absorber, h.speed)
    shaft, absorber, speed = ([m.data for m in topic] for topic in topics)
    for k, t in enumerate(sorted(states)):
        s, j = states[t], joints[t]
        assert list(s.inertia_names) == ['engine', 'vehicle', 'absorber']
        assert list(s.coupling_names) == ['shaft', 'absorber']
        assert list(s.inertia_angles) == list(j.position)
        assert list(s.inertia_speeds) == list(j.velocity)
        assert s.coupling_torques[0] == shaft[k] == j.effort[1]
        assert s.coupling_torques[1] == absorber[k] == j.effort[2]
        assert s.engine_torque == j.effort[0]
        assert s.vehicle_speed == speed[k]
        twist = h.absorber_state[k]
        assert -s.coupling_twists[1] == pytest.approx(twist.position[0], abs=1e-15)
        assert -s.coupling_twist_rates[1] == pytest.approx(twist.velocity[0], abs=1e-12)
    before, after = states[5 * MS], states[30 * MS]
    assert before.input_source == DrivetrainState.SOURCE_PARAMETER
    assert math.isnan(before.input_age) and math.isnan(before.throttle)
    assert after.input_source == DrivetrainState.SOURCE_TORQUE and after.mean_torque == 150.0
    # In lockstep the age is simulated time: it arrived while /clock stood at 5 ms (it
    # applies from the 6 ms tick on), so it is 25 ms old at 30 ms.
    assert after.input_age == pytest.approx(0.025, abs=1e-9)


def test_a_fast_recording_holds_one_state_a_cycle_read_by_rosbags_and_mcap(tmp_path):
    from mcap.reader import make_reader
    path = tmp_path / 'fast.mcap'
    h = Harness(f'/state_fast_{os.getpid()}', PAPER + [
        Parameter('timing.mode', value='fast'), Parameter('timing.duration', value=0.5),
        Parameter('recording.enabled', value=True), Parameter('recording.path',
                                                              value=str(path))])
    try:
        h.wait_for(h.stop_event.is_set, 60.0, 'timing.duration reached')
    finally:
        h.close()
    data = read_back(path)
    joints = data[f'{h.ns}/drivetrain/joint_states']
    states = data[f'{h.ns}/drivetrain/state']
    shaft = data[f'{h.ns}/drivetrain/shaft_torque']
    assert len(states) == len(joints) == 500 == h.node._published
    for (t_state, s), (t_joint, j), (t_shaft, m) in zip(states, joints, shaft):
        assert t_state == t_joint == t_shaft == to_ns(s.header.stamp) == to_ns(j.header.stamp)
        assert list(s.inertia_angles) == list(j.position)
        assert s.coupling_torques[0] == m.data
    # mcap's own reader: a rosbag2 channel (cdr, the ros2msg schema of the installed .msg).
    with open(path, 'rb') as f:
        records = list(make_reader(f).iter_messages(topics=[f'{h.ns}/drivetrain/state']))
    schema, channel, _ = records[0]
    assert len(records) == 500 and schema.name == E.STATE_TYPE
    assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
    assert b'float64[] coupling_twist_rates' in schema.data
    assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
    last = states[-1][1]
    assert last.input_source == 0 and math.isnan(last.input_age)     # no input came
    # The stamps are a clean 1 ms grid: the fast node's own time.
    stamps = np.array([to_ns(s.header.stamp) for _, s in states])
    assert np.all(np.diff(stamps) == MS)

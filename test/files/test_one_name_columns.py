"""A one-name JointState (a chain of one spring): (count, 1) columns encode as rclpy reads them."""

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from drivetrain_sim.files import cdr_encode


def test_one_name_columns_of_shape_count_by_one_are_its_numbers():
    """Read back each row's number and the name with rclpy's own deserializer."""
    n = 5
    torque = np.linspace(-3.5, 7.25, n).reshape(n, 1)
    twist = np.arange(n, dtype=float).reshape(n, 1) * 1e-3
    raw = cdr_encode.joint_state_layout(('shaft',)).encode_many(
        n, sec=np.arange(n), nanosec=np.full(n, 250), position=twist,
        velocity=np.zeros((n, 1)), effort=torque)
    for k in range(n):
        msg = deserialize_message(raw[k].tobytes(), JointState)
        assert list(msg.name) == ['shaft']
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (k, 250)
        assert list(msg.effort) == [torque[k, 0]] and list(msg.position) == [twist[k, 0]]


def test_a_column_of_the_wrong_size_is_still_refused():
    """Two numbers a row into a one-name layout is an error, not a silent reshape."""
    layout = cdr_encode.joint_state_layout(('shaft',))
    try:
        layout.encode_many(3, effort=np.zeros((3, 2)))
    except ValueError:
        return
    raise AssertionError('a (3, 2) column went into a one-name layout')

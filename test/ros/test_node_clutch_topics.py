"""
drivetrain/clutch and drivetrain/clutch_slip_energy through a real lockstep node (launch car).

Each recorded message is checked against what the same recording says
independently: the slip angle and speed against the two sides' angles and
speeds in drivetrain/joint_states, the torque of a slipping Coulomb clutch
against engagement × capacity, the slip energy against the integral of
torque × slip speed.
"""

import os

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from ros_harness import Harness
from testkit import read_back

LAUNCH = 'config/drivetrain_rwd_launch.yaml'
MS = 1_000_000
CAPACITY = 280.0        # the launch car's clutch.capacity, N·m
TICKS = 60
PEDAL = 0.1          # slips long: 28 N·m against the engine at idle

pytestmark = pytest.mark.usefixtures('ros')


def _by_stamp(rows):
    return {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m for _, m in rows}


def test_the_node_publishes_and_records_the_clutch_as_it_slips(tmp_path):
    rec = tmp_path / 'clutch.mcap'
    h = Harness(f'/clutch_{os.getpid()}', [
        Parameter('model.file', value=LAUNCH), Parameter('use_sim_time', value=True),
        Parameter('input_timeout', value=10.0), Parameter('initial.speed', value=84.0),
        Parameter('recording.enabled', value=True), Parameter('recording.path', value=str(rec))])
    clutch = h.probe.create_publisher(Float64, 'driver/clutch', 10)
    try:
        h.wait_for(lambda: clutch.get_subscription_count() >= 1, 10.0, 'driver/clutch')
        h.tick(0)
        clutch.publish(Float64(data=PEDAL))
        h.wait_for(lambda: h.node.runtime.driver.engagement == PEDAL, 10.0, 'clutch taken')
        for k in range(1, TICKS + 1):
            h.tick(k * MS)
    finally:
        h.close()
    data = read_back(rec)
    joints = _by_stamp(data[f'{h.ns}/drivetrain/joint_states'])
    clutches = _by_stamp(data[f'{h.ns}/drivetrain/clutch'])
    energy = [m.data for _, m in data[f'{h.ns}/drivetrain/clutch_slip_energy']]
    assert len(clutches) == len(energy) == len(joints) >= TICKS
    slipping = []
    for stamp, m in sorted(clutches.items()):
        j = joints[stamp]
        names = list(j.name)
        fly, disc = names.index('flywheel'), names.index('gearbox_in')
        assert list(m.name) == ['clutch']
        assert m.position[0] == pytest.approx(j.position[fly] - j.position[disc], abs=1e-12)
        assert m.velocity[0] == pytest.approx(j.velocity[fly] - j.velocity[disc], abs=1e-12)
        if stamp > 2 * MS:          # the pedal in force from the cycle after it came
            slipping.append((stamp, m.velocity[0], m.effort[0]))
    stamps, slip, torque = (np.array(c) for c in zip(*slipping))
    assert np.all(slip > 1.0)       # still slipping: the engine far above the disc
    np.testing.assert_allclose(torque, PEDAL * CAPACITY, rtol=1e-12)
    energy = np.array(energy)
    assert energy[0] == 0.0 and np.all(np.diff(energy) >= 0.0)
    # Slip power torque × slip speed, integrated by the trapezoid over the 1-ms samples.
    at = [i for i, s in enumerate(sorted(clutches)) if s in set(stamps)]
    work = np.trapezoid(torque * slip, stamps * 1e-9)
    assert energy[at[-1]] - energy[at[0]] == pytest.approx(work, rel=1e-3)

"""
The driver's clutch and gear through a real node on loopback (node_driver, driver_inputs).

A lockstep node running the launch car (config/drivetrain_rwd_launch.yaml):
driver/clutch (Float64) moves the clutch's engagement from the next period
on, a bad value and a gear change with the clutch engaged are refused (the
gear stays), the change with the clutch released is taken (the gearbox's
two sides then turn at the new ratio, synchronized), and the recording
holds both topics as they arrived, refused ones too; /diagnostics says the
clutch's state, slip speed and energy and the gear.
"""

import os

import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, Int32

from ros_harness import Harness
from testkit import read_back

LAUNCH = 'config/drivetrain_rwd_launch.yaml'
MS = 1_000_000

pytestmark = pytest.mark.usefixtures('ros')


def test_clutch_and_gear_inputs_refusals_and_the_recording(tmp_path):
    rec = tmp_path / 'driver.mcap'
    h = Harness(f'/driver_{os.getpid()}', [
        Parameter('model.file', value=LAUNCH), Parameter('use_sim_time', value=True),
        Parameter('input_timeout', value=10.0), Parameter('initial.speed', value=84.0),
        Parameter('recording.enabled', value=True), Parameter('recording.path', value=str(rec))])
    clutch = h.probe.create_publisher(Float64, 'driver/clutch', 10)
    gear = h.probe.create_publisher(Int32, 'driver/gear', 10)
    driver = h.node.runtime.driver
    chain = h.node.runtime.chain
    try:
        h.wait_for(lambda: clutch.get_subscription_count() >= 1
                   and gear.get_subscription_count() >= 1, 10.0, 'driver topics connected')
        h.tick(0)
        clutch.publish(Float64(data=0.5))
        h.wait_for(lambda: driver.engagement == 0.5, 10.0, 'driver/clutch taken')
        h.tick(1 * MS)
        assert chain.description.element('clutch').engagement == 0.5
        clutch.publish(Float64(data=2.0))
        gear.publish(Int32(data=2))
        h.wait_for(lambda: driver.refused >= 2, 10.0, 'two refusals')
        h.tick(2 * MS)
        assert chain.description.element('gearbox').gear == 1
        clutch.publish(Float64(data=0.0))
        h.wait_for(lambda: driver.engagement == 0.0, 10.0, 'clutch released')
        h.tick(3 * MS)
        gear.publish(Int32(data=2))
        h.wait_for(lambda: driver.gear == 2, 10.0, 'driver/gear taken')
        m = h.tick(4 * MS)
        names = list(m.name)
        ratio = m.velocity[names.index('gearbox_in')] / m.velocity[names.index('gearbox_out')]
        assert ratio == pytest.approx(2.1, rel=1e-9)
        assert driver.refused == 2
        # /diagnostics: the clutch's state, slip speed and energy, the gear, the refusals.
        h.wait_for(lambda: (h.diagnostic('drivetrain_sim: driver') or (0, '', {}))[2].get(
            'gearbox.gear') == '2', 10.0, 'the driver diagnostics in second gear')
        level, message, values = h.diagnostic('drivetrain_sim: driver')
        assert message == 'clutch slipping forward; gearbox in 2'
        assert values['clutch.engagement'] == '0' and values['refused'] == '2'
        assert float(values['clutch.slip_speed_rad_s']) > 0.0
        assert float(values['clutch.slip_energy_j']) >= 0.0
    finally:
        h.close()
    data = read_back(rec)
    clutches = [msg.data for _, msg in data[f'{h.ns}/driver/clutch']]
    gears = [msg.data for _, msg in data[f'{h.ns}/driver/gear']]
    assert clutches == [0.5, 2.0, 0.0] and gears == [2, 2]

"""
The node running a drivetrain with a pendulum absorber, through a real node on loopback.

config/drivetrain_rwd_pendulum.yaml in fast mode to MCAP, read back with
rosbags, against the same drive stepped here in Python (ChainSimulator,
compiled=False: pendulum_step) to 1e-9: the pendulum moves the chain the
node publishes as the reference moves it; its quantities are declared
parameters (pendulum.order, with its range).
"""

import os

import numpy as np
import pytest
from rclpy.parameter import Parameter

from drivetrain_sim.core import parameters as P
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.loads import ConstantTorque
from drivetrain_sim.files import description
from ros_harness import Harness
from testkit import read_back

PENDULUM = 'config/drivetrain_rwd_pendulum.yaml'

pytestmark = pytest.mark.usefixtures('ros')


def test_fast_mode_with_a_pendulum_runs_as_the_python_reference(tmp_path):
    rec = tmp_path / 'pendulum.mcap'
    h = Harness(f'/pendulum_fast_{os.getpid()}', [
        Parameter('model.file', value=PENDULUM), Parameter('timing.mode', value='fast'),
        Parameter('timing.duration', value=0.2), Parameter('load.model', value='road'),
        Parameter('recording.enabled', value=True),
        Parameter('recording.path', value=str(rec))])
    try:
        assert h.get_parameter('pendulum.order') == 2.0
        assert h.describe('pendulum.order').floating_point_range
        h.wait_for(h.stop_event.is_set, 60.0, 'timing.duration reached')
    finally:
        h.close()
    joints = [m for _, m in read_back(rec)[f'{h.ns}/drivetrain/joint_states']]
    assert len(joints) == 200
    v = dict(P.defaults(), **{'load.model': 'road'})
    sim = ChainSimulator(description.load(PENDULUM), step=v['timing.step'],
                         load=P.road_load(v), compiled=False)
    sim.set_engine(ConstantTorque(v['engine.mean_torque']))
    sim.steady_start(v['initial.speed'])
    out, _ = sim.drive(2, np.full(200, np.nan), np.full(200, v['engine.mean_torque']), None)
    got = np.array([m.velocity for m in joints])
    assert np.max(np.abs(got - out.speeds)) <= 1e-9 * np.max(np.abs(out.speeds))
    got = np.array([m.position for m in joints])
    assert np.max(np.abs(got - out.angles)) <= 1e-9 * np.max(np.abs(out.angles))
    # The pendulum is in that motion: the same car without it moves otherwise.
    bare = ChainSimulator(description.load('config/drivetrain_rwd.yaml'), step=v['timing.step'],
                          load=P.road_load(v), compiled=False)
    bare.set_engine(ConstantTorque(v['engine.mean_torque']))
    bare.steady_start(v['initial.speed'])
    other, _ = bare.drive(2, np.full(200, np.nan), np.full(200, v['engine.mean_torque']), None)
    assert np.max(np.abs(other.speeds - out.speeds)) > 1e-6 * np.max(np.abs(out.speeds))

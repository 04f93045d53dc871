"""
The launch from standstill and the tip-in through the lash, end to end through `simulate`.

config/scenario_launch.yaml on the RWD car with its clutch, gearbox and
backlash runs to MCAP; the recording, read back with mcap's reader and
rclpy's deserialize_message, shows the engine never below its stall speed
(engine.stall_speed of the scenario) nor backwards, the clutch slipping,
then stuck (slip speed exactly 0), its slip energy growing only while it
slips, and the change to second gear. config/scenario_tipin_lash.yaml
crosses the propeller shaft's lash: on the coast flank, through the gap
(torque 0) onto the drive flank.
"""

import json
import subprocess
import sys

from mcap.reader import make_reader
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drivetrain_sim.files import description, scenario

STALL = 50.0      # engine.stall_speed in both scenarios, rad/s


def _simulate(path, out):
    done = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli.main', 'simulate', path,
                           '--out', str(out), '--json'], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _topics(path):
    types = {'sensor_msgs/msg/JointState': JointState, 'std_msgs/msg/Float64': Float64}
    out = {}
    with open(path, 'rb') as stream:
        for schema, channel, message in make_reader(stream).iter_messages():
            if schema.name not in types:        # drivetrain/state: not read here
                continue
            out.setdefault(channel.topic, []).append(
                deserialize_message(message.data, types[schema.name]))
    return out


@pytest.fixture(scope='module')
def launch(tmp_path_factory):
    """Run the launch scenario once; return its summary and recorded topics."""
    out = tmp_path_factory.mktemp('launch') / 'launch.mcap'
    result = _simulate('config/scenario_launch.yaml', out)
    return result, _topics(out)


def test_the_scenarios_say_the_stall_speed_this_test_checks():
    """The numbers this test holds the recording to are the scenarios' own."""
    for name in ('config/scenario_launch.yaml', 'config/scenario_tipin_lash.yaml'):
        assert scenario.load(name).parameters['engine.stall_speed'] == STALL


def test_the_engine_never_falls_below_its_stall_speed_nor_turns_backwards(launch):
    """Every recorded tick of the engine inertia's speed."""
    _, topics = launch
    joints = topics['/drivetrain/joint_states']
    engine = np.array([m.velocity[list(m.name).index('engine')] for m in joints])
    assert len(engine) == 10000
    assert engine.min() >= STALL
    vehicle = np.array([m.velocity[list(m.name).index('vehicle')] for m in joints])
    assert vehicle[0] == 0.0 and vehicle[-1] > 10.0   # from standstill to moving


def test_the_clutch_slips_then_sticks_and_its_slip_energy_grows_while_it_slips(launch):
    """drivetrain/clutch and drivetrain/clutch_slip_energy, against the summary."""
    result, topics = launch
    slip = np.array([m.velocity[0] for m in topics['/drivetrain/clutch']])
    energy = np.array([m.data for m in topics['/drivetrain/clutch_slip_energy']])
    stuck = np.flatnonzero(slip == 0.0)
    assert abs(slip[0]) > 50.0 and stuck.size > 0
    assert np.all(np.diff(energy) >= 0.0)
    held = (slip[:-1] == 0.0) & (slip[1:] == 0.0)      # stuck over a whole tick
    assert held.sum() > 1000 and np.all(np.diff(energy)[held] == 0.0)
    assert energy[-1] == pytest.approx(result['summary']['clutch']['slip_energy'], rel=1e-12)
    assert 1e3 < energy[-1] < 1e5     # a launch's slip energy, J
    clutch = [m.data for m in topics['/driver/clutch']]
    assert clutch[0] == 0.0 and clutch[-1] == 1.0


def test_the_gear_change_shows_in_the_gearbox_speeds(launch):
    """First gear, then second: the input shaft over the output shaft is the ratio."""
    _, topics = launch
    ratios = description.load('config/drivetrain_rwd_launch.yaml').element('gearbox').ratios
    joints = topics['/drivetrain/joint_states']

    def ratio(m):
        names = list(m.name)
        return m.velocity[names.index('gearbox_in')] / m.velocity[names.index('gearbox_out')]
    assert ratio(joints[5000]) == pytest.approx(ratios[0], rel=1e-9)
    assert ratio(joints[-1]) == pytest.approx(ratios[1], rel=1e-9)


def test_the_tip_in_crosses_the_lash_and_clunks(tmp_path):
    """The propeller shaft's twist: coast flank, the gap at zero torque, drive flank."""
    result = _simulate('config/scenario_tipin_lash.yaml', tmp_path / 'tipin.mcap')
    springs = _topics(tmp_path / 'tipin.mcap')['/drivetrain/spring_torques']
    k = list(springs[0].name).index('propshaft')
    twist = np.array([m.position[k] for m in springs])
    torque = np.array([m.effort[k] for m in springs])
    half = 0.5 * description.load('config/drivetrain_rwd_launch.yaml').element(
        'propshaft').lash
    assert twist[900] < -half and torque[900] < 0.0            # coasting at 0.9 s
    gap = np.flatnonzero(np.abs(twist) < half)
    assert gap.size and np.all(torque[gap] == 0.0)
    assert twist[1200] > half and torque.max() > 300.0          # struck the drive flank
    assert result['summary']['engine_speed_range'][0] >= STALL

"""
The slipping clutch's torque has the sign of its slip, in every place it is computed.

Clutch.kinetic is τ = sign(w)·engagement·capacity·μ(|w|) (docs/model.md), the
torque side a passes to side b at slip speed w = φa' − φb'. The mode steps take
its magnitude with the mode's own sign, so only the outputs of a state read
without its clutch record (ChainRuntime's outputs of the state now) see the
element's sign: a launch whose engine runs ahead of the gearbox must report a
positive torque there, the value by hand, as the recorded outputs do.
"""

import numpy as np
import pytest

from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.loads import EngineMap, IdleGovernor, RoadLoad
from drivetrain_sim.files import description


@pytest.mark.parametrize('slip', [3.0, -3.0, 20.0, -60.0])
def test_the_kinetic_torque_by_hand_has_the_sign_of_the_slip(slip):
    flat = Clutch('c', between=('a', 'b'), capacity=200.0, peak=1.25, engagement=0.5)
    table = Clutch('c', between=('a', 'b'), capacity=200.0, peak=1.25, engagement=0.5,
                   slip_speeds=(0.0, 20.0, 100.0), friction=(1.0, 0.92, 0.85))
    mu = np.interp(abs(slip), [0.0, 20.0, 100.0], [1.0, 0.92, 0.85])
    assert flat.kinetic(slip) == np.sign(slip) * 0.5 * 200.0
    assert table.kinetic(slip) == pytest.approx(np.sign(slip) * 0.5 * 200.0 * mu, rel=1e-15)


def test_a_launch_reports_the_clutch_torque_of_its_slip_with_and_without_the_record():
    d = description.load('config/drivetrain_rwd_launch.yaml')
    step, cycles = 1e-3, 300
    sim = HybridSimulator(d, step=step, load=RoadLoad(final_drive_ratio=1.0, wheel_radius=0.31))
    sim.steady_start(84.0)
    t = step * np.arange(cycles)
    pedal, engagement = np.clip((t - 0.05) * 2.0, 0.0, 0.4), np.clip((t - 0.1) * 1.5, 0.0, 1.0)
    sim.drive(1, pedal, np.zeros(cycles), IdleGovernor(EngineMap(), 84.0), clutch=engagement)
    recorded = sim.outputs()
    (i,) = [k for k, name in enumerate(recorded.clutch_names) if name == 'clutch']
    assert recorded.clutch_state[i] == 1.0 and recorded.slip_speed[i] > 1.0   # slipping ahead
    clutch = sim.description.element('clutch')
    by_hand = clutch.engagement * clutch.capacity       # the launch car's flat table: μ = 1
    assert 0.0 < clutch.engagement < 1.0
    assert recorded.clutch_torque[i] == pytest.approx(by_hand, rel=1e-12)
    state_only = sim.outputs_of(sim.z, sim.time)
    assert state_only.clutch_state[i] == 1.0
    assert state_only.clutch_torque[i] == pytest.approx(by_hand, rel=1e-12)

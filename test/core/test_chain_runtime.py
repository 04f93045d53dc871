"""
ChainRuntime, the node's cycle of a described drivetrain, without ROS.

A fast-mode batch (cycles) is bit for bit the same periods run one by one
(cycle); a non-finite state is reset and counted, the good cycles before it
kept; a live element quantity is checked against its range and a read-only
parameter refused, in one line each.
"""

import numpy as np
import pytest

from drivetrain_sim.core.chain_runtime import ChainRuntime
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description

RWD = 'config/drivetrain_rwd.yaml'


def _runtime(**values):
    values = {k.replace('__', '.'): v for k, v in values.items()}
    return ChainRuntime(description.load(RWD), values)


def test_a_batch_is_bit_for_bit_the_cycles_one_by_one():
    batch, single = _runtime(), _runtime()
    for rt in (batch, single):
        rt.offer('engine/throttle', 0.4, 0.0)
    out, cycle = batch.cycles(50, 0.0)
    rows = [single.cycle(0.0).outputs for _ in range(50)]
    assert not cycle.fault and cycle.source == 'engine/throttle'
    assert np.array_equal(out.angles, np.vstack([r.angles for r in rows]))
    assert np.array_equal(out.torques, np.vstack([r.torques for r in rows]))
    assert np.array_equal(out.time, np.concatenate([r.time for r in rows]))
    assert out.time[-1] == pytest.approx(0.05, abs=1e-12)


def test_a_non_finite_state_is_reset_and_counted():
    rt = _runtime()
    rt.cycles(5, 0.0)
    rt.chain.z[1] = np.inf
    out, cycle = rt.cycles(5, 0.0)
    assert cycle.fault and cycle.outputs is None and len(out.time) == 0
    assert rt.faults == 1 and rt.chain.is_finite()
    # Back at the steady state at initial.speed, time kept.
    assert rt.chain.outputs().speeds[0] == pytest.approx(rt.values['initial.speed'])


def test_element_quantities_are_checked_and_read_only_ones_refused():
    rt = _runtime(propshaft__stiffness=9000.0)
    assert rt.components.description.element('propshaft').stiffness == 9000.0
    with pytest.raises(ParameterError, match='propshaft.stiffness'):
        rt.apply({'propshaft.stiffness': -1.0})
    with pytest.raises(ParameterError, match='timing.step cannot change'):
        rt.apply({'timing.step': 1e-4})
    with pytest.raises(ParameterError, match='did you mean'):
        rt.apply({'propshaft.stifness': 1.0})
    assert rt.values['propshaft.stiffness'] == 9000.0     # nothing applied

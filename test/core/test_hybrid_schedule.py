"""
A drive's cycles of one mode in one compiled block, the engagement cycle by cycle.

HybridSimulator.drive hands the kernel the first clutch's torque of each
cycle as a held state (kernel.advance_chain's `held`: set at each cycle's
start to the cycle's second value), so the cycles of a clutch coming in run
in one block; a stuck clutch whose next cycle's engagement cannot hold it
ends the block at that cycle's end. Checked here: the held state against
calls of one cycle each with the state set by hand (bit for bit), its
refusals, a drive whose clutch breaks away as its engagement drops against
the Python steps (1e-11 of each output's scale) and against itself cycle by
cycle (bit for bit; its slip energy, a running sum from each block's start,
to 1e-12), and an engagement set through set_engagement (the
mode kept, no projection) against set_description (to rounding).
"""

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.loads import ConstantTorque, EngineMap, IdleGovernor, RoadLoad
from drivetrain_sim.files import description

pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())
STEP = 1e-3


def car(**changes):
    """Return the shipped launch car with some quantities changed."""
    return description.load('config/drivetrain_rwd_launch.yaml').with_values(changes)


def simulator(d, compiled=None, speed=150.0):
    """Return a HybridSimulator of d on the road, started rigidly at `speed`."""
    sim = HybridSimulator(d, step=STEP, load=RoadLoad(final_drive_ratio=1.0,
                                                      wheel_radius=0.31),
                          compiled=compiled)
    sim.steady_start(speed)
    return sim


def segment(sim):
    """Return the augmented state, its matrices and where the first clutch's torque is held."""
    m = sim.mode(sim._key)
    (matrices, engine_at, load_at, offset), torques = sim._segment_of(sim._key, sim._force,
                                                                      sim.h)
    z = sim._augmented_state(m, sim._q, sim._v, torques, sim.z[-2:])
    return z, (matrices, engine_at, load_at, offset), 2 * m.size + 2


def test_the_held_state_is_each_cycle_s_second_value_as_if_set_by_hand():
    """Three cycles in one call with a held torque each, against three calls set by hand."""
    sim = simulator(car(**{'clutch.engagement': 1.0, 'gearbox.gear': 2}))
    z, (matrices, engine_at, load_at, offset), held = segment(sim)
    k = sim._hybrid_kernel
    k.set_engine(ConstantTorque(80.0))
    k.set_load(sim.load)
    orders = sim.description.orders
    taus = [0.0, 150.0, -40.0]
    one = z.copy()
    rows = np.empty((9, len(z)))
    done, fault = k.advance_chain(one, matrices, orders, sim.crank_offset + offset, engine_at,
                                  load_at, np.array([3, 6, 9], np.int64), rows, 1,
                                  np.zeros(3, np.int8), np.array([80.0] * 3 + taus), held)
    assert (done, fault) == (3, False)
    by_hand = z.copy()
    for c, tau in enumerate(taus):
        by_hand[held] = tau
        part = np.empty((3, len(z)))
        k.advance_chain(by_hand, matrices, orders, sim.crank_offset + offset, engine_at,
                        load_at, np.array([3], np.int64), part, 1, np.zeros(1, np.int8),
                        np.array([80.0]))
        assert np.array_equal(rows[3 * c:3 * c + 3], part)
        assert np.all(rows[3 * c:3 * c + 3, held] == tau)
    assert np.array_equal(one, by_hand)
    assert np.ptp(rows[:, 1]) > 0.0               # it moved


@pytest.mark.parametrize('held, values, word', [(10 ** 3, 6, 'held state'),
                                                (-1, 6, 'held state'),
                                                ('ok', 3, 'two values a cycle')])
def test_a_held_state_out_of_place_is_refused_in_one_line(held, values, word):
    """A held index past the chain's states, or one value a cycle with it: ValueError."""
    sim = simulator(car(**{'clutch.engagement': 1.0, 'gearbox.gear': 2}))
    z, (matrices, engine_at, load_at, offset), at = segment(sim)
    k = sim._hybrid_kernel
    k.set_engine(ConstantTorque(80.0))
    k.set_load(sim.load)
    with pytest.raises(ValueError, match=word):
        k.advance_chain(z, matrices, sim.description.orders, offset, engine_at, load_at,
                        np.array([1, 2, 3], np.int64), None, 1, np.zeros(3, np.int8),
                        np.zeros(values), at if held == 'ok' else held)


def breakaway(compiled, per_cycle=False):
    """Cruise in second, clutch in, then its engagement drops so it slips; the outputs."""
    sim = simulator(car(**{'clutch.engagement': 1.0, 'gearbox.gear': 2}), compiled)
    governed = IdleGovernor(EngineMap(), 84.0)
    pedal = np.full(400, 0.8)
    clutch = np.concatenate([np.ones(100), np.linspace(1.0, 0.05, 100), np.full(200, 0.05)])
    if not per_cycle:
        return sim.drive(1, pedal, np.zeros(400), governed, clutch=clutch)[0], sim
    rows = [sim.drive(1, pedal[c:c + 1], np.zeros(1), governed, clutch=clutch[c:c + 1])[0]
            for c in range(400)]
    return rows, sim


def test_a_clutch_breaking_away_as_its_engagement_drops_is_the_python_steps():
    """Stuck, then slipping where the dropping engagement can no longer hold: both paths."""
    ours, sim = breakaway(None)
    theirs, _ = breakaway(False)
    states = ours.clutch_state[:, 0]
    assert states[0] == 0.0 and states[-1] != 0.0        # it broke away
    assert np.array_equal(states, theirs.clutch_state[:, 0])
    assert sim.compiled_steps > 300
    for name in ('speeds', 'angles', 'torques', 'slip_speed', 'clutch_torque'):
        a, b = getattr(ours, name), getattr(theirs, name)
        scale = np.maximum(np.max(np.abs(b), axis=0), 1e-6)
        assert np.all(np.abs(a - b) <= 1e-11 * scale), name


def test_the_breakaway_in_bulk_is_the_drive_cycle_by_cycle_bit_for_bit():
    """One block across the engagement's cycles changes nothing in the numbers."""
    bulk, a = breakaway(None)
    rows, b = breakaway(None, per_cycle=True)
    assert np.array_equal(a.z, b.z)
    assert np.array_equal(bulk.speeds, np.concatenate([r.speeds for r in rows]))
    assert np.array_equal(bulk.clutch_torque, np.concatenate([r.clutch_torque for r in rows]))
    # The slip energy is a running sum from each block's start: the same to its rounding.
    assert a.slip_energy[0] > 1.0
    assert np.allclose(a.slip_energy, b.slip_energy, rtol=1e-12, atol=0.0)


def test_set_engagement_keeps_the_mode_and_agrees_with_set_description():
    """The driver's engagement (no projection) against a full set_description, to rounding."""
    results = []
    for fast in (True, False):
        sim = simulator(car(), False, speed=84.0)
        sim.set_mean_torque(60.0)
        rows = []
        for c in range(300):
            e = float(np.clip((c - 20) / 200.0, 0.0, 1.0))
            if fast:
                sim.set_engagement('clutch', e)
            else:
                sim.set_description(sim.description.with_values({'clutch.engagement': e}))
            rows.append(sim.run(1).speeds)
        results.append(np.concatenate(rows))
    fast, full = results
    assert np.ptp(full[:, -1]) > 1.0                  # the car moved off
    assert np.max(np.abs(fast - full)) <= 1e-10 * np.max(np.abs(full))

"""
HybridSimulator.set_driver, the node's way to put the pedal and the gear in force.

A node's cycle (ChainRuntime._apply_driver) hands the driver's engagement
and gear to set_driver, which builds nothing where they are in force
already. Checked, on the pendulum launch car at the node's 0.5-ms step and
2-step cycle: a launch cycle by cycle through set_driver (the pedal held at
0, ramped, held at 1) is bit for bit the same launch through
set_description of a with_values every cycle (the general path) and the
bulk drive() of the same engagements (a re-run's path; its slip energy,
pendulum reactions and engine torque to rounding, 1e-12 of their peak);
skipping a stuck clutch's start check while its engagement rises
(_checked_here) changes no bit against checking every block's start; a
held pedal keeps the Description itself; a changed engagement is in force
at the next cycle (a slipping clutch of a flat friction table passes
engagement × capacity, by hand); a gear selected with the clutch open is in
force at the next cycle (the gearbox's two sides turn at its ratio); a
quantity other than an engagement or a gear is refused in one line, an
engagement out of range as with_values refuses it; a
ChainRuntime's cycles with a held and a moving pedal are those of its
former rule (set_description where a value changed).
"""

import numpy as np
import pytest

from drivetrain_sim.core import kernel
from drivetrain_sim.core.chain_runtime import ChainRuntime
from drivetrain_sim.core.driver_inputs import CLUTCH
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.loads import EngineMap, IdleGovernor, RoadLoad, ThrottleTorque
from drivetrain_sim.core.model import ParameterError
from drivetrain_sim.files import description

pytestmark = pytest.mark.skipif(not kernel.available(), reason=kernel.status())
PENDULUM = 'config/drivetrain_rwd_launch_pendulum.yaml'
STEP = 5e-4
CYCLE = 2
#: Cycles idling with the pedal down, the clutch coming in (0 → 1), stuck.
IDLE, RAMP, STUCK = 30, 120, 50


def launch_car(path=PENDULUM):
    """Return the launch car idling under its governor, clutch open, first gear."""
    d = description.load(path).with_values({'clutch.engagement': 0.0, 'gearbox.gear': 1})
    sim = HybridSimulator(d, step=STEP, load=RoadLoad(final_drive_ratio=1.0,
                                                      wheel_radius=0.31))
    sim.steady_start(84.0)
    sim.set_engine(ThrottleTorque(0.3, IdleGovernor(EngineMap(), 84.0)))
    return sim


def engagements():
    """Return each cycle's engagement: held at 0, ramped to 1, held at 1."""
    c = np.arange(IDLE + RAMP + STUCK)
    return np.clip((c - IDLE) / RAMP, 0.0, 1.0)


def cycle_by_cycle(put):
    """Run the launch a cycle at a time, put(sim, e) before each; the rows, the sim."""
    sim = launch_car()
    rows = []
    for e in engagements():
        put(sim, float(e))
        rows.append(sim.run(CYCLE, every=CYCLE))
    return rows, sim


def test_a_launch_through_set_driver_is_the_general_path_and_the_bulk_one_bit_for_bit():
    """set_driver a cycle, set_description a cycle, drive() in bulk: the same numbers."""
    fast, a = cycle_by_cycle(lambda sim, e: sim.set_driver({'clutch.engagement': e}))
    full, b = cycle_by_cycle(lambda sim, e: sim.set_description(
        sim.description.with_values({'clutch.engagement': e})))
    bulk_sim = launch_car()
    governed = bulk_sim.engine.engine_map
    n = len(engagements())
    bulk, done = bulk_sim.drive(CYCLE, np.full(n, 0.3), np.zeros(n), governed,
                                clutch=engagements())
    assert done == n
    states = np.concatenate([r.clutch_state for r in fast])[:, 0]
    assert 0.0 in states and np.any(states != 0.0)       # it slipped and it stuck
    names = ('speeds', 'angles', 'torques', 'engine_torque', 'clutch_state', 'slip_speed',
             'clutch_torque', 'slip_energy', 'swings', 'swing_speeds', 'pendulum_torques')
    # The bulk re-run's slip energy is a running sum from each block's start, its
    # reactions those of its blocks' rows, its engine torque the orders' cosines of
    # many samples at once: those three the same to rounding, the rest bit for bit.
    rounded = ('engine_torque', 'slip_energy', 'pendulum_torques')
    for name in names:
        ours = np.concatenate([getattr(r, name) for r in fast])
        assert np.array_equal(ours, np.concatenate([getattr(r, name) for r in full])), name
        theirs = getattr(bulk, name)
        if name in rounded:
            scale = np.max(np.abs(theirs))
            assert scale > 1.0 and np.max(np.abs(ours - theirs)) <= 1e-12 * scale, name
        else:
            assert np.array_equal(ours, theirs), name
    assert np.array_equal(a.z, b.z) and np.array_equal(a.z, bulk_sim.z)
    assert np.array_equal(a.w, b.w) and np.array_equal(a.w, bulk_sim.w)
    assert a.slip_energy[0] > 1.0


def test_skipping_a_stuck_clutch_s_start_check_as_its_pedal_comes_up_changes_no_bit():
    """The launch with every block's start check against the one that skips it."""
    def put(sim, e):
        sim.set_driver({'clutch.engagement': e})

    skipping, a = cycle_by_cycle(put)
    checking = launch_car()
    checking._checked_here = lambda: False          # every block checks its start
    rows, raised = [], 0
    for e in engagements():
        before = checking.description.element('clutch').engagement
        put(checking, float(e))
        raised += checking._key[0][0] == 0 and e > before
        rows.append(checking.run(CYCLE, every=CYCLE))
    assert raised > 20                  # stuck while the pedal still came up
    for name in ('speeds', 'angles', 'torques', 'clutch_state', 'clutch_torque',
                 'slip_energy', 'swings', 'pendulum_torques'):
        assert np.array_equal(np.concatenate([getattr(r, name) for r in skipping]),
                              np.concatenate([getattr(r, name) for r in rows])), name
    assert np.array_equal(a.z, checking.z) and np.array_equal(a.w, checking.w)


def test_a_held_pedal_keeps_the_description():
    """An engagement already in force builds no new Description (nor a gear in force)."""
    sim = launch_car()
    before = sim.description
    for _ in range(5):
        sim.set_driver({'clutch.engagement': 0.0, 'gearbox.gear': 1})
        sim.run(CYCLE, every=CYCLE)
    assert sim.description is before
    sim.set_driver({'clutch.engagement': 0.25, 'gearbox.gear': 1})
    assert sim.description is not before
    assert sim.description == before.with_values({'clutch.engagement': 0.25})
    assert sim.description.element('clutch').engagement == 0.25
    assert sim.fine.clutches == (sim.description.element('clutch'),)


def test_an_engagement_out_of_range_is_refused_as_with_values_refuses_it():
    """The clutch's own check of the quantity, one line; the engagement in force stays."""
    sim = launch_car()
    with pytest.raises(ParameterError) as theirs:
        sim.description.with_values({'clutch.engagement': 1.5})
    with pytest.raises(ParameterError) as ours:
        sim.set_driver({'clutch.engagement': 1.5})
    assert str(ours.value) == str(theirs.value) and '\n' not in str(ours.value)
    assert sim.description.element('clutch').engagement == 0.0


def test_a_changed_engagement_is_in_force_at_the_next_cycle():
    """A slipping clutch of a flat table passes engagement × capacity from the next step."""
    sim = launch_car()
    capacity = sim.description.element('clutch').capacity      # 280 N·m in the file
    assert capacity == 280.0
    sim.run(20, every=20)                       # the engine idling, the car at rest
    for e in (0.05, 0.1, 0.12):
        sim.set_driver({'clutch.engagement': e})
        out = sim.run(CYCLE, every=CYCLE)
        assert out.clutch_state[0, 0] == 1.0           # slipping forward: engine side faster
        assert out.clutch_torque[0, 0] == pytest.approx(e * capacity, rel=1e-15)


def test_a_gear_selected_with_the_clutch_open_is_in_force_at_the_next_cycle():
    """Second gear: the gearbox's input turns 2.1 times its output from the next cycle."""
    sim = launch_car()
    sim.run(20, every=20)
    sim.set_driver({'clutch.engagement': 0.0, 'gearbox.gear': 2})
    out = sim.run(CYCLE, every=CYCLE)
    names = list(out.names)
    inner = out.speeds[0, names.index('gearbox_in')]
    outer = out.speeds[0, names.index('gearbox_out')]
    assert sim.description.element('gearbox').gear == 2
    # The car stands (both sides 0) or rolls: a side's angle tells the ratio either way.
    a_in = out.angles[0, names.index('gearbox_in')]
    a_out = out.angles[0, names.index('gearbox_out')]
    assert inner == pytest.approx(2.1 * outer, rel=1e-12, abs=1e-12)
    assert a_in == pytest.approx(2.1 * a_out, rel=1e-12, abs=1e-12)


def test_another_quantity_is_refused_in_one_line():
    """set_driver takes engagements and gears only; the rest is set_description's."""
    sim = launch_car()
    with pytest.raises(ValueError, match=r'^set_driver: clutch.capacity is not a clutch '
                       r'engagement or a gear \(set_description'):
        sim.set_driver({'clutch.capacity': 300.0})
    with pytest.raises(ValueError, match='set_driver: propshaft.gear is not'):
        sim.set_driver({'propshaft.gear': 2})
    assert sim.description.element('clutch').capacity == 280.0


def _former_rule(runtime):
    """Give runtime ChainRuntime's former _apply_driver: set_description where one changed."""
    def apply(now):
        d = runtime.driver
        key = f'{d.clutch.name}.engagement'
        changes = {key: d.engagement_at(now, runtime.values[key])}
        described = runtime.chain.description
        if described.element(d.clutch.name).engagement != changes[key]:
            runtime.chain.set_description(described.with_values(changes))
    runtime._apply_driver = apply
    return runtime


def test_a_runtime_s_cycles_with_a_held_and_a_moving_pedal_are_its_former_rule_s():
    """The node's cycles: the pedal held, ramped, held; the same bits as before."""
    d = description.load(PENDULUM)
    values = {'clutch.engagement': 0.0, 'gearbox.gear': 1, 'input_timeout': 1.0}
    ours, theirs = ChainRuntime(d, values), _former_rule(ChainRuntime(d, values))
    held = []
    for c, e in enumerate(engagements()):
        now = c * CYCLE * STEP
        rows = []
        for rt in (ours, theirs):
            rt.offer('engine/throttle', 0.3, now)
            rt.offer(CLUTCH, float(e), now)
            before = rt.chain.description
            rows.append(rt.advance(CYCLE, now).outputs)
            held.append(rt.chain.description is before)
        for name in ('speeds', 'torques', 'clutch_torque', 'clutch_state', 'slip_energy',
                     'swings', 'pendulum_torques'):
            assert np.array_equal(getattr(rows[0], name), getattr(rows[1], name)), (c, name)
    # The pedal held at 0 and at 1 kept the Description on both paths.
    assert sum(held) >= 2 * (IDLE + STUCK - 2)
    assert ours.chain.description.element('clutch').engagement == 1.0

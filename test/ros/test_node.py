"""The drivetrain_sim node through its real ROS 2 interface (rclpy over Fast DDS, loopback)."""

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter

from drivetrain_sim.core import parameters as P
from drivetrain_sim.core.inputs import THROTTLE, TORQUE
from drivetrain_sim.core.runtime import Runtime
from drivetrain_sim.files.config import load_parameter_file
from ros_harness import params_from_file, to_ns
from testkit import PAPER_CONFIG as CONFIG

PAPER = params_from_file(CONFIG)
PAPER_VALUES = load_parameter_file(CONFIG)
MS = 1_000_000


pytestmark = pytest.mark.usefixtures('ros')


def lockstep(*extra):
    """Paper parameters in lockstep with the probe's /clock, plus extra Parameters."""
    return PAPER + [Parameter('use_sim_time', value=True)] + list(extra)


def core_runtime(values=None):
    """Build the pure Runtime on the paper's parameters (what the node wraps)."""
    return Runtime(dict(PAPER_VALUES, **(values or {})))


def test_interface_names_types_stamps_and_descriptors(harness):
    """Relative names under the namespace, the documented types, sim-time stamps, units."""
    h = harness(lockstep())
    h.wait_connected()
    first = h.tick(5 * MS)
    for k in range(1, 6):
        h.tick((5 + k) * MS)
    topics = dict(h.probe.get_topic_names_and_types())
    ns = h.ns
    expected = {
        f'{ns}/drivetrain/joint_states': 'sensor_msgs/msg/JointState',
        f'{ns}/drivetrain/shaft_torque': 'std_msgs/msg/Float64',
        f'{ns}/drivetrain/absorber_torque': 'std_msgs/msg/Float64',
        f'{ns}/drivetrain/absorber_state': 'sensor_msgs/msg/JointState',
        f'{ns}/drivetrain/vehicle_speed': 'std_msgs/msg/Float64',
        f'{ns}/engine/torque': 'std_msgs/msg/Float64',
        f'{ns}/engine/throttle': 'std_msgs/msg/Float64',
        '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    }
    for name, type_name in expected.items():
        assert topics.get(name) == [type_name], name
    services = dict(h.probe.get_service_names_and_types())
    assert services[f'{ns}/drivetrain/reset'] == ['std_srvs/srv/Trigger']
    assert list(first.name) == ['engine', 'vehicle', 'absorber']
    assert to_ns(first.header.stamp) == 5 * MS
    h.wait_for(lambda: len(h.absorber_state) >= 6 and len(h.shaft) >= 6, 5.0, 'outputs')
    last, twist = h.joints[-1], h.absorber_state[-1]
    assert list(twist.name) == ['absorber_twist']
    assert twist.position[0] == pytest.approx(last.position[2] - last.position[0], abs=1e-12)
    assert twist.effort[0] == pytest.approx(last.effort[2], rel=1e-12)
    assert h.shaft[-1].data == pytest.approx(last.effort[1], rel=1e-12)
    # 196 rad/s through r = 0.34 m and i0 = 4.1: the paper's car at ~58 km/h.
    assert h.speed[-1].data == pytest.approx(last.velocity[1] * 0.34 / 4.1, rel=1e-12)
    stiffness = h.describe('absorber.stiffness')
    assert 'N·m/rad' in stiffness.description and 'Cn' in stiffness.description
    assert stiffness.floating_point_range[0].from_value == pytest.approx(1e-3)
    assert not stiffness.read_only
    assert h.describe('timing.step').read_only


def test_paper_mode_equals_the_core_exact_solution(harness):
    """Lockstep on the paper's case: shaft torque equals the core's to 1e-9 of its amplitude."""
    h = harness(lockstep())
    h.wait_connected()
    h.tick(0)
    got = [h.tick(k * MS) for k in range(1, 301)]
    core = core_runtime()
    expected = core.sim.run(300 * core.cycle_steps, every=core.cycle_steps)
    shaft = np.array([m.effort[1] for m in got])
    amplitude = np.max(np.abs(expected.shaft_torque - 200.0))
    assert amplitude > 50.0
    np.testing.assert_allclose(shaft, expected.shaft_torque, rtol=0, atol=1e-9 * amplitude)
    np.testing.assert_allclose([m.position[2] for m in got], expected.absorber_angle,
                               rtol=0, atol=1e-9)


def test_realtime_paper_run_delivers_its_messages_in_order_with_the_run_s_values(harness):
    """
    Realtime at 1 kHz: every sample received is on the 1-ms grid, in order, the run's value.

    Best effort may lose a sample on a loaded machine; what must hold is that
    each one received carries the stamp of its cycle and the value the exact
    solution has at that cycle (so a lost sample cannot shift the others).
    """
    h = harness(PAPER)
    h.wait_for(lambda: len(h.joints) >= 1500, 60.0, '1500 joint_states')
    received = h.joints[:1500]
    stamps = np.array([to_ns(m.header.stamp) for m in received])
    steps = np.diff(stamps)
    assert np.all(steps > 0) and np.all(steps % MS == 0), np.unique(steps)
    index = (stamps - stamps[0]) // MS
    values = np.array([m.effort[1] for m in received])
    core = core_runtime()
    reference = core.sim.run((1500 + int(index[-1]) + 1) * core.cycle_steps,
                             every=core.cycle_steps).shaft_torque
    # The first received samples fix where in the run the probe joined.
    k0 = int(np.argmin([np.max(np.abs(reference[k + index[:50]] - values[:50]))
                        for k in range(1500)]))
    np.testing.assert_allclose(values, reference[k0 + index], rtol=0, atol=1e-9 * 150.0)
    print(f'\n{int(index[-1]) + 1 - len(received)} of {int(index[-1]) + 1} samples lost')


def test_live_absorber_change_is_continuous_and_takes_effect(harness):
    """Cn, Jn changed at 100 ms: outputs equal the core changed at the same step."""
    h = harness(lockstep())
    h.wait_connected()
    h.tick(0)
    before = [h.tick(k * MS) for k in range(1, 101)]
    results = h.set_parameters(absorber__stiffness=260.0, absorber__inertia=0.0065)
    assert all(r.successful for r in results), [r.reason for r in results]
    after = [h.tick(k * MS) for k in range(101, 201)]
    core = core_runtime()
    n = core.cycle_steps
    ref_before = core.sim.run(100 * n, every=n)
    core.apply({'absorber.stiffness': 260.0, 'absorber.inertia': 0.0065})
    ref_after = core.sim.run(100 * n, every=n)
    got = np.array([m.effort[1] for m in before + after])
    ref = np.concatenate([ref_before.shaft_torque, ref_after.shaft_torque])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * 150.0)
    unchanged = core_runtime()
    old = unchanged.sim.run(200 * n, every=n).shaft_torque
    assert np.max(np.abs(old[100:] - got[100:])) > 5.0     # the change did act
    assert h.get_parameter('absorber.stiffness') == 260.0


@pytest.mark.parametrize('name, value, reason', [
    ('absorber.inertia', -1.0, 'it must be in [1e-06, 10000] kg·m²'),
    ('absorber.inertia', 0.0, 'it must be in [1e-06, 10000] kg·m²'),
    ('absorber.stiffness', 'stiff', "absorber.stiffness = 'stiff' is not allowed: it must be "
                                    'a number in ['),
    ('absorber.stiffness', 1e8, 'at most 2000 rad/s'),
    ('excitation.frequency', 2e4, 'at most 2000 rad/s'),
    ('load.model', 'ice', "'constant' or 'road'"),
    ('engine.full_load.shaft_speeds', [471.0, 356.0, 251.0, 168.0, 105.0, 63.0],
     'strictly increasing'),
    ('timing.step', 1e-3, 'timing.step cannot change while the node runs'),
])
def test_refused_parameter_leaves_everything_as_it_was(harness, name, value, reason):
    """A refused value: successful=False, a reason naming the bound, no effect on the motion."""
    h = harness(lockstep())
    h.wait_connected()
    h.tick(0)
    got = [h.tick(k * MS) for k in range(1, 21)]
    before = h.get_parameter(name)
    (result,) = h.set_parameters(**{name.replace('.', '__'): value})
    assert not result.successful
    assert reason in result.reason
    got += [h.tick(k * MS) for k in range(21, 41)]
    assert h.get_parameter(name) == before
    core = core_runtime()
    ref = core.sim.run(40 * core.cycle_steps, every=core.cycle_steps).shaft_torque
    np.testing.assert_allclose([m.effort[1] for m in got], ref, rtol=0, atol=1e-9 * 150.0)


def test_bad_inputs_are_refused_and_counted(harness):
    """NaN, ±inf, 1e300 torque and throttles of 7, −0.1, NaN: refused, state untouched."""
    h = harness(lockstep())
    h.wait_connected()
    h.tick(0)
    bad = [(TORQUE, math.nan), (TORQUE, math.inf), (TORQUE, -math.inf), (TORQUE, 1e300),
           (THROTTLE, 7.0), (THROTTLE, -0.1), (THROTTLE, math.nan)]
    for topic, value in bad:
        h.publish(topic, value)
    h.wait_for(lambda: (h.diagnostic('drivetrain_sim: inputs') or (0, '', {}))[2].get(
        'refused') == str(len(bad)), 5.0, 'refusals in /diagnostics')
    level, message, values = h.diagnostic('drivetrain_sim: inputs')
    assert values['received'] == '0' and values['source'] == 'parameter'
    assert 'must be' in values['last_refusal']
    got = [h.tick(k * MS) for k in range(1, 51)]
    assert all(np.all(np.isfinite(m.position)) and np.all(np.isfinite(m.effort)) for m in got)
    core = core_runtime()
    ref = core.sim.run(50 * core.cycle_steps, every=core.cycle_steps).shaft_torque
    np.testing.assert_allclose([m.effort[1] for m in got], ref, rtol=0, atol=1e-9 * 150.0)


def test_input_timeout_falls_back_to_zero_torque_and_recovers(harness):
    """A torque input older than input_timeout gives Mg = 0 and a stale WARN, until one returns."""
    h = harness(lockstep(Parameter('input_timeout', value=0.05),
                         Parameter('excitation.amplitude', value=0.0)))
    h.wait_connected()
    h.tick(0)
    h.publish(TORQUE, 120.0)
    h.wait_for(lambda: (h.diagnostic('drivetrain_sim: inputs') or (0, '', {}))[2].get(
        'received') == '1', 5.0, 'the input in /diagnostics')
    got = {k: h.tick(k * MS) for k in range(1, 81)}
    # effort[0] is the engine torque Te = Mg here (MB = 0); the input arrived at t = 0.
    assert all(got[k].effort[0] == 120.0 for k in range(1, 51))
    assert all(got[k].effort[0] == 0.0 for k in range(52, 81))
    h.wait_for(lambda: h.diagnostic('drivetrain_sim: inputs')[1].startswith('stale'), 5.0,
               'stale in /diagnostics')
    assert h.diagnostic('drivetrain_sim: inputs')[0] == 1    # WARN
    h.publish(TORQUE, 80.0)
    h.wait_for(lambda: h.diagnostic('drivetrain_sim: inputs')[2].get('received') == '2', 5.0,
               'the second input')
    assert h.tick(81 * MS).effort[0] == 80.0
    h.wait_for(lambda: h.diagnostic('drivetrain_sim: inputs')[0] == 0, 5.0, 'OK again')


def test_most_recent_fresh_input_wins_and_throttle_goes_through_the_map(harness):
    """Torque, then throttle: the throttle's Mg = 0.5·T_full(φ1'); then torque again wins."""
    h = harness(lockstep(Parameter('excitation.amplitude', value=0.0)))
    h.wait_connected()
    h.tick(0)
    h.publish(TORQUE, 30.0)
    h.wait_for(lambda: h.node.runtime.inputs.received == 1, 5.0, 'torque input')
    assert h.tick(1 * MS).effort[0] == 30.0
    h.publish(THROTTLE, 0.5)
    h.wait_for(lambda: h.node.runtime.inputs.received == 2, 5.0, 'throttle input')
    m = h.tick(2 * MS)
    # The map is read at every physics step (at its Gauss points); the published Te is the
    # map at the published speed, plus the excitation (1e-3 holds it).
    full = P.engine_map({}).full_load_torque(m.velocity[0])
    assert m.effort[0] == pytest.approx(0.5 * full, rel=1e-3)
    h.publish(TORQUE, 40.0)
    h.wait_for(lambda: h.node.runtime.inputs.received == 3, 5.0, 'second torque input')
    assert h.tick(3 * MS).effort[0] == 40.0


def test_reset_returns_to_the_initial_state(harness):
    """After drivetrain/reset the next output is the steady start advanced one period."""
    h = harness(lockstep())
    h.wait_connected()
    h.tick(0)
    for k in range(1, 51):
        h.tick(k * MS)
    response = h.reset()
    assert response.success and '196' in response.message
    m = h.tick(51 * MS)
    core = core_runtime()
    ref = core.sim.advance(core.cycle_steps)
    assert m.effort[1] == pytest.approx(float(ref.shaft_torque), abs=1e-9)
    assert m.velocity[0] == pytest.approx(float(ref.engine_speed), abs=1e-9)
    assert m.effort[1] != pytest.approx(h.joints[-2].effort[1], abs=1.0)
    assert h.get_parameter('absorber.stiffness') == 200.0


def drive(h, schedule, ticks):
    """Lockstep drive: throttle changes (tick -> value), each received before its tick."""
    out = []
    h.tick(0)
    for k in range(1, ticks + 1):
        if k in schedule:
            h.publish(THROTTLE, schedule[k])
            count = sum(1 for j in schedule if j <= k)
            h.wait_for(lambda: h.node.runtime.inputs.received == count, 5.0, 'throttle')
        m = h.tick(k * MS)
        out.append((to_ns(m.header.stamp), tuple(m.position), tuple(m.velocity),
                    tuple(m.effort)))
    return out


def test_lockstep_is_bit_identical_and_equals_the_pure_runtime(harness):
    """The same /clock and throttle sequence twice: identical outputs, and equal to Runtime."""
    schedule = {1: 0.2, 40: 0.6, 90: 1.0, 150: 0.3}
    runs = []
    for _ in range(2):
        h = harness([Parameter('use_sim_time', value=True)])   # the built-in road car
        h.wait_connected()
        runs.append(drive(h, schedule, 200))
        h.close()
    assert runs[0] == runs[1]
    rt = Runtime()
    rt.sim.set_state(rt.sim.y, time=0.0)
    replay = []
    for k in range(1, 201):
        if k in schedule:
            rt.offer(THROTTLE, schedule[k], (k - 1) * 1e-3)
        cycle = rt.advance(rt.steps_until(k * 1e-3), k * 1e-3)
        out = cycle.outputs
        replay.append((float(out.engine_angle), float(out.shaft_torque)))
    assert [(r[1][0], r[3][1]) for r in runs[0]] == replay


def test_fast_mode_publishes_clock_and_stops_at_its_duration(harness):
    """Fast mode: /clock = the stamps of the outputs, and the node stops at timing.duration."""
    from rosgraph_msgs.msg import Clock
    h = harness(PAPER + [Parameter('timing.mode', value='fast'),
                         Parameter('timing.duration', value=2.0)], start=False)
    clocks = []
    h.probe.create_subscription(Clock, '/clock', lambda m: clocks.append(to_ns(m.clock)), 10000)
    h.wait_for(lambda: h.node.pub_clock.get_subscription_count() > 0, 30.0, 'clock subscriber')
    h.node.start()
    h.wait_for(h.stop_event.is_set, 60.0, 'the node to stop at 2 s of simulated time')
    h.wait_for(lambda: clocks and clocks[-1] == 2000 * MS, 30.0, 'the last /clock')
    assert h.node.runtime.sim.time == pytest.approx(2.0, abs=1e-9)
    stamps = {to_ns(m.header.stamp) for m in h.joints}
    assert len(set(clocks) & stamps) > 0.9 * len(clocks)
    assert np.all(np.diff(clocks) == MS)

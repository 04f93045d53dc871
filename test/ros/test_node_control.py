"""
The test-rig interface of the node (pause, step, lockstep), through real rclpy over loopback DDS.

The input taken in the loop, pause/step/resume in the three modes, /clock's
jump and silence, SIGINT in a long catch-up and the real-time parameters'
fallback (subprocesses where a signal or a start matters).
"""

import itertools
import os
import signal
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from drivetrain_sim.ros.node import FAST_SWITCH_INTERVAL
from ros_harness import node_process, params_from_file, to_ns
from testkit import communicate, PAPER_CONFIG as CONFIG

PAPER = params_from_file(CONFIG)
MS = 1_000_000
_names = itertools.count()

pytestmark = pytest.mark.usefixtures('ros')


def call(h, service):
    """Call the node's drivetrain/SERVICE (std_srvs/Trigger); return the response."""
    return h._call(Trigger, f'{h.ns}/drivetrain/{service}', Trigger.Request(), timeout=20.0)


def no_excitation(*extra):
    """Paper parameters with MB = 0: the engine effort is exactly the mean torque Mg."""
    return PAPER + [Parameter('excitation.amplitude', value=0.0)] + list(extra)


def clock(t_ns):
    """Return a /clock message of t_ns."""
    return Clock(clock=Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000))


def test_an_input_sent_just_before_a_tick_is_in_that_ticks_output(harness):
    """Lockstep: each torque published right before its /clock shows in that tick's effort."""
    h = harness(no_excitation(Parameter('use_sim_time', value=True)))
    h.wait_connected()
    h.tick(MS)
    values = [150.0, 250.0, -40.0, 333.25, 0.0, 1234.5, 7.0, 99.0]
    for k, value in enumerate(values):
        h.publish('engine/torque', value)
        out = h.tick((k + 2) * MS)
        # engine effort = Mg + MB cos(phase) with MB = 0: the input's value, bit for bit.
        assert out.effort[0] == value


def joints_after(h, count):
    """Return the joint_states received from index `count` on."""
    return list(h.joints)[count:]


def step(h, cycles):
    """Set simulation.step_cycles and call drivetrain/step; return the response."""
    (result,) = h.set_parameters(simulation__step_cycles=float(cycles))
    assert result.successful
    return call(h, 'step')


@pytest.mark.parametrize('mode', ['realtime', 'fast', 'external'])
def test_pause_step_resume(harness, mode):
    """
    Started paused: only /diagnostics (saying paused); steps of N publish N; resume goes on.

    Inputs are taken while paused (the latest wins: the stepped cycles carry
    the last torque sent). In lockstep /clock wins: a step never runs ahead of
    the latest /clock. In real time resume restarts the schedule: no burst of
    the paused time's cycles.
    """
    extra = [Parameter('simulation.start_paused', value=True)]
    extra.append(Parameter('use_sim_time', value=True) if mode == 'external' else
                 Parameter('timing.mode', value=mode))
    h = harness(no_excitation(*extra))
    h.wait_connected()
    if mode == 'external':
        h.clock_pub.publish(clock(5 * MS))      # the start, then held: paused
        h.clock_pub.publish(clock(10 * MS))     # one publisher, reliable: taken in order
        h.wait_for(lambda: getattr(h.node, '_clock_now', None) == 0.01, 10.0,
                   'the node holding /clock at 10 ms')
    time.sleep(0.3)
    h.wait_for(lambda: h.diagnostic('drivetrain_sim: control') is not None, 5.0,
               'a /diagnostics report')
    assert h.joints == [] and h.clocks == []
    level, message, values = h.diagnostic('drivetrain_sim: control')
    assert values['state'] == 'paused' and message.startswith('paused')
    assert call(h, 'get_state').message.startswith('paused')
    assert 'step' in call(h, 'get_features').message
    for k, value in enumerate((150.0, 250.0), start=1):   # taken while paused, latest wins
        h.publish('engine/torque', value)
        h.wait_inputs(k)

    reply = step(h, 3)
    assert reply.success, reply.message
    h.wait_for(lambda: len(h.joints) >= 3, 5.0, 'the stepped outputs')
    time.sleep(0.2)
    stepped = list(h.joints)
    assert len(stepped) == 3
    stamps = np.array([to_ns(m.header.stamp) for m in stepped])
    assert np.all(np.diff(stamps) == MS)
    assert all(m.effort[0] == 250.0 for m in stepped)

    if mode == 'external':
        # The first /clock started the run at 5 ms; stepped to 8 ms. /clock is at 10 ms:
        # 10 more would pass it, so only 2 run.
        assert stamps[-1] == 8 * MS
        reply = step(h, 10)
        assert not reply.success and 'stepped 2 of 10' in reply.message
        h.wait_for(lambda: len(h.joints) >= 5, 5.0, 'two more')
        assert to_ns(h.joints[-1].header.stamp) == 10 * MS
    assert call(h, 'pause').success                 # already paused: says so
    resumed_at = time.monotonic()
    before = len(h.joints)
    assert call(h, 'resume').success
    if mode == 'external':
        out = h.tick(11 * MS)
        assert out.effort[0] == 250.0
    else:
        h.wait_for(lambda: len(h.joints) > before + 50, 10.0, 'outputs after resume')
        after = joints_after(h, before)
        stamps = np.array([to_ns(m.header.stamp) for m in after])
        # The run goes on from where it stood: the next cycle, 1 ms on.
        assert stamps[0] == to_ns(h.joints[before - 1].header.stamp) + MS
        assert np.all(np.diff(stamps) == MS)
    if mode == 'realtime':
        # No catch-up: what arrived within the first 0.2 s of wall time after resume
        # is at most that time's cycles (a burst would bring the paused ~0.6 s at once).
        time.sleep(0.2)
        arrived = len(h.joints) - before
        wall = time.monotonic() - resumed_at
        assert arrived <= wall * 1000 + 50, (arrived, wall)
    assert call(h, 'get_state').message.startswith('playing')
    assert not step(h, 1).success                   # only while paused


def test_clock_jump_is_held_counted_and_silence_is_reported(harness):
    """A /clock 1e5 s ahead: one output there with the state held; a silent /clock WARNs."""
    h = harness(PAPER + [Parameter('use_sim_time', value=True),
                         Parameter('timing.clock_timeout', value=0.2)])
    h.wait_connected()
    for k in range(1, 200):
        before = h.tick(k * MS)
    far = 100_000 * 1_000_000_000
    seen = len(h.diagnostics)
    jumped = h.tick(far, timeout=5.0)
    # State held, time moved: the same angles and speeds, stamped at the far time.
    assert list(jumped.position) == list(before.position)
    assert list(jumped.velocity) == list(before.velocity)
    # Published at once on the jump (before the 1-s timer would).
    h.wait_for(lambda: len(h.diagnostics) > seen, 0.8, 'the jump report')
    _, message, values = h.diagnostic('drivetrain_sim: control')
    assert values['clock_jumps'] == '1' and 'jumped 1' in message
    # ... and from there it integrates step by step again.
    nxt = h.tick(far + MS)
    assert list(nxt.position) != list(jumped.position)
    # Silent for longer than timing.clock_timeout: the next report says so.
    h.wait_for(lambda: (h.diagnostic('drivetrain_sim: control') or (0, '', {}))[2]
               .get('clock_silences') == '1', 3.0, 'the silence report')
    level, message, _ = h.diagnostic('drivetrain_sim: control')
    assert level == 1 and '/clock silent' in message
    # Back, then silent again: counted as a second silence (0.2 s is short).
    h.tick(far + 2 * MS)
    h.wait_for(lambda: h.diagnostic('drivetrain_sim: control')[2]['clock_silences'] == '2',
               3.0, 'a second silence after /clock came back')


def test_sigint_in_a_long_catch_up_stops_the_node_at_once():
    """max_catch_up 1e7 s and a /clock 1e5 s on: SIGINT ends it cleanly (printed: how soon)."""
    ns = f'/control_test_{os.getpid()}_{next(_names)}'
    proc = node_process(ns, 'use_sim_time:=true', 'timing.max_catch_up:=10000000.0')
    probe = rclpy.create_node('catch_up_probe', namespace=ns)
    try:
        pub = probe.create_publisher(Clock, '/clock', 10)
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() > 0, 'the node never subscribed /clock'
        # The start at 1 ms taken (its output came; /clock is best effort: sent again until
        # then), so the next /clock is a catch-up, not a start.
        started = []
        probe.create_subscription(JointState, 'drivetrain/joint_states', started.append,
                                  QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 30.0
        while not started and time.monotonic() < deadline:
            pub.publish(clock(MS))
            rclpy.spin_once(probe, timeout_sec=0.1)
        assert started and to_ns(started[0].header.stamp) == MS, 'no output of the start'
        pub.publish(clock(100_000 * 1_000_000_000))   # 2e8 steps: tens of minutes
        time.sleep(1.0)
        assert proc.poll() is None
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=5.0)
        took = time.monotonic() - sent
    finally:
        probe.destroy_node()
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    print(f'\nSIGINT in a 1e5-s catch-up: the process ended {took:.3f} s after it')
    assert proc.returncode == 0, err
    assert 'jumped' not in err and 'Traceback' not in err + out


def test_realtime_settings_fall_back_with_one_warning_each():
    """Each refused real-time setting gives one WARN; the run goes on; bad CPUs exit 2."""
    ns = f'/control_test_{os.getpid()}_{next(_names)}'
    # Is SCHED_FIFO allowed here? Asked independently, on a thread of this process.
    fifo = []

    def try_fifo():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            fifo.append(True)
        except OSError:
            fifo.append(False)
    thread = threading.Thread(target=try_fifo)
    thread.start()
    thread.join()
    cpu = max(os.sched_getaffinity(0)) + 64       # a CPU this machine does not have
    proc = node_process(ns, 'realtime.priority:=10.0', f'realtime.cpu_affinity:={cpu}',
                        'realtime.switch_interval:=0.001', 'timing.duration:=0.3')
    out, err = communicate(proc, timeout=30)
    assert proc.returncode == 0, err
    warnings = [line for line in err.splitlines() if '[WARN]' in line]
    priority = [line for line in warnings if 'realtime.priority' in line]
    assert len(priority) == (0 if fifo[0] else 1), err
    assert len([line for line in warnings if 'realtime.cpu_affinity' in line]) == 1, err
    assert 'thread switch interval 1 ms' in err
    assert 'timing.duration 0.3 s reached' in err
    proc = node_process(ns, 'realtime.cpu_affinity:=one')
    out, err = communicate(proc, timeout=30)
    assert proc.returncode == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'realtime.cpu_affinity' in lines[0], err


@pytest.mark.parametrize('asked', [0.0, 0.002])
def test_fast_mode_runs_at_a_short_switch_interval_and_gives_it_back(harness, asked):
    """
    Fast mode: 0.1 ms thread switches while the loop runs, unless one is asked; then back.

    At Python's 5 ms the flat-out loop kept the GIL from the executor thread and a
    service call waited up to seconds (bench_node part 5 measures the calls). The
    setting is process-wide, so the loop gives the host process its own back.
    """
    before = sys.getswitchinterval()
    h = harness(no_excitation(Parameter('timing.mode', value='fast'),
                              Parameter('timing.duration', value=20.0),
                              Parameter('realtime.switch_interval', value=asked)))
    h.wait_for(lambda: h.node._published > 0, 10.0, 'a first batch')
    during = sys.getswitchinterval()
    h.node._thread.join(30.0)
    assert not h.node._thread.is_alive()
    assert during == pytest.approx(asked or FAST_SWITCH_INTERVAL)
    assert sys.getswitchinterval() == before

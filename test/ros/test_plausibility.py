"""
Physical plausibility in /diagnostics, and the idle governor, through a real node over DDS.

References are independent of the node: the rigid-body coast-down under a
constant load, ω(t) = ω0 − Mc·t/(J1 + J2 + Jn), and the idle governor's
equilibrium g(ω)·T_full(ω) = T_road(ω) (docs/model.md) solved here with
scipy from the equations typed again.
"""

import math
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from scipy.optimize import brentq

from drivetrain_sim.core import parameters as P
from drivetrain_sim.core.runtime import Runtime

S = 1_000_000_000
pytestmark = pytest.mark.usefixtures('ros')


@pytest.fixture
def harness(harness):
    """Harnesses of nodes in lockstep (use_sim_time), in fresh namespaces."""
    return lambda overrides: harness([Parameter('use_sim_time', value=True)] + overrides)


def plausibility_reports(h):
    """Every plausibility status of h's node so far: [(level, message, values)]."""
    name = h.node.get_fully_qualified_name().lstrip('/') + ': plausibility'
    out = []
    for array in list(h.diagnostics):
        for status in array.status:
            if status.name == name:
                level = status.level[0] if isinstance(status.level, bytes) else status.level
                out.append((level, status.message, {kv.key: kv.value for kv in status.values}))
    return out


def settle(h):
    """Wait for two more reports; return the newest one that covers outputs."""
    count = len(plausibility_reports(h))
    h.wait_for(lambda: len(plausibility_reports(h)) >= count + 2, 5.0, 'two reports')
    return [r for r in plausibility_reports(h) if r[2]['samples'] != '0'][-1]


def test_stall_then_backwards_engine_and_vehicle_warn(harness):
    """No drive against a constant 200 N·m: OK, then a stall WARN, then backwards WARNs."""
    values = P.defaults()
    inertia = values['engine.inertia'] + values['vehicle.inertia'] + values['absorber.inertia']
    load, w0 = 200.0, 196.0
    h = harness([Parameter('load.model', value='constant'),
                 Parameter('load.torque', value=load),
                 Parameter('initial.speed', value=w0),
                 Parameter('excitation.amplitude', value=0.0)])
    h.wait_connected()
    h.tick(0)

    def coast(t):
        return w0 - load * t / inertia

    stall_at = (w0 - values['engine.stall_speed']) * inertia / load
    backwards_at = w0 * inertia / load
    phases = ((0.7 * stall_at, 'plausible'),
              (0.5 * (stall_at + backwards_at), 'below the stall speed'),
              (1.2 * backwards_at, 'turned backwards'))
    tick = 0.0
    for end, expected in phases:
        while tick < end:
            tick = min(end, tick + 0.5)
            m = h.tick(round(tick * S))
        # The shaft carries J2 (most of the inertia): the rigid coast-down within 0.1 %.
        assert m.velocity[1] == pytest.approx(coast(tick), abs=1e-3 * w0)
        level, message, _ = settle(h)
        assert expected in message, (tick, message)
        assert level == (0 if expected == 'plausible' else 1)
    assert 'vehicle moving backwards' in message and 'constant load 200' in message
    earlier = [r[1] for r in plausibility_reports(h)]
    assert not any('backwards' in text for text in earlier[:len(earlier) // 3])


def full_load(w):
    """T_full of the default table (np.interp over rad/s, held beyond the ends)."""
    values = P.defaults()
    return float(np.interp(abs(w), values['engine.full_load.shaft_speeds'],
                           values['engine.full_load.torques']))


def road(w):
    """Return the rolling + aero resistance of the default car at shaft speed w, N·m."""
    v = P.defaults()
    r, i0 = v['load.wheel_radius'], v['load.final_drive_ratio']
    speed = w * r / i0
    force = v['load.vehicle_mass'] * 9.80665 * v['load.rolling_resistance'] * \
        math.tanh(speed / 0.5) + 0.5 * v['load.air_density'] * v['load.drag_area'] * speed ** 2
    return force * r / i0


def test_idle_governor_idles_at_its_equilibrium_with_a_pedal_of_zero(harness):
    """engine.idle_speed 80: throttle 0 (then stale) settles where g·T_full = T_road."""
    idle = 80.0

    def excess(w):
        g = min(1.0, max(0.0, (idle - w) / (0.1 * idle)))
        return g * full_load(w) - road(w)

    reference = brentq(excess, 0.9 * idle, idle)
    h = harness([Parameter('engine.idle_speed', value=idle),
                 Parameter('excitation.amplitude', value=0.0)])
    h.wait_connected()
    h.tick(0)
    h.publish('engine/throttle', 0.0)
    h.wait_for(lambda: h.node.runtime.inputs.received == 1, 5.0, 'the throttle')
    for k in range(1, 41):
        m = h.tick(k * S // 2)
    assert m.velocity[0] == pytest.approx(reference, abs=0.02)
    assert h.node.runtime.inputs.stale       # the pedal of 0 timed out: still idling
    level, message, values = settle(h)
    assert level == 0 and message == 'plausible'
    # Without the governor the same pedal coasts down (the core the node wraps).
    free = Runtime({'excitation.amplitude': 0.0})
    free.offer('engine/throttle', 0.0, 0.0)
    assert free.advance(40 * free.steps_until(0.5), 0.0).outputs.engine_speed < 0.6 * reference


def test_offline_simulate_idles_at_the_same_equilibrium(tmp_path):
    """`drivetrain-sim simulate` of a pedal-0 scenario with the governor: the same speed."""
    idle = 80.0

    def excess(w):
        g = min(1.0, max(0.0, (idle - w) / (0.1 * idle)))
        return g * full_load(w) - road(w)

    reference = brentq(excess, 0.9 * idle, idle)
    scenario = tmp_path / 'idle.yaml'
    scenario.write_text('duration: 20.0\ninterpolation: step\nparameters:\n'
                        '  excitation:\n    amplitude: 0.0\n'
                        'points:\n  - {time: 0.0, throttle: 0.0}\n', encoding='utf-8')
    out = tmp_path / 'idle.mcap'
    done = subprocess.run([str(Path(sys.executable).parent / 'drivetrain-sim'), 'simulate',
                           str(scenario), '--set', f'engine.idle_speed={idle}',
                           '--out', str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    last = None
    with AnyReader([out]) as reader:
        for connection, log_time, raw in reader.messages():
            if connection.topic.endswith('drivetrain/joint_states'):
                if last is None or log_time > last[0]:
                    last = (log_time, reader.deserialize(raw, connection.msgtype))
    assert last[1].velocity[0] == pytest.approx(reference, abs=0.02)

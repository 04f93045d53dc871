"""
`drivetrain-sim demo` (what `make run` runs): a throttle run-up through the resonance.

Two drivetrain_node processes on their built-in default (the paper's car,
engine order 2, road load), one with the absorber and one without, in the
namespaces /with_absorber and /without_absorber, run in real time for the
chosen simulated duration and stop by themselves. A driver node in this
process feeds both the same throttle ramp and a monitor records their
joint_states; at the end it prints the peak shaft torque and dynamic factor
of each, and the vehicle speed at the resonance, measured and predicted.
"""

import os
import shutil
import subprocess
import sys
import threading
import time

from . import parameters as P
from .analysis import undamped_modes
from .drive_metrics import summarize

CASES = (('with_absorber', True), ('without_absorber', False))


def throttle_at(t, duration, start=0.3, end=0.8):
    """Pedal position of the ramp at t seconds into the run."""
    return start + (end - start) * min(max(t / duration, 0.0), 1.0)


def node_command():
    """Return the drivetrain_node beside this Python, else `python -m drivetrain_sim.node`."""
    exe = shutil.which('drivetrain_node', path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, '-m', 'drivetrain_sim.node']


def predicted_resonances(order):
    """Vehicle speeds, km/h, at which engine order `order` meets each natural frequency."""
    values = P.defaults()
    road = P.road_load(values)
    out = {}
    for name, enabled in CASES:
        params = P.drivetrain(dict(values, **{'absorber.enabled': enabled}))
        frequencies = undamped_modes(params).elastic_frequencies
        out[name] = [float(road.vehicle_speed(w / order) * 3.6) for w in frequencies]
    return out


def run(duration=20.0, extra_args=()):
    """Run the demo; return {case: DriveSummary} and print the report."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from .ros_messages import OUTPUT_QOS

    procs = {}
    for name, enabled in CASES:
        procs[name] = subprocess.Popen(
            node_command() + ['--ros-args', '-r', f'__ns:=/{name}',
                              '-p', f'absorber.enabled:={str(enabled).lower()}',
                              '-p', f'timing.duration:={float(duration)}', *extra_args])
    rclpy.init()
    node = rclpy.create_node('demo_driver')
    samples = {name: [] for name, _ in CASES}
    pubs = {}
    for name, _ in CASES:
        pubs[name] = node.create_publisher(Float64, f'/{name}/engine/throttle', 10)
        node.create_subscription(
            JointState, f'/{name}/drivetrain/joint_states',
            lambda m, store=samples[name]: store.append(
                (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.effort[1],
                 m.velocity[1])), OUTPUT_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    start = time.monotonic()
    print(f'run-up: throttle {throttle_at(0, 1):.1f} -> {throttle_at(1, 1):.1f} over '
          f'{duration:g} s of real time, with and without the absorber ...', flush=True)
    try:
        while any(p.poll() is None for p in procs.values()):
            pedal = throttle_at(time.monotonic() - start, duration)
            for pub in pubs.values():
                pub.publish(Float64(data=pedal))
            time.sleep(0.02)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
            p.wait(timeout=20)
        executor.shutdown()
        spinner.join()
        node.destroy_node()
        rclpy.try_shutdown()
    return report(samples, procs, duration)


def report(samples, procs, duration):
    """Summarize and print each case; return {case: DriveSummary}."""
    road = P.road_load(P.defaults())
    order = P.defaults()['excitation.order']
    predicted = predicted_resonances(order)
    summaries = {}
    print()
    print(f'{"":18s} {"samples":>8s} {"peak M N*m":>11s} {"K (M/mean)":>11s} '
          f'{"max |M-mean|":>13s} {"at km/h":>8s}  predicted resonances, km/h')
    for name, _ in CASES:
        rows = samples[name]
        if len(rows) < 2:
            print(f'{name:18s} no samples received (exit code {procs[name].returncode})')
            continue
        t, torque, shaft_speed = (list(c) for c in zip(*rows))
        s = summarize(t, torque, [road.vehicle_speed(w) for w in shaft_speed])
        summaries[name] = s
        print(f'{name:18s} {len(rows):8d} {s.shaft_torque_max:11.1f} {s.dynamic_factor:11.3f} '
              f'{s.fluctuation_max:13.1f} {s.speed_at_fluctuation_max:8.1f}  '
              + ', '.join(f'{v:.1f}' for v in predicted[name]))
    print(f'\n(order {order:g} excitation; K is the peak over the moving mean of M; '
          f'{duration:g} s each, node exit codes '
          + ', '.join(f'{n}={p.returncode}' for n, p in procs.items()) + ')')
    return summaries

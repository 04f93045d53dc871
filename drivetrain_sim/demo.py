"""
`drivetrain-sim demo` (what `make run` runs): a throttle run-up through the resonance.

Two drivetrain_node processes on their built-in default (the paper's car,
engine order 2, road load), one with the absorber and one without, in the
namespaces /with_absorber and /without_absorber, run in real time for the
chosen simulated duration, record themselves to MCAP (runs/ by default) and
stop by themselves. A driver node in this
process feeds both the same throttle ramp (by its own clock, from when it
starts); at the end it reads both recordings and prints the peak shaft
torque and dynamic factor of each, and the vehicle speed at the resonance,
measured and predicted.
"""

import os
import shutil
import subprocess
import sys
import time

from . import parameters as P
from .analysis import undamped_modes
from .drive_metrics import summarize
from .view import view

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


def recording_paths(directory):
    """Return {case: directory/runup-CASE-YYYYmmdd-HHMMSS.mcap}, the directory created."""
    os.makedirs(directory, exist_ok=True)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    return {name: os.path.abspath(os.path.join(directory, f'runup-{name}-{stamp}.mcap'))
            for name, _ in CASES}


def run(duration=20.0, directory='runs', extra_args=()):
    """Run the demo, recording each node into `directory`; print and return the summaries."""
    import rclpy
    from std_msgs.msg import Float64

    paths = recording_paths(directory)
    procs = {}
    for name, enabled in CASES:
        procs[name] = subprocess.Popen(
            node_command() + ['--ros-args', '-r', f'__ns:=/{name}',
                              '-p', f'absorber.enabled:={str(enabled).lower()}',
                              '-p', f'timing.duration:={float(duration)}',
                              '-p', 'recording.enabled:=true',
                              '-p', f'recording.path:={paths[name]}', *extra_args])
    rclpy.init()
    node = rclpy.create_node('demo_driver')
    pubs = {name: node.create_publisher(Float64, f'/{name}/engine/throttle', 10)
            for name, _ in CASES}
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
        node.destroy_node()
        rclpy.try_shutdown()
    summaries = report(paths, procs, duration)
    print('\nrecordings (MCAP, as rosbag2 writes them) and their rerun views (.rrd):')
    for name, path in paths.items():
        if not os.path.exists(path):
            print(f'  {name:18s} {path} MISSING')
            continue
        rrd = os.path.splitext(path)[0] + '.rrd'
        try:
            view(path, save=rrd)
        except (OSError, ValueError) as error:
            rrd = f'(no .rrd: {error})'
        print(f'  {name:18s} {path}\n  {"":18s} {rrd}')
    print('open: `rerun FILE.rrd` (or `rerun FILE.mcap`), Foxglove or `ros2 bag info FILE.mcap`'
          ';\nwith a display `drivetrain-sim view FILE.mcap` opens the viewer; another absorber '
          'on the same drive:\n  drivetrain-sim simulate FILE.mcap --set absorber.inertia=0.006')
    return summaries


def report(paths, procs, duration):
    """Summarize each case from its recording and print it; return {case: DriveSummary}."""
    from .mcap_input import read_run
    road = P.road_load(P.defaults())
    order = P.defaults()['excitation.order']
    predicted = predicted_resonances(order)
    summaries = {}
    print()
    print(f'{"":18s} {"samples":>8s} {"peak M N*m":>11s} {"K (M/mean)":>11s} '
          f'{"max |M-mean|":>13s} {"at km/h":>8s}  predicted resonances, km/h')
    for name, _ in CASES:
        try:
            run = read_run(paths[name])
        except (OSError, ValueError) as error:
            print(f'{name:18s} no recording ({error}; exit code {procs[name].returncode})')
            continue
        s = summarize(run.shaft_torque.time, run.shaft_torque.value,
                      road.vehicle_speed(run.vehicle_speed.value))
        summaries[name] = s
        print(f'{name:18s} {len(run.shaft_torque):8d} {s.shaft_torque_max:11.1f} '
              f'{s.dynamic_factor:11.3f} {s.fluctuation_max:13.1f} '
              f'{s.speed_at_fluctuation_max:8.1f}  '
              + ', '.join(f'{v:.1f}' for v in predicted[name]))
    print(f'\n(order {order:g} excitation; K is the peak over the moving mean of M; '
          f'{duration:g} s each, node exit codes '
          + ', '.join(f'{n}={p.returncode}' for n, p in procs.items()) + ')')
    return summaries

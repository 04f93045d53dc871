"""
Render the README's pictures of the rerun views, headless: Xvfb + the rerun viewer.

Usage (needs Xvfb, xdotool and a Vulkan driver, e.g. Debian's xvfb, xdotool and
mesa-vulkan-drivers for lavapipe; takes about a minute)::

    .venv/bin/python docs/images/make_images.py [--keep DIR]

It runs ``drivetrain-sim simulate config/scenario_runup_paper.yaml`` (the built-in
car, throttle 0.3 -> 0.8 over 20 s, through the shaft resonance), then:

- view_runup.png: ``drivetrain-sim view``'s conversion of that MCAP
  (view.view, panels collapsed): every series, the envelope, the dynamic
  factor and the order map;
- live_resonance.png: the same run fed sample by sample to a LiveLogger
  (save mode) up to the largest fluctuation, as a live viewer shows it
  there (10-s window, following the newest data): the schematic with the
  absorber swinging against the flywheel;
- orders.png: the order map and the Campbell diagram side by side, with the
  envelope and the dynamic factor, from the same .rrd as view_runup.png.

- launch_view.png: ``drivetrain-sim simulate config/scenario_runup.yaml`` (the
  shipped run-up, a launch from standstill of the launch car with its spring
  absorber, what ``make run`` drives live) in ``drivetrain-sim view``'s view of
  a described drivetrain: every inertia's speed and spring's torque by name,
  the machine picture, the order views and the summary.

``--only paper`` or ``--only launch`` renders one part alone.

Each .rrd is opened by the rerun viewer (the rerun-cli binary, on a private
Xvfb display and a loopback port) with --screenshot-to, then scaled down.
"""

import argparse
import contextlib
import os
from pathlib import Path
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from drivetrain_sim.viz import view  # noqa: E402
from drivetrain_sim.viz import live as viz  # noqa: E402

HERE = Path(__file__).resolve().parent
WIDTH = 1600


def free_port():
    """Return a free loopback port."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def rerun_binary():
    """Return the rerun-cli viewer binary (not the Python wrapper: it is killed by pid)."""
    import rerun_cli
    return str(Path(rerun_cli.__file__).with_name('rerun'))


@contextlib.contextmanager
def xvfb(display):
    """Run a virtual X display (4K, no TCP) for the block; stop it after, however it ends."""
    server = subprocess.Popen(['Xvfb', display, '-screen', '0', '3840x2400x24', '-nolisten',
                               'tcp'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        yield
    finally:
        server.terminate()
        server.wait(10)


def screenshot(rrd, png, display, size='1800x1100', blueprint_file=None):
    """Open `rrd` in the viewer on `display`, save a screenshot to `png`, scale it down."""
    env = {**os.environ, 'DISPLAY': display, 'RERUN_ANALYTICS': 'off',
           'RUST_LOG': 'error'}  # no warning toasts (software rasterizer, container)
    runtime = tempfile.mkdtemp(prefix='xdg-')
    env['XDG_RUNTIME_DIR'] = runtime
    raw = Path(str(png) + '.raw.png')
    # The pointer to the far corner of the (larger) screen, off the window: no hover.
    subprocess.run(['xdotool', 'mousemove', '3800', '2350'], env=env, timeout=10,
                   check=False)
    args = [rerun_binary(), str(rrd)] + ([str(blueprint_file)] if blueprint_file else []) + [
        '--screenshot-to', str(raw), '--window-size', size, '--renderer', 'vulkan',
        '--bind', '127.0.0.1', '--port', str(free_port()), '--hide-welcome-screen']
    subprocess.run(args, env=env, timeout=180, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=True)
    shutil.rmtree(runtime, ignore_errors=True)
    from PIL import Image
    image = Image.open(raw)
    height = round(image.height * WIDTH / image.width)
    image.convert('RGB').resize((WIDTH, height), Image.LANCZOS).save(png, optimize=True)
    raw.unlink()
    print(f'wrote {png} ({WIDTH}x{height})')


def live_rrd(run, until, path):
    """Feed the run's series to a LiveLogger (save) up to `until` s, as the node would."""
    logger = viz.LiveLogger('save', path=str(path))
    t = run.engine_angle.time
    keep = t <= until
    keys = ['engine_angle', 'vehicle_angle', 'absorber_angle', 'engine_speed', 'vehicle_speed',
            'absorber_speed', 'engine_torque', 'shaft_torque', 'absorber_torque',
            'vehicle_speed_mps', 'throttle']
    columns = {k: np.interp(t, getattr(run, k).time, getattr(run, k).value) for k in keys}
    for k in np.flatnonzero(keep):
        logger.add(float(t[k]), {key: columns[key][k] for key in keys})
        if k % 500 == 499:
            time.sleep(0.01)
    print('live logger:', logger.close())


def orders_blueprint(path):
    """Write a blueprint (.rbl) with the order map and Campbell diagram side by side."""
    import rerun.blueprint as rrb
    bp = rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin='/' + viz.ORDER_MAP,
                                  name='order map: |FFT M| over order and engine speed'),
                rrb.Spatial2DView(origin='/' + viz.CAMPBELL,
                                  name='Campbell: |FFT M| over frequency and engine speed')),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin='/', name='shaft torque and its envelope, N·m',
                                   contents=['+ /torque/shaft', '+ /envelope/**']),
                rrb.TimeSeriesView(origin='/', name='dynamic factor M / M̄',
                                   contents=['+ /dynamic_factor/**'])),
            row_shares=[1.6, 1.0]),
        collapse_panels=True)
    bp.save(viz.APPLICATION_ID, str(path))


def launch_image(work, display):
    """Write launch_view.png: the shipped run-up (the launch), as `view` shows a chain."""
    mcap = work / 'launch.mcap'
    subprocess.run([str(Path(sys.executable).with_name('drivetrain-sim')), 'simulate',
                    str(ROOT / 'config' / 'scenario_runup.yaml'), '--out', str(mcap),
                    '--no-progress', '--force'], check=True, timeout=300, cwd=ROOT)
    rrd = work / 'launch.rrd'
    print(view.view(mcap, save=rrd).message)
    # view's own layout, its side and time panels collapsed, the time at the end.
    import rerun.blueprint as rrb
    from drivetrain_sim.files.chain_recording import read_chain
    from drivetrain_sim.viz import chain_view
    layout = chain_view.blueprint(read_chain(mcap)).root_container
    rbl = work / 'launch.rbl'
    rrb.Blueprint(layout, rrb.TimePanel(timeline=viz.SIM_TIME, play_state='following',
                                        state='collapsed'),
                  collapse_panels=True).save(viz.APPLICATION_ID, str(rbl))
    screenshot(rrd, HERE / 'launch_view.png', display, blueprint_file=rbl)


def main(argv=None):
    """Simulate, convert, screenshot."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--keep', help='keep the MCAP and .rrd files in this directory')
    parser.add_argument('--only', choices=('paper', 'launch'),
                        help='render only the paper run-up\'s pictures or the launch\'s')
    args = parser.parse_args(argv)
    work = Path(args.keep or tempfile.mkdtemp(prefix='drivetrain-images-'))
    work.mkdir(parents=True, exist_ok=True)
    if args.only == 'launch':
        with xvfb(':91'):
            launch_image(work, ':91')
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
        return
    mcap = work / 'runup.mcap'
    subprocess.run([str(Path(sys.executable).with_name('drivetrain-sim')), 'simulate',
                    str(ROOT / 'config' / 'scenario_runup_paper.yaml'), '--out', str(mcap),
                    '--no-progress'], check=True, timeout=300)
    with xvfb(':91'):
        full = work / 'runup.rrd'
        result = view.view(mcap, save=full, collapse_panels=True)
        print(result.message)
        following = work / 'view.rbl'
        viz.blueprint(derived=True, collapse_panels=True, play_state='following').save(
            viz.APPLICATION_ID, str(following))
        screenshot(full, HERE / 'view_runup.png', ':91', blueprint_file=following)
        drive = result.computed['drive']
        live = work / 'live.rrd'
        live_rrd(result.run, drive.time_at_fluctuation_max + 0.15, live)
        live_blueprint = work / 'live.rbl'
        viz.blueprint(window=10.0, collapse_panels=True, play_state='following').save(
            viz.APPLICATION_ID, str(live_blueprint))
        screenshot(live, HERE / 'live_resonance.png', ':91', blueprint_file=live_blueprint)
        rbl = work / 'orders.rbl'
        orders_blueprint(rbl)
        screenshot(full, HERE / 'orders.png', ':91', size='1600x1000', blueprint_file=rbl)
        if args.only is None:
            launch_image(work, ':91')
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
    main()

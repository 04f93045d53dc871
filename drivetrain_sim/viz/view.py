"""
``drivetrain-sim view FILE.mcap [--save OUT.rrd]``: a recorded run in rerun.

The recording's series go to the entity paths of viz/live.py under the
same blueprint as a live run, plus what only a whole run shows:

- envelope/max, envelope/min, envelope/mean: moving max, min and mean M̄ of
  the shaft torque over drive_metrics.WINDOW (N·m);
- dynamic_factor/instant (M/M̄) and dynamic_factor/peak (moving max M / M̄),
  where M̄ carries load (drive_metrics' min_mean);
- order/map: |FFT| of the shaft torque (short-time, Hann) over order
  (= frequency / engine speed, vertical) and engine speed (horizontal), an
  image with its axes as labelled points: a run-up's excitation order is a
  horizontal line; order/campbell: the same over frequency (vertical), where
  the orders are rays and a resonance a horizontal band;
- order/tracked: the amplitude of the dominant order over sim_time;
- summary: peak torque, dynamic factor, resonance (drive_metrics.summarize).

A recording of a described drivetrain (model.description) is viewed by
chain_view.py instead: every inertia and spring by name.

A viewer is spawned only where a display exists and no --save is given;
otherwise the run is saved (default: FILE.rrd beside FILE.mcap). Headless,
nothing waits for a viewer: there is no spawn, and every flush is bounded.
"""

from dataclasses import dataclass
import errno
import math
import os
import threading
import time

import numpy as np
import rerun as rr
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from . import live as viz
from ..core.drive_metrics import moving_average, summarize, WINDOW
from ..core.errors import Interrupted, UserError
from ..files.recording import read_run
from ..core.order_map import order_map
from .schematic import Schematic

#: Seconds a spawned viewer may take to start before the view falls back to a file.
SPAWN_TIMEOUT = 10.0
#: Seconds a spawned viewer may take to receive the run before the view saves it instead.
VIEWER_FLUSH = 20.0
#: The port of the viewer view() spawns (rerun's default: an open one is reused).
VIEWER_PORT = 9876
MIN_MEAN = 10.0


def colorize(amplitude, dynamic_range_db=50.0):
    """Return an RGB uint8 image of amplitudes on a dB scale (viridis; NaN dark grey)."""
    from matplotlib import colormaps
    a = np.asarray(amplitude, dtype=float)
    peak = np.nanmax(a) if np.any(np.isfinite(a)) else 1.0
    peak = peak if peak > 0 else 1.0
    with np.errstate(divide='ignore', invalid='ignore'):
        level = 20.0 * np.log10(np.maximum(a, 1e-300) / peak)
    unit = np.clip(1.0 + level / dynamic_range_db, 0.0, 1.0)
    rgb = colormaps['viridis'](np.nan_to_num(unit))[..., :3]
    rgb[~np.isfinite(a)] = (0.12, 0.12, 0.12)
    return (rgb * 255).round().astype(np.uint8)


def _ticks(values, count=6):
    """Return 'nice' tick values inside [min, max]."""
    low, high = float(np.min(values)), float(np.max(values))
    if high <= low:
        return np.array([low])
    raw = (high - low) / count
    magnitude = 10 ** math.floor(math.log10(raw))
    step = min((m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw), default=raw)
    return np.arange(math.ceil(low / step) * step, high + 1e-9, step)


def log_map(recording, path, values, rows, columns, row_label, column_label, row_format,
            width=480, height=360, dynamic_range_db=50.0):
    """
    Log an (rows × columns) amplitude map as an image at path/image with axes at path/axes.

    Row 0 of `values` is the lowest row value; it is drawn at the bottom.
    """
    image = colorize(values, dynamic_range_db)[::-1]
    ry = max(1, int(round(height / image.shape[0])))
    rx = max(1, int(round(width / image.shape[1])))
    image = np.repeat(np.repeat(image, ry, axis=0), rx, axis=1)
    h, w = image.shape[:2]
    recording.log(f'{path}/image', rr.Image(image), static=True)

    def y_of(value):
        return h * (1.0 - (value - rows[0]) / (rows[-1] - rows[0])) if rows[-1] > rows[0] \
            else h / 2
    positions, labels = [], []
    for value in _ticks(rows):
        positions.append((-0.06 * w, y_of(value)))
        labels.append(row_format(value))
    step = (columns[-1] - columns[0]) / max(1, len(columns) - 1)
    for value in _ticks(columns):
        x = (value - columns[0] + step / 2) / (step * len(columns)) * w if step else w / 2
        positions.append((x, h + 0.05 * h))
        labels.append(f'{value:g}')
    positions.append((-0.06 * w, -0.07 * h))
    labels.append(row_label)
    positions.append((w / 2, h + 0.17 * h))
    labels.append(column_label)
    peak = float(np.nanmax(values)) if np.any(np.isfinite(values)) else 0.0
    positions.append((0.72 * w, -0.07 * h))
    labels.append(f'colour: |FFT M|, 0 dB = {peak:.3g} N·m, {dynamic_range_db:g} dB range')
    recording.log(f'{path}/axes', rr.Points2D(positions, labels=labels, radii=0.5,
                                              colors=[(200, 200, 200)], show_labels=True),
                  static=True)


def _summary_text(run, drive, orders):
    lines = ['## drive summary', '',
             f'- file: `{os.path.basename(run.path)}`, namespace `{run.namespace}`',
             f'- duration: {drive.duration:.3f} s of simulation time']
    lines += [f'- shaft torque: max {drive.shaft_torque_max:.1f} N·m, '
              f'min {drive.shaft_torque_min:.1f} N·m',
              f'- dynamic factor max M / M̄: {drive.dynamic_factor:.3f}',
              f'- largest |M − M̄|: {drive.fluctuation_max:.1f} N·m at '
              f'{drive.time_at_fluctuation_max:.2f} s'
              + (f', {drive.speed_at_fluctuation_max:.1f} km/h'
                 if math.isfinite(drive.speed_at_fluctuation_max) else '')]
    if orders is not None:
        k = int(np.nanargmax(orders.tracked))
        lines.append(f'- dominant order {orders.dominant_order:.2f}: largest amplitude '
                     f'{orders.tracked[k]:.1f} N·m at engine speed '
                     f'{orders.frame_speeds[k]:.1f} rad/s '
                     f'({orders.frame_speeds[k] * 60 / (2 * math.pi):.0f} rpm)')
    lines += ['', 'M̄: moving mean over %.2f s; the order map is |FFT M| over order '
              '(frequency / engine speed) and engine speed.' % WINDOW]
    return '\n'.join(lines)


def log_run(recording, run, schematic_rate=30.0, twist_scale=None):
    """
    Log a files.recording.Run and its derived series to `recording`; return what was computed.

    Returns a dict: drive (DriveSummary or None), orders (OrderMap or None),
    twist_scale, frames (schematic frames), values (scalars sent).
    """
    viz.log_styles(recording, derived=True)
    sent = 0
    for key, series in run.series().items():
        spec = viz.SERIES_BY_KEY.get(key)
        if spec is not None:
            sent += viz.log_series(recording, spec.path, series.time, series.value, spec.scale)
    schematic = Schematic(rate=schematic_rate, scale=twist_scale)
    frames = 0
    angles = (run.engine_angle, run.vehicle_angle, run.absorber_angle)
    if all(len(a) > 2 for a in angles):
        t = run.engine_angle.time
        m = _on(t, run.shaft_torque)
        mn = _on(t, run.absorber_torque)
        frames = schematic.log_run(recording, t, *(a.value for a in angles),
                                   shaft_torque=m, absorber_torque=mn)
    drive = orders = None
    shaft = run.shaft_torque
    if len(shaft) > 8:
        drive, more = _derived(recording, run)
        sent += more
        if len(run.engine_speed) > 8:
            try:
                orders = order_map(shaft.time, shaft.value,
                                   np.interp(shaft.time, run.engine_speed.time,
                                             run.engine_speed.value))
            except ValueError:
                orders = None
        if orders is not None:
            speed_label = 'engine speed, rad/s (× 9.55 = rpm)'
            log_map(recording, viz.ORDER_MAP, orders.amplitude, orders.orders, orders.speeds,
                    'order', speed_label, lambda v: f'{v:g}')
            log_map(recording, viz.CAMPBELL, orders.campbell, orders.frequencies,
                    orders.speeds, 'frequency, rad/s', speed_label, lambda v: f'{v:g}')
            viz.log_series(recording, 'order/tracked', orders.frame_times, orders.tracked)
            recording.log('order/tracked', viz.series_lines(
                f'order {orders.dominant_order:g} amplitude, N·m',
                viz.DERIVED_SERIES['order/tracked'][1]), static=True)
        recording.log(viz.SUMMARY, rr.TextDocument(_summary_text(run, drive, orders),
                                                   media_type='text/markdown'), static=True)
    return {'drive': drive, 'orders': orders, 'twist_scale': schematic.scale,
            'frames': frames, 'values': sent}


def _on(times, series):
    if len(series) == 0:
        return None
    return np.interp(times, series.time, series.value)


def _derived(recording, run):
    t, m = run.shaft_torque.time, run.shaft_torque.value
    dt = float(np.median(np.diff(t)))
    samples = max(1, int(round(WINDOW / dt)))
    mean = moving_average(m, samples)
    sent = viz.log_series(recording, 'envelope/max', t, maximum_filter1d(m, samples,
                                                                         mode='nearest'))
    sent += viz.log_series(recording, 'envelope/min', t, minimum_filter1d(m, samples,
                                                                          mode='nearest'))
    sent += viz.log_series(recording, 'envelope/mean', t, mean)
    loaded = mean > MIN_MEAN
    if np.any(loaded):
        peak = maximum_filter1d(m, samples, mode='nearest')
        sent += viz.log_series(recording, 'dynamic_factor/instant', t[loaded],
                               m[loaded] / mean[loaded])
        sent += viz.log_series(recording, 'dynamic_factor/peak', t[loaded],
                               peak[loaded] / mean[loaded])
    speed = _on(t, run.vehicle_speed_mps)
    drive = summarize(t, m, speed if speed is not None else np.full(t.size, np.nan),
                      min_mean=MIN_MEAN)
    return drive, sent


@dataclass(frozen=True)
class ViewResult:
    """What view() did: saved to `path` (or ''), spawned a viewer, and what it computed."""

    path: str
    spawned: bool
    message: str
    run: object
    computed: dict


def default_output(mcap_path):
    """Return FILE.rrd beside FILE.mcap."""
    root, _ = os.path.splitext(os.fspath(mcap_path))
    return root + '.rrd'


def _spawn(recording, blueprint, timeout, port=None):
    """
    Spawn a viewer on a thread; return (True, None) once it listens, else (False, why).

    rr.spawn returns even when the viewer dies at once (a display that is
    set but not there), so success is the viewer's port accepting within
    `timeout` s.
    """
    port = VIEWER_PORT if port is None else port
    outcome = {}

    def target():
        try:
            rr.spawn(port=port, connect=True, default_blueprint=blueprint,
                     executable_path=viz.viewer_executable(), recording=recording)
            outcome['ok'] = True
        except Exception as error:  # no viewer executable, a port in use by something else
            outcome['error'] = error
    started = time.monotonic()
    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(timeout)
    if 'error' in outcome:
        return False, outcome['error']
    if not outcome.get('ok'):
        return False, f'the viewer did not start within {timeout:g} s'
    listening = viz.wait_until(lambda: viz.listening('127.0.0.1', port),
                               max(1.0, timeout - (time.monotonic() - started)))
    if not listening:
        return False, f'the viewer exited or does not listen on port {port}'
    return True, None


def _check_writable(path):
    """
    Write a byte to the .rrd before rerun does: an OSError names the path and errno.

    rerun reports a full disk (/dev/full) or a refused path only once its
    sink fails, as a RuntimeError plus a log line of its own.
    """
    try:
        with open(path, 'wb') as probe:
            probe.write(b'\0')
            probe.flush()
    except OSError as error:
        raise type(error)(error.errno, error.strerror, path) from None


def _quiet_disconnect(rec):
    """Drop what a failed file sink still holds, without rerun's warning about it."""
    try:
        rec.disconnect()
    except Exception:  # noqa: B902 - the error being reported is the one that matters
        pass


def view(mcap_path, save=None, namespace=None, environ=None, schematic_rate=30.0,
         twist_scale=None, collapse_panels=False, recording_id=None, overwrite=True):
    """
    Convert a recording to rerun: spawn a viewer where a display exists, else save an .rrd.

    save: write this .rrd (and spawn nothing). A viewer that does not come
    up, or does not take the data within VIEWER_FLUSH s, is given up and
    the run saved instead. overwrite=False: an existing .rrd is refused
    (FileExistsError) before anything is written. Returns a ViewResult.
    """
    from ..files.chain_recording import is_described, read_chain
    if is_described(mcap_path):
        # A described drivetrain: every inertia and spring by name (chain_view).
        from . import chain_view
        run = read_chain(mcap_path, namespace)
        bp = chain_view.blueprint(run)

        def log(rec):
            return {'values': chain_view.log_chain(rec, run)}
    else:
        run = read_run(mcap_path, namespace=namespace)
        bp = viz.blueprint(derived=True, collapse_panels=collapse_panels)

        def log(rec):
            return log_run(rec, run, schematic_rate=schematic_rate, twist_scale=twist_scale)
    path = os.path.abspath(save) if save else ''
    message = ''
    if not save and viz.has_display(environ):
        rec = rr.RecordingStream(viz.APPLICATION_ID, recording_id=recording_id)
        spawned, error = _spawn(rec, bp, SPAWN_TIMEOUT)
        if spawned:
            computed = log(rec)
            try:
                rec.flush(timeout_sec=VIEWER_FLUSH)
                rec.disconnect()
                return ViewResult(path='', spawned=True, message='opened in a rerun viewer',
                                  run=run, computed=computed)
            except Exception as flush_error:  # the viewer went away
                error = flush_error
        message = f'could not show it in a viewer ({error}); '
        # That stream may still be connecting: the file gets a stream of its own.
    if not path:
        path = os.path.abspath(default_output(mcap_path))
        if not message:
            message = 'no display ($DISPLAY/$WAYLAND_DISPLAY unset); '
    if not overwrite and os.path.isfile(path):      # a device (/dev/full) is written to
        raise FileExistsError(errno.EEXIST, 'File exists', path)
    _check_writable(path)
    rec = rr.RecordingStream(viz.APPLICATION_ID, recording_id=recording_id)
    try:
        rec.save(path, default_blueprint=bp)
        computed = log(rec)
        rec.flush(timeout_sec=60.0)
        rec.disconnect()
    except RuntimeError as error:
        # rerun's sink reports an OS error (a full disk, /dev/full) as RuntimeError.
        _quiet_disconnect(rec)
        if os.path.isfile(path):
            os.remove(path)         # a cut .rrd is no view of the run
        raise UserError(f'{path}: cannot write the .rrd: {error}') from None
    except (KeyboardInterrupt, Interrupted):
        _quiet_disconnect(rec)
        if os.path.isfile(path):
            os.remove(path)         # Ctrl-C: no short .rrd under the final name
        raise
    message += f'saved {path}; open it with: rerun {path}'
    return ViewResult(path=path, spawned=False, message=message, run=run, computed=computed)

"""
Rerun views of the drivetrain: entity paths, the blueprint, batched logging, a live logger.

Everything here is a function of arrays (no rclpy): the node feeds LiveLogger,
``drivetrain-sim view`` feeds log_series/log_batch from a recording (view.py).
The rerun API is that of rerun-sdk 0.41 (``rr.Scalars``, ``rr.SeriesLines``,
``rr.TimeColumn(..., duration=...)``, ``rr.send_columns``, ``rerun.blueprint``).

Entity paths (stable: they are part of the product), all on the timeline
``sim_time`` (a duration: simulation seconds from the start of the run):

=====================  ==========================================  ===========
entity path            quantity (sample key)                       unit
=====================  ==========================================  ===========
torque/shaft           shaft torque M in C (shaft_torque)          N·m
torque/absorber        absorber spring torque (absorber_torque)    N·m
torque/engine          engine torque Te on J1 (engine_torque)      N·m
angle/engine           φ1 (engine_angle)                           rad
angle/vehicle          φ2 (vehicle_angle)                          rad
angle/absorber         φn (absorber_angle)                         rad
speed/engine           φ1' (engine_speed)                          rad/s
speed/vehicle          φ2', propeller shaft (vehicle_speed)        rad/s
speed/absorber         φn' (absorber_speed)                        rad/s
speed/vehicle_kmh      vehicle speed (vehicle_speed_mps × 3.6)     km/h
absorber/twist         φn − φ1 (absorber_twist)                    rad
input/throttle         pedal (throttle)                            0..1
input/torque           mean engine torque asked for (torque_input)  N·m
input/mean_torque      Mg in effect, from drivetrain/state          N·m
schematic/...          the machine picture (schematic.py)
=====================  ==========================================  ===========

The sample keys are the names of simulator.Outputs' fields plus
``vehicle_speed_mps`` (drivetrain/vehicle_speed), ``absorber_twist`` (derived
from the angles when absent), ``throttle`` and ``torque_input`` (the inputs).
The offline view adds envelope/..., dynamic_factor/..., order/... and
summary (see DERIVED_* below and view.py).

Each series carries a static ``rr.SeriesLines`` with its name (unit included)
and colour, logged once per sink by log_styles().
"""

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
import logging
import os
from pathlib import Path
import shutil
import socket
import sysconfig
import threading
import time as _time
from urllib.parse import urlparse

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .schematic import BOUNDS, Schematic, SCHEMATIC_ROOT, SIM_TIME, time_column

_LOG = logging.getLogger(__name__)

#: The rerun application id of every recording the package makes.
APPLICATION_ID = 'drivetrain_sim'
#: Where `rerun` (the viewer) listens by default.
DEFAULT_URL = 'rerun+http://127.0.0.1:9876/proxy'
MODES = ('off', 'spawn', 'connect', 'save')


@dataclass(frozen=True)
class SeriesSpec:
    """One plotted quantity: sample key, entity path, legend name (with unit), colour."""

    key: str
    path: str
    name: str
    color: tuple
    scale: float = 1.0


SERIES = (
    SeriesSpec('shaft_torque', 'torque/shaft', 'shaft M (C), N·m', (220, 60, 50)),
    SeriesSpec('absorber_torque', 'torque/absorber', 'absorber spring (Cn), N·m',
               (60, 170, 80)),
    SeriesSpec('engine_torque', 'torque/engine', 'engine Te on J1, N·m', (240, 150, 40)),
    SeriesSpec('engine_angle', 'angle/engine', 'engine φ1, rad', (240, 150, 40)),
    SeriesSpec('vehicle_angle', 'angle/vehicle', 'vehicle φ2, rad', (70, 130, 230)),
    SeriesSpec('absorber_angle', 'angle/absorber', 'absorber φn, rad', (60, 170, 80)),
    SeriesSpec('engine_speed', 'speed/engine', "engine φ1', rad/s", (240, 150, 40)),
    SeriesSpec('vehicle_speed', 'speed/vehicle', "vehicle φ2' (prop shaft), rad/s",
               (70, 130, 230)),
    SeriesSpec('absorber_speed', 'speed/absorber', "absorber φn', rad/s", (60, 170, 80)),
    SeriesSpec('vehicle_speed_mps', 'speed/vehicle_kmh', 'vehicle speed, km/h',
               (70, 130, 230), 3.6),
    SeriesSpec('absorber_twist', 'absorber/twist', 'absorber twist φn − φ1, rad',
               (60, 170, 80)),
    SeriesSpec('throttle', 'input/throttle', 'throttle, 0..1', (150, 150, 150)),
    SeriesSpec('torque_input', 'input/torque', 'torque input Mg, N·m', (150, 150, 150)),
    SeriesSpec('mean_torque', 'input/mean_torque', 'Mg in effect (drivetrain/state), N·m',
               (240, 150, 40)),
)
SERIES_BY_KEY = {spec.key: spec for spec in SERIES}
SERIES_BY_PATH = {spec.path: spec for spec in SERIES}

#: Derived series of the offline view (view.py): path -> (name, colour).
DERIVED_SERIES = {
    'envelope/max': ('moving max of M, N·m', (250, 120, 110)),
    'envelope/min': ('moving min of M, N·m', (120, 150, 250)),
    'envelope/mean': ('moving mean M̄, N·m', (235, 235, 235)),
    'dynamic_factor/instant': ('M / M̄', (220, 60, 50)),
    'dynamic_factor/peak': ('moving max M / M̄', (250, 200, 80)),
    'order/tracked': ('dominant order amplitude, N·m', (200, 120, 230)),
}
ORDER_MAP = 'order/map'
CAMPBELL = 'order/campbell'
SUMMARY = 'summary'


def log_series(recording, path, times, values, scale=1.0):
    """Send one scalar series (times in s) to entity `path` in a single send_columns call."""
    values = np.asarray(values, dtype=float).reshape(-1)
    if scale != 1.0:
        values = values * scale
    if values.size == 0:
        return 0
    recording.send_columns(path, indexes=[time_column(times)],
                           columns=rr.Scalars.columns(scalars=values))
    return values.size


def _as_dict(sample):
    """Return a sample as a mapping (an Outputs or another object: its attributes)."""
    if isinstance(sample, Mapping):
        return sample
    try:
        return vars(sample)
    except TypeError:  # __slots__: read the keys one by one
        return {key: getattr(sample, key, None) for key in SERIES_BY_KEY}


def _getter(data):
    if isinstance(data, Mapping):
        return data.get
    return lambda key: getattr(data, key, None)


def series_of(data):
    """
    Return {key: array} of the SERIES present in `data` (an Outputs, a mapping or an object).

    ``absorber_twist`` is derived from absorber_angle − engine_angle when it is
    not given.
    """
    get = _getter(data)
    found = {}
    for spec in SERIES:
        value = get(spec.key)
        if value is not None:
            found[spec.key] = np.asarray(value, dtype=float)
    if 'absorber_twist' not in found and {'absorber_angle', 'engine_angle'} <= found.keys():
        found['absorber_twist'] = found['absorber_angle'] - found['engine_angle']
    return found


def log_batch(recording, times, data):
    """
    Log a batch of samples at `times` (s): one send_columns call per quantity present.

    data: a simulator.Outputs of arrays, or a mapping of sample keys (see the
    module docstring) to arrays as long as `times`. Returns the number of
    values sent. Never one rr.log per sample: a live node buffers ~50-100 ms
    of samples and sends them here in one go.
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    sent = 0
    for key, values in series_of(data).items():
        values = np.broadcast_to(values, times.shape) if values.ndim == 0 else values
        spec = SERIES_BY_KEY[key]
        sent += log_series(recording, spec.path, times, values, spec.scale)
    return sent


def series_lines(name, color):
    """
    Return the SeriesLines of a series: its name, colour, and min-max aggregation.

    A vibration has many samples a pixel when a plot is zoomed out: rerun's
    default aggregation (the average) would flatten its peaks, MinMax keeps
    the envelope the eye needs.
    """
    return rr.SeriesLines(names=name, colors=[color], aggregation_policy='MinMax')


def log_styles(recording, derived=False):
    """Log the static legend names (with units) and colours of every series (once per sink)."""
    for spec in SERIES:
        recording.log(spec.path, series_lines(spec.name, spec.color), static=True)
    if derived:
        for path, (name, color) in DERIVED_SERIES.items():
            recording.log(path, series_lines(name, color), static=True)


def series_view(name, paths, window=None, legend=True):
    """Return a time-series view of entity paths; window: s of sim_time behind the cursor."""
    kwargs = {}
    if window:
        kwargs['time_ranges'] = [rrb.VisibleTimeRange(
            SIM_TIME, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-float(window)),
            end=rrb.TimeRangeBoundary.cursor_relative())]
    return rrb.TimeSeriesView(
        origin='/', contents=['+ /' + p for p in paths], name=name,
        plot_legend=rrb.PlotLegend(visible=legend), **kwargs)


def blueprint(derived=False, window=None, collapse_panels=False, schematic_name=None,
              play_state=None):
    """
    Return the rerun blueprint: one time-series view per group of quantities, the schematic.

    derived: add the offline views (torque envelope, dynamic factor, order
    map, Campbell diagram, summary). collapse_panels: hide the side panels
    and fold the time panel to its controls (more room for the views).
    window: seconds of sim_time the time-series views show behind the time
    cursor (a live run; None: all).
    play_state: the time panel's 'paused', 'playing' or 'following' (the
    latest data: what a live run wants); None: the viewer's default.
    """
    w = window
    machine = rrb.Spatial2DView(origin='/' + SCHEMATIC_ROOT,
                                name=schematic_name or 'machine (marks and bars × twist factor)',
                                visual_bounds=rrb.VisualBounds2D(x_range=BOUNDS[0],
                                                                 y_range=BOUNDS[1]))
    left = rrb.Vertical(
        machine,
        series_view('absorber twist φn − φ1, rad', ['absorber/twist'], w),
        rrb.Horizontal(series_view('throttle, 0..1', ['input/throttle'], w),
                       series_view('torque input and Mg in effect, N·m',
                                   ['input/torque', 'input/mean_torque'], w)),
        row_shares=[2.2, 1.0, 1.0])
    middle = rrb.Vertical(
        series_view('torques, N·m', ['torque/shaft', 'torque/absorber', 'torque/engine'], w),
        series_view('speeds, rad/s', ['speed/engine', 'speed/vehicle', 'speed/absorber'], w),
        series_view('vehicle speed, km/h', ['speed/vehicle_kmh'], w),
        series_view('angles, rad', ['angle/engine', 'angle/vehicle', 'angle/absorber'], w))
    columns = [left, middle]
    if derived:
        columns.append(rrb.Vertical(
            series_view('shaft torque and its envelope, N·m',
                        ['torque/shaft', 'envelope/max', 'envelope/min', 'envelope/mean'], w),
            series_view('dynamic factor M / M̄ (1 = no vibration)',
                        ['dynamic_factor/instant', 'dynamic_factor/peak'], w),
            rrb.Tabs(
                rrb.Spatial2DView(origin='/' + ORDER_MAP,
                                  name='order map: |FFT M| over order and engine speed'),
                rrb.Spatial2DView(origin='/' + CAMPBELL,
                                  name='Campbell: |FFT M| over frequency and engine speed'),
                series_view('dominant order amplitude, N·m', ['order/tracked'], w),
                rrb.TextDocumentView(origin='/' + SUMMARY, name='summary')),
            row_shares=[1.0, 1.0, 1.6]))
    return rrb.Blueprint(rrb.Horizontal(*columns),
                         rrb.TimePanel(timeline=SIM_TIME, play_state=play_state,
                                       state='collapsed' if collapse_panels else None),
                         collapse_panels=collapse_panels)


def has_display(environ=None):
    """Tell whether a graphical display is there for a viewer ($DISPLAY or $WAYLAND_DISPLAY)."""
    environ = os.environ if environ is None else environ
    return bool(environ.get('DISPLAY') or environ.get('WAYLAND_DISPLAY'))


def viewer_executable():
    """Return the `rerun` viewer executable: on PATH, else the one of this Python's rerun-cli."""
    found = shutil.which('rerun')
    if found:
        return found
    candidate = Path(sysconfig.get_paths()['purelib']) / 'rerun_cli' / 'rerun'
    return str(candidate) if candidate.exists() else None


def parse_url(url):
    """Return (host, port) of a rerun gRPC URL; raise ValueError for anything else."""
    parsed = urlparse(url)
    if parsed.scheme not in ('rerun', 'rerun+http', 'rerun+https') or parsed.path != '/proxy':
        raise ValueError(f'rerun.url must look like {DEFAULT_URL} (scheme rerun://, '
                         f'rerun+http:// or rerun+https://, path /proxy), got {url!r}')
    default = 443 if parsed.scheme in ('rerun', 'rerun+https') else 9876
    try:
        port = parsed.port or default
    except ValueError as error:
        raise ValueError(f'rerun.url {url!r}: {error}') from None
    return parsed.hostname or '127.0.0.1', port


def default_save_path():
    """Return ./drivetrain_sim-YYYYmmdd-HHMMSS.rrd (save mode without a path)."""
    return os.path.abspath(_time.strftime('drivetrain_sim-%Y%m%d-%H%M%S.rrd'))


def listening(host, port, timeout=0.2):
    """Tell whether something accepts TCP connections at host:port."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


class LiveLogger:
    """
    Stream a running simulation to rerun without ever slowing the caller.

    mode: ``off`` (nothing), ``spawn`` (start a viewer and stream to it; with
    no display, falls back to ``save`` with a warning: a headless spawn blocks
    and drops data), ``connect`` (stream to a viewer at `url`), ``save``
    (write an .rrd at `path`).

    add(time, sample) only appends to a bounded buffer (O(1), no rerun call,
    no lock): a background thread sends what has accumulated every `period`
    seconds with one send_columns per quantity (log_batch) and the schematic
    at `schematic_rate` frames per simulated second. The sink is opened on
    that thread too, so a missing viewer never blocks the caller (rerun's
    connect_grpc waits 5 s for an absent one): for connect/spawn the thread
    first probes the viewer's port, streams while it is there, and when it
    goes away (killed, closed) counts the error, drops samples (counted)
    instead of piling them up, and reconnects when a viewer listens again.
    status() reports all of it; close() flushes and finalizes the file.

    Call add() from one thread (the loop); `capacity` samples (20 s at 1 kHz)
    bound the buffer should the sender stall. The other keyword arguments:
    period (s between sends), schematic_rate (frames per simulated second),
    window (s of sim_time the live plots show), twist_scale (the schematic's
    factor; None: automatic), probe_interval (s between looks for a viewer),
    flush_timeout (s a viewer may take to acknowledge a batch before it
    counts as gone), recording_id, environ (for the display check), machine
    (the schematic's schematic.Machine; None: the paper's car).
    """

    def __init__(self, mode='off', url=None, path=None, *, period=0.1, schematic_rate=30.0,
                 window=10.0, capacity=20_000, twist_scale=None, probe_interval=1.0,
                 flush_timeout=2.0, recording_id=None, environ=None, machine=None):
        """Check the arguments (ValueError) and start the background thread (not for off)."""
        if mode not in MODES:
            raise ValueError(f'rerun.mode must be one of {", ".join(MODES)}, got {mode!r}')
        self.requested_mode = mode
        self.mode = mode
        self.warning = ''
        if mode == 'spawn' and not has_display(environ):
            self.mode = 'save'
            self.warning = ('rerun.mode spawn: no display ($DISPLAY/$WAYLAND_DISPLAY unset), '
                            'where a spawned viewer blocks and drops data; saving to a file '
                            'instead')
            _LOG.warning(self.warning)
        self.url = url or DEFAULT_URL
        self.host, self.port = parse_url(self.url) if self.mode in ('connect', 'spawn') \
            else (None, None)
        self.path = None
        if self.mode == 'save':
            self.path = os.path.abspath(path) if path else default_save_path()
            parent = os.path.dirname(self.path)
            if not os.path.isdir(parent):
                raise ValueError(f'rerun.path {self.path!r}: directory {parent!r} does not exist')
        self.period = float(period)
        self.probe_interval = float(probe_interval)
        self.flush_timeout = float(flush_timeout)
        self.capacity = int(capacity)
        self.window = window
        self.schematic = Schematic(rate=schematic_rate, scale=twist_scale,
                                   **({} if machine is None else {'machine': machine}))
        self._queue = deque()
        self._added = 0
        self._dropped_full = 0
        self._sent = 0
        self._discarded = 0
        self._failed = 0
        self._batches = 0
        self._errors = 0
        self._last_error = ''
        self._state = 'off' if self.mode == 'off' else 'starting'
        self._send_seconds = 0.0
        self._send_cpu_seconds = 0.0
        self._closed = False
        self._stop = threading.Event()
        self._thread = None
        self.recording = None
        if self.mode != 'off':
            self.recording = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
            self._thread = threading.Thread(target=self._run, name='rerun-live-logger',
                                            daemon=True)
            self._thread.start()

    # -- the caller's side (the real-time loop) -----------------------------
    def add(self, time, sample, **extra):
        """
        Buffer one sample at simulation time `time` (s); never blocks, never raises.

        sample: a mapping of sample keys to floats, or an object with the
        attributes of simulator.Outputs; extra: more keys (e.g.
        vehicle_speed_mps=..., throttle=...). A full buffer drops the sample
        and counts it.
        """
        if self._closed or self._thread is None:
            return
        if len(self._queue) >= self.capacity:
            self._dropped_full += 1
            return
        self._queue.append((time, sample, extra))
        self._added += 1

    def status(self):
        """Return a dict: mode, state, where, counts of samples added/sent/dropped, errors."""
        return {
            'mode': self.mode, 'requested_mode': self.requested_mode, 'state': self._state,
            'url': self.url if self.mode in ('connect', 'spawn') else '',
            'path': self.path or '', 'warning': self.warning,
            'samples_added': self._added, 'samples_sent': self._sent,
            'samples_dropped_buffer_full': self._dropped_full,
            'samples_dropped_no_viewer': self._discarded, 'samples_failed': self._failed,
            'queued': len(self._queue),
            'batches': self._batches, 'errors': self._errors, 'last_error': self._last_error,
            'send_seconds': self._send_seconds, 'send_cpu_seconds': self._send_cpu_seconds,
            'twist_scale': self.schematic.scale,
        }

    def close(self, timeout=10.0):
        """Send what is buffered, flush and close the sink (an .rrd gets its footer)."""
        if self._thread is not None and not self._closed:
            self._closed = True
            self._stop.set()
            self._thread.join(timeout)
            if self._thread.is_alive():
                self._note_error(f'close: the sink did not finish within {timeout:g} s')
        self._closed = True
        return self.status()

    def __enter__(self):
        """Use as a context manager: close() on exit."""
        return self

    def __exit__(self, *exc):
        """Close the logger."""
        self.close()
        return False

    # -- the background thread -----------------------------------------------
    def _note_error(self, message):
        self._errors += 1
        self._last_error = message
        _LOG.warning('rerun: %s', message)

    def _blueprint(self):
        """Return the blueprint a sink is opened with (a subclass draws another machine)."""
        return blueprint(window=self.window, play_state='following')

    def _log_static(self, rec):
        """Log what a new sink needs once: the series' names and colours, the schematic."""
        log_styles(rec)
        self.schematic.log_static(rec)
        self.schematic.forget_sent_scale()  # a new viewer needs the 'twist ×N' label too

    def _open(self):
        """Attach the sink; return True when data can flow."""
        rec, bp = self.recording, self._blueprint()
        try:
            if self.mode == 'save':
                rec.save(self.path, default_blueprint=bp)
                self._state = 'saving'
            elif self.mode == 'connect':
                if not listening(self.host, self.port):
                    self._state = f'waiting for a viewer at {self.url}'
                    return False
                rec.connect_grpc(self.url, default_blueprint=bp)
                self._state = 'connected'
            else:
                if self._state == 'starting':
                    rr.spawn(port=self.port, connect=True, default_blueprint=bp,
                             executable_path=viewer_executable(), recording=rec)
                elif not listening(self.host, self.port):
                    return False
                else:
                    rec.connect_grpc(self.url, default_blueprint=bp)
                self._state = 'connected'
        except Exception as error:  # a sink failure must never reach the caller
            self._note_error(f'{self.mode}: {type(error).__name__}: {error}')
            self._state = 'error' if self.mode == 'save' else 'disconnected'
            return False
        self._log_static(rec)
        return True

    def _drain(self):
        count = len(self._queue)
        return [self._queue.popleft() for _ in range(count)]

    def _send(self, items):
        started, cpu = _time.perf_counter(), _time.thread_time()
        count = len(items)
        times = np.fromiter((item[0] for item in items), dtype=float, count=count)
        dicts = []
        for _, sample, extra in items:
            values = _as_dict(sample)
            dicts.append({**values, **extra} if extra else values)
        columns = {}
        for spec in SERIES:
            key = spec.key
            values = [d.get(key) for d in dicts]
            missing = values.count(None)
            if missing == count:
                continue
            if missing:
                indices = [i for i, v in enumerate(values) if v is not None]
                values = [values[i] for i in indices]
            else:
                indices = range(count)
            columns[key] = (indices, np.array(values, dtype=float))
            _time.sleep(0)
        full = {key: np.asarray(v) for key, (i, v) in columns.items() if len(i) == count}
        if 'absorber_twist' not in columns and {'absorber_angle', 'engine_angle'} <= full.keys():
            twist = full['absorber_angle'] - full['engine_angle']
            columns['absorber_twist'] = (range(count), twist)
        for key, (indices, values) in columns.items():
            spec = SERIES_BY_KEY[key]
            at = times if isinstance(indices, range) else times[indices]
            log_series(self.recording, spec.path, at, values, spec.scale)
            _time.sleep(0)  # let a waiting real-time thread have the GIL between sends
        if {'engine_angle', 'vehicle_angle', 'absorber_angle'} <= full.keys():
            self.schematic.stream(self.recording, times, full['engine_angle'],
                                  full['vehicle_angle'], full['absorber_angle'],
                                  shaft_torque=full.get('shaft_torque'),
                                  absorber_torque=full.get('absorber_torque'))
        self._sent += count
        self._batches += 1
        self._send_seconds += _time.perf_counter() - started
        self._send_cpu_seconds += _time.thread_time() - cpu

    def _healthy(self):
        """For a viewer sink: flush within flush_timeout; an error means it went away."""
        if self.mode == 'save':
            return True
        try:
            self.recording.flush(timeout_sec=self.flush_timeout)
            return True
        except Exception as error:
            self._note_error(f'viewer at {self.url}: {error}')
            self._state = 'disconnected'
            return False

    def _run(self):
        connected = self._open()
        next_probe = _time.monotonic() + self.probe_interval
        while True:
            stopping = self._stop.wait(self.period)
            items = self._drain()
            if not connected and self._state != 'error' and _time.monotonic() >= next_probe:
                next_probe = _time.monotonic() + self.probe_interval
                connected = self._open()
            if items:
                if connected:
                    try:
                        self._send(items)
                    except Exception as error:
                        self._failed += len(items)
                        self._note_error(f'send: {type(error).__name__}: {error}')
                    connected = self._healthy()
                else:
                    self._discarded += len(items)
            if stopping:
                break
        self._finish(connected)

    def _finish(self, connected):
        rec = self.recording
        if connected:
            try:
                rec.flush(timeout_sec=max(self.flush_timeout, 2.0))
            except Exception as error:
                self._note_error(f'close: flush: {type(error).__name__}: {error}')
        if self.mode == 'save' or connected:
            try:
                rec.disconnect()  # a file gets its footer here
            except Exception as error:
                self._note_error(f'close: {type(error).__name__}: {error}')
        self._state = 'closed'


def wait_until(predicate, timeout, interval=0.02):
    """Poll predicate() until it is true or `timeout` s pass; return its last value."""
    deadline = _time.monotonic() + timeout
    while True:
        value = predicate()
        if value or _time.monotonic() >= deadline:
            return value
        _time.sleep(interval)


__all__ = ['APPLICATION_ID', 'CAMPBELL', 'DEFAULT_URL', 'DERIVED_SERIES', 'LiveLogger',
           'MODES', 'ORDER_MAP', 'SERIES', 'SERIES_BY_KEY', 'SERIES_BY_PATH', 'SIM_TIME',
           'SUMMARY', 'SeriesSpec', 'blueprint', 'default_save_path', 'has_display',
           'listening', 'log_batch', 'log_series', 'log_styles', 'parse_url', 'series_lines',
           'series_of', 'series_view', 'time_column', 'viewer_executable', 'wait_until']

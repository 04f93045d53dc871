"""
Live rerun logging: batches, the blueprint, the LiveLogger in every mode, the schematic.

Headless and loopback only: files are verified with ``rerun rrd verify`` and
read back with rerun.chunk.RrdReader; "connect" goes to 127.0.0.1 ports, one
where nothing listens and one where a rerun server (the rerun-cli binary,
started and killed by pid here) saves what it receives.
"""

import signal
import subprocess
import time

from drivetrain_sim.viz import schematic
from drivetrain_sim.viz import live as viz
import numpy as np
import pytest
import rerun as rr
from rerun_kit import free_port, read_rrd, rerun_server, runup, verify

KEYS = ('shaft_torque', 'absorber_torque', 'engine_torque', 'engine_angle', 'vehicle_angle',
        'absorber_angle', 'engine_speed', 'vehicle_speed', 'absorber_speed')


def samples(out, k):
    """Return sample k of Outputs `out` as the node would hand it over (a dict of floats)."""
    return {key: float(getattr(out, key)[k]) for key in KEYS}


def feed(logger, out, throttle=0.4, pace=None):
    """Add every sample of `out`; return the per-call cost of add(), s."""
    costs = np.empty(out.time.size)
    for k in range(out.time.size):
        sample = samples(out, k)
        begin = time.perf_counter()
        logger.add(float(out.time[k]), sample, throttle=throttle,
                   vehicle_speed_mps=sample['vehicle_speed'] * 0.075)
        costs[k] = time.perf_counter() - begin
        if pace and k % 50 == 49:
            time.sleep(pace)
    return costs


@pytest.fixture(scope='module')
def out():
    """Simulate a 1.5-s order-2 run-up sampled at 1 kHz."""
    return runup(seconds=1.5)


def test_every_series_path_is_documented_once():
    paths = [spec.path for spec in viz.SERIES]
    assert len(set(paths)) == len(paths)
    for spec in viz.SERIES:
        assert spec.path in viz.__doc__ and spec.key in viz.__doc__, spec.path
        assert ',' in spec.name or 'rad' in spec.name, spec.name   # a unit in the name


def test_log_batch_sends_columns_at_sim_time(tmp_path, out):
    path = tmp_path / 'batch.rrd'
    rec = rr.RecordingStream(viz.APPLICATION_ID)
    rec.save(path, default_blueprint=viz.blueprint())
    viz.log_styles(rec)
    sent = viz.log_batch(rec, out.time, out)
    rec.flush(timeout_sec=10)
    rec.disconnect()
    assert sent == out.time.size * 10          # nine Outputs series + the derived twist
    assert verify(path).returncode == 0
    temporal, static = read_rrd(path)
    ns = np.rint(out.time * 1e9).astype(np.int64)
    for key in KEYS:
        t, v = temporal['/' + viz.SERIES_BY_KEY[key].path]
        assert np.array_equal(t, ns)
        np.testing.assert_array_equal(v, getattr(out, key))
    np.testing.assert_array_equal(temporal['/absorber/twist'][1],
                                  out.absorber_angle - out.engine_angle)
    assert '/torque/shaft' in static           # its SeriesLines


def test_time_column_rounds_to_whole_nanoseconds():
    column = viz.time_column(np.array([0.009, 0.007, 1e-9]))
    assert column.as_arrow_array().cast('int64').to_pylist() == [9_000_000, 7_000_000, 1]


def test_blueprints_build():
    assert isinstance(viz.blueprint(), rr.blueprint.Blueprint)
    assert isinstance(viz.blueprint(derived=True, window=10.0, collapse_panels=True),
                      rr.blueprint.Blueprint)


def test_live_logger_save_holds_every_value(tmp_path, out):
    path = tmp_path / 'live.rrd'
    logger = viz.LiveLogger('save', path=str(path), period=0.05)
    assert viz.wait_until(lambda: logger.status()['state'] == 'saving', 5.0)
    feed(logger, out, pace=0.005)   # 1500 samples over > 0.15 s: several batches
    status = logger.close()
    assert status['state'] == 'closed' and status['errors'] == 0, status
    assert status['samples_added'] == status['samples_sent'] == out.time.size, status
    assert status['batches'] > 1, status
    # What add() costs the caller is measured in benchmarks/bench_visualization.py.
    done = verify(path)
    assert done.returncode == 0, done.stdout + done.stderr
    temporal, static = read_rrd(path)
    ns = np.rint(out.time * 1e9).astype(np.int64)
    for key in KEYS:
        t, v = temporal['/' + viz.SERIES_BY_KEY[key].path]
        assert np.array_equal(t, ns), key
        np.testing.assert_array_equal(v, getattr(out, key))
    t, v = temporal['/speed/vehicle_kmh']
    np.testing.assert_allclose(v, out.vehicle_speed * 0.075 * 3.6, rtol=1e-15)
    np.testing.assert_array_equal(temporal['/input/throttle'][1], 0.4)
    for entity in ('/schematic/marks', '/schematic/springs', '/schematic/scale'):
        assert entity in temporal, entity
    assert '/schematic/discs' in static


def test_live_logger_accepts_outputs_objects(tmp_path, out):
    path = tmp_path / 'objects.rrd'
    logger = viz.LiveLogger('save', path=str(path))
    sim_outputs = [type(out)(**{f: getattr(out, f)[k] for f in out.__dataclass_fields__})
                   for k in range(200)]
    for k, sample in enumerate(sim_outputs):
        logger.add(float(out.time[k]), sample)
    assert logger.close()['samples_sent'] == 200
    temporal, _ = read_rrd(path)
    np.testing.assert_array_equal(temporal['/torque/shaft'][1], out.shaft_torque[:200])


def test_spawn_without_display_saves_instead(tmp_path, out, caplog):
    path = tmp_path / 'spawned.rrd'
    logger = viz.LiveLogger('spawn', path=str(path), environ={})
    feed(logger, out)
    status = logger.close()
    assert status['requested_mode'] == 'spawn' and status['mode'] == 'save'
    assert 'no display' in status['warning']
    assert verify(path).returncode == 0


def test_connect_to_nothing_never_blocks_nor_raises(out):
    url = f'rerun+http://127.0.0.1:{free_port()}/proxy'
    begin = time.perf_counter()
    logger = viz.LiveLogger('connect', url=url, period=0.02, probe_interval=0.2)
    started = time.perf_counter() - begin
    costs = feed(logger, out, pace=0.001)
    # Its thread finds no viewer there and drops what came meanwhile (however late it
    # runs): it waits for one.
    assert viz.wait_until(lambda: logger.status()['state'].startswith('waiting')
                          and logger.status()['samples_dropped_no_viewer'] > 0, 30.0)
    status = logger.status()
    begin = time.perf_counter()
    final = logger.close()
    closing = time.perf_counter() - begin
    # Never waits for the viewer: a connect that waited would take the whole probe
    # loop, seconds; the bounds are guards a loaded machine stays far inside (the
    # costs themselves are benchmarks/bench_visualization.py's).
    assert started < 5.0 and closing < 10.0
    assert np.max(costs) < 1.0
    assert status['state'].startswith('waiting for a viewer at ' + url), status
    assert status['samples_dropped_no_viewer'] > 0
    assert final['samples_sent'] == 0
    assert final['samples_dropped_no_viewer'] == out.time.size


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='rerun.mode'):
        viz.LiveLogger('stream')
    with pytest.raises(ValueError, match='rerun.url'):
        viz.LiveLogger('connect', url='http://127.0.0.1:9876')
    with pytest.raises(ValueError, match='does not exist'):
        viz.LiveLogger('save', path='/nonexistent/dir/x.rrd')
    off = viz.LiveLogger('off')
    off.add(0.0, {'shaft_torque': 1.0})
    assert off.close()['samples_added'] == 0


def _scalars(path, entity):
    from rerun.chunk import RrdReader
    import pyarrow as pa
    times = []
    for chunk in RrdReader(path).stream().collect().stream():
        if chunk.entity_path == entity and not chunk.is_static:
            times.extend(chunk.to_record_batch().column(viz.SIM_TIME).cast(pa.int64())
                         .to_numpy())
    return np.sort(np.array(times, dtype=np.int64))


@pytest.mark.filterwarnings('ignore:RRD file has no footer')
def test_connect_survives_a_killed_viewer_and_reconnects(tmp_path, out):
    port = free_port()
    first, second = tmp_path / 'first.rrd', tmp_path / 'second.rrd'
    server = rerun_server(port, first)
    logger = viz.LiveLogger('connect', url=f'rerun+http://127.0.0.1:{port}/proxy',
                            period=0.02, probe_interval=0.2, flush_timeout=0.3)
    try:
        half = out.time.size // 3
        assert viz.wait_until(lambda: logger.status()['state'] == 'connected', 30.0)
        for k in range(half):
            logger.add(float(out.time[k]), samples(out, k))
        assert viz.wait_until(lambda: logger.status()['samples_sent'] == half, 30.0)
        server.send_signal(signal.SIGKILL)
        server.wait(10)
        k = half
        deadline = time.monotonic() + 30
        # Samples go on until the logger notices; the deadline is a guard only, and the
        # run-up's samples last out however slow that is (the rest are sent after).
        while logger.status()['state'] != 'disconnected' and time.monotonic() < deadline:
            if k < 2 * half:
                logger.add(float(out.time[k]), samples(out, k))
                k += 1
            time.sleep(0.002)
        status = logger.status()
        assert status['state'] == 'disconnected' and status['errors'] >= 1, status
        server = rerun_server(port, second)
        assert viz.wait_until(lambda: logger.status()['state'] == 'connected', 30.0)
        resumed = k
        for k in range(resumed, out.time.size):
            logger.add(float(out.time[k]), samples(out, k))
    finally:
        final = logger.close()
        time.sleep(0.5)
        server.send_signal(signal.SIGINT)
        try:
            server.wait(10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    assert final['samples_sent'] >= out.time.size - resumed + half
    # What the first server got before SIGKILL is its business (it may not have
    # flushed its file); the second one must hold every sample sent after the
    # reconnection, at its sim_time.
    after = _scalars(second, '/torque/shaft')
    ns = np.rint(out.time * 1e9).astype(np.int64)
    assert np.array_equal(after[-(out.time.size - resumed):], ns[resumed:])


def test_choose_scale_is_a_1_2_5_step():
    assert schematic.choose_scale(0.8) == 1
    assert schematic.choose_scale(2.0) == 1
    assert schematic.choose_scale(0.1) == 5
    assert schematic.choose_scale(0.003) == 200
    assert schematic.choose_scale(0.0) == 1


def test_vibration_removes_an_accelerating_rotation():
    t = np.arange(0.0, 2.0, 1e-3)
    wiggle = 0.01 * np.sin(2 * np.pi * 40 * t)
    angle = 60.0 * t + 10.0 * t ** 2 + 0.3 + wiggle
    inner = slice(300, -300)
    np.testing.assert_allclose(schematic.vibration(t, angle)[inner], wiggle[inner],
                               atol=1.5e-3)


def test_marks_and_bars_turn_with_the_angles():
    marks, springs = schematic.frame_geometry([0.0, 0.0, 0.0], 10)
    for (_, center, radius, _), m in zip(schematic.DISCS, marks):
        np.testing.assert_allclose(m[1], (center[0], center[1] - radius), atol=1e-12)
    assert springs.shape == (6, schematic.STRIPE_POINTS, 2)
    # Untwisted: each painted line of the horizontal bar C runs parallel to it.
    np.testing.assert_allclose(np.ptp(springs[:3, :, 1], axis=1), 0.0, atol=1e-12)
    marks, springs = schematic.frame_geometry([0.01, 0.0, -0.02], 10)
    tip = marks[0][1] - np.asarray(schematic.DISCS[0][1])
    assert np.arctan2(tip[0], -tip[1]) == pytest.approx(0.1)
    # Twisted by 0.1 rad: the line at phase 0 slants by r·sin(0.1) along C.
    half_width = schematic.BARS[0][3]
    assert springs[1, 0, 1] - springs[1, -1, 1] == pytest.approx(half_width * np.sin(0.1))


def test_live_frames_match_the_offline_fit(out):
    frames = []

    class Recorder(schematic.Schematic):
        def send_frames(self, recording, times, deviations, *torques):
            frames.append((np.array(times), np.array(deviations)))
    live = Recorder(scale=10)
    for start in range(0, out.time.size, 97):
        part = slice(start, start + 97)
        live.stream(None, out.time[part], out.engine_angle[part], out.vehicle_angle[part],
                    out.absorber_angle[part], shaft_torque=out.shaft_torque[part])
    times = np.concatenate([f[0] for f in frames])
    deviations = np.concatenate([f[1] for f in frames], axis=1)
    assert np.all(np.diff(times) > 1 / 30 - 1.5e-3)
    assert times[-1] > out.time[-1] - schematic.WINDOW / 2 - 1 / 30 - 1e-3
    index = np.searchsorted(out.time, times)
    offline = np.array([schematic.vibration(out.time, a)[index]
                        for a in (out.engine_angle, out.vehicle_angle, out.absorber_angle)])
    np.testing.assert_allclose(deviations, offline, atol=1e-9)

"""
Offline view: an MCAP written here with known values, read back, converted, verified.

The MCAP is written as rosbag2 writes one (profile ros2, ros2msg schemas with
the full dependency text, CDR by rclpy's serializer); the .rrd that view()
saves must pass ``rerun rrd verify`` and hold the published values at the
published sim_time (read back with rerun.chunk.RrdReader). Headless: no
viewer is spawned, and every subprocess is time-bounded.
"""

import os

from drivetrain_sim.files import recording as mcap_input
from drivetrain_sim.viz import view
from drivetrain_sim.viz import live as viz
from drivetrain_sim.core.order_map import order_map
from mcap.writer import Writer
import numpy as np
import pyarrow as pa
import pytest
from rerun_kit import read_rrd, runup, verify

HEADLESS = {'PATH': os.environ.get('PATH', '')}

# Minimal definitions, used only if msg_definitions (ament index) cannot give the full text.
_TIME = 'int32 sec\nuint32 nanosec\n'
_HEADER = 'builtin_interfaces/Time stamp\nstring frame_id\n'
_FALLBACK = {
    'sensor_msgs/msg/JointState':
        'std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n'
        'float64[] effort\n' + '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' + _HEADER
        + '\n' + '=' * 80 + '\nMSG: builtin_interfaces/Time\n' + _TIME,
    'std_msgs/msg/Float64': 'float64 data\n',
}


def definition(type_name):
    """Return the ros2msg schema text of a type, as rosbag2 writes it."""
    try:
        from drivetrain_sim.files.msg_definitions import message_definition
        return message_definition(type_name)
    except Exception:  # msg_definitions missing or the ament index not found
        return _FALLBACK[type_name]


def write_mcap(path, out, namespace='/car', start_ns=1_000_000_000, throttle=None):
    """
    Write our topics for Outputs `out` as the node publishes them; return the stamps (ns).

    Stamps are start_ns + the simulation time; log_time = stamp, as our recorder
    writes it. vehicle_speed is φ2' · 0.3 / 4 m/s; engine/throttle gets `throttle`.
    """
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from builtin_interfaces.msg import Time
    stamps = start_ns + np.rint(out.time * 1e9).astype(np.int64)
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros2', library='drivetrain_sim test')
        schemas = {t: writer.register_schema(t, 'ros2msg', definition(t).encode())
                   for t in ('sensor_msgs/msg/JointState', 'std_msgs/msg/Float64')}
        channels = {}
        for suffix, type_name in mcap_input.TOPICS.items():
            if type_name not in schemas:        # drivetrain/state: a recording may lack it
                continue
            channels[suffix] = writer.register_channel(
                f'{namespace}/{suffix}', 'cdr', schemas[type_name],
                {'offered_qos_profiles': ''})

        def put(suffix, msg, stamp):
            writer.add_message(channels[suffix], int(stamp), serialize_message(msg), int(stamp))
        for k, stamp in enumerate(stamps):
            t = Time(sec=int(stamp // 1_000_000_000), nanosec=int(stamp % 1_000_000_000))
            js = JointState()
            js.header.stamp = t
            js.name = ['engine', 'vehicle', 'absorber']
            js.position = [float(out.engine_angle[k]), float(out.vehicle_angle[k]),
                           float(out.absorber_angle[k])]
            js.velocity = [float(out.engine_speed[k]), float(out.vehicle_speed[k]),
                           float(out.absorber_speed[k])]
            js.effort = [float(out.engine_torque[k]), float(out.shaft_torque[k]),
                         float(out.absorber_torque[k])]
            put('drivetrain/joint_states', js, stamp)
            put('drivetrain/shaft_torque', Float64(data=float(out.shaft_torque[k])), stamp)
            put('drivetrain/absorber_torque', Float64(data=float(out.absorber_torque[k])),
                stamp)
            state = JointState()
            state.header.stamp = t
            state.name = ['absorber_twist']
            state.position = [float(out.absorber_angle[k] - out.engine_angle[k])]
            state.velocity = [float(out.absorber_speed[k] - out.engine_speed[k])]
            state.effort = [float(out.absorber_torque[k])]
            put('drivetrain/absorber_state', state, stamp)
            put('drivetrain/vehicle_speed', Float64(data=float(out.vehicle_speed[k]) * 0.075),
                stamp)
            if throttle is not None and k % 10 == 0:
                put('engine/throttle', Float64(data=float(throttle[k])), stamp)
        writer.finish()
    return stamps


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """Write a 3-s order-2 run-up to MCAP under /car and view it once (saved)."""
    folder = tmp_path_factory.mktemp('view')
    out = runup()
    throttle = np.linspace(0.2, 0.6, out.time.size)
    mcap_path = folder / 'run.mcap'
    stamps = write_mcap(mcap_path, out, throttle=throttle)
    rrd = folder / 'run.rrd'
    result = view.view(mcap_path, save=rrd, environ=HEADLESS)
    return {'out': out, 'stamps': stamps, 'mcap': mcap_path, 'rrd': rrd, 'result': result,
            'throttle': throttle, 'folder': folder}


def test_read_run_gives_the_published_values(recording):
    out, run = recording['out'], mcap_input.read_run(recording['mcap'])
    assert run.namespace == '/car'
    assert run.start_ns == recording['stamps'][0]
    seconds = (recording['stamps'] - recording['stamps'][0]) / 1e9
    assert np.array_equal(run.shaft_torque.time, seconds)
    assert np.array_equal(run.engine_angle.time, seconds)
    for key in ('engine_angle', 'vehicle_angle', 'absorber_angle', 'engine_speed',
                'vehicle_speed', 'absorber_speed', 'shaft_torque', 'absorber_torque',
                'engine_torque'):
        assert np.array_equal(getattr(run, key).value, getattr(out, key)), key
    assert np.array_equal(run.absorber_twist.value, out.absorber_angle - out.engine_angle)
    assert np.array_equal(run.vehicle_speed_mps.value, out.vehicle_speed * 0.075)
    assert np.array_equal(run.throttle.value, recording['throttle'][::10])
    assert np.array_equal(run.throttle.time, run.engine_angle.time[::10])
    assert run.topics['/car/drivetrain/joint_states'] == out.time.size


def test_namespace_is_matched_by_suffix_and_ambiguity_refused(tmp_path):
    out = runup(seconds=0.05)
    path = tmp_path / 'two.mcap'
    write_mcap(path, out, namespace='/a/b')
    assert mcap_input.namespaces(path) == ['/a/b/']
    assert mcap_input.read_run(path, namespace='a/b').namespace == '/a/b'
    with pytest.raises(ValueError, match='no drivetrain topics under'):
        mcap_input.read_run(path, namespace='/other')
    with pytest.raises(FileNotFoundError):
        mcap_input.read_run(tmp_path / 'missing.mcap')


def test_log_time_is_mapped_onto_the_stamp_clock():
    stamps = np.array([0, 1000, 2000, 3000], dtype=np.int64)
    wall = stamps * 2 + 5_000_000   # a recorder on another clock, at another rate
    convert = mcap_input.log_to_stamp(wall, stamps)
    assert np.array_equal(convert(wall), stamps)
    assert convert(np.array([wall[0] + 1000]))[0] == 500
    assert convert(np.array([wall[-1] + 10]))[0] == 3000 + 10


def test_view_saves_a_file_that_verifies(recording):
    result = recording['result']
    assert not result.spawned and result.path == str(recording['rrd'])
    assert 'saved' in result.message
    done = verify(recording['rrd'])
    assert done.returncode == 0, done.stdout + done.stderr


def test_rrd_holds_the_published_values_at_their_sim_time(recording):
    out = recording['out']
    temporal, static = read_rrd(recording['rrd'])
    ns = recording['stamps'] - recording['stamps'][0]
    expected = {
        '/torque/shaft': out.shaft_torque, '/torque/absorber': out.absorber_torque,
        '/torque/engine': out.engine_torque, '/angle/engine': out.engine_angle,
        '/angle/vehicle': out.vehicle_angle, '/angle/absorber': out.absorber_angle,
        '/speed/engine': out.engine_speed, '/speed/vehicle': out.vehicle_speed,
        '/speed/absorber': out.absorber_speed,
        '/absorber/twist': out.absorber_angle - out.engine_angle,
        '/speed/vehicle_kmh': out.vehicle_speed * 0.075 * 3.6,
    }
    for path, values in expected.items():
        t, v = temporal[path]
        assert np.array_equal(t, ns), path
        np.testing.assert_allclose(v, values, rtol=1e-15, atol=1e-12, err_msg=path)
    t, v = temporal['/input/throttle']
    assert np.array_equal(t, ns[::10])
    np.testing.assert_array_equal(v, recording['throttle'][::10])
    for path in ('/envelope/max', '/envelope/min', '/envelope/mean',
                 '/dynamic_factor/instant', '/dynamic_factor/peak', '/order/tracked'):
        assert path in temporal, path
    m = out.shaft_torque
    assert np.all(temporal['/envelope/max'][1] >= m - 1e-9)
    assert np.all(temporal['/envelope/min'][1] <= m + 1e-9)
    for path in ('/schematic/marks', '/schematic/springs', '/schematic/readout',
                 '/schematic/scale'):
        assert path in temporal, path
    for path in ('/schematic/discs', '/schematic/labels', '/order/map/image',
                 '/order/map/axes', '/order/campbell/image', '/summary', '/torque/shaft'):
        assert path in static, path


def test_schematic_frames_are_decimated_to_30_hz(recording):
    from rerun.chunk import RrdReader
    times = []
    for chunk in RrdReader(recording['rrd']).store().stream():
        if chunk.entity_path == '/schematic/marks' and not chunk.is_static:
            times.extend(chunk.to_record_batch().column(viz.SIM_TIME)
                         .cast(pa.int64()).to_numpy())
    times = np.sort(np.array(times)) / 1e9
    assert abs(np.median(np.diff(times)) - 1 / 30) < 2e-3
    assert recording['result'].computed['frames'] == times.size


def test_the_file_holds_the_blueprint(recording):
    from rerun.chunk import RrdReader
    reader = RrdReader(recording['rrd'])
    assert reader.blueprints(), 'no blueprint store in the file'


def test_order_map_of_a_run_up_peaks_in_the_order_2_bin():
    step = 1e-3
    t = np.arange(0.0, 8.0, step)
    speed = 60.0 + 15.0 * t                      # rad/s, a steady run-up
    angle = 60.0 * t + 7.5 * t ** 2              # φ1
    torque = 150.0 + 40.0 * np.sin(2.0 * angle)  # order 2 on a mean
    orders = order_map(t, torque, speed)
    row, column = np.unravel_index(np.nanargmax(orders.amplitude), orders.amplitude.shape)
    assert abs(orders.orders[row] - 2.0) < 1e-9
    best = orders.orders[np.nanargmax(orders.amplitude, axis=0)]
    assert np.all(np.abs(best - 2.0) < 1e-9)     # in every speed column
    assert orders.dominant_order == pytest.approx(2.0)
    assert np.nanmax(orders.amplitude) == pytest.approx(40.0, rel=0.05)
    # Campbell: the ray ω = 2·Ω, its peak frequency rising with the speed.
    peaks = orders.frequencies[np.nanargmax(orders.campbell, axis=0)]
    np.testing.assert_allclose(peaks, 2.0 * orders.speeds, atol=2 * (
        orders.frequencies[1] - orders.frequencies[0]) + 2.0 * (
        orders.speeds[1] - orders.speeds[0]))


def test_simulated_run_up_is_dominated_by_its_engine_order(recording):
    orders = recording['result'].computed['orders']
    assert orders.dominant_order == pytest.approx(2.0, abs=0.06)


def test_headless_view_without_save_writes_beside_the_mcap(tmp_path):
    path = tmp_path / 'short.mcap'
    write_mcap(path, runup(seconds=0.3))
    result = view.view(path, environ=HEADLESS)
    assert not result.spawned
    assert result.path == str(tmp_path / 'short.rrd')
    assert 'no display' in result.message
    assert verify(result.path).returncode == 0


def test_a_viewer_that_never_listens_is_given_up_for_a_file(tmp_path, monkeypatch):
    # A display is set but the spawned viewer dies at once (rr.spawn still returns):
    # simulated by a spawn that does nothing, on a port where nothing listens.
    from rerun_kit import free_port
    calls = []
    monkeypatch.setattr(view.rr, 'spawn', lambda **kwargs: calls.append(kwargs))
    monkeypatch.setattr(view, 'VIEWER_PORT', free_port())
    monkeypatch.setattr(view, 'SPAWN_TIMEOUT', 1.0)
    path = tmp_path / 'dead.mcap'
    write_mcap(path, runup(seconds=0.2))
    result = view.view(path, environ={'DISPLAY': ':999'})
    assert len(calls) == 1 and calls[0]['port'] == view.VIEWER_PORT
    assert not result.spawned and 'does not listen' in result.message
    assert result.path == str(tmp_path / 'dead.rrd')
    assert verify(result.path).returncode == 0


def test_a_recording_of_this_package_is_read_and_viewed(tmp_path):
    # `drivetrain-sim simulate` writes what the node publishes, through the node's
    # Recorder: read it back by suffix under its namespace, and view it.
    from drivetrain_sim.ros.simulate import simulate
    scenario = tmp_path / 'short.yaml'
    scenario.write_text('duration: 0.6\ninterpolation: linear\npoints:\n'
                        '  - {time: 0.0, throttle: 0.3}\n  - {time: 0.6, throttle: 0.5}\n')
    mcap_path = tmp_path / 'short.mcap'
    summary = simulate(str(scenario), out=str(mcap_path), namespace='/car')
    assert mcap_input.namespaces(mcap_path) == ['/car/']
    run = mcap_input.read_run(mcap_path)
    ticks = summary['ticks']
    assert run.namespace == '/car' and len(run.engine_angle) == ticks
    assert run.topics['/car/drivetrain/joint_states'] == ticks
    assert len(run.shaft_torque) == ticks and len(run.throttle) > 0
    assert run.engine_angle.time[0] == 0.0
    assert np.allclose(np.diff(run.engine_angle.time), 1e-3, atol=1e-9)
    # The Float64 topics' log times land on the joint_states stamps; the twist
    # of drivetrain/absorber_state is φn − φ1 of drivetrain/joint_states.
    np.testing.assert_array_equal(run.shaft_torque.time, run.engine_angle.time)
    np.testing.assert_allclose(run.absorber_twist.value,
                               run.absorber_angle.value - run.engine_angle.value, atol=1e-12)
    assert np.all(run.throttle.value >= 0.3 - 1e-12) and np.all(run.throttle.value <= 0.5)
    result = view.view(mcap_path, save=tmp_path / 'short.rrd', environ=HEADLESS)
    assert verify(result.path).returncode == 0
    temporal, _ = read_rrd(result.path)
    np.testing.assert_array_equal(temporal['/torque/shaft'][1], run.shaft_torque.value)

"""
The recorder: files read back by independent readers, parameters, flushing and errors.

No ROS graph: rclpy.serialization works without rclpy.init(). Every file is
real and is read back with rosbags (AnyReader and its own CDR decoder), the
mcap library's readers and `rerun mcap check`.
"""

import datetime
import errno
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import textwrap
import threading
import time

from drivetrain_sim.core.errors import os_error_line
from drivetrain_sim.files import cdr
from drivetrain_sim.ros import recorder as recording
from drivetrain_sim.files.msg_definitions import DELIMITER, dependencies, message_definition
from drivetrain_sim.files.msg_definitions import split_definition, topic_type_hash
from drivetrain_sim.ros.recorder import default_path, qos_yaml, read_parameters, Recorder
from drivetrain_sim.ros.messages import OUTPUT_QOS
from mcap.reader import make_reader, NonSeekingReader
import pytest
from rclpy.qos import QoSProfile
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

JOINTS = '/ns/drivetrain/joint_states'
SHAFT = '/ns/drivetrain/shaft_torque'
RERUN = Path(sys.executable).with_name('rerun')
TYPESTORE = get_typestore(Stores.ROS2_KILTED)


def joint_state(i):
    """Return a JointState whose values say which message it is (all arrays filled)."""
    msg = JointState()
    msg.header.stamp.sec = i // 1000
    msg.header.stamp.nanosec = (i % 1000) * 1_000_000
    msg.header.frame_id = f'frame{i % 7}'
    msg.name = ['engine', 'vehicle', 'absorber']
    msg.position = [i * 0.5, -i * 0.25, i + 0.125]
    msg.velocity = [196.0 + i, 1.5, -i * 1e-3]
    msg.effort = [50.0, i * 2.0, -1.0e6]
    return msg


def record(path, n, **kwargs):
    """Record n JointState and n Float64 messages at 1 ms; return the closed status."""
    kwargs.setdefault('parameters', {'absorber.inertia': 0.005})
    with Recorder(path, **kwargs) as rec:
        rec.add_topic(JOINTS, 'sensor_msgs/msg/JointState', qos=OUTPUT_QOS)
        rec.add_topic(SHAFT, 'std_msgs/msg/Float64')
        for i in range(n):
            assert rec.write(JOINTS, joint_state(i), i * 1_000_000)
            assert rec.write(SHAFT, Float64(data=i * 1.5 - 7.0), i * 1_000_000 + 1)
    return rec.status()


def read_rosbags(path):
    """Return {topic: [(log_time, decoded message)]} read by rosbags' AnyReader."""
    out = {}
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (timestamp, reader.deserialize(raw, connection.msgtype)))
    return out


def installed_msg(type_name):
    """Read an installed .msg straight from the venv's share directory."""
    package, _, name = type_name.split('/')
    return (Path(sys.prefix) / 'share' / package / 'msg' / f'{name}.msg').read_text()


def without_comments(text):
    """Return the non-empty, non-comment lines of a definition (delimiters kept)."""
    lines = [line.split('#')[0].rstrip() for line in text.splitlines()]
    return '\n'.join(line for line in lines if line)


# ------------------------------------------------------------------ schema text


def test_joint_state_definition_is_rosbag2s_layout():
    text = message_definition('sensor_msgs/msg/JointState')
    expected = (installed_msg('sensor_msgs/msg/JointState')
                + f'\n{DELIMITER}\nMSG: std_msgs/Header\n'
                + installed_msg('std_msgs/msg/Header')
                + f'\n{DELIMITER}\nMSG: builtin_interfaces/Time\n'
                + installed_msg('builtin_interfaces/msg/Time'))
    assert text == expected
    assert without_comments(text) == textwrap.dedent("""\
        std_msgs/Header header
        string[] name
        float64[] position
        float64[] velocity
        float64[] effort
        ================================================================================
        MSG: std_msgs/Header
        builtin_interfaces/Time stamp
        string frame_id
        ================================================================================
        MSG: builtin_interfaces/Time
        int32 sec
        uint32 nanosec""")
    assert message_definition('sensor_msgs/JointState') == text


def test_dependencies_once_depth_first_sorted_and_package_relative():
    # rosbag2's example: the root without a delimiter, then each dependency once.
    assert message_definition('std_msgs/msg/Float64') == installed_msg('std_msgs/msg/Float64')
    names = [name for name, _ in split_definition(
        message_definition('diagnostic_msgs/msg/DiagnosticArray'))]
    assert names == ['', 'diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue',
                     'std_msgs/Header', 'builtin_interfaces/Time']
    names = [name for name, _ in split_definition(
        message_definition('rcl_interfaces/msg/ParameterEvent'))]
    assert names == ['', 'builtin_interfaces/Time', 'rcl_interfaces/Parameter',
                     'rcl_interfaces/ParameterValue']
    text = 'uint8 FOO=1\n# Bar[] not_a_field\nBar[<=3] bars\npkg/Baz baz  # comment\nstring s\n'
    assert dependencies(text, 'pkg') == ['pkg/Bar', 'pkg/Baz']
    assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', topic_type_hash('sensor_msgs/msg/JointState'))


def test_unknown_type_is_refused_at_add_topic(tmp_path):
    with Recorder(tmp_path / 'run.mcap') as rec:
        with pytest.raises(ValueError, match='no_such_pkg'):
            rec.add_topic('/x', 'no_such_pkg/msg/Thing')
        with pytest.raises(ValueError, match='not a ROS message type'):
            rec.add_topic('/x', 'Float64')
    assert rec.status()['state'] == 'closed'


def test_qos_yaml_is_rosbag2s():
    assert qos_yaml(None) == ''
    infinite = ['    sec: 9223372036', '    nsec: 854775807']
    assert qos_yaml(OUTPUT_QOS).splitlines() == [
        '- history: keep_last', '  depth: 100', '  reliability: reliable',
        '  durability: volatile', '  deadline:', *infinite, '  lifespan:', *infinite,
        '  liveliness: system_default', '  liveliness_lease_duration:', *infinite,
        '  avoid_ros_namespace_conventions: false']
    from rclpy.duration import Duration
    assert '  deadline:\n    sec: 1\n    nsec: 500000000' in qos_yaml(
        QoSProfile(depth=1, deadline=Duration(seconds=1.5)))


# ------------------------------------------------------------------ round trip


def test_recorded_values_read_back_by_rosbags(tmp_path):
    path = tmp_path / 'run.mcap'
    n = 400
    status = record(path, n)
    assert status['state'] == 'closed' and status['error'] is None
    assert status['written'] == 2 * n and status['dropped'] == 0 and status['queue'] == 0
    assert status['path'] == status['file'] == str(path)
    assert path.exists() and not Path(str(path) + '.part').exists()
    got = read_rosbags(path)
    assert sorted(got) == [JOINTS, SHAFT]
    assert len(got[JOINTS]) == len(got[SHAFT]) == n
    for i, ((t_j, msg), (t_s, shaft)) in enumerate(zip(got[JOINTS], got[SHAFT])):
        want = joint_state(i)
        assert t_j == i * 1_000_000 and t_s == i * 1_000_000 + 1
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (
            want.header.stamp.sec, want.header.stamp.nanosec)
        assert msg.header.frame_id == want.header.frame_id
        assert msg.name == list(want.name)
        assert msg.position.tolist() == list(want.position)
        assert msg.velocity.tolist() == list(want.velocity)
        assert msg.effort.tolist() == list(want.effort)
        assert shaft.data == i * 1.5 - 7.0


def test_file_is_what_rosbag2_writes(tmp_path):
    path = tmp_path / 'run.mcap'
    record(path, 50)
    with open(path, 'rb') as file:
        reader = make_reader(file)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert sorted(schemas) == ['rcl_interfaces/msg/ParameterEvent',
                                   'sensor_msgs/msg/JointState', 'std_msgs/msg/Float64']
        for name, schema in schemas.items():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == message_definition(name)
        channels = {c.topic: c for c in summary.channels.values()}
        for channel in channels.values():
            assert channel.message_encoding == 'cdr'
            assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert channels[JOINTS].metadata['offered_qos_profiles'] == qos_yaml(OUTPUT_QOS)
        assert channels[SHAFT].metadata['offered_qos_profiles'] == ''
        assert channels[JOINTS].metadata['topic_type_hash'] == topic_type_hash(
            'sensor_msgs/msg/JointState')
        stats = summary.statistics
        assert stats.message_count == 100 and stats.channel_count == 3
        assert stats.chunk_count >= 1
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        sequences = [m.sequence for _, c, m in reader.iter_messages(topics=[JOINTS])]
        assert sequences == list(range(1, 51))
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos[SHAFT] == [] and qos[JOINTS][0].depth == 100


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
def test_rerun_mcap_check_passes(tmp_path, compression):
    path = tmp_path / 'run.mcap'
    record(path, 200, compression=compression, chunk_size=4096)
    result = subprocess.run(['timeout', '60', str(RERUN), 'mcap', 'check', str(path)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    for topic in (JOINTS, SHAFT):
        assert re.search(rf'^ok\s.*{re.escape(topic)}', result.stdout, re.M), result.stdout


def test_exact_cdr_lengths(tmp_path):
    """serialize_message pads after empty sequences; the file holds the message only."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import deserialize_message, serialize_message
    cases = [
        ('sensor_msgs/msg/JointState', JointState()),
        ('sensor_msgs/msg/JointState', JointState(name=['a'], position=[1.0])),
        ('sensor_msgs/msg/JointState', joint_state(3)),
        ('rcl_interfaces/msg/ParameterEvent', recording.parameter_event(
            {'a': 1.0, 'b': [1, 2], 'c': 'x', 'd': True, 'e': b'ab', 'f': ['s']}, 5, '/n')),
        ('diagnostic_msgs/msg/DiagnosticArray', DiagnosticArray(status=[
            DiagnosticStatus(name='x', values=[KeyValue(key='k', value='v')]),
            DiagnosticStatus()])),
        ('std_msgs/msg/Float64', Float64(data=2.0)),
    ]
    padded = 0
    for type_name, msg in cases:
        data = serialize_message(msg)
        end = cdr.cdr_length(type_name)(data)
        padded += end < len(data)
        assert end <= len(data)
        assert deserialize_message(data[:end], type(msg)) == msg
        TYPESTORE.deserialize_cdr(data[:end], type_name)     # strict: at most 3 spare bytes
    assert padded >= 3          # the padding this works around is real
    path = tmp_path / 'run.mcap'
    with Recorder(path) as rec:
        rec.add_topic(JOINTS, 'sensor_msgs/msg/JointState')
        rec.write(JOINTS, JointState(name=['a'], position=[4.0]), 1)
        rec.parameter_change({'absorber.enabled': False}, 2)
    got = read_rosbags(path)
    assert got[JOINTS][0][1].position.tolist() == [4.0]
    assert got[JOINTS][0][1].velocity.tolist() == []


# ------------------------------------------------------------------ parameters


def test_parameters_and_timestamped_changes(tmp_path):
    path = tmp_path / 'run.mcap'
    initial = {'absorber.inertia': 0.005, 'absorber.enabled': True, 'timing.mode': 'realtime',
               'load.coefficients': [0.01, 0.3], 'count': 3}
    with Recorder(path, parameters=initial, node_name='/ns/drivetrain_sim') as rec:
        rec.add_topic(SHAFT, 'std_msgs/msg/Float64')
        rec.write(SHAFT, Float64(data=1.0), 10)
        assert rec.parameter_change({'absorber.inertia': 0.006}, 1_500_000_000)
        assert rec.parameter_change({'absorber.enabled': False, 'absorber.stiffness': 210.0},
                                    2_250_000_001)
    assert read_parameters(path) == (initial, [
        (1_500_000_000, {'absorber.inertia': 0.006}),
        (2_250_000_001, {'absorber.enabled': False, 'absorber.stiffness': 210.0})])
    with open(path, 'rb') as file:
        records = {m.name: m.metadata for m in make_reader(file).iter_metadata()}
    assert records['drivetrain_sim.parameters'] == {k: json.dumps(v) for k, v in initial.items()}
    assert records['drivetrain_sim.recording'] == {'written': '3', 'dropped': '0'}
    # Under the node's own namespace, as a ROS user looks for it.
    events = read_rosbags(path)['/ns/drivetrain_sim/parameter_changes']
    stamp, event = events[1]
    assert stamp == 2_250_000_001
    assert (event.stamp.sec, event.stamp.nanosec) == (2, 250_000_001)
    assert event.node == '/ns/drivetrain_sim'
    assert [(p.name, p.value.type) for p in event.changed_parameters] == [
        ('absorber.enabled', 1), ('absorber.stiffness', 3)]


# ------------------------------------------------------------------ flushing


def test_flush_period_makes_the_part_file_readable(tmp_path):
    path = tmp_path / 'run.mcap'
    rec = Recorder(path, parameters={'a': 1}, flush_period=0.1)
    rec.add_topic(SHAFT, 'std_msgs/msg/Float64')
    for i in range(30):
        rec.write(SHAFT, Float64(data=float(i)), i)
    deadline = time.monotonic() + 30                # a guard only
    while rec.status()['flushed'] < 30 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.status()['flushed'] == 30
    with open(str(path) + '.part', 'rb') as file:
        values = []
        try:
            for _, channel, message in NonSeekingReader(file).iter_messages(
                    log_time_order=False):
                values.append(message.log_time)
        except Exception:  # noqa: B902 - the open end of the file
            pass
    assert values == list(range(30))
    assert read_parameters(str(path) + '.part') == ({'a': 1}, [])
    rec.close()


# ------------------------------------------------------------------ paths


def test_default_path_under_ros_home(tmp_path, monkeypatch):
    monkeypatch.delenv('ROS_HOME', raising=False)
    monkeypatch.setenv('HOME', str(tmp_path))
    now = datetime.datetime(2024, 5, 6, 7, 8, 9)
    assert default_path(now=now) == str(tmp_path / '.ros/drivetrain_sim/run-20240506-070809.mcap')
    assert (tmp_path / '.ros/drivetrain_sim').is_dir()
    monkeypatch.setenv('ROS_HOME', str(tmp_path / 'rh'))
    assert default_path(now=now) == str(tmp_path / 'rh/drivetrain_sim/run-20240506-070809.mcap')
    assert default_path(tmp_path / 'd', now=now) == str(tmp_path / 'd/run-20240506-070809.mcap')
    # Two recorders in the same second get two files.
    first, second = Recorder(), Recorder()
    names = [first.close()['path'], second.close()['path']]
    assert names[0] != names[1]
    for name in names:
        assert re.fullmatch(re.escape(str(tmp_path / 'rh/drivetrain_sim') + '/')
                            + r'run-\d{8}-\d{6}(-\d+)?\.mcap', name)
        assert Path(name).exists()


def test_existing_file_is_kept_unless_overwrite(tmp_path):
    path = tmp_path / 'run.mcap'
    path.write_bytes(b'earlier run')
    rec = Recorder(path)
    assert rec.status()['state'] == 'error'
    assert rec.status()['error'] == f'{path}: File exists [EEXIST]'
    rec.close()
    assert path.read_bytes() == b'earlier run'
    status = record(path, 3, overwrite=True)
    assert status['state'] == 'closed' and len(read_rosbags(path)[JOINTS]) == 3


# ------------------------------------------------------------------ errors


def unwritable_cases(tmp_path):
    """Paths that fail even for root here, with the errno each gives."""
    (tmp_path / 'a_file').write_text('')
    return [
        (tmp_path / 'a_file' / 'run.mcap', str(tmp_path / 'a_file'), 'Not a directory'),
        (Path('/proc/drivetrain_sim_test/run.mcap'), '/proc/drivetrain_sim_test',
         'No such file or directory'),
        (Path('/sys/drivetrain_sim_test.mcap'), '/sys/drivetrain_sim_test.mcap.part', None),
        (Path('/dev/full'), '/dev/full', 'No space left on device'),
    ]


def test_unwritable_paths_go_to_error_without_raising(tmp_path):
    for path, named, text in unwritable_cases(tmp_path):
        rec = Recorder(path, parameters={'a': 1.0})
        rec.add_topic(SHAFT, 'std_msgs/msg/Float64')
        accepted = [rec.write(SHAFT, Float64(data=float(i)), i) for i in range(25)]
        assert not rec.parameter_change({'a': 2.0}, 30)
        status = rec.close()
        assert status['state'] == 'error', (path, status)
        assert status['error'].startswith(f'{named}: '), status['error']
        if text is not None:
            assert text in status['error']
        assert not any(accepted)
        assert status['dropped'] == 26 and status['written'] == 0
        assert rec.close() == status          # idempotent, still no exception


def test_chmod_read_only_directory_stops_only_non_root(tmp_path):
    # A chmod 0o500 directory stops other users, not root (CAP_DAC_OVERRIDE): as root
    # the recording works, which is why the error tests use the paths above.
    directory = tmp_path / 'ro'
    directory.mkdir()
    directory.chmod(0o500)
    status = record(directory / 'run.mcap', 2)
    if os.geteuid() == 0:
        assert status['state'] == 'closed'
    else:
        assert status['state'] == 'error' and 'Permission denied' in status['error']


CHILD_FILE_LIMIT = """
import json, resource, signal, sys
from drivetrain_sim.ros.recorder import Recorder
from std_msgs.msg import Float64
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
rec = Recorder(sys.argv[1], compression='none', chunk_size=4096, flush_period=0.05)
rec.add_topic('/f', 'std_msgs/msg/Float64')
resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))   # the disk is full at 64 KiB
accepted = 0
for i in range(20000):
    accepted += rec.write('/f', Float64(data=float(i)), i)
    if i % 500 == 0:
        import time; time.sleep(0.02)
status = rec.close()
status['accepted'] = accepted
print(json.dumps(status))
"""


def test_disk_full_during_the_run(tmp_path):
    """The file stops growing mid-run: error state, the loop goes on, all counted."""
    path = tmp_path / 'run.mcap'
    result = subprocess.run([sys.executable, '-c', CHILD_FILE_LIMIT, str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    status = json.loads(result.stdout)
    assert status['state'] == 'error'
    assert status['error'] == f'{path}.part: File too large [EFBIG]'
    assert status['written'] + status['dropped'] == 20000
    assert 0 < status['written'] == status['flushed'] < status['accepted'] < 20000
    from drivetrain_sim.files.recover import recover
    result = recover(str(path) + '.part')
    assert result['messages'] >= status['flushed']
    assert [m.data for _, m in read_rosbags(result['dst'])['/f']] == [
        float(i) for i in range(result['messages'])]


def test_write_never_raises(tmp_path):
    rec = Recorder(tmp_path / 'run.mcap')
    rec.add_topic(SHAFT, 'std_msgs/msg/Float64')
    assert not rec.write('/never/added', Float64(data=1.0), 0)
    assert not rec.write(['unhashable'], Float64(data=1.0), 0)
    assert rec.write(SHAFT, object(), 1)                   # refused on the writer thread
    assert rec.write(SHAFT, Float64(data=2.0), 'not a time')
    assert rec.write(SHAFT, Float64(data=3.0))             # log time: now
    assert rec.write(SHAFT, b'\x00\x01\x00\x00' + bytes(8), 5)   # CDR bytes as they are
    status = rec.close()
    assert status['state'] == 'closed'
    assert (status['written'], status['dropped']) == (2, 4)
    assert not rec.write(SHAFT, Float64(data=4.0), 6)      # after close
    assert rec.status()['dropped'] == 5
    assert [m.data for _, m in read_rosbags(tmp_path / 'run.mcap')[SHAFT]] == [0.0, 3.0]


def test_queue_overflow_counts_drops_exactly(tmp_path, monkeypatch):
    entered, release = threading.Event(), threading.Event()
    real = recording.serialize_message

    def stalled(msg):
        entered.set()
        assert release.wait(10)
        return real(msg)

    monkeypatch.setattr(recording, 'serialize_message', stalled)
    rec = Recorder(tmp_path / 'run.mcap', queue_size=5)
    rec.add_topic(SHAFT, 'std_msgs/msg/Float64')
    assert rec.write(SHAFT, Float64(data=0.0), 0)
    assert entered.wait(10)                    # the writer holds message 0
    results = [rec.write(SHAFT, Float64(data=float(i)), i) for i in range(1, 13)]
    assert results == [True] * 5 + [False] * 7
    status = rec.status()
    assert (status['queue'], status['dropped'], status['state']) == (5, 7, 'recording')
    release.set()
    status = rec.close()
    assert (status['written'], status['dropped']) == (6, 7)
    assert [m.data for _, m in read_rosbags(tmp_path / 'run.mcap')[SHAFT]] == [
        0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


def test_error_text_names_errno(tmp_path):
    """The recorder's error line (core.errors.os_error_line) names the path and the errno."""
    error = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert os_error_line(error, '/x/run.mcap.part') == \
        '/x/run.mcap.part: No space left on device [ENOSPC]'

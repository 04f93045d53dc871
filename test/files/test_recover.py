"""
recover(): a killed recording becomes a complete file that independent readers open.

A subprocess records and is killed with SIGKILL; files cut at chosen bytes
stand in for every other way a writer can stop mid-record.
"""

from pathlib import Path
import select
import signal
import subprocess
import sys
import time

from drivetrain_sim.ros.recorder import read_parameters, Recorder
from drivetrain_sim.files.recover import default_destination, recover, RECOVERY_METADATA
from mcap.reader import make_reader, NonSeekingReader
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import Float64

RERUN = Path(sys.executable).with_name('rerun')
TYPESTORE = get_typestore(Stores.ROS2_KILTED)

CHILD = """
import sys, time
from drivetrain_sim.ros.recorder import Recorder
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
rec = Recorder(sys.argv[1], parameters={'absorber.inertia': 0.005}, flush_period=0.5)
rec.add_topic('/joints', 'sensor_msgs/msg/JointState')
rec.add_topic('/shaft', 'std_msgs/msg/Float64')
i, flushed = 0, -1
while True:
    msg = JointState(name=['engine'], position=[float(i)], velocity=[1.0], effort=[2.0])
    rec.write('/joints', msg, i * 1_000_000)
    rec.write('/shaft', Float64(data=float(i)), i * 1_000_000)
    if i == 100:
        rec.parameter_change({'absorber.inertia': 0.006}, i * 1_000_000)
    i += 1
    if rec.status()['flushed'] != flushed:
        flushed = rec.status()['flushed']
        print(flushed, flush=True)
    time.sleep(0.001)
"""


def read_rosbags(path):
    """Return {topic: [decoded message]} read by rosbags' AnyReader."""
    out = {}
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                reader.deserialize(raw, connection.msgtype))
    return out


def non_seeking_messages(path):
    """Return the messages NonSeekingReader gets out of a file before its end."""
    messages = []
    with open(path, 'rb') as file:
        try:
            for _, channel, message in NonSeekingReader(file).iter_messages(
                    log_time_order=False):
                messages.append((channel.topic, message))
        except Exception:  # noqa: B902 - the cut end
            pass
    return messages


def rerun_check(path):
    result = subprocess.run(['timeout', '60', str(RERUN), 'mcap', 'check', str(path)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_sigkill_everything_up_to_the_last_flush_is_recovered(tmp_path):
    path = tmp_path / 'run.mcap'
    child = subprocess.Popen([sys.executable, '-c', CHILD, str(path)],
                             stdout=subprocess.PIPE, text=True)
    flushed, flushes = 0, 0
    started = None
    try:
        while True:
            ready, _, _ = select.select([child.stdout], [], [], 10)
            assert ready, 'the recording child said nothing for 10 s'
            line = child.stdout.readline()
            assert line, 'the recording child ended by itself'
            started = started or time.monotonic()     # it is recording
            flushed, flushes = int(line), flushes + 1
            # Killed once five flushes and a second of samples are out (60 s: a guard).
            if (flushes >= 5 and flushed > 1000) or time.monotonic() - started > 60.0:
                break
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
        child.stdout.close()
    assert child.returncode == -signal.SIGKILL
    assert flushes >= 5 and flushed > 1000          # 0.5-s flushes at ~1 kHz
    part = Path(str(path) + '.part')
    assert part.exists() and not path.exists()
    # What was flushed is readable as it is, in order, without gaps.
    messages = non_seeking_messages(part)
    assert len(messages) >= flushed
    assert [m.log_time for t, m in messages if t == '/shaft'] == [
        i * 1_000_000 for i in range(sum(1 for t, _ in messages if t == '/shaft'))]
    assert read_parameters(part) == ({'absorber.inertia': 0.005},
                                     [(100_000_000, {'absorber.inertia': 0.006})])
    result = recover(part)
    assert result['dst'] == str(path) and not result['complete'] and result['end']
    assert result['messages'] == len(messages) >= flushed
    got = read_rosbags(path)
    joints = [m.position[0] for m in got['/joints']]
    assert joints == [float(i) for i in range(len(joints))]
    assert [m.data for m in got['/shaft']] == [float(i) for i in range(len(got['/shaft']))]
    assert sum(len(v) for v in got.values()) == result['messages']
    assert read_parameters(path) == read_parameters(part)
    rerun_check(path)


def recorded(path, n=600, chunk_size=2048):
    """Record n Float64 messages (value i at i ms) in small chunks; return the path."""
    with Recorder(path, parameters={'absorber.stiffness': 200.0}, chunk_size=chunk_size) as rec:
        rec.add_topic('/shaft', 'std_msgs/msg/Float64')
        for i in range(n):
            rec.write('/shaft', Float64(data=float(i)), i * 1_000_000)
    return path


def test_cut_anywhere_keeps_every_whole_chunk(tmp_path):
    full = recorded(tmp_path / 'full.mcap')
    data = full.read_bytes()
    with open(full, 'rb') as file:
        reader = make_reader(file)
        summary = reader.get_summary()
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        counts = []
        for index in chunks:
            counts.append(sum(1 for _, _, m in reader.iter_messages(log_time_order=False)
                              if index.message_start_time <= m.log_time
                              <= index.message_end_time))
    assert len(chunks) >= 4
    cuts = {
        'inside the first chunk': (chunks[0].chunk_start_offset + 20, 0),
        'right after chunk 2': (chunks[1].chunk_start_offset + chunks[1].chunk_length,
                                sum(counts[:2])),
        'inside chunk 3': (chunks[2].chunk_start_offset + chunks[2].chunk_length // 2,
                           sum(counts[:2])),
        'in the summary': (len(data) - 100, sum(counts)),
    }
    for name, (cut, expected) in cuts.items():
        part = tmp_path / f'cut{cut}.mcap.part'
        part.write_bytes(data[:cut])
        result = recover(part)
        assert result['messages'] >= expected, name
        values = [m.data for m in read_rosbags(result['dst']).get('/shaft', [])]
        assert values == [float(i) for i in range(result['messages'])], name
        assert read_parameters(result['dst'])[0] == {'absorber.stiffness': 200.0}, name
        assert result['metadata'][0] == 'drivetrain_sim.parameters'
    rerun_check(result['dst'])


def test_complete_file_is_copied_whole(tmp_path):
    full = recorded(tmp_path / 'run.mcap', n=50)
    result = recover(full)
    assert result == {'messages': 50, 'topics': {'/shaft': 50},
                      'metadata': ['drivetrain_sim.parameters', 'drivetrain_sim.recording'],
                      'dst': str(tmp_path / 'run.recovered.mcap'), 'complete': True,
                      'end': 'footer'}
    with open(result['dst'], 'rb') as file:
        reader = make_reader(file)
        assert reader.get_header().profile == 'ros2'
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        original = list(make_reader(open(full, 'rb')).iter_messages())
        copied = list(reader.iter_messages())
    assert records[RECOVERY_METADATA]['source'] == str(full)
    assert records[RECOVERY_METADATA]['end'] == 'footer'
    assert [(c.topic, c.metadata, s.data, m.data, m.log_time, m.sequence)
            for s, c, m in copied] == [
        (c.topic, c.metadata, s.data, m.data, m.log_time, m.sequence) for s, c, m in original]


def test_destinations_and_refusals(tmp_path):
    assert default_destination('/d/run.mcap.part') == '/d/run.mcap'
    assert default_destination('/d/run.mcap') == '/d/run.recovered.mcap'
    assert default_destination('/d/run.bin') == '/d/run.bin.recovered.mcap'
    full = recorded(tmp_path / 'run.mcap', n=5)
    (tmp_path / 'other.mcap').write_bytes(b'')
    with pytest.raises(FileExistsError):
        recover(full, dst=tmp_path / 'other.mcap')
    assert recover(full, dst=tmp_path / 'other.mcap', overwrite=True)['messages'] == 5
    with pytest.raises(ValueError, match='onto itself'):
        recover(full, dst=full, overwrite=True)
    (tmp_path / 'junk.mcap.part').write_bytes(b'not an mcap file at all')
    with pytest.raises(ValueError, match='not an MCAP file'):
        recover(tmp_path / 'junk.mcap.part')
    (tmp_path / 'empty.mcap.part').write_bytes(b'')
    with pytest.raises(ValueError, match='no MCAP header'):
        recover(tmp_path / 'empty.mcap.part')
    with pytest.raises(FileNotFoundError):
        recover(full, dst=tmp_path / 'missing' / 'run.mcap')
    assert not list(tmp_path.glob('**/*.recovering'))

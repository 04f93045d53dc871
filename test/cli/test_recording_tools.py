"""
`info`, `export` and `analyze`/`tune --config REC.mcap` on a real node recording.

One drivetrain_node process records a short fast-mode run; the commands run
as subprocesses on it, and what they print or write is held against the
file read independently (rosbags' reader and deserializer, csv, pyarrow).
"""

import csv
import json
import math
import os
from pathlib import Path
import subprocess
import sys

import pyarrow.parquet as pq
import pytest
from rosbags.highlevel import AnyReader

BIN = Path(sys.executable).parent
JN, MEAN = 0.007, 50.0


def tool(*args):
    """Run drivetrain-sim; return the CompletedProcess."""
    return subprocess.run([str(BIN / 'drivetrain-sim'), *args], capture_output=True,
                          text=True, timeout=120, env=dict(os.environ))


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """Record a 0.3-s fast-mode run of the real node with a non-default absorber."""
    path = tmp_path_factory.mktemp('rec') / 'run.mcap'
    out = subprocess.run(
        [str(BIN / 'drivetrain_node'), '--ros-args', '-p', 'timing.mode:=fast',
         '-p', 'timing.duration:=0.3', '-p', 'recording.enabled:=true',
         '-p', f'recording.path:={path}', '-p', f'absorber.inertia:={JN}',
         '-p', f'engine.mean_torque:={MEAN}'],
        capture_output=True, text=True, timeout=60, env=dict(os.environ))
    assert out.returncode == 0, out.stderr[-2000:]
    return path


def read_joint_states(path):
    """[(log_time, position, velocity, effort)] and shaft torques, by rosbags."""
    joints, shaft = [], []
    with AnyReader([Path(path)]) as reader:
        for connection, log_time, raw in reader.messages():
            if connection.topic == '/drivetrain/joint_states':
                m = reader.deserialize(raw, connection.msgtype)
                joints.append((log_time, list(m.position), list(m.velocity), list(m.effort)))
            elif connection.topic == '/drivetrain/shaft_torque':
                shaft.append(reader.deserialize(raw, connection.msgtype).data)
    joints.sort(key=lambda row: row[0])
    return joints, shaft


def test_analyze_and_tune_take_the_recordings_parameters(recording):
    got = tool('analyze', '--config', str(recording), '--json')
    assert got.returncode == 0, got.stderr
    result = json.loads(got.stdout)
    assert result['parameters']['absorber_inertia'] == JN
    assert result['parameters']['absorber_frequency_rad_s'] == pytest.approx(
        math.sqrt(200.0 / JN), rel=1e-12)
    same = json.loads(tool('analyze', '--set', f'absorber.inertia={JN}', '--json').stdout)
    # The same as typing the recording's values: modes and response, number for number.
    for key in ('parameters', 'with_absorber', 'without_absorber', 'frequency_response'):
        assert result[key] == same[key], key
    assert result['ignored_parameters'] == []
    tuned = tool('tune', '--config', str(recording), '--json')
    assert tuned.returncode == 0, tuned.stderr
    assert json.loads(tuned.stdout)['parameters']['absorber_inertia'] == JN


def test_info_reports_duration_parameters_and_peaks(recording):
    got = tool('info', str(recording), '--json')
    assert got.returncode == 0, got.stderr
    info = json.loads(got.stdout)
    joints, shaft = read_joint_states(recording)
    assert info['samples'] == len(joints) == 300
    assert info['duration'] == pytest.approx((joints[-1][0] - joints[0][0]) / 1e9, abs=1e-9)
    assert info['non_default']['absorber.inertia'] == [JN, 0.005]
    assert info['non_default']['engine.mean_torque'] == [MEAN, 0.0]
    peak = next(p for p in info['peaks'] if p['quantity'] == 'shaft torque M')
    assert (peak['low'], peak['high']) == (min(shaft), max(shaft))
    assert 'shaft torque M, N*m' in tool('info', str(recording)).stdout


def test_info_lists_every_topic_of_the_file_with_its_count(recording):
    """/diagnostics and parameter_changes too: counted here by reading every message."""
    from mcap.reader import make_reader
    counts = {}
    with open(recording, 'rb') as file:
        reader = make_reader(file)
        for channel in reader.get_summary().channels.values():
            counts.setdefault(channel.topic, 0)
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] += 1
    assert '/diagnostics' in counts and '/drivetrain_sim/parameter_changes' in counts
    assert json.loads(tool('info', str(recording), '--json').stdout)['topics'] == counts
    line = next(li for li in tool('info', str(recording)).stdout.splitlines()
                if li.strip().startswith('topics:'))
    assert line.strip() == 'topics: ' + ', '.join(f'{t} {n}' for t, n in sorted(counts.items()))


def test_export_csv_and_parquet_hold_the_recorded_samples(recording, tmp_path):
    out_csv, out_pq = tmp_path / 'run.csv', tmp_path / 'run.parquet'
    got = tool('export', str(recording), '--csv', str(out_csv), '--parquet', str(out_pq))
    assert got.returncode == 0, got.stderr
    joints, shaft = read_joint_states(recording)
    with open(out_csv, newline='', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    parquet = pq.read_table(out_pq).to_pydict()
    assert len(rows) == len(parquet['time_s']) == len(joints)
    start = joints[0][0]
    for k, (log_time, position, velocity, effort) in enumerate(joints):
        for table in (rows[k], {name: values[k] for name, values in parquet.items()}):
            assert float(table['time_s']) == (log_time - start) / 1e9
            assert float(table['engine_speed_rad_s']) == velocity[0]
            assert float(table['vehicle_angle_rad']) == position[1]
            assert float(table['engine_torque_nm']) == effort[0]
            assert float(table['shaft_torque_nm']) == shaft[k]
    assert pq.read_schema(out_pq).metadata[b'unit.shaft_torque_nm'] == b'N*m'
    assert not list(tmp_path.glob('*.part'))
    refused = tool('export', str(recording))
    assert refused.returncode == 2 and 'nothing to write' in refused.stderr

"""
A careless user is never misled: the real commands on real files.

Each test runs `drivetrain-sim` or `drivetrain_node` as a process, as a user
would, and checks what the user reads (one line on stderr, the exit code)
against what the files hold, read back by mcap's own reader.
"""

import json
import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap.writer import Writer
import pytest

from drivetrain_sim.core.parameters import SPECS
from testkit import stop_process, wait_for

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'gaz_paper.yaml'
SCENARIO = ROOT / 'config' / 'scenario_runup_paper.yaml'
BIN = Path(sys.executable).parent
CLI = BIN / 'drivetrain-sim'
NODE = BIN / 'drivetrain_node'


def run(*args, timeout=60, cwd=None):
    """Run a console script; return the CompletedProcess (text)."""
    return subprocess.run([str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=os.environ.copy())


def one_line(done):
    """Check a refused command left one line on stderr and no traceback; return it."""
    lines = [line for line in done.stderr.splitlines() if line.strip()
             and ' WARN ' not in line]            # rerun's own log lines, if any
    assert 'Traceback' not in done.stderr, done.stderr
    assert len(lines) == 1, done.stderr
    return lines[0]


def scenario(path, text):
    """Write a text file (a scenario, a params file) there; return where."""
    path.write_text(text)
    return path


SHORT = '''duration: 0.2
points:
  - {time: 0.0, throttle: 0.3}
  - {time: 0.2, throttle: 0.5}
'''


def messages(path, suffix):
    """Return the (log time, data) of a file's messages on topics ending with suffix."""
    with open(path, 'rb') as file:
        return [(m.log_time, m.data) for _, c, m in make_reader(file).iter_messages()
                if c.topic.endswith(suffix)]


# ------------------------------------------------------------------ unknown names (1)

@pytest.mark.parametrize('command', ['tune', 'analyze'])
def test_sizing_refuses_a_misspelt_set_with_the_closest_name(command):
    done = run(CLI, command, '--set', 'absorbr.inertia=0.01')
    assert done.returncode == 2 and done.stdout == ''
    line = one_line(done)
    assert "unknown parameter 'absorbr.inertia'" in line and 'did you mean absorber.inertia' \
        in line, line


def test_analyze_refuses_a_misspelt_name_in_its_config(tmp_path):
    config = scenario(tmp_path / 'car.yaml', CONFIG.read_text().replace(
        'damping: 0.0           # d:', 'dampng: 0.0           # d:'))
    done = run(CLI, 'analyze', '--config', config)
    assert done.returncode == 2
    assert 'shaft.dampng' in one_line(done) and 'did you mean shaft.damping' in done.stderr


@pytest.mark.parametrize('text, wrong, right', [
    (SHORT.replace('duration', 'duraton'), 'duraton', 'duration'),
    (SHORT.replace('throttle: 0.5', 'throtle: 0.5'), 'throtle', 'throttle'),
    (SHORT + 'parameters: {absorber: {inertai: 0.006}}\n', 'absorber.inertai',
     'absorber.inertia')])
def test_simulate_refuses_unknown_names_in_a_scenario_before_running(tmp_path, text, wrong,
                                                                     right):
    out = tmp_path / 'out.mcap'
    done = run(CLI, 'simulate', scenario(tmp_path / 's.yaml', text), '--out', out)
    assert done.returncode == 2
    line = one_line(done)
    assert repr(wrong) in line and f'did you mean {right}' in line, line
    assert not out.exists() and not Path(str(out) + '.part').exists()


def node(*ros_args, timeout=30):
    """Run drivetrain_node with ros_args (it stops by itself or is refused)."""
    return run(NODE, '--ros-args', *ros_args, timeout=timeout)


def test_node_refuses_a_misspelt_start_parameter():
    # On a refusal the node never runs; were it ignored, it would run the 5 s asked for.
    started = time.monotonic()
    done = node('-p', 'absorbr.inertia:=0.006', '-p', 'timing.mode:=fast',
                '-p', 'timing.duration:=5.0', '-p', 'timing.fast_batch:=1.0')
    assert done.returncode == 2, done.stderr
    line = one_line(done)
    assert "unknown parameter 'absorbr.inertia'" in line and 'did you mean absorber.inertia' \
        in line, line
    assert time.monotonic() - started < 30


def test_node_refuses_a_misspelt_key_of_a_params_file(tmp_path):
    params = scenario(tmp_path / 'p.yaml',
                      '/**:\n  ros__parameters:\n    absorber:\n      inertai: 0.006\n')
    done = node('-r', '__ns:=/rig1', '--params-file', params)
    assert done.returncode == 2, done.stderr
    assert "'absorber.inertai'" in one_line(done) and 'did you mean absorber.inertia' \
        in done.stderr


def test_shipped_params_file_applies_under_a_namespace(tmp_path):
    """config/gaz_paper.yaml (keys '/**') under /rig1: the recording says what ran."""
    path = tmp_path / 'rig1.mcap'
    done = node('-r', '__ns:=/rig1', '--params-file', CONFIG, '-p', 'timing.mode:=fast',
                '-p', 'timing.duration:=0.05', '-p', 'recording.enabled:=true',
                '-p', f'recording.path:={path}')
    assert done.returncode == 0, done.stderr
    with open(path, 'rb') as file:
        (record,) = [m for m in make_reader(file).iter_metadata()
                     if m.name == 'drivetrain_sim.parameters']
    ran = {k: json.loads(v) for k, v in record.metadata.items()}
    assert ran['run.node'] == '/rig1/drivetrain_sim'
    # The file's values, where the built-in car differs (order 2, Mg 0, road load).
    assert (ran['excitation.order'], ran['engine.mean_torque'], ran['load.model'],
            ran['initial.speed'], ran['shaft.damping']) == (0.0, 200.0, 'constant', 196.0, 0.0)
    assert messages(path, '/rig1/drivetrain/joint_states')


# ------------------------------------------------------------------ numbers (2)

def test_node_takes_a_whole_number_for_a_number_parameter(tmp_path):
    """A `1` (an integer to rcl, refused by rclpy for a double) is taken by the node."""
    path = tmp_path / 'one.mcap'
    done = node('-p', 'absorber.inertia:=1', '-p', 'engine.full_load.shaft_speeds:=[100, 600]',
                '-p', 'engine.full_load.torques:=[100, 120]', '-p', 'timing.mode:=fast',
                '-p', 'timing.duration:=0.02', '-p', 'recording.enabled:=true',
                '-p', f'recording.path:={path}')
    assert done.returncode == 0, done.stderr
    with open(path, 'rb') as file:
        (record,) = [m for m in make_reader(file).iter_metadata()
                     if m.name == 'drivetrain_sim.parameters']
    assert json.loads(record.metadata['absorber.inertia']) == 1.0
    assert json.loads(record.metadata['engine.full_load.shaft_speeds']) == [100.0, 600.0]


def test_exponent_and_bare_dot_numbers_are_numbers(tmp_path):
    """`inertia: 6e-3` (PyYAML 1.1: a string) in --config, and 5e-3, 1E3, .5 in --set."""
    config = scenario(tmp_path / 'car.yaml', CONFIG.read_text().replace(
        'inertia: 0.005', 'inertia: 6e-3'))
    done = run(CLI, 'analyze', '--config', config, '--json')
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)['parameters']['absorber_inertia'] == 0.006
    done = run(CLI, 'analyze', '--config', config, '--set', 'absorber.inertia=5e-3',
               '--set', 'absorber.stiffness=1E3', '--set', 'absorber.damping=.5', '--json')
    assert done.returncode == 0, done.stderr
    values = json.loads(done.stdout)['parameters']
    assert (values['absorber_inertia'], values['absorber_stiffness'],
            values['absorber_damping']) == (0.005, 1000.0, 0.5)


def test_a_refused_number_names_bounds_that_can_be_typed_back(tmp_path):
    done = run(CLI, 'simulate', SCENARIO, '--set', 'timing.step=5e-9', '--out',
               tmp_path / 'o.mcap')
    assert done.returncode == 2
    line = one_line(done)
    low, high = line.split('it must be in [')[1].split(']')[0].split(', ')
    # Typed back, the lower bound itself is taken.
    ok = run(CLI, 'simulate', scenario(tmp_path / 's.yaml', SHORT), '--set',
             f'timing.step={low}', '--set', 'publish_rate=1000', '--out', tmp_path / 'o.mcap',
             '--json')
    assert float(low) == 1e-6 and float(high) == 1e-2
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)['parameters']['timing.step'] == 1e-6


def test_scenario_numbers_in_exponent_form(tmp_path):
    text = 'duration: 2e-1\npoints:\n  - {time: 0, throttle: 3e-1}\n  - {time: 2E-1, ' \
           'throttle: .5}\n'
    done = run(CLI, 'simulate', scenario(tmp_path / 's.yaml', text), '--out',
               tmp_path / 'o.mcap', '--json')
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)['ticks'] == 200
    throttles = [struct.unpack('<d', data[4:12])[0]
                 for _, data in messages(tmp_path / 'o.mcap', '/engine/throttle')]
    # The ramp 0.3 -> 0.5 over 0.2 s, one input a tick (CDR: 4-byte header, a double).
    assert abs(throttles[0] - 0.3) < 0.002 and abs(throttles[-1] - 0.5) < 0.002, throttles


# ------------------------------------------------------------------ simulate's answers (4)

def test_simulate_honours_timing_duration_and_lists_every_parameter(tmp_path):
    out = tmp_path / 'o.mcap'
    done = run(CLI, 'simulate', SCENARIO, '--set', 'timing.duration=0.5', '--out', out, '--json')
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result['summary']['duration'] == 0.5 and result['ticks'] == 500
    assert set(result['parameters']) == set(SPECS)
    assert len(messages(out, '/drivetrain/joint_states')) == 500
    assert result['recorder']['written'] == sum(1 for _ in messages(out, ''))


def test_simulate_to_a_full_device_is_refused_before_it_runs():
    done = run(CLI, 'simulate', SCENARIO, '--out', '/dev/full')
    assert done.returncode == 2 and done.stdout == ''
    line = one_line(done)
    assert '/dev/full' in line and '[ENOSPC]' in line, line


@pytest.mark.parametrize('make, says', [
    (lambda d: scenario(d / 'bad.yaml', 'duration: [1,\n points: 2\n'), 'line 3'),
    (lambda d: ROOT / 'README.md', 'not a scenario'),
    (lambda d: d / 'missing.yaml', '[ENOENT]')])
def test_simulate_of_a_file_that_is_not_a_scenario_is_one_line(tmp_path, make, says):
    done = run(CLI, 'simulate', make(tmp_path), '--out', tmp_path / 'o.mcap')
    assert done.returncode == 2
    assert says in one_line(done), done.stderr


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """Write a 0.3-s recording with simulate (the node's topics and metadata)."""
    path = tmp_path_factory.mktemp('rec') / 'run.mcap'
    text = SHORT.replace('0.2', '0.3')
    done = run(CLI, 'simulate', scenario(path.parent / 's.yaml', text), '--out', path)
    assert done.returncode == 0, done.stderr
    return path


def test_analyze_config_of_a_binary_file_is_one_line(recording, tmp_path):
    binary = tmp_path / 'params.yaml'           # an MCAP's bytes under a YAML name
    binary.write_bytes(recording.read_bytes())
    done = run(CLI, 'analyze', '--config', binary)
    assert done.returncode == 2
    assert 'not UTF-8 text' in one_line(done)
    # Under its own name the recording is a configuration: its start parameters.
    done = run(CLI, 'analyze', '--config', recording)
    assert done.returncode == 0, done.stderr


def test_a_truncated_recording_points_to_recover_and_recover_makes_it_whole(tmp_path):
    recording = tmp_path / 'long.mcap'      # 4 s: several chunks of 1 MiB
    done = run(CLI, 'simulate', SCENARIO, '--set', 'timing.duration=4', '--out', recording)
    assert done.returncode == 0, done.stderr
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(recording.read_bytes()[:recording.stat().st_size // 2])
    for command in ('simulate', 'view', 'replay'):
        done = run(CLI, command, cut)
        assert done.returncode == 2, (command, done.stderr)
        assert f'drivetrain-sim recover {cut}' in one_line(done), done.stderr
    fixed = run(CLI, 'recover', cut, '--out', tmp_path / 'fixed.mcap')
    assert fixed.returncode == 0, fixed.stderr
    assert 0 < len(messages(tmp_path / 'fixed.mcap', '')) < len(messages(recording, ''))


def test_a_rosbag2_directory_names_its_mcap_file(recording, tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag_0.mcap').write_bytes(recording.read_bytes())
    for command in ('simulate', 'view'):
        done = run(CLI, command, bag)
        assert done.returncode == 2
        assert str(bag / 'bag_0.mcap') in one_line(done), done.stderr


def test_recover_with_nothing_to_recover_fails_and_writes_nothing(recording, tmp_path):
    part = tmp_path / 'run.mcap.part'
    part.write_bytes(recording.read_bytes()[:100])      # the header, no whole chunk
    done = run(CLI, 'recover', part)
    assert done.returncode == 1
    assert 'nothing to recover' in one_line(done)
    assert not (tmp_path / 'run.mcap').exists()


def test_view_save_to_a_full_device_is_one_line(recording):
    done = run(CLI, 'view', recording, '--save', '/dev/full', timeout=120)
    assert done.returncode == 2
    assert '/dev/full' in one_line(done) and '[ENOSPC]' in done.stderr


def test_ctrl_c_in_simulate_keeps_the_part_never_the_final_name(tmp_path):
    out = tmp_path / 'long.mcap'
    part = Path(str(out) + '.part')
    proc = subprocess.Popen([str(CLI), 'simulate', str(SCENARIO), '--set',
                             'timing.duration=1000', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Interrupted once a first chunk of outputs is in the file (1 MiB chunks).
        wait_for(lambda: part.exists() and part.stat().st_size > 100_000, 60.0,
                 'a first chunk in the .part', interval=0.01)
    finally:
        code, _, stderr = stop_process(proc, signal.SIGINT, timeout=60)
    assert code == 130, stderr
    assert 'Traceback' not in stderr and 'interrupted at t =' in stderr, stderr
    assert not out.exists()
    kept = messages(part, '')                 # a whole MCAP, read back by mcap
    joints = sum(1 for _, data in kept if len(data) > 100)     # JointState, not Float64
    assert 0 < joints < 1_000_000
    assert f'({len(kept)} messages)' in stderr


# ------------------------------------------------------------------ replay (3)

@pytest.mark.parametrize('rate', ['0', '-1', 'nan'])
def test_replay_refuses_a_rate_that_is_not_positive(recording, rate):
    done = run(CLI, 'replay', recording, f'--rate={rate}')
    assert done.returncode == 2 and 'must be a number > 0' in done.stderr


@pytest.mark.parametrize('clock', [[], ['--clock']])
def test_replay_to_nobody_says_so_and_fails(recording, clock):
    started = time.monotonic()
    done = run(CLI, 'replay', recording, '--namespace', '/nobody_here', *clock)
    assert done.returncode == 1
    line = one_line(done)
    assert 'nobody subscribes to' in line and '/nobody_here/engine/throttle' in line, line
    assert time.monotonic() - started < 30


@pytest.mark.parametrize('sig, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_replay_stopped_by_a_signal_is_one_line(recording, sig, code, ros):
    import rclpy
    namespace = f'/nobody_{os.getpid()}_{sig.value}'
    probe = rclpy.create_node('replay_watcher')
    # Started last before `try`: nothing between can fail and leave it running.
    proc = subprocess.Popen([str(CLI), 'replay', str(recording), '--namespace', namespace],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Signalled while it waits for a subscriber: once its publishers are in the graph
        # (its handlers are set before, in cli/main.py), 60 s only as a guard.
        wait_for(lambda: sum(probe.count_publishers(f'{namespace}/engine/{topic}')
                             for topic in ('throttle', 'torque')) > 0, 60.0,
                 "the replay's publishers", interval=0.05)
        assert proc.poll() is None, proc.communicate()[1]
    finally:
        probe.destroy_node()
        code_got, _, stderr = stop_process(proc, sig, timeout=30)
    assert code_got == code, stderr
    assert 'Traceback' not in stderr and len(stderr.strip().splitlines()) == 1, stderr


# ------------------------------------------------------------------ where runs part (8)

def copy_without(src, dst, drop):
    """Copy an MCAP, leaving out the messages for which drop(topic, log_time) is true."""
    with open(src, 'rb') as file, open(dst, 'wb') as out:
        reader = make_reader(file)
        writer = Writer(out)
        writer.start(profile='ros2', library='test')
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, dict(record.metadata))
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if drop(channel.topic, message.log_time):
                continue
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                                schema.data)
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    dict(channel.metadata))
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time)
        writer.finish()


def resimulate(path, *more):
    # The same scratch output for every re-run of a recording: replaced on purpose.
    done = run(CLI, 'simulate', path, '--out', path.with_suffix('.re.mcap'), '--force',
               '--json', *more)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)['divergence']


def test_resimulation_of_its_own_output_is_identical(recording):
    parted = resimulate(recording)
    assert parted['identical'] and parted['compared'] == 300


def test_resimulation_says_where_an_input_timed_out(tmp_path):
    """
    A steady throttle with its inputs taken out of 0.05..0.8 s.

    The recording's node had them; offline the throttle holds (the same
    value) until the inputs go stale, 0.5 s after the last one: the runs part there.
    """
    steady = tmp_path / 'steady.mcap'
    text = 'duration: 1.0\npoints:\n  - {time: 0, throttle: 0.4}\n'
    done = run(CLI, 'simulate', scenario(tmp_path / 's.yaml', text), '--out', steady)
    assert done.returncode == 0, done.stderr
    holed = tmp_path / 'holed.mcap'
    copy_without(steady, holed,
                 lambda topic, t: topic.endswith('engine/throttle') and 5e7 < t < 8e8)
    # Ticks every 1 ms; the last input kept is stamped 0.050 s, so the inputs are stale
    # from the first tick more than input_timeout = 0.5 s after it.
    parted = resimulate(holed)
    assert not parted['identical']
    assert abs(parted['time'] - 0.551) <= 0.0015, parted
    assert 'input timeout' in parted['reason'] and '0.050000' in parted['reason'], parted


def test_resimulation_says_where_an_input_was_taken_at_another_tick(recording, tmp_path):
    """One throttle input left out: the outputs part at the tick after it."""
    one = tmp_path / 'one.mcap'
    copy_without(recording, one,
                 lambda topic, t: topic.endswith('engine/throttle') and t == 120_000_000)
    parted = resimulate(one)
    assert not parted['identical'] and abs(parted['time'] - 0.121) < 1e-9, parted
    assert 'another tick' in parted['reason']
    text = run(CLI, 'simulate', one, '--out', tmp_path / 'x.mcap')
    assert 'identical to the recording up to t = 0.121000 s' in text.stdout


def test_resimulation_with_another_setting_says_so(recording):
    parted = resimulate(recording, '--set', 'absorber.inertia=0.006')
    assert not parted['identical'] and 'absorber.inertia' in parted['reason']


def with_parameter_change(src, dst, time_ns, change):
    """Copy a recording and add one recorded parameter change, as the node records it."""
    from drivetrain_sim.ros.recorder import Recorder
    with open(src, 'rb') as file:
        reader = make_reader(file)
        (record,) = [m for m in reader.iter_metadata() if m.name == 'drivetrain_sim.parameters']
        initial = {k: json.loads(v) for k, v in record.metadata.items()}
        items = list(reader.iter_messages(log_time_order=True))
    with Recorder(dst, parameters=initial, node_name='/drivetrain_sim', blocking=True) as rec:
        for schema, channel, _ in items:
            if channel.topic not in rec._topics:
                rec.add_topic(channel.topic, schema.name)
        for _, channel, message in items:
            if time_ns is not None and message.log_time > time_ns:
                assert rec.parameter_change(change, time_ns)
                time_ns = None
            if not channel.topic.endswith('parameter_changes'):
                rec.write(channel.topic, message.data, message.log_time)


def test_replay_says_it_left_parameter_changes_out(recording, tmp_path):
    changed = tmp_path / 'changed.mcap'
    with_parameter_change(recording, changed, 150_000_000, {'absorber.inertia': 0.006})
    node = subprocess.Popen([str(NODE), '--ros-args', '-r', '__ns:=/rp1'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        done = run(CLI, 'replay', changed, '--namespace', '/rp1', '--rate', '4')
    finally:
        stop_process(node, timeout=30)
    assert done.returncode == 0, done.stderr
    assert '1 recorded parameter changes were not replayed (--parameters replays them)' \
        in done.stderr


def test_replay_parameters_reproduces_a_change_in_lockstep(recording, tmp_path):
    """
    A change at t = 0.15 s, replayed with --clock --parameters to a use_sim_time node.

    The node's own recording must hold it under its namespace, stamped where
    the source has it (between the same two ticks), with its value; and
    re-simulating the node's recording (the change acting from the first
    tick after its stamp) must give the node's outputs bit for bit.
    """
    from drivetrain_sim.ros.recorder import read_parameters
    source = tmp_path / 'source.mcap'
    with_parameter_change(recording, source, 150_000_000, {'absorber.inertia': 0.006})
    recorded = tmp_path / 'node.mcap'
    node = subprocess.Popen([str(NODE), '--ros-args', '-r', '__ns:=/rp2', '-p',
                             'use_sim_time:=true', '-p', 'recording.enabled:=true', '-p',
                             f'recording.path:={recorded}'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        done = run(CLI, 'replay', source, '--namespace', '/rp2', '--clock', '--parameters',
                   '--rate', '4', timeout=120)
    finally:
        stop_process(node, timeout=30)
    assert done.returncode == 0, done.stderr
    assert '1 parameter changes' in done.stdout and 'not replayed' not in done.stderr
    assert [t for t, _ in messages(recorded, '/rp2/drivetrain_sim/parameter_changes')] == \
        [150_000_000]
    assert read_parameters(recorded)[1] == [(150_000_000, {'absorber.inertia': 0.006})]
    assert len(messages(recorded, '/rp2/drivetrain/joint_states')) == 300
    parted = resimulate(recorded)
    assert parted['identical'] and parted['compared'] == 300, parted


def test_resimulation_refuses_a_duration_its_ticks_fix(recording, tmp_path):
    done = run(CLI, 'simulate', recording, '--set', 'timing.duration=5', '--out',
               tmp_path / 'o.mcap')
    assert done.returncode == 2 and 'recorded ticks' in one_line(done)
    assert not (tmp_path / 'o.mcap').exists()


# ------------------------------------------------------------------ options in their terms

@pytest.mark.parametrize('command, args, says', [
    ('tune', ['--max-inertia', '-1'],
     '--max-inertia -1 is not allowed: it must be a number > 0 (kg*m^2)'),
    ('tune', ['--speed-band', '40', '20'],
     '--speed-band 40 20 is not allowed: LO must be below HI (km/h), e.g. --speed-band 20 40'),
    ('tune', ['--speed-band', '0', '20'], '--speed-band 0 20 is not allowed: LO and HI must'),
    ('tune', ['--speed-band', '30', '30'], '--speed-band 30 30 is not allowed: LO must be'),
    ('tune', ['--frequency', '0'], '--frequency 0 is not allowed: it must be a number > 0'),
    ('tune', ['--max-twist', '-0.1'], '--max-twist -0.1 is not allowed'),
    ('tune', ['--runup', '--runup-rate', '0'], '--runup-rate 0 is not allowed'),
    ('tune', ['--runup-step', 'nan'], '--runup-step nan is not allowed'),
    ('tune', ['--order', '-2'], '--order -2 is not allowed'),
    ('analyze', ['--damping-ratio', '-0.1'], '--damping-ratio -0.1 is not allowed'),
    ('analyze', ['--rpm-range', '3000', '500'],
     '--rpm-range 3000 500 is not allowed: LO must be below HI (engine rpm), e.g. '
     '--rpm-range 500 3000'),
])
def test_a_sizing_option_is_refused_in_the_terms_typed(command, args, says):
    """What the user typed and what is allowed, before any work; never swapped in silence."""
    done = run(CLI, command, *args)
    assert done.returncode == 2 and done.stdout == '', done.stderr
    line = one_line(done)
    assert says in line, line
    assert 'mass ratio' not in line


def test_a_speed_band_in_order_is_the_band_tuned():
    done = run(CLI, 'tune', '--speed-band', '20', '40', '--json', timeout=120)
    assert done.returncode == 0, done.stderr
    low, high = json.loads(done.stdout)['band']['vehicle_speed_km_h']
    assert abs(low - 20.0) < 1e-9 and abs(high - 40.0) < 1e-9, (low, high)


# ------------------------------------------------------------------ one overwrite rule

PNG, MCAP, PARQUET = b'\x89PNG', b'\x89MCAP0\r\n', b'PAR1'


def _writers(tmp_path, recording):
    """(name, command line, file it writes, how that file begins) of every writing command."""
    rec = tmp_path / 'rec.mcap'
    rec.write_bytes(recording.read_bytes())
    part = tmp_path / 'cut.mcap.part'
    part.write_bytes(recording.read_bytes()[:len(recording.read_bytes()) * 3 // 4])
    short = scenario(tmp_path / 'short.yaml', SHORT)
    spec = scenario(tmp_path / 'spec.yaml', 'axes:\n  absorber.inertia: [0.005]\n'
                    f'drives: [{short}]\nmetrics: [shaft_torque_max]\n')
    return [
        ('export csv', [CLI, 'export', rec, '--csv', tmp_path / 'o.csv'], tmp_path / 'o.csv',
         b'time'),
        ('export parquet', [CLI, 'export', rec, '--parquet', tmp_path / 'o.parquet'],
         tmp_path / 'o.parquet', PARQUET),
        ('simulate --out', [CLI, 'simulate', short, '--out', tmp_path / 'o.mcap'],
         tmp_path / 'o.mcap', MCAP),
        ('simulate, default name', [CLI, 'simulate', short], tmp_path / 'short-simulated.mcap',
         MCAP),
        ('recover --out', [CLI, 'recover', part, '--out', tmp_path / 'r.mcap'],
         tmp_path / 'r.mcap', MCAP),
        ('recover, default name', [CLI, 'recover', part], tmp_path / 'cut.mcap', MCAP),
        ('view --save', [CLI, 'view', rec, '--save', tmp_path / 'o.rrd'], tmp_path / 'o.rrd',
         b'RR'),
        ('view, no display', [CLI, 'view', rec], tmp_path / 'rec.rrd', b'RR'),
        ('tune --plot', [CLI, 'tune', '--plot', tmp_path / 'p'],
         tmp_path / 'p' / 'tuning_response.png', PNG),
        ('analyze --plot', [CLI, 'analyze', '--plot', tmp_path / 'p'],
         tmp_path / 'p' / 'response.png', PNG),
        ('sweep --plot', [CLI, 'sweep', spec, '--serial', '--out', tmp_path / 's.parquet',
                          '--plot', tmp_path / 'p'],
         tmp_path / 'p' / 'sweep_shaft_torque_max.png', PNG),
        ('sweep --out', [CLI, 'sweep', spec, '--serial', '--out', tmp_path / 't.parquet'],
         tmp_path / 't.parquet', PARQUET),
        ('paper --plot', [CLI, 'paper', '--plot', tmp_path / 'p'], tmp_path / 'p' / 'figure6.png',
         PNG),
    ]


@pytest.mark.parametrize('which', range(13))
def test_no_command_replaces_a_file_without_force(recording, tmp_path, which):
    """Refused before any work, one line naming the file and --force; with it, replaced."""
    name, command, path, magic = _writers(tmp_path, recording)[which]
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(b'old content')
    env = {k: v for k, v in os.environ.items() if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
    done = subprocess.run([str(a) for a in command], capture_output=True, text=True,
                          timeout=180, cwd=tmp_path, env=env)
    assert done.returncode == 2, (name, done.stderr)
    line = one_line(done)
    assert path.name in line and ' exists' in line and line.endswith(
        ': give --force to replace it, or another name'), (name, line)
    assert path.read_bytes() == b'old content', name
    forced = subprocess.run([str(a) for a in command] + ['--force'], capture_output=True,
                            text=True, timeout=180, cwd=tmp_path, env=env)
    assert forced.returncode == 0, (name, forced.stderr)
    assert path.read_bytes().startswith(magic), name


def test_a_sweep_table_of_this_spec_is_completed_one_of_another_is_not_replaced(tmp_path):
    """Resuming loses nothing, so it needs no --force; a table of other designs does."""
    short = scenario(tmp_path / 'short.yaml', SHORT)
    one = scenario(tmp_path / 'one.yaml', f'axes:\n  absorber.inertia: [0.005]\n'
                   f'drives: [{short}]\nmetrics: [shaft_torque_max]\n')
    two = scenario(tmp_path / 'two.yaml', f'axes:\n  absorber.inertia: [0.005, 0.006]\n'
                   f'drives: [{short}]\nmetrics: [shaft_torque_max]\n')
    other = scenario(tmp_path / 'other.yaml', f'axes:\n  absorber.inertia: [0.007]\n'
                     f'drives: [{short}]\nmetrics: [shaft_torque_max]\n')
    out = tmp_path / 't.parquet'
    assert run(CLI, 'sweep', one, '--serial', '--out', out).returncode == 0
    done = run(CLI, 'sweep', two, '--serial', '--out', out)
    assert done.returncode == 0, done.stderr
    assert '1 computed' in done.stdout and '1 already on disk' in done.stdout, done.stdout
    before = out.read_bytes()
    done = run(CLI, 'sweep', other, '--serial', '--out', out)
    assert done.returncode == 2
    assert f'{out} holds 2 rows of another sweep: give --force' in one_line(done)
    assert out.read_bytes() == before


WRITERS = ('export', 'simulate', 'recover', 'view', 'tune', 'analyze', 'sweep', 'paper')


@pytest.mark.parametrize('command', WRITERS + ('demo',))
def test_every_writing_command_states_the_rule_in_its_help(command):
    from drivetrain_sim.cli._output import RULE
    done = run(CLI, command, '--help')
    assert done.returncode == 0
    text = ' '.join(done.stdout.split())
    if command == 'demo':
        assert 'never replaces a file' in text, text
    elif command == 'sweep':
        assert '--force' in text and 'an existing file is never replaced' in text, text
    else:
        assert '--force' in text and RULE in text, text


def test_the_rule_is_in_the_usage_guide():
    from drivetrain_sim.cli._output import RULE
    usage = ' '.join((ROOT / 'docs' / 'usage.md').read_text().split())
    assert RULE in usage
    assert all(f'`{command}`' in usage.split(RULE)[1][:1500] for command in WRITERS)


# ------------------------------------------------------------------ a recorder killed

def test_info_and_simulate_point_at_recover_for_a_part_left_by_a_kill(recording, tmp_path):
    """A SIGKILL leaves RUN.mcap.part and no RUN.mcap: both commands name `recover`."""
    part = tmp_path / 'run.mcap.part'
    part.write_bytes(recording.read_bytes()[:len(recording.read_bytes()) // 2])
    done = run(CLI, 'info', tmp_path / 'run.mcap')
    assert done.returncode == 2
    line = one_line(done)
    assert f'{part} is beside it' in line and f'`drivetrain-sim recover {part}`' in line, line
    done = run(CLI, 'simulate', part, cwd=tmp_path)
    assert done.returncode == 2
    line = one_line(done)
    assert f'drivetrain-sim recover {part}' in line and 'not a scenario' not in line, line
    # Under a name of neither kind, an MCAP file is named as one, not as broken YAML.
    other = tmp_path / 'run.bin'
    other.write_bytes(recording.read_bytes())
    done = run(CLI, 'simulate', other, cwd=tmp_path)
    assert done.returncode == 2 and 'an MCAP recording, not a scenario' in one_line(done)
    assert not list(tmp_path.glob('*simulated*'))


def test_replay_of_a_recording_without_inputs_says_so(tmp_path):
    """A node run on its parameters alone: nothing to replay, one line, exit 2, fast."""
    path = tmp_path / 'alone.mcap'
    done = run(NODE, '--ros-args', '-p', 'timing.mode:=fast', '-p', 'timing.duration:=0.2',
               '-p', 'recording.enabled:=true', '-p', f'recording.path:={path}')
    assert done.returncode == 0, done.stderr[-2000:]
    assert not messages(path, '/engine/throttle') and not messages(path, '/engine/torque')
    started = time.monotonic()
    done = run(CLI, 'replay', path)
    assert done.returncode == 2 and done.stdout == ''
    line = one_line(done)
    assert 'nothing to replay' in line and '--clock replays its ticks alone' in line, line
    assert time.monotonic() - started < 20       # no wait for a subscriber


# ------------------------------------------------------------------ REP 103: rad/s

def test_the_rpm_name_of_the_full_load_speeds_is_refused_with_its_new_name():
    done = run(CLI, 'analyze', '--set', 'engine.full_load.speeds=[600, 4500]')
    assert done.returncode == 2
    line = one_line(done)
    assert "'engine.full_load.speeds' was renamed: give engine.full_load.shaft_speeds, in " \
           'rad/s' in line, line


def test_a_recording_of_rpm_speeds_is_read_as_the_same_table_in_rad_s():
    """A recording made before the rename runs on the same full-load curve."""
    import math
    from drivetrain_sim.core import parameters as P
    from drivetrain_sim.core.loads import EngineMap
    rpm = [500.0, 1500.0, 3000.0, 5000.0]
    torques = [100.0, 160.0, 190.0, 140.0]
    old = P.upgrade({'engine.full_load.speeds': rpm, 'engine.full_load.torques': torques})
    assert 'engine.full_load.speeds' not in old
    assert old['engine.full_load.shaft_speeds'] == pytest.approx(
        [n * 2.0 * math.pi / 60.0 for n in rpm], rel=1e-15)
    upgraded, reference = P.engine_map(old), EngineMap(speeds_rpm=tuple(rpm),
                                                       torques=tuple(torques))
    for w in (0.0, 40.0, 100.0, 157.08, 300.0, 600.0):
        assert abs(upgraded.full_load_torque(w) - reference.full_load_torque(w)) < 1e-9, w


@pytest.mark.parametrize('delay', [0.15, 0.3, 0.6])
def test_ctrl_c_while_the_command_starts_is_one_line(tmp_path, delay):
    """A SIGINT while numpy and scipy still load (or just after) gives one line, exit 130."""
    process = subprocess.Popen([str(CLI), 'paper'], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        stop_process(process)
    if process.returncode == -signal.SIGINT:
        pytest.skip('the signal came before Python took SIGINT over (its default ends the '
                    'process at once)')
    if 'init_import_site' in err:
        # Python's own start-up (the site module), before the first line of the program:
        # the interpreter reports it as a fatal error with its traceback, not the program.
        pytest.skip('the signal came while Python itself started, before the program ran')
    if process.returncode == 0:
        pytest.skip(f'paper finished within {delay} s: nothing left to interrupt')
    assert 'Traceback' not in err, err
    assert process.returncode == 130 and len(err.strip().splitlines()) == 1, err
    assert 'interrupted' in err.lower(), err

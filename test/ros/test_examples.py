"""
examples/ run as a user runs them: scripts against real drivetrain_node processes.

Every script is a subprocess on loopback DDS; what it claims is held against
the node's own recording, read back with rosbags and the mcap reader, and
the closed loop in lockstep is run twice on fresh nodes and compared bit for
bit.
"""

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys

from mcap.reader import make_reader
import pytest

from drivetrain_sim.ros.recorder import read_parameters
from testkit import read_back, topic_ending

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / 'examples'
NODE = Path(sys.executable).parent / 'drivetrain_node'


def start_node(*params, namespace):
    """Start drivetrain_node under `namespace` with -p params; return the Popen."""
    args = [str(NODE), '--ros-args', '-r', f'__ns:={namespace}']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ))


def stop_node(proc):
    """SIGINT the node (it closes its recording) and return its exit code."""
    proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    if code != 0:
        # Shown with the failure: the node's last lines (a hung stop's thread stacks).
        print(proc.stderr.read())
    return code


def example(name, *args, timeout=120):
    """Run examples/NAME with this Python; return the CompletedProcess."""
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                          text=True, timeout=timeout, env=dict(os.environ))


def cruise(namespace):
    """One closed loop on a fresh lockstep node; return the script's JSON."""
    node = start_node('use_sim_time:=true', namespace=namespace)
    try:
        out = example('cruise_control.py', '--namespace', namespace, '--speed', '6.0',
                      '--duration', '10')
    finally:
        assert stop_node(node) == 0
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_cruise_control_in_lockstep_is_bit_identical_and_holds_its_speed():
    first = cruise(f'/cruise_a_{os.getpid()}')
    second = cruise(f'/cruise_b_{os.getpid()}')
    assert first['ticks'] == second['ticks'] == 1001
    assert first['sha256'] == second['sha256']
    assert first['final_speed_m_s'] == second['final_speed_m_s']
    # From 4.98 m/s (initial.speed 60 rad/s) to the set point, within 1 %.
    assert first['final_speed_m_s'] == pytest.approx(6.0, rel=0.01)


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """Run a real-time node with recording, driven and changed by the other examples."""
    path = tmp_path_factory.mktemp('examples') / 'live.mcap'
    ns = f'/examples_{os.getpid()}'
    node = start_node('recording.enabled:=true', f'recording.path:={path}', namespace=ns)
    try:
        results = {
            'set': example('set_parameter.py', 'absorber.inertia', '0.006', '--namespace', ns),
            'refused': example('set_parameter.py', 'absorber.inertia', '-1',
                               '--namespace', ns),
            'drive': example('throttle_driver.py', '--from', '0.3', '--to', '0.5',
                             '--duration', '1', '--namespace', ns),
            'listen': example('output_listener.py', '--count', '300', '--namespace', ns),
        }
    finally:
        code = stop_node(node)
    assert code == 0
    return path, ns, results


def recorded(path, suffix):
    """Values of the recording's topic ending in suffix (Float64), in log-time order."""
    return [m.data for _, m in topic_ending(read_back(path), suffix)]


def test_set_parameter_applies_and_reports_refusals(live_run):
    path, _, results = live_run
    assert results['set'].returncode == 0, results['set'].stderr
    refused = results['refused']
    assert refused.returncode == 2 and 'refused' in refused.stderr
    assert 'absorber.inertia' in refused.stderr
    _, changes = read_parameters(path)
    assert [c.get('absorber.inertia') for _, c in changes] == [0.006]


def test_throttle_driver_ramp_arrives(live_run):
    path, _, results = live_run
    assert results['drive'].returncode == 0, results['drive'].stderr
    throttle = recorded(path, '/engine/throttle')
    assert len(throttle) >= 20
    assert throttle[0] == pytest.approx(0.3, abs=0.02) and throttle[-1] == 0.5
    assert all(b >= a for a, b in zip(throttle, throttle[1:]))


def test_output_listener_hears_the_nodes_messages(live_run):
    path, _, results = live_run
    assert results['listen'].returncode == 0, results['listen'].stderr
    heard = json.loads(results['listen'].stdout)
    assert heard['messages'] == 300
    shaft = set(recorded(path, '/drivetrain/shaft_torque'))
    # Bit for bit values the node published, not numbers of the listener's own.
    assert heard['shaft_torque_min'] in shaft and heard['shaft_torque_max'] in shaft
    assert heard['vehicle_speed_last'] in set(recorded(path, '/drivetrain/vehicle_speed'))


def test_foxglove_layout_is_json_on_the_nodes_topics_and_fields(live_run):
    path, ns, _ = live_run
    layout = json.loads((EXAMPLES / 'foxglove_layout.json').read_text(encoding='utf-8'))
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    schemas = {c.topic[len(ns):]: summary.schemas[c.schema_id].name
               for c in summary.channels.values() if c.topic.startswith(ns + '/')}
    schemas['/diagnostics'] = 'diagnostic_msgs/msg/DiagnosticArray'
    from drivetrain_sim_interfaces.msg import DrivetrainState
    fields = {'std_msgs/msg/Float64': {'data'},
              'sensor_msgs/msg/JointState': {'position', 'velocity', 'effort', 'name'},
              'drivetrain_sim_interfaces/msg/DrivetrainState':
                  set(DrivetrainState.get_fields_and_field_types())}
    panels = layout['configById']
    paths = [p['value'] for c in panels.values() for p in c.get('paths', [])]
    assert len(paths) >= 8 and '/drivetrain/state.mean_torque' in paths
    for value in paths:
        topic, field = re.fullmatch(r'(/[\w/]+)\.(\w+)(\[\d+\])?', value).group(1, 2)
        assert topic in schemas, value
        assert field in fields[schemas[topic]], value
    assert panels['DiagnosticSummary!diag']['topicToRender'] in schemas

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + \
            leaves(node['second'])
    assert sorted(leaves(layout['layout'])) == sorted(panels)

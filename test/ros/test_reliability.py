"""
Faults a running node must survive, through its real interface.

A flood of inputs at 10x the expected rate, an input publisher killed
mid-run, a second node of the same name, the rerun viewer killed while the
node streams to it, the disk filling up under a recording (a 256-KiB tmpfs,
and a file-size limit placed inside a chunk's index), a state that becomes
non-finite, a simulation loop that fails, inputs still arriving when a run
ends, and two nodes on the global /diagnostics. Publishers, second nodes
and the viewer are separate processes, started and killed by pid here; DDS
stays on loopback (conftest.py). Assertions are on counts and values; time
only bounds the waiting. The loop's rate is printed, not asserted (a figure
of speed: benchmarks/bench_node.py measures it).
docs/reliability.md has what each found.
"""

import itertools
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.srv import SetParameters
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from drivetrain_sim.ros.diagnostics import named
from drivetrain_sim.core.loads import EngineMap
from drivetrain_sim.files.recover import recover
from ros_harness import Harness, node_process, Spinner, to_ns
from rerun_kit import free_port, rerun_server
from testkit import joint_states_in, stop_process, stop_tree, wait_for

MS = 1_000_000
OK, WARN, ERROR = 0, 1, 2
_names = itertools.count()
#: The probe's joint_states: reliable (the node's outputs are reliable, keep-last
#: 100), so a probe that falls a few ms behind under load gets the retransmits;
#: a best-effort one loses what the loopback drops (seen with two nodes).
DEEP_RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                           reliability=ReliabilityPolicy.RELIABLE)

#: A Float64 publisher process. Arguments: namespace, topic, messages per second,
#: messages per burst, seconds (0: until killed), the final value, then the values
#: it cycles through (none: the final one). It publishes rate x seconds messages
#: in bursts paced to absolute deadlines, then one burst of the final value. It
#: prints 'start' once the node's subscription matched and 'sent N ...' at the end.
PUBLISHER = r'''
import sys, time
import rclpy
from std_msgs.msg import Float64
ns, topic, rate, burst, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3]), \
    int(sys.argv[4]), float(sys.argv[5])
final = float(sys.argv[6])
values = [float(v) for v in sys.argv[7:]] or [final]
rclpy.init()
node = rclpy.create_node('input_publisher', namespace=ns)
pub = node.create_publisher(Float64, topic, 10)
deadline = time.monotonic() + 30
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.01)
print('start', flush=True)
period = burst / rate
total = round(rate * seconds)
begin = time.monotonic()
next_wake, sent, k, longest = begin, 0, 0, 0.0
while seconds == 0 or sent < total:
    for _ in range(burst):
        pub.publish(Float64(data=values[k % len(values)]))
        k += 1
    sent += burst
    next_wake += period
    now = time.monotonic()
    if now - next_wake > longest:
        longest = now - next_wake
    if next_wake > now:
        time.sleep(next_wake - now)
for _ in range(burst):
    pub.publish(Float64(data=final))
sent += burst
print(f'sent {sent} in {time.monotonic() - begin:.3f} s, at most {longest * 1e3:.1f} ms behind',
      flush=True)
time.sleep(0.5)
node.destroy_node()
rclpy.try_shutdown()
'''


@pytest.fixture(scope='module', autouse=True)
def ros():
    """Initialise rclpy once for the module."""
    rclpy.init()
    yield
    rclpy.try_shutdown()


def namespace():
    """Return a namespace no other test (or run) uses."""
    return f'/reliability_{os.getpid()}_{next(_names)}'


def publisher(ns, topic, rate, burst, seconds, *values, wait=True):
    """Start a PUBLISHER process; return it once its subscriber matched (unless not wait)."""
    proc = subprocess.Popen([sys.executable, '-c', PUBLISHER, ns, topic, str(rate), str(burst),
                             str(seconds), *map(str, values)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy())
    if wait:
        wait_started(proc)
    return proc


def wait_started(proc):
    """Wait until a PUBLISHER process printed 'start' (its subscriber matched)."""
    line = proc.stdout.readline()
    assert line.strip() == 'start', (line, proc.stderr.read() if proc.poll() is not None
                                     else '')


def newest_status(arrays, node, part):
    """
    Return the newest status PART of node NODE (its full name) as (level, msg, values, array).

    NODE's statuses are named 'NODE: PART' (less the leading slash), with
    hardware_id NODE (drivetrain_sim.ros.diagnostics.named).
    """
    name, hardware_id = named(node, part)
    for array in reversed(arrays):
        for status in array.status:
            if status.name == name and status.hardware_id == hardware_id:
                level = status.level[0] if isinstance(status.level, bytes) else status.level
                return (level, status.message, {kv.key: kv.value for kv in status.values},
                        array)
    return None


class Probe:
    """A probe node in namespace ns spinning in the background: joint_states and /diagnostics."""

    def __init__(self, ns):
        """Subscribe drivetrain/joint_states (every message) and /diagnostics, with publishers."""
        self.node = rclpy.create_node('reliability_probe', namespace=ns)
        self.target = f'{ns}/drivetrain_sim'          # the node under test, by its full name
        self.joints, self.joint_gids, self.diagnostics, self.diagnostic_gids = [], [], [], []
        self.node.create_subscription(JointState, 'drivetrain/joint_states',
                                      self._keep(self.joints, self.joint_gids), DEEP_RELIABLE)
        self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                      self._keep(self.diagnostics, self.diagnostic_gids), 50)
        self.spinner = Spinner(self.node)

    @staticmethod
    def _keep(messages, gids):
        def callback(msg, info):
            gids.append(bytes(info['publisher_gid']['data']))
            messages.append(msg)
        return callback

    def status(self, part):
        """Return the newest status PART (timing, inputs, ...) of the node under test."""
        return newest_status(list(self.diagnostics), self.target, part)

    def snapshot(self):
        """Return (stamp s, published, resyncs, late cycles) of the newest timing status."""
        _, _, values, array = self.status('timing')
        return (to_ns(array.header.stamp) / 1e9, int(values['published']),
                int(values.get('resyncs', 0)), int(values.get('late_cycles', 0)))

    def close(self):
        """Stop spinning and destroy the node."""
        self.spinner.close()
        self.node.destroy_node()


def assert_every_cycle(joints, period=MS):
    """
    Assert the samples received are in order on the grid of `period` (ns), with finite values.

    A sample the probe did not get (its reader fell behind the writer's history
    on a loaded machine) is not the node's fault: the count of those is printed.
    """
    stamps = np.array([to_ns(m.header.stamp) for m in joints])
    assert stamps.size > 1
    steps = np.diff(stamps)
    assert np.all(steps > 0) and np.all(steps % period == 0), \
        np.unique(steps, return_counts=True)
    values = np.array([(*m.position, *m.velocity, *m.effort) for m in joints])
    assert np.all(np.isfinite(values))
    span = int((stamps[-1] - stamps[0]) // period) + 1
    print(f'\nreceived {stamps.size} of the {span} cycles between the first and last')


def rate_between(before, after):
    """Cycles a second the node published between two snapshots (its own count and clock)."""
    return (after[1] - before[1]) / (after[0] - before[0])


def next_diagnostics(probe, count=1, timeout=10.0):
    """Wait for `count` more /diagnostics arrays; return the probe's snapshot then."""
    seen = len(probe.diagnostics)
    wait_for(lambda: len(probe.diagnostics) >= seen + count, timeout, '/diagnostics')
    return probe.snapshot()


# -- 1. a flood of inputs ------------------------------------------------------------

def test_input_flood_is_coalesced_and_the_loop_keeps_its_rate():
    """
    Throttle at 10 kHz for 2 s into a realtime node process: every 1-ms cycle published.

    The node's input queue is keep-last 10, best effort: it takes far fewer
    messages than were sent, the latest value wins (the engine torque after
    the flood is the final throttle through the engine map), and the state
    stays finite. The node's /diagnostics timing during the flood is printed.
    """
    ns = namespace()
    node = node_process(ns, 'excitation.amplitude:=0.0', 'input_timeout:=5.0')
    probe = flood = None            # stopped in `finally`, whatever failed
    final, others = 0.5, (0.2, 0.8, 0.35, 0.65)
    try:
        probe = Probe(ns)
        wait_for(lambda: len(probe.joints) > 500 and probe.status('timing'),
                 30.0, 'the node running')
        flood = publisher(ns, 'engine/throttle', 10_000, 10, 2.0, final, *others)
        first = next_diagnostics(probe)
        start = len(probe.joints)
        first_diag = len(probe.diagnostics)
        out, err = flood.communicate(timeout=60)
        assert flood.returncode == 0, err
        end = len(probe.joints)
        last = next_diagnostics(probe)
        during = [newest_status([a], probe.target, 'timing')
                  for a in probe.diagnostics[first_diag - 1:]]
        after_flood = probe.status('inputs')
        next_diagnostics(probe)
        inputs = probe.status('inputs')
        simulation = probe.status('simulation')
        joints = list(probe.joints)
    finally:
        if probe is not None:
            probe.close()
        if flood is not None:
            stop_tree(flood)
        code, _, node_err = stop_process(node)
    sent = int(out.split()[1])
    received = int(inputs[2]['received'])
    print(f'\nflood: {out.strip()}; the node took {received} ({received / sent:.0%}), refused '
          f'{inputs[2]["refused"]}; it published {rate_between(first, last):.1f} cycles/s, '
          f'resyncs {last[2] - first[2]}, late cycles {last[3] - first[3]}')
    for level, message, values, _ in filter(None, during):
        print('  /diagnostics timing:', message, {k: v for k, v in values.items()
                                                  if k != 'mode'})
    assert code == 0, node_err
    assert sent == 20_010 and end > start
    # In order and finite, the flood's window included.
    assert_every_cycle(joints)
    # The loop went on through the flood (by the node's own count; its rate is printed).
    assert last[1] > first[1]
    # Coalesced, not queued: no backlog is left to work off once the flood ends (its
    # count of inputs taken moves by at most the 10 queued and the final burst of
    # 10 after the first report following it), none refused.
    assert 0 < received <= sent and inputs[2]['refused'] == '0'
    assert received - int(after_flood[2]['received']) <= 20
    assert inputs[2]['source'] == 'engine/throttle'
    # The latest value wins: Te = 0.5 * T_full(engine speed) (MB = 0), and none of
    # the flood's other values would come near it.
    newest = joints[-1]
    expected = EngineMap().mean_torque(final, newest.velocity[0])
    assert newest.effort[0] == pytest.approx(expected, abs=0.5)
    for other in others:
        assert abs(EngineMap().mean_torque(other, newest.velocity[0]) - expected) > 5.0
    assert simulation[1] == 'finite' and simulation[2]['non_finite_resets'] == '0'


# -- 2. the input publisher dies -----------------------------------------------------

def test_killed_input_publisher_times_out_and_a_new_one_brings_it_back():
    """
    SIGKILL the engine/torque publisher (50 Hz): stale WARN and Mg = 0; a new one restores it.

    effort[0] of joint 'engine' is the engine torque Te = Mg with
    excitation.amplitude 0: exactly the input, then exactly 0 once the input
    is older than input_timeout (0.5 s: a publisher process stalled for 0.2 s
    under load made one stale blip), then the new publisher's value.
    Published at 100 Hz: the in-process probe takes five output topics, which
    at 1 kHz it could not keep pace with on a loaded machine (measured: 330
    cycles/s, its newest sample 8 s old after 12 s). Each value is looked for
    in the samples stamped after the /diagnostics report that announced it.
    """
    ns = namespace()
    h = Harness(ns, [Parameter('input_timeout', value=0.5),
                     Parameter('excitation.amplitude', value=0.0),
                     Parameter('publish_rate', value=100.0)])
    procs = []

    def inputs_report(level):
        """Wait for the inputs status at `level`; return it and its report's stamp, ns."""
        h.wait_for(lambda: (h.diagnostic('drivetrain_sim: inputs') or (None,))[0] == level,
                   30.0, f'inputs at level {level} in /diagnostics')
        stamp = next(to_ns(a.header.stamp) for a in reversed(h.diagnostics)
                     if newest_status([a], h.node.get_fully_qualified_name(), 'inputs'))
        return h.diagnostic('drivetrain_sim: inputs'), stamp

    def sample_after(stamp):
        """Wait for a joint_states sample stamped after `stamp`; return it."""
        h.wait_for(lambda: h.joints and to_ns(h.joints[-1].header.stamp) > stamp, 60.0,
                   'a sample stamped after the report')
        return next(m for m in h.joints if to_ns(m.header.stamp) > stamp)

    try:
        h.wait_connected()
        procs.append(publisher(ns, 'engine/torque', 50, 1, 0, 150.0))
        h.wait_for(lambda: (h.diagnostic('drivetrain_sim: inputs') or (0, ''))[1]
                   == 'from engine/torque', 30.0, 'inputs from engine/torque')
        (level, _, _), stamp = inputs_report(OK)
        assert sample_after(stamp).effort[0] == 150.0
        procs[0].kill()
        procs[0].wait(10)
        killed_at = len(h.joints)
        (level, message, values), stamp = inputs_report(WARN)
        assert message == 'stale: zero torque' and values['source'] == 'stale'
        assert values['stale_events'] == '1' and float(values['age_s']) > 0.5
        assert sample_after(stamp).effort[0] == 0.0
        stale_at = len(h.joints)
        procs.append(publisher(ns, 'engine/torque', 50, 1, 0, 120.0))
        (level, message, values), stamp = inputs_report(OK)
        assert message == 'from engine/torque' and values['stale_events'] == '1'
        assert sample_after(stamp).effort[0] == 120.0
        joints = list(h.joints)
    finally:
        for proc in procs:
            proc.kill()
            proc.communicate()
        h.close()
    assert_every_cycle(joints, period=10 * MS)
    # After the kill: 150 until the timeout, then 0 until the new publisher, then 120.
    after = [m.effort[0] for m in joints[killed_at:]]
    changes = [after[0]] + [b for a, b in zip(after, after[1:]) if b != a]
    assert changes in ([150.0, 0.0, 120.0], [0.0, 120.0]), changes
    assert joints[stale_at - 1].effort[0] == 0.0


# -- 3. a second node of the same name -----------------------------------------------

def test_a_second_node_of_the_same_name_is_refused_unless_allowed():
    """
    A second drivetrain_node as /NS/drivetrain_sim exits 2 with one line naming it.

    With node.allow_duplicate_name:=true it runs beside the first (ROS 2
    itself does not refuse a duplicate name): each process keeps its own loop
    (its own stamps on drivetrain/joint_states, told apart by publisher
    gid, and its own count in /diagnostics) and stops cleanly.
    A parameter set by the node's name is sent to whichever of the two the
    service matched: the test only checks that what each node says it applied
    is what its outputs show (docs/reliability.md has the numbers).
    Both publish at 100 Hz: two 1-kHz streams into one Python probe fell
    behind by a second every second on a loaded machine (the second node's
    samples queued behind a minute of the first's).
    """
    ns = namespace()
    rate = 'publish_rate:=100.0'
    nodes = [node_process(ns, rate)]
    refused = None          # the second node: stopped in `finally` whatever it did
    probe = Probe(ns)

    def streams():
        found = {}
        for gid, msg in zip(list(probe.joint_gids), list(probe.joints)):
            found.setdefault(gid, []).append(msg)
        return found
    try:
        wait_for(lambda: len(probe.joints) > 100, 30.0, 'the first node running')
        # Discovery took 3.2 s in 1 of 5 tries here under load (Fast DDS announces a
        # participant again every few seconds when the first announcements are missed).
        refused = node_process(ns, 'node.discovery_wait:=5.0')
        _, refusal = refused.communicate(timeout=30)
        lines = [line for line in refusal.splitlines() if line.strip() and '[INFO]' not in line]
        assert refused.returncode == 2, refusal
        assert len(lines) == 1 and f'{ns}/drivetrain_sim' in lines[0] \
            and 'node.allow_duplicate_name' in lines[0], refusal
        assert nodes[0].poll() is None
        nodes.append(node_process(ns, rate, 'node.allow_duplicate_name:=true'))
        wait_for(lambda: len(streams()) == 2 and min(map(len, streams().values())) > 200,
                 60.0, 'joint_states from both processes')
        assert probe.node.count_publishers(f'{ns}/drivetrain/joint_states') == 2
        assert probe.node.get_node_names_and_namespaces().count(('drivetrain_sim', ns)) == 2
        client = probe.node.create_client(SetParameters, f'{ns}/drivetrain_sim/set_parameters')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(SetParameters.Request(parameters=[
            Parameter('excitation.amplitude', value=0.0).to_parameter_msg()]))
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        # Realtime stamps follow the wall clock from the first output: wait for samples
        # stamped half a second after the reply, however far the probe's reliable queue
        # lags behind two 1-kHz streams on a loaded machine.
        after_ns = time.time_ns() + 500_000_000
        wait_for(lambda: all(to_ns(msgs[-1].header.stamp) > after_ns
                             for msgs in streams().values()), 60.0,
                 'samples stamped half a second after the reply, from both')
        found = streams()
        since = len(probe.diagnostics)
        wait_for(lambda: len(set(probe.diagnostic_gids[since:])) == 2, 10.0,
                 'a report of each node after it')
        # The second node started later: two reports of its own at least, 1 s apart.
        wait_for(lambda: min(probe.diagnostic_gids.count(g) for g in
                             set(probe.diagnostic_gids[since:])) >= 2, 10.0,
                 'two reports of each node')
        diagnostics, diagnostic_gids = list(probe.diagnostics), list(probe.diagnostic_gids)
        alive = [proc.poll() is None for proc in nodes]
    finally:
        probe.close()
        if refused is not None:
            stop_process(refused)
        results = [stop_process(proc) for proc in nodes]
    assert alive == [True, True]
    for code, out, err in results:
        assert code == 0, err
        assert 'Traceback' not in err + out
    assert len(found) == 2
    # Each keeps its own loop: its own stamps, 10 ms apart (a burst lost on the way,
    # seen at 1 kHz, would be a step of several periods).
    for msgs in found.values():
        steps = np.diff([to_ns(m.header.stamp) for m in msgs])
        assert np.all(steps > 0) and np.all(steps % (10 * MS) == 0)
        assert np.count_nonzero(steps == 10 * MS) > 0.9 * steps.size
    # ... and by their own counts in /diagnostics, both published on.
    published = {}
    for gid, array in zip(diagnostic_gids, diagnostics):
        status = newest_status([array], f'{ns}/drivetrain_sim', 'timing')
        if status:
            published.setdefault(gid, []).append(int(status[2]['published']))
    assert len(published) == 2
    # Two reports of each at least, 1 s apart: half a second of cycles at the least.
    assert all(counts[-1] > counts[0] + 50 for counts in published.values()), published
    # Te = Mg + MB cos(phase) with Mg = 0: exactly 0 where MB = 0 was applied.
    said = sum('parameters changed: excitation.amplitude=0.0' in err for _, _, err in results)
    shown = sum(msgs[-1].effort[0] == 0.0 for msgs in found.values())
    reply = future.result() if future.done() else None
    print(f'\nset_parameters on {ns}/drivetrain_sim: reply '
          f'{reply.results[0] if reply else None}; applied by {said} of the 2 nodes')
    assert shown == said
    if reply is not None:
        assert reply.results[0].successful and said >= 1


# -- 4. the rerun viewer killed while streaming --------------------------------------

@pytest.mark.filterwarnings('ignore:RRD file has no footer')
def test_killed_rerun_viewer_leaves_the_loop_running(tmp_path):
    """
    rerun.mode connect to a viewer that is SIGKILLed: the loop goes on at its rate.

    /diagnostics 'drivetrain_sim: rerun' goes from connected (OK) to WARN:
    disconnected, then waiting for a viewer, with the error; the samples
    meanwhile are dropped and counted, not piled up.
    """
    port = free_port()
    viewer = rerun_server(port, tmp_path / 'viewer.rrd')
    ns = namespace()
    node = probe = None             # stopped in `finally`, whatever failed
    try:
        node = node_process(ns, 'rerun.mode:=connect',
                            f'rerun.url:=rerun+http://127.0.0.1:{port}/proxy')
        probe = Probe(ns)
        rerun = lambda: (probe.status('rerun') or (0, '', {}))[:3]  # noqa: E731
        wait_for(lambda: rerun()[1] == 'connected' and int(rerun()[2]['samples_sent']) > 0,
                 30.0, 'the viewer connected and taking samples')
        assert rerun()[0] == OK
        viewer.send_signal(signal.SIGKILL)
        viewer.wait(10)
        killed = len(probe.joints)
        wait_for(lambda: rerun()[0] == WARN, 20.0, 'rerun WARN in /diagnostics')
        level, message, values = rerun()
        assert values['errors'] != '0' and values['last_error'] in message
        assert 'connection severed' in values['last_error']
        first = next_diagnostics(probe)
        # Two seconds of outputs after the kill (60 s: a guard on a loaded machine).
        wait_for(lambda: len(probe.joints) > killed + 2000, 60.0, 'outputs after the kill')
        last = next_diagnostics(probe, 2, timeout=30.0)
        level, message, values = rerun()
        joints = list(probe.joints)
    finally:
        if probe is not None:
            probe.close()
        if node is not None:
            code, _, err = stop_process(node)
        if viewer.poll() is None:
            viewer.kill()
            viewer.wait()
    assert code == 0, err
    # Disconnected, then looking for a viewer again (once a probe_interval), the
    # error named in the message.
    assert level == WARN and message.startswith(('disconnected', 'waiting for a viewer'))
    assert int(values['samples_dropped_no_viewer']) > 1000
    assert values['samples_dropped_buffer_full'] == '0' and int(values['queued']) < 1000
    assert_every_cycle(joints)
    assert len(joints) > killed + 2000
    print(f'\nviewer killed: {message}; {values["samples_dropped_no_viewer"]} samples '
          f'dropped for it, {rate_between(first, last):.1f} cycles/s over the 2 s after; resyncs '
          f'{last[2] - first[2]}')
    assert last[1] > first[1]


# -- 5. the disk fills up mid-run ----------------------------------------------------

@pytest.fixture
def small_disk(tmp_path):
    """Mount a 256-KiB tmpfs under tmp_path (root only); unmount it afterwards."""
    disk = tmp_path / 'disk'
    disk.mkdir()
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=256k,mode=0700', 'tmpfs',
                           str(disk)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.strip()}')
    try:
        yield disk
    finally:
        if subprocess.run(['umount', str(disk)], capture_output=True).returncode != 0:
            subprocess.run(['umount', '-l', str(disk)], capture_output=True)


def test_disk_full_mid_run_keeps_the_outputs_and_the_flushed_part(small_disk, tmp_path):
    """
    Recording onto a 256-KiB file system: ENOSPC mid-run, the node publishes on.

    /diagnostics recorder goes ERROR naming ENOSPC; what was flushed before
    the disk filled is in NAME.mcap.part, and recover() turns it into a
    complete file holding at least the messages the recorder counts as
    written (exactly: test_after_a_full_disk_written_is_what_the_file_holds):
    the first samples the probe received, in order.
    """
    path = small_disk / 'run.mcap'
    h = Harness(namespace(), [Parameter('recording.enabled', value=True),
                              Parameter('recording.path', value=str(path))])
    try:
        h.wait_for(lambda: (h.diagnostic('drivetrain_sim: recorder') or (0,))[0] == ERROR,
                   30.0, 'recorder ERROR in /diagnostics')
        level, message, values = h.diagnostic('drivetrain_sim: recorder')
        failed = len(h.joints)
        h.wait_for(lambda: len(h.joints) > failed + 1500, 20.0, 'outputs after the error')
        joints = list(h.joints)
    finally:
        h.close()
    assert 'No space left on device' in message and '[ENOSPC]' in values['error']
    assert values['state'] == 'error' and int(values['written']) > 0
    assert_every_cycle(joints)
    part = Path(str(path) + '.part')
    assert part.exists() and not path.exists()
    result = recover(part, tmp_path / 'recovered.mcap')
    assert result['messages'] >= int(values['written'])
    recorded = joint_states_in(tmp_path / 'recovered.mcap')
    print(f'\ndisk full: {values["error"]}; written {values["written"]}, recovered '
          f'{result["messages"]} messages, '
          f'{len(recorded)} ms of joint_states; {len(joints)} published meanwhile')
    assert len(recorded) >= 500
    assert recorded == [to_ns(m.header.stamp) for m in joints[:len(recorded)]]


#: A Recorder of Float64 messages i at i ns in 4-KiB uncompressed chunks, no timed
#: flush, into argv[1]; argv[2]: a file-size limit in bytes (0: none). Prints status().
LIMITED_RECORDER = r'''
import json, resource, signal, sys
from drivetrain_sim.ros.recorder import Recorder
from std_msgs.msg import Float64
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
rec = Recorder(sys.argv[1], compression='none', chunk_size=4096, flush_period=3600.0)
rec.add_topic('/f', 'std_msgs/msg/Float64')
if int(sys.argv[2]):
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[2]),) * 2)
for i in range(300):
    rec.write('/f', Float64(data=float(i)), i)
print(json.dumps(rec.close()))
'''


def test_after_a_full_disk_written_is_what_the_file_holds(tmp_path):
    """
    The disk fills up just after a whole chunk, inside its message index.

    recording.py: "after an error ``written`` is what the file holds", and
    what was lost with the failed file is counted as dropped. The same 300
    messages are recorded twice: once freely, to find where the first chunk
    ends, then with the file limited to 10 bytes past it.
    """
    import json
    from mcap.reader import make_reader

    def record(path, limit):
        done = subprocess.run([sys.executable, '-c', LIMITED_RECORDER, str(path), str(limit)],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)
    record(tmp_path / 'free.mcap', 0)
    with open(tmp_path / 'free.mcap', 'rb') as file:
        first = make_reader(file).get_summary().chunk_indexes[0]
    status = record(tmp_path / 'cut.mcap', first.chunk_start_offset + first.chunk_length + 10)
    assert status['state'] == 'error' and '[EFBIG]' in status['error']
    assert status['written'] + status['dropped'] == 300
    result = recover(tmp_path / 'cut.mcap.part', tmp_path / 'recovered.mcap')
    assert result['messages'] > 0           # the first chunk is whole in the file
    assert status['written'] == result['messages'], (status, result)


# -- 6. a state that becomes non-finite ---------------------------------------------

def test_non_finite_state_is_reset_never_published_and_reported():
    """
    Inject NaN into the running node's state: reset, ERROR in /diagnostics, outputs go on.

    Valid parameters and inputs cannot make the state non-finite (the
    properties tests); this is the node's last line of defence (README: "it
    resets, reports ERROR for 5 s, and goes on"), tried on the built-in car
    (engine-order excitation) by writing NaN into φ1' of the live simulator
    under the node's lock.
    """
    h = Harness(namespace(), [Parameter('engine.mean_torque', value=1000.0)])
    try:
        h.wait_for(lambda: len(h.joints) > 200 and h.joints[-1].velocity[1] > 70.0, 20.0,
                   'the car accelerating above 70 rad/s')
        with h.node.lock:
            h.node.runtime.sim.z[1] = math.nan
            injected = len(h.joints)
        h.wait_for(lambda: h.stop_event.is_set()
                   or (h.diagnostic('drivetrain_sim: simulation') or (0,))[0] == ERROR,
                   5.0, 'simulation ERROR in /diagnostics')
        assert not h.stop_event.is_set(), 'the simulation loop died (its FATAL log says why)'
        level, message, values = h.diagnostic('drivetrain_sim: simulation')
        # The joint stream may trail /diagnostics (a loaded machine): wait for the first
        # cycle after the reset (back near 60 rad/s, where the car ran above 70 before).
        h.wait_for(lambda: any(m.velocity[1] < 65.0 for m in list(h.joints)[injected:]), 20.0,
                   'a joint_states message after the reset')
        joints = list(h.joints)
    finally:
        h.close()
    assert message == 'state became non-finite: reset' and values['non_finite_resets'] == '1'
    values = np.array([(*m.position, *m.velocity, *m.effort) for m in joints])
    assert np.all(np.isfinite(values))
    # The faulty cycle is not published: one 2-ms step in the stamps, the rest 1 ms.
    steps = np.diff([to_ns(m.header.stamp) for m in joints])
    (gap,) = np.flatnonzero(steps != MS)
    assert steps[gap] == 2 * MS
    # Before it the car ran above 70 rad/s; after it, back at the steady start (60 rad/s,
    # one 1-ms cycle of 1000 N·m on J2 = 15.5 kg·m² later).
    assert joints[gap].velocity[1] > 70.0
    assert joints[gap + 1].velocity[1] == pytest.approx(60.0, abs=0.2)


#: drivetrain_node whose physics step raises after 0.5 s of simulated time.
FAILING_NODE = r'''
import sys
import drivetrain_sim.core.simulator as simulator
real, calls = simulator.Simulator.advance, [0]
def advance(self, n):
    calls[0] += 1
    if calls[0] > 500:
        raise RuntimeError('injected fault in the physics step')
    return real(self, n)
simulator.Simulator.advance = advance
from drivetrain_sim.ros.node import main
sys.exit(main())
'''


def test_a_failed_simulation_loop_ends_the_process_with_an_error_code():
    """
    The physics step raises (an injected fault): the node must not exit 0.

    The loop logs FATAL and stops the node; a supervisor (launch respawn,
    systemd, CI) sees only the exit code, and 0 says a clean stop.
    """
    ns = namespace()
    proc = subprocess.Popen([sys.executable, '-c', FAILING_NODE, '--ros-args', '-r',
                             f'__ns:={ns}'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=os.environ.copy())
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            out, err = proc.communicate()
    assert 'simulation loop failed' in err and 'injected fault' in err
    assert proc.returncode not in (0, None), (proc.returncode, err[-2000:])


# -- 7. what the node reports while other things happen ------------------------------

def test_inputs_arriving_at_the_end_of_a_run_are_not_counted_as_dropped(tmp_path):
    """
    A fast-mode run to timing.duration while an input publisher goes on at 10 kHz.

    Fast mode runs some 40x real time, so the run's last 100 ms of simulated
    time last under 3 ms of wall time: at 1 kHz an input fell there only now
    and then; at 10 kHz (10 a millisecond) about 25 do.

    The run ends cleanly (exit 0, NAME.mcap complete, every output in it),
    so the recording must say nothing was dropped: docs/usage.md, "Nothing is
    dropped in the normal case". Inputs that arrive after the last cycle,
    while the node closes the file, have no effect on the run (the loop no
    longer takes them).
    """
    from mcap.reader import make_reader
    ns, path = namespace(), tmp_path / 'fast.mcap'
    driver = publisher(ns, 'engine/throttle', 1000, 10, 0, 0.5, wait=False)
    node = probe = None             # stopped in `finally`, whatever failed
    try:
        # Started paused, resumed once the publisher matched: the run is ~0.1 s of wall
        # time, shorter than a publisher process takes to start and match.
        node = node_process(ns, 'timing.mode:=fast', 'timing.duration:=4.0',
                            'simulation.start_paused:=true',
                            'recording.enabled:=true', f'recording.path:={path}')
        probe = rclpy.create_node('resume_probe', namespace=ns)
        wait_started(driver)
        client = probe.create_client(Trigger, 'drivetrain/resume')
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(probe, future, timeout_sec=10.0)
        assert future.done() and future.result().success
        out, err = node.communicate(timeout=120)
    finally:
        if probe is not None:
            probe.destroy_node()
        driver.kill()
        driver.communicate()
        if node is not None and node.poll() is None:
            node.kill()
            out, err = node.communicate()
    assert node.returncode == 0, err
    assert path.exists() and not Path(str(path) + '.part').exists()
    assert len(joint_states_in(path)) == 4000
    with open(path, 'rb') as file:
        reader = make_reader(file)
        (summary,) = [dict(m.metadata) for m in reader.iter_metadata()
                      if m.name == 'drivetrain_sim.recording']
        inputs = [m.log_time for _, _, m in reader.iter_messages(topics=[f'{ns}/engine/throttle'])]
    # The case is what it says: inputs went on to the end of the run. The loop takes
    # them once a 20-ms batch, and a starved publisher (2 cores, the loop at 100 %)
    # gets its bursts out some 5 ms of wall time (200 ms simulated) apart, and a loaded
    # machine more (seen: the last at 3.58 s): the last take with inputs lies within the
    # run's last quarter.
    assert inputs and max(inputs) >= 3_000 * MS
    closing = [line for line in err.splitlines() if 'recording closed' in line]
    assert summary['dropped'] == '0', (summary, closing)
    assert closing and closing[0].endswith(' 0 dropped'), closing


def test_diagnostics_of_two_nodes_in_different_namespaces_can_be_told_apart():
    """
    Two nodes, /A/drivetrain_sim and /B/drivetrain_sim, both report on the global /diagnostics.

    A monitor (rqt_robot_monitor, diagnostic_aggregator) keys a status by its
    name and hardware_id: the two nodes' statuses must differ in them, or one
    node's OK hides the other's ERROR.
    """
    first, second = Harness(namespace(), []), Harness(namespace(), [])
    probe = Probe(namespace())
    try:
        wait_for(lambda: len(set(probe.diagnostic_gids)) >= 2, 20.0,
                 '/diagnostics of both nodes')
        keys = {}
        for gid, array in zip(list(probe.diagnostic_gids), list(probe.diagnostics)):
            keys.setdefault(gid, set()).update((s.name, s.hardware_id) for s in array.status)
    finally:
        probe.close()
        first.close()
        second.close()
    assert len(keys) == 2
    one, other = keys.values()
    assert one.isdisjoint(other), sorted(one & other)

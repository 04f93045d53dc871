"""
What a test rig relies on, through real rclpy nodes over loopback DDS.

A publish that fails is survived and counted; stamps follow the wall clock
from the first output in real time and share one time base with /diagnostics
in every mode; use_sim_time never conflicts with timing.mode in silence; an
input's freshness survives a /clock jump; a lockstep node with no /clock says
what it waits for.
"""

import os
import time

import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from ros_harness import help_misses, node_process, to_ns
from testkit import communicate

OK, WARN = 0, 1
MS = 1_000_000
SECOND = 1_000_000_000

pytestmark = pytest.mark.usefixtures('ros')


def timing(h):
    """Return the newest timing status of the node as (level, message, values), or None."""
    return h.diagnostic('drivetrain_sim: timing')


@pytest.mark.parametrize('mode', ['realtime', 'fast'])
def test_a_publish_that_fails_is_counted_reported_and_survived(harness, mode):
    """
    A publisher gone under the loop: each message it refuses is counted, the loop goes on.

    The vehicle_speed publisher's rcl handle is destroyed while the node runs, so every
    publish on it really fails in rclpy (fast mode publishes a batch through
    the raw handles, realtime message by message): the other outputs keep
    coming, the node has not failed, and /diagnostics' timing part is WARN
    with the count and the topic.
    """
    h = harness([Parameter('timing.mode', value=mode)])
    h.wait_for(lambda: len(h.shaft) > 200, 20.0, 'outputs')
    # Its handle only: the node keeps the publisher (and its QoS events the executor waits on).
    h.node.pub_speed.handle.destroy_when_not_in_use()
    before = len(h.shaft)
    h.wait_for(lambda: h.node.publish_failures > 100, 20.0, 'failed publishes counted')
    since = len(h.diagnostics)
    h.wait_for(lambda: len(h.diagnostics) > since + 1, 10.0, 'two reports after it')
    h.wait_for(lambda: len(h.shaft) > before + 200, 20.0, 'outputs after it')
    assert h.node.failed is None and h.node._thread.is_alive()
    level, message, values = timing(h)
    assert int(values['publish_failures']) > 100
    assert values['last_publish_error'].startswith(f'{h.ns}/drivetrain/vehicle_speed: ')
    # The latest report may be the first with no new failure only if none happened: they do.
    assert level == WARN and 'not published since the last report' in message, message


# -- an input across a /clock jump ------------------------------------------------

def test_a_throttle_sent_just_before_a_clock_jump_drives_the_tick_after_it(harness):
    """
    In lockstep an input's age is the simulated time the model ran since it came.

    A throttle published after the tick at 0.12 s and before a /clock that
    jumps to 5.0 s (beyond timing.max_catch_up, so the state is held): the
    jump's own output already has the throttle's torque (Te = Mg > 0 with
    no excitation), it stays fresh for input_timeout (0.5 s) of ticks after
    the jump and goes stale only then (Te = 0).
    """
    h = harness([Parameter('use_sim_time', value=True),
                 Parameter('excitation.amplitude', value=0.0)])
    h.wait_connected()
    for k in range(1, 25):
        h.tick(k * 5 * MS)                  # up to 0.12 s, no input: Te is the parameter, 0
    h.publish('engine/throttle', 0.5)
    h.wait_for(lambda: h.node.runtime.inputs.received == 1, 5.0, 'the throttle taken')
    jumped = h.tick(5 * SECOND)
    assert h.node.clock_jumps == 1
    assert jumped.effort[0] > 10.0, jumped.effort    # N·m: the map's torque at 0.5
    fresh = h.tick(5 * SECOND + 450 * MS)            # 0.45 s run since: fresh
    assert fresh.effort[0] > 10.0
    stale = h.tick(5 * SECOND + 550 * MS)            # 0.55 s: stale, zero torque
    assert stale.effort[0] == 0.0
    assert h.node.runtime.inputs.stale_events == 1


# -- stamps and time bases ----------------------------------------------------------

def test_realtime_stamps_are_the_wall_clock_from_the_first_output(harness, tmp_path):
    """
    A node started 1 s after it was made (as the duplicate-name wait does): no 1-s lag.

    The first output's stamp lies between the start and the wall time it was
    seen at (printed: how far before); /diagnostics carries the same time base; the
    recording's epoch is the one the stamps were made with (stamp = epoch +
    simulated time: the first output, 1 ms in, is epoch + 1 ms, not + 1 s).
    """
    from drivetrain_sim.ros.recorder import read_parameters
    path = tmp_path / 'run.mcap'
    h = harness([Parameter('recording.enabled', value=True),
                 Parameter('recording.path', value=str(path))], start=False)
    time.sleep(1.0)
    # The probe matched first, so the first output is received (discovery took 3 s under load).
    h.wait_for(lambda: h.node.pub_joints.get_subscription_count() > 0, 30.0, 'the probe')
    started = time.time_ns()
    h.node.start()
    h.wait_for(lambda: h.joints, 10.0, 'the first output')
    seen = time.time_ns()
    first = to_ns(h.joints[0].header.stamp)
    print(f'\nfirst output stamped {(seen - first) / 1e6:.3f} ms before it was seen here, '
          f'{(first - started) / 1e6:.3f} ms after the start')
    # Made after the start and before it was seen, however slow the loopback: it trailed
    # by the 1-s wait before (stamped before the start), which no load can make up.
    assert started <= first <= seen, (started, first, seen)
    since = len(h.diagnostics)
    h.wait_for(lambda: len(h.diagnostics) > since, 5.0, 'a report')
    seen = time.time_ns()
    report = to_ns(h.diagnostics[-1].header.stamp)
    assert 0 <= (seen - report) / 1e6 < 1000.0 + 50.0

    def flushed():
        """Read the .part as it grows: the epoch once a flush (once a second) holds it."""
        try:
            return 'run.epoch_ns' in read_parameters(f'{path}.part')[0]
        except OSError:                  # not written yet
            return False
    h.wait_for(flushed, 30.0, 'the epoch flushed into the .part')
    initial, changes = read_parameters(f'{path}.part')
    since = first - int(initial['run.epoch_ns'])
    # The first one seen: the first output (1 ms) unless the loopback lost it.
    assert since % MS == 0 and 0 < since <= 10 * MS, since
    assert all(not name.startswith('run.') for _, change in changes for name in change)


def test_diagnostics_share_the_outputs_time_base_in_fast_mode(harness):
    """Fast: simulated time from 0, not the wall clock."""
    fast = harness([Parameter('timing.mode', value='fast')])
    fast.wait_for(lambda: len(fast.diagnostics) >= 2, 10.0, 'two fast reports')
    stamps = [to_ns(a.header.stamp) for a in list(fast.diagnostics)]
    now = round(fast.node.runtime.sim.time * 1e9)
    # Simulated time, as the outputs: well under the wall clock's 1.7e18 ns, and behind now.
    assert 0 < stamps[0] < stamps[-1] <= now < 10_000 * SECOND, (stamps, now)


def test_diagnostics_share_the_outputs_time_base_in_external_mode(harness):
    """External mode without use_sim_time: the latest /clock, not the wall clock."""
    lockstep = harness([Parameter('timing.mode', value='external')])
    lockstep.wait_connected()
    for k in range(1, 11):
        lockstep.tick(k * 20 * MS)
    since = len(lockstep.diagnostics)
    lockstep.wait_for(lambda: len(lockstep.diagnostics) > since, 5.0, 'a report')
    assert to_ns(lockstep.diagnostics[-1].header.stamp) == 200 * MS


def test_use_sim_time_and_timing_mode_never_conflict_in_silence(harness):
    """Refused beside timing.mode fast at start; refused when changed while running."""
    proc = node_process(f'/rig_test_{os.getpid()}', 'use_sim_time:=true', 'timing.mode:=fast')
    out, err = communicate(proc, timeout=60)
    lines = [line for line in err.splitlines() if line.strip() and '[INFO]' not in line]
    assert proc.returncode == 2, err
    assert len(lines) == 1 and 'use_sim_time' in lines[0] and "'external'" in lines[0], err
    h = harness()
    h.wait_for(lambda: len(h.joints) > 10, 10.0, 'outputs')
    (result,) = h.set_parameters(use_sim_time=True)
    assert not result.successful
    assert 'use_sim_time' in result.reason and 'cannot change' in result.reason
    assert h.get_parameter('use_sim_time') is False
    assert not h.node.get_clock().ros_time_is_active
    count = len(h.joints)
    h.wait_for(lambda: len(h.joints) > count + 100, 10.0, 'outputs go on in real time')


# -- parameters at runtime ------------------------------------------------------------

def test_runtime_parameter_errors_are_one_line_of_ours(harness):
    """A string for a number, an unknown name, 2.5 for a whole number: our line, no rclpy text."""
    h = harness(start=False)
    (wrong,) = h.set_parameters(absorber__inertia='heavy')
    assert not wrong.successful
    assert wrong.reason.startswith("absorber.inertia = 'heavy' is not allowed: it must be a "
                                   'number in ['), wrong.reason
    (unknown,) = h.set_parameters(absorber__inertai=0.01)
    assert not unknown.successful
    assert unknown.reason.startswith("unknown parameter 'absorber.inertai' (did you mean "
                                     'absorber.inertia'), unknown.reason
    (half,) = h.set_parameters(simulation__step_cycles=2.5)
    assert not half.successful and 'whole number' in half.reason, half.reason
    (far,) = h.set_parameters(input_timeout=1e9)
    assert not far.successful and far.reason.startswith('input_timeout = '), far.reason
    (fixed,) = h.set_parameters(timing__step=1e-3)
    assert not fixed.successful and 'cannot change while the node runs' in fixed.reason
    for result in (wrong, unknown, half, far, fixed):
        assert '\n' not in result.reason and 'expected' not in result.reason


def test_whole_number_parameters_are_integers(harness):
    """step_cycles, fast_batch, priority: INTEGER with a range; 5 and 5.0 taken, 2.5 refused."""
    from rcl_interfaces.msg import ParameterType
    h = harness([Parameter('timing.fast_batch', value=10.0)], start=False)
    assert h.get_parameter('timing.fast_batch') == 10
    for name in ('simulation.step_cycles', 'timing.fast_batch', 'realtime.priority'):
        d = h.describe(name)
        assert d.type == ParameterType.PARAMETER_INTEGER, name
        assert len(d.integer_range) == 1 and d.integer_range[0].step == 1, name
    (five,) = h.set_parameters(simulation__step_cycles=5)
    (six,) = h.set_parameters(simulation__step_cycles=6.0)
    assert five.successful and six.successful
    assert h.get_parameter('simulation.step_cycles') == 6
    # A double given as an integer at runtime is a double, as at start.
    (one,) = h.set_parameters(input_timeout=1)
    assert one.successful and h.get_parameter('input_timeout') == 1.0
    from drivetrain_sim.core.model import ParameterError
    with pytest.raises(ParameterError, match=r'^simulation.step_cycles = 2.5 is not allowed: '
                                             r'it must be a whole number in \[1, 1e\+06\]$'):
        harness([Parameter('simulation.step_cycles', value=2.5)], start=False)


# -- a real-time priority by default ---------------------------------------------------

def _fifo_allowed(prefix=()):
    """Ask, in a fresh interpreter (under `prefix`), whether SCHED_FIFO 50 is granted."""
    import subprocess
    import sys
    code = ('import os\ntry:\n    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))'
            '\nexcept OSError:\n    raise SystemExit(1)')
    return subprocess.run([*prefix, sys.executable, '-c', code]).returncode == 0


def _priority_lines(*params, prefix=()):
    import subprocess
    from ros_harness import NODE
    args = [*prefix, str(NODE), '--ros-args', '-r', f'__ns:=/rig_prio_{os.getpid()}']
    for param in ('timing.duration:=0.3',) + params:
        args += ['-p', param]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return [line for line in proc.stderr.splitlines() if 'realtime.priority' in line]


def test_realtime_mode_tries_a_fifo_priority_by_default_with_one_warning_if_refused():
    """Default realtime start: SCHED_FIFO 50 where granted (INFO), one WARN where not."""
    lines = _priority_lines()
    assert len(lines) == 1, lines
    if _fifo_allowed():
        assert '[INFO]' in lines[0] and 'SCHED_FIFO priority 50' in lines[0], lines
    else:
        assert '[WARN]' in lines[0] and 'refused' in lines[0], lines
    assert _priority_lines('timing.mode:=fast') == []
    # Without CAP_SYS_NICE (setpriv drops it from root's bounding set): refused, one WARN.
    drop = ('setpriv', '--bounding-set', '-sys_nice', '--inh-caps', '-sys_nice')
    if os.geteuid() == 0 and not _fifo_allowed(drop):
        (line,) = _priority_lines(prefix=drop)
        assert '[WARN]' in line and 'SCHED_FIFO priority 50 refused' in line \
            and 'the normal scheduler stays' in line, line


# -- a lockstep node without /clock -------------------------------------------------

def _stderr_lines(proc):
    """Collect a process's stderr lines with the steady time each was read, on a thread."""
    import threading
    lines = []

    def read():
        for line in proc.stderr:
            lines.append((time.monotonic(), line.rstrip('\n')))
    threading.Thread(target=read, daemon=True).start()
    return lines


def test_a_lockstep_node_without_clock_says_what_it_waits_for_and_again_later():
    """
    use_sim_time and no /clock: a WARN within 2 s of its start line, and again after.

    At timing.clock_timeout 0.2 s the first comes after 0.2 s and the next
    CLOCK_WAIT_REPEAT (10) timeouts later; the default 1 s gives 1 s and 10 s.
    """
    import signal
    from drivetrain_sim.ros.node import CLOCK_WAIT_REPEAT
    proc = node_process(f'/rig_wait_{os.getpid()}', 'use_sim_time:=true',
                        'timing.clock_timeout:=0.2')
    lines = _stderr_lines(proc)
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and \
                sum('waiting for /clock' in text for _, text in lines) < 2:
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
    started = next(t for t, text in lines if 'external mode' in text)
    waits = [t for t, text in lines if 'waiting for /clock' in text]
    assert len(waits) >= 2, lines
    assert '[WARN]' in next(text for _, text in lines if 'waiting for /clock' in text)
    print(f'\nfirst "waiting for /clock" {waits[0] - started:.3f} s after the start line, '
          f'the next {waits[1] - waits[0]:.3f} s later')
    assert waits[0] - started < 2.0
    assert 0.9 * CLOCK_WAIT_REPEAT * 0.2 < waits[1] - waits[0] < CLOCK_WAIT_REPEAT * 0.2 + 2.0
    assert proc.returncode == 0


def test_time_paused_is_not_counted_as_clock_silence(harness):
    """Paused 1.5 s with /clock quiet (clock_timeout 1 s): no silence at the resume, one later."""
    h = harness([Parameter('use_sim_time', value=True)])
    h.wait_connected()
    for k in range(1, 11):
        h.tick(k * MS)
    assert h._call(Trigger, f'{h.ns}/drivetrain/pause', Trigger.Request()).success
    time.sleep(1.5)
    resumed = time.monotonic()               # before the node resumes: a lower bound
    assert h._call(Trigger, f'{h.ns}/drivetrain/resume', Trigger.Request()).success
    # It was 1 at once (1.5 s paused counted); now it comes a clock_timeout after the
    # resume, however late the machine lets this thread look.
    h.wait_for(lambda: h.node.clock_silences >= 1, 30.0, 'the silence after the resume')
    assert time.monotonic() - resumed > 1.0
    assert h.node.clock_silences == 1


# -- a params file for another node -------------------------------------------------------

def _run_node(*args, timeout=60):
    import subprocess
    from ros_harness import NODE
    return subprocess.run([str(NODE), *args], capture_output=True, text=True, timeout=timeout)


def test_a_params_file_for_another_node_is_refused_and_one_for_several_works(tmp_path):
    """Only `my_drivetrain:`: one line, exit 2; beside a `drivetrain_sim:` section: it runs."""
    foreign = tmp_path / 'foreign.yaml'
    foreign.write_text('my_drivetrain:\n  ros__parameters:\n    absorber:\n'
                       '      inertia: 0.006\n')
    done = _run_node('--ros-args', '-r', f'__ns:=/rig_params_{os.getpid()}',
                     '--params-file', str(foreign))
    lines = [line for line in done.stderr.splitlines() if line.strip() and '[INFO]' not in line]
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and "'my_drivetrain'" in lines[0] and 'nothing in it applies' \
        in lines[0] and 'drivetrain_sim' in lines[0], done.stderr
    several = tmp_path / 'several.yaml'
    # Under a namespace, `drivetrain_sim:` is /drivetrain_sim: the section names the full name.
    several.write_text('my_drivetrain:\n  ros__parameters:\n    speed: 3\n'
                       f'/rig_params_{os.getpid()}/drivetrain_sim:\n  ros__parameters:\n'
                       '    absorber:\n'
                       '      inertia: 0.006\n    timing:\n      duration: 0.2\n')
    done = _run_node('--ros-args', '-r', f'__ns:=/rig_params_{os.getpid()}',
                     '--params-file', str(several))
    assert done.returncode == 0, done.stderr
    assert 'timing.duration 0.2 s reached' in done.stderr
    wildcard = tmp_path / 'wildcard.yaml'
    wildcard.write_text("/**:\n  ros__parameters:\n    timing:\n      duration: 0.2\n")
    done = _run_node('--ros-args', '--params-file', str(wildcard), '-r',
                     f'__ns:=/rig_params_{os.getpid()}')
    assert done.returncode == 0 and 'timing.duration 0.2 s reached' in done.stderr, done.stderr


# -- the timing status on a loaded machine --------------------------------------------------

def test_timing_is_warn_only_above_one_percent_late_cycles():
    """A real Pacer on a driven clock: 5 late of 1000 is OK (and said), 20 of 1000 is WARN."""
    from drivetrain_sim.core.timing import Pacer
    from drivetrain_sim.ros import messages as M
    from drivetrain_sim.ros.diagnostics import LATE_WARN_SHARE, timing_status
    assert LATE_WARN_SHARE == 0.01
    now = [0]
    pacer = Pacer(1e-3, clock=lambda: now[0])

    def run(cycles, late):
        for k in range(cycles):
            now[0] = pacer.deadline_ns + (800_000 if k < late else 0)   # 0.8 ms: late
            pacer.wait()
    run(1000, 5)
    level, message, values = timing_status('realtime', 1000.0, 1000, pacer)[1:]
    assert level == M.OK and '5 late cycles of 1000' in message and values['late_cycles'] == 5
    before = (pacer.late, pacer.cycles)
    run(1000, 20)
    level, message, _ = timing_status('realtime', 1000.0, 2000, pacer, before[0],
                                      cycles_before=before[1])[1:]
    assert level == M.WARN and message == '20 late cycles of 1000 since the last report'


# -- what a user reads and sees --------------------------------------------------------------

def test_help_lists_every_topic_service_and_parameter_group_of_the_running_node(harness):
    """Each publisher, subscription, service and action of a running node is in --help."""
    from drivetrain_sim.core import parameters as P
    from drivetrain_sim.ros.node_usage import usage
    text = usage()
    for overrides in ([Parameter('timing.mode', value='fast')],
                      [Parameter('timing.mode', value='external')],
                      [Parameter('timing.mode', value='fast'),
                       Parameter('model.file', value='config/drivetrain_rwd.yaml')]):
        h = harness(overrides, start=False)
        assert help_misses(h.node, text) == []
        assert '~/simulate_steps' in text
    groups = {n.split('.')[0] for n in P.SPECS if '.' in n}
    listed = text.split('parameter groups: ')[1].split('\n\n')[0]
    assert all(group in listed for group in groups)


def test_log_level_debug_shows_the_nodes_own_reports():
    """--log-level debug: the parameters other than the defaults, and a line each report."""
    done = _run_node('--ros-args', '-r', f'__ns:=/rig_debug_{os.getpid()}', '--log-level',
                     'debug', '-p', 'timing.duration:=2.5', '-p', 'input_timeout:=2.0')
    assert done.returncode == 0, done.stderr[-2000:]
    own = [line for line in done.stderr.splitlines()
           if line.startswith('[DEBUG]') and f'rig_debug_{os.getpid()}.drivetrain_sim]' in line]
    assert any('parameters other than the defaults: ' in line and 'input_timeout=2.0' in line
               for line in own), own
    assert sum('report: t = ' in line for line in own) >= 2, own

"""
Helpers shared by the tests of several folders: paths, waiting, processes, recordings read back.

One copy of each (test modules never import each other): waiting on an
event with a deadline only as a guard, stopping a process whatever happens,
and reading a recording with rosbags (an independent reader of what the
package writes). ROS and rerun helpers are imported where used, so the
pure tests that use this module load neither.
"""

from pathlib import Path
import signal
import subprocess
import time

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / 'config'
#: The paper's drivetrain as a parameter file: what most node tests run.
PAPER_CONFIG = CONFIG_DIR / 'gaz_paper.yaml'


def wait_for(predicate, timeout=10.0, what='condition', interval=0.002):
    """Poll predicate until true; fail naming `what` after timeout seconds (a guard only)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(interval)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def spin_until(node, predicate, timeout, what):
    """Spin an rclpy node until predicate() is true; fail naming `what` after timeout s."""
    import rclpy
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
        if predicate():
            return
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def stop_process(proc, sig=signal.SIGINT, timeout=20):
    """
    Send sig and wait; return (returncode, stdout, stderr).

    A process that does not end within timeout s is SIGKILLed and reaped
    (returncode None then), so a failing test never leaves it running.
    """
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        return None, out, err
    return proc.returncode, out, err


def stop_tree(proc, sig=signal.SIGINT, timeout=20):
    """
    Stop proc and every process it started; return (returncode, stdout, stderr).

    The descendants are listed before proc is signalled (once it is gone they
    are reparented and no longer found from it). proc gets sig and timeout s
    to end (returncode None if it had to be SIGKILLed); its descendants still
    alive then are SIGKILLed and reaped. A child that keeps proc's pipes open
    would keep stop_process's wait from ever ending; here the pipes are read
    to their end once the tree is gone, within timeout s more, else given up
    (the output None). Of a process already ended only the output is collected: its
    descendants, reparented, are no longer found from it.
    """
    import psutil
    children = []
    if proc.poll() is None:           # not reaped: the pid is still proc's
        try:
            children = psutil.Process(proc.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            pass
        proc.send_signal(sig)
    hung, out, err = False, None, None
    deadline = time.monotonic() + timeout
    while True:
        try:           # a communicate tried again after its timeout loses no output
            out, err = proc.communicate(timeout=0.1)
            break
        except subprocess.TimeoutExpired:
            if proc.poll() is not None:         # ended; a descendant holds its pipes
                break
            if time.monotonic() > deadline:
                hung = True
                proc.kill()
                break
    for child in children:
        try:
            child.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(children, timeout=timeout)
    if out is None and err is None:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:   # a descendant not found still holds a pipe
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()
            proc.wait()
    return (None if hung else proc.returncode), out, err


def communicate(proc, timeout):
    """
    Return the (stdout, stderr) of a process that ends by itself within timeout s.

    A wait that ends otherwise (its timeout, a Ctrl-C) stops the process with
    its tree (stop_tree) before the error goes on, so a test that waits for
    a refusal never leaves a process that did not refuse.
    """
    try:
        return proc.communicate(timeout=timeout)
    except BaseException:
        stop_tree(proc)
        raise


def read_back(path, typestore=None):
    """Every message of a recording by topic, read by rosbags: {topic: [(log_time ns, msg)]}."""
    from rosbags.highlevel import AnyReader
    options = {} if typestore is None else {'default_typestore': typestore}
    out = {}
    with AnyReader([Path(path)], **options) as reader:
        for connection, log_time, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (log_time, reader.deserialize(raw, connection.msgtype)))
    for rows in out.values():
        rows.sort(key=lambda row: row[0])
    return out


def topic_ending(messages, suffix):
    """Return the [(log_time, msg)] of the one topic of read_back()'s result ending in suffix."""
    found = [rows for topic, rows in messages.items() if topic.endswith(suffix)]
    assert len(found) <= 1, f'more than one topic ends in {suffix}'
    return found[0] if found else []


def joint_states_in(path):
    """Header stamps (ns) of the recording's joint_states, in log-time order."""
    return [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            for _, m in topic_ending(read_back(path), 'joint_states')]

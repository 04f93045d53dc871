"""
The duplicate-name check when discovery is slow, with real node processes over loopback DDS.

Discovery is delayed for real: the first node's process is stopped (SIGSTOP)
while the second starts, so it answers no discovery until it is continued.
"""

import os
import signal
import threading
import time

import pytest

from ros_harness import node_process

pytestmark = pytest.mark.usefixtures('ros')


def _collect(proc):
    """Collect a process's stderr lines on a thread; return the list it fills."""
    lines = []

    def read():
        for line in proc.stderr:
            lines.append(line.rstrip('\n'))
    threading.Thread(target=read, daemon=True).start()
    return lines


def _wait(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def _stop(proc):
    """SIGINT (a stopped process is continued first), then SIGKILL if it does not end."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGCONT)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except Exception:
            proc.kill()
            proc.wait()
    return proc.returncode


def _notices(err):
    """Return the lines of `err` (a _collect list) saying another node of its name runs."""
    return [line for line in list(err) if 'another node named' in line]


def _gone(err):
    """Return the lines of `err` saying the other node of its name is gone."""
    return [line for line in list(err) if 'the other node named' in line and 'is gone' in line]


def test_a_duplicate_is_refused_or_noticed_when_discovery_is_slow():
    """
    Discovery delayed 2 s: refused with node.discovery_wait 5 s; with 1 s, noticed after.

    A node that started before it could see its twin says so once (ERROR)
    as soon as discovery shows it, and so does the twin; both keep running.
    """
    ns = f'/duplicates_{os.getpid()}'
    first = node_process(ns)
    procs = [first]
    first_err = _collect(first)
    try:
        # Its loop started (the line it logs then): its discovery wait is over, it runs.
        _wait(lambda: any('realtime.priority' in line for line in first_err), 30.0,
              'the first node running')
        first.send_signal(signal.SIGSTOP)
        waited = node_process(ns, 'node.discovery_wait:=5.0')
        procs.append(waited)
        time.sleep(2.0)
        first.send_signal(signal.SIGCONT)
        _, refusal = waited.communicate(timeout=30)
        lines = [line for line in refusal.splitlines() if line.strip() and '[INFO]' not in line]
        assert waited.returncode == 2, refusal
        assert len(lines) == 1 and 'already running' in lines[0], refusal
        # A first that saw the refused twin while both ran says it is gone at its next look.
        _wait(lambda: len(_gone(first_err)) == len(_notices(first_err)), 20.0,
              'the refused twin gone')

        first.send_signal(signal.SIGSTOP)
        late = node_process(ns)               # node.discovery_wait 1 s: it misses the first
        procs.append(late)
        late_err = _collect(late)
        # Past its discovery wait (however slowly it started): it missed the first.
        _wait(lambda: any('realtime.priority' in line for line in late_err), 30.0,
              'the late node running')
        # The first may have seen the refused twin in the moment both ran (a loaded
        # machine lets it look before the twin refused): that was a twin too, noticed once.
        first_before = len(_notices(first_err))
        first.send_signal(signal.SIGCONT)
        continued = time.monotonic()
        assert late.poll() is None, late_err
        assert first_before <= 1, first_err
        for err, earlier in ((late_err, 0), (first_err, first_before)):
            _wait(lambda: len(_notices(err)) > earlier, 20.0, 'the duplicate noticed')
            print(f'\nnoticed {time.monotonic() - continued:.2f} s after discovery could '
                  'go on')
            noticed = _notices(err)[earlier:]
            assert len(noticed) == 1 and '[ERROR]' in noticed[0] \
                and f'{ns}/drivetrain_sim' in noticed[0], noticed
        assert first.poll() is None and late.poll() is None
    finally:
        codes = [_stop(proc) for proc in procs]
    assert codes[0] == 0 and codes[2] == 0, codes

"""
testkit's process helpers stop what a test started, its children too, whatever happens.

A parent that starts a child and prints the child's pid stands for a command
with workers (a sweep, a Dask cluster): stop_tree must end both, and
communicate must not leave a process running when its wait times out.
"""

import subprocess
import sys

import psutil
import pytest

from testkit import communicate, stop_tree

# A parent that ignores nothing, starts a sleeping child, says its pid, then sleeps too.
PARENT = """
import subprocess, sys, time
child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
print(child.pid, flush=True)
time.sleep(600)
"""
# A parent whose child ignores SIGINT and SIGTERM: only a SIGKILL ends it.
STUBBORN = PARENT.replace("'import time; time.sleep(600)'",
                          "'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                          "signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)'")


def started(source):
    proc = subprocess.Popen([sys.executable, '-c', source], stdout=subprocess.PIPE, text=True)
    child = psutil.Process(int(proc.stdout.readline()))
    return proc, child


@pytest.mark.parametrize('source', [PARENT, STUBBORN], ids=['plain', 'stubborn child'])
def test_stop_tree_ends_the_process_and_its_children(source):
    proc, child = started(source)
    try:
        assert child.is_running() and child.ppid() == proc.pid
    finally:
        code, _, _ = stop_tree(proc, timeout=3)
    assert proc.poll() is not None and code is not None
    assert not child.is_running() or child.status() == psutil.STATUS_ZOMBIE


def test_communicate_that_times_out_stops_the_tree_before_it_fails():
    proc, child = started(PARENT)
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            communicate(proc, timeout=0.5)
        assert proc.poll() is not None
        assert not child.is_running() or child.status() == psutil.STATUS_ZOMBIE
    finally:
        stop_tree(proc, timeout=3)


def test_communicate_returns_the_output_of_a_process_that_ends_by_itself():
    proc = subprocess.Popen([sys.executable, '-c', 'print("done")'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert communicate(proc, timeout=60) == ('done\n', '')
    assert proc.returncode == 0

"""
The stop's watchdog: a stop that hangs ends the process with one line and the stacks.

A real process of its own (the watchdog ends it with os._exit), with a thread
that never finishes standing in for a stop that hangs.
"""

import subprocess
import sys
import time

SCRIPT = """
import threading
from drivetrain_sim.ros.node_main import arm_stop_watchdog
def stuck_stop():
    threading.Event().wait()
arm_stop_watchdog({seconds})
stuck_stop()
"""


def run(seconds, guard=30.0):
    """Run the script with the watchdog at `seconds`; return (completed, wall time)."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, '-c', SCRIPT.format(seconds=seconds)],
                          capture_output=True, text=True, timeout=guard)
    return done, time.monotonic() - start


def test_a_hung_stop_ends_with_code_1_a_line_and_the_stack_of_the_stuck_thread():
    done, wall = run(1.0)
    assert done.returncode == 1
    lines = done.stderr.splitlines()
    assert lines[0].startswith('drivetrain_node: the stop did not finish in 1 s; ending the '
                               'process with exit code 1')
    assert 'drivetrain-sim recover' in lines[0]
    # faulthandler's dump names the function the main thread hangs in.
    assert any('stuck_stop' in line for line in lines[1:]), done.stderr
    assert wall >= 1.0


def test_a_stop_that_finishes_in_time_is_not_cut_short():
    script = ('from drivetrain_sim.ros.node_main import arm_stop_watchdog\n'
              'arm_stop_watchdog(5.0)\nprint("done")\n')
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=30)
    assert (done.returncode, done.stdout, done.stderr) == (0, 'done\n', '')

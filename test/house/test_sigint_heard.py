"""
A process the suite starts hears Ctrl-C, however the suite itself was started.

A suite run as a background job of a script (or under nohup) starts with SIGINT
ignored, and an ignored signal survives exec: every Ctrl-C test would then send
a SIGINT that nobody hears. The session's conftest restores the handler.
"""

import signal
import subprocess
import sys


def test_a_started_python_turns_sigint_into_keyboardinterrupt():
    probe = 'import signal; print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)'
    done = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                          timeout=30)
    assert (done.returncode, done.stdout) == (0, 'True\n'), done.stderr
    assert signal.getsignal(signal.SIGINT) is not signal.SIG_IGN

"""
Real-time settings of the simulation loop, each applied or refused on its own.

As the ros2_control node offers them: SCHED_FIFO priority and CPU affinity
of the calling thread (Linux schedules threads, so pid 0 is this thread),
the process's memory locked (mlockall), and Python's thread switch interval
(the GIL's hand-over, process-wide). A setting the system refuses (no
CAP_SYS_NICE, a CPU not there, RLIMIT_MEMLOCK) returns a reason instead of
raising: the caller logs one WARN and runs without it. No ROS imports.
"""

import ctypes
import ctypes.util
import os
import sys

MCL_CURRENT, MCL_FUTURE = 1, 2


def parse_cpus(text):
    """Return the CPU set of '1' or '0,2' (empty: None); raise ValueError if malformed."""
    text = text.strip()
    if not text:
        return None
    try:
        cpus = {int(part) for part in text.split(',')}
    except ValueError:
        raise ValueError(f'realtime.cpu_affinity = {text!r} is not allowed: it must be CPU '
                         "numbers separated by commas, e.g. '1' or '0,1'") from None
    if any(c < 0 for c in cpus):
        raise ValueError(f'realtime.cpu_affinity = {text!r} is not allowed: CPU numbers are '
                         '>= 0')
    return cpus


def apply(priority=0, cpus=None, lock_memory=False, switch_interval=0.0):
    """
    Apply the requested settings to the calling thread; return [(name, applied, text)].

    Only the settings asked for are listed; text says what was set or why not.
    """
    results = []
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            results.append(('realtime.priority', True, f'SCHED_FIFO priority {int(priority)}'))
        except (OSError, AttributeError) as error:
            results.append(('realtime.priority', False,
                            f'SCHED_FIFO priority {int(priority)} refused '
                            f'({_reason(error)}): the normal scheduler stays'))
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
            results.append(('realtime.cpu_affinity', True,
                            'loop thread on CPU ' + ','.join(map(str, sorted(cpus)))))
        except (OSError, AttributeError, ValueError) as error:
            results.append(('realtime.cpu_affinity', False,
                            f'CPU affinity {sorted(cpus)} refused ({_reason(error)}): '
                            'the loop thread runs on any CPU'))
    if lock_memory:
        libc = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            results.append(('realtime.lock_memory', True, 'memory locked (mlockall)'))
        else:
            results.append(('realtime.lock_memory', False,
                            f'mlockall refused ({os.strerror(ctypes.get_errno())}): memory '
                            'stays pageable'))
    if switch_interval:
        sys.setswitchinterval(switch_interval)
        results.append(('realtime.switch_interval', True,
                        f'thread switch interval {sys.getswitchinterval() * 1e3:g} ms'))
    return results


def _reason(error):
    return os.strerror(error.errno) if getattr(error, 'errno', None) else str(error)

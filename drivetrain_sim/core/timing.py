"""
Real-time pacing to absolute deadlines on the steady clock, and its statistics.

Cycle k is due at start + (k+1)·period: the loop sleeps to that deadline,
then steps and publishes, so simulation time stays locked to the steady
clock without accumulating drift. A cycle that wakes more than half a period
late is counted late; the loop then runs the missed cycles back to back to
catch up. If it falls more than `max_backlog` periods behind (the VM paused),
it gives the backlog up and restarts its schedule from now (a resync).
No ROS imports.
"""

import collections
import time

import numpy as np


class Pacer:
    """Absolute-deadline pacing for one loop; times in integer nanoseconds."""

    def __init__(self, period, max_backlog=100, clock=time.monotonic_ns):
        """Pace cycles of `period` seconds."""
        self.period_ns = int(round(period * 1e9))
        self.max_backlog = max_backlog
        self.clock = clock
        self.start_ns = clock()
        self.deadline_ns = self.start_ns + self.period_ns
        self.cycles = 0
        self.late = 0
        self.resyncs = 0
        self.max_lateness_ns = 0
        self._last_wake = None
        self.periods = collections.deque(maxlen=4096)

    def wait(self) -> None:
        """Sleep until the next deadline, and account for how late the wake-up was."""
        remaining = self.deadline_ns - self.clock()
        if remaining > 0:
            time.sleep(remaining / 1e9)
        wake = self.clock()
        lateness = wake - self.deadline_ns
        if lateness > self.period_ns // 2:
            self.late += 1
        self.max_lateness_ns = max(self.max_lateness_ns, lateness)
        if self._last_wake is not None:
            self.periods.append(wake - self._last_wake)
        self._last_wake = wake
        self.cycles += 1
        self.deadline_ns += self.period_ns
        if wake - self.deadline_ns > self.max_backlog * self.period_ns:
            self.resyncs += 1
            self.deadline_ns = wake + self.period_ns

    def reanchor(self) -> None:
        """Restart the schedule from now (after a pause): no missed cycles are owed."""
        self.deadline_ns = self.clock() + self.period_ns
        self._last_wake = None

    def period_percentiles(self):
        """Wake-to-wake period p50, p99 and max over the recent cycles, seconds."""
        if not self.periods:
            return None
        p = np.asarray(self.periods, dtype=float) / 1e9
        return float(np.percentile(p, 50)), float(np.percentile(p, 99)), float(p.max())

"""
An executor spun on a thread of its own, stopped before it is shut down.

Not ``executor.spin()`` on that thread: rclpy's ``Executor.shutdown()`` called
from another thread can destroy the guard condition that would wake
``spin()`` before ``spin()`` has built its wait set, and ``spin()`` then
waits forever (a known rclpy race: ros2/rclpy pull request 1666, "Fix the
flaky immediate shutdown"); the thread's ``join()`` never returns. Spinning
in slices while an event is set ends by itself within a slice, and the
executor is shut down only after the thread has ended.
"""

import threading

#: Seconds of one spin_once: how long stopping may wait for the thread.
SLICE = 0.05


def spin_while(executor, spinning, slice_s=SLICE):
    """Spin `executor` in slices of `slice_s` s while the event `spinning` is set."""
    while spinning.is_set():
        executor.spin_once(timeout_sec=slice_s)


class BackgroundSpin:
    """`executor` spun on a daemon thread from start() until stop()."""

    def __init__(self, executor, name=None, slice_s=SLICE):
        self.executor = executor
        self._spinning = threading.Event()
        self.thread = threading.Thread(target=spin_while,
                                       args=(executor, self._spinning, slice_s),
                                       name=name, daemon=True)
        self.slice_s = slice_s

    def start(self):
        """Start spinning."""
        self._spinning.set()
        self.thread.start()

    def stop(self, bounded=False):
        """
        End the spinning thread, then shut the executor down.

        bounded: wait at most a slice and a second for the thread, and a
        second for the executor's shutdown (a process that must end even if
        a callback hangs); else wait as long as they take.
        """
        self._spinning.clear()
        if self.thread.is_alive():
            self.thread.join(self.slice_s + 1.0 if bounded else None)
        self.executor.shutdown(timeout_sec=1.0 if bounded else None)

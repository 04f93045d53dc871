"""
A plain progress bar on stderr, for the tools' longer computations.

No dependency: one line redrawn with a carriage return, at most about ten
times a second, and only when it is wanted (by default: stderr is a
terminal), so a log or a test's captured stderr stays clean.
"""

import sys
import time

#: Least time between two redraws, s.
_REDRAW = 0.1
#: Width of the bar, characters.
_WIDTH = 30


class Progress:
    """
    A bar for `total` units of work; update(done) redraws it, close() ends the line.

    enabled: True, False, or None (auto: when the stream is a terminal).
    """

    def __init__(self, total, label='', enabled=None, stream=None):
        """Prepare the bar; nothing is drawn until the first update."""
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, 'isatty', None)
            enabled = bool(isatty and isatty())
        self.enabled = bool(enabled)
        self.total = max(float(total), 1e-300)
        self.label = label
        self.done = 0.0
        self._start = time.perf_counter()
        self._last = -1.0
        self._drawn_done = None

    def update(self, done=None, label=None):
        """Set the work done (default: one more unit) and redraw if due."""
        self.done = self.done + 1.0 if done is None else float(done)
        if label is not None:
            self.label = label
        now = time.perf_counter()
        if self.enabled and (now - self._last >= _REDRAW or self.done >= self.total):
            self._draw(now)

    def _draw(self, now):
        self._last = now
        self._drawn_done = self.done
        share = min(max(self.done / self.total, 0.0), 1.0)
        filled = int(round(share * _WIDTH))
        elapsed = now - self._start
        self.stream.write('\r[%s%s] %3d%% %5.1f s %s' % (
            '#' * filled, '.' * (_WIDTH - filled), round(100 * share), elapsed, self.label))
        self.stream.flush()

    def close(self):
        """Draw the final state and end the line (when enabled)."""
        if self.enabled:
            if self._drawn_done != self.done:
                self._draw(time.perf_counter())
            self.stream.write('\n')
            self.stream.flush()

    def __enter__(self):
        """Use as a context manager: the line is ended on exit."""
        return self

    def __exit__(self, *exc):
        """End the line."""
        self.close()
        return False

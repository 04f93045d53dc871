"""replay's tick hand-shake (ros.replay._tick): a lost first tick is sent again."""

import threading
import time

from drivetrain_sim.ros.replay import _tick


class Node:
    """Answers a tick on another thread, as a node does, but loses the first `lost`."""

    def __init__(self, lost):
        self.lost, self.sent, self.answered = lost, [], False
        self.done = threading.Condition()

    def publish(self, message):
        self.sent.append((time.monotonic(), message))
        if len(self.sent) > self.lost:
            threading.Timer(0.01, self._answer).start()

    def _answer(self):
        with self.done:
            self.answered = True
            self.done.notify_all()


def test_a_lost_tick_is_sent_again_until_answered_and_not_after():
    """The first tick lost: sent again after `every`; once answered, never again."""
    node = Node(lost=1)
    assert _tick(node, 'tick', node.done, lambda: node.answered, 2.0, 0.2)
    assert [m for _, m in node.sent] == ['tick', 'tick']
    assert 0.19 <= node.sent[1][0] - node.sent[0][0] < 1.0


def test_a_tick_never_answered_gives_up_at_the_timeout():
    """Nobody answers: False after the timeout, with a resend every `every` until then."""
    node = Node(lost=100)
    start = time.monotonic()
    assert not _tick(node, 'tick', node.done, lambda: node.answered, 0.5, 0.2)
    assert 0.5 <= time.monotonic() - start < 1.5
    assert 2 <= len(node.sent) <= 3       # at 0, 0.2 and 0.4 s (fewer if this thread lags)

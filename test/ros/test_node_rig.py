"""
What a test rig relies on, through real rclpy nodes over loopback DDS.

A publish that fails is survived and counted; stamps follow the wall clock
from the first output in real time and share one time base with /diagnostics
in every mode; use_sim_time never conflicts with timing.mode in silence; an
input's freshness survives a /clock jump; a lockstep node with no /clock says
what it waits for.
"""

import pytest
from rclpy.parameter import Parameter

OK, WARN = 0, 1
MS = 1_000_000

pytestmark = pytest.mark.usefixtures('ros')


def timing(h):
    """Return the newest timing status of the node as (level, message, values), or None."""
    return h.diagnostic('drivetrain_sim: timing')


@pytest.mark.parametrize('mode', ['realtime', 'fast'])
def test_a_publish_that_fails_is_counted_reported_and_survived(harness, mode):
    """
    A publisher gone under the loop: each message it refuses is counted, the loop goes on.

    The vehicle_speed publisher is destroyed while the node runs, so every
    publish on it really fails in rclpy (fast mode publishes a batch through
    the raw handles, realtime message by message): the other outputs keep
    coming, the node has not failed, and /diagnostics' timing part is WARN
    with the count and the topic.
    """
    h = harness([Parameter('timing.mode', value=mode)])
    h.wait_for(lambda: len(h.shaft) > 200, 20.0, 'outputs')
    h.node.destroy_publisher(h.node.pub_speed)
    before = len(h.shaft)
    h.wait_for(lambda: h.node.publish_failures > 100, 20.0, 'failed publishes counted')
    since = len(h.diagnostics)
    h.wait_for(lambda: len(h.diagnostics) > since + 1, 10.0, 'two reports after it')
    h.wait_for(lambda: len(h.shaft) > before + 200, 20.0, 'outputs after it')
    assert h.node.failed is None and h.node._thread.is_alive()
    level, message, values = timing(h)
    assert int(values['publish_failures']) > 100
    assert values['last_publish_error'].startswith(f'{h.ns}/drivetrain/vehicle_speed: ')
    # The latest report may be the first with no new failure only if none happened: they do.
    assert level == WARN and 'not published since the last report' in message, message

"""
Subscriptions the simulation loop takes from itself, never the executor.

rclpy has no public take API. This does what ``rclpy.wait_for_message``
does (rclpy 9.1.2, Kilted: rclpy/wait_for_message.py), and relies on the
same private parts (docs/test_rig.md):

- ``Subscription.handle``: the ``_rclpy.Subscription``; entered as a context
  manager while in use (as the executor's ``_take_subscription`` does), its
  ``take_message(msg_type, raw)`` returns ``(message, info)`` or None when
  nothing is waiting (rcl's RCL_RET_SUBSCRIPTION_TAKE_FAILED); ``info`` has
  'source_timestamp' (ns, the publisher's clock);
- ``_rclpy.WaitSet(subscriptions, guard_conditions, timers, clients,
  services, events, context.handle)`` with ``clear_entities``,
  ``add_subscription`` / ``add_guard_condition`` (an index), ``wait(ns)`` and
  ``is_ready('subscription', index)``.

Public parts: a CallbackGroup whose ``can_execute`` is False keeps the
executor from waiting on or taking from a subscription (Executor.can_execute),
and GuardCondition wakes a waiting loop. Raw takes: the CDR bytes are what
the recorder writes, and a Float64 or a Clock is read from them with one
struct call, with no message object in between.
"""

import struct

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

_LE_DOUBLE, _BE_DOUBLE = struct.Struct('<d'), struct.Struct('>d')
_LE_TIME, _BE_TIME = struct.Struct('<iI'), struct.Struct('>iI')


class LoopOnly(CallbackGroup):
    """A callback group the executor never runs: its entities belong to the loop thread."""

    def can_execute(self, entity):
        """Never: the executor leaves these subscriptions alone."""
        return False

    def beginning_execution(self, entity):
        """Never: the executor leaves these subscriptions alone."""
        return False

    def ending_execution(self, entity):
        """Nothing began, nothing ends."""


def float64(data):
    """Return the value of a CDR std_msgs/Float64 (4-byte encapsulation header, then 8 bytes)."""
    return (_LE_DOUBLE if data[1] & 1 else _BE_DOUBLE).unpack_from(data, 4)[0]


def clock_ns(data):
    """Return the time of a CDR rosgraph_msgs/Clock, integer nanoseconds."""
    sec, nanosec = (_LE_TIME if data[1] & 1 else _BE_TIME).unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


class Taker:
    """Raw subscriptions of one node that only the caller's thread takes and waits on."""

    def __init__(self, node):
        """Prepare for subscriptions of `node` (add them with subscribe)."""
        self.node = node
        self.group = LoopOnly()
        self.subscriptions = []
        self.guard = GuardCondition(None, None, node.context)
        self._wait_set = None
        self._destroyed = False

    def subscribe(self, msg_type, topic, qos):
        """Create a raw subscription the executor never takes from; return it."""
        sub = self.node.create_subscription(msg_type, topic, _never, qos,
                                            callback_group=self.group, raw=True)
        self.subscriptions.append(sub)
        self._wait_set = None
        return sub

    def take(self, sub, limit=1000):
        """
        Take what is waiting on `sub`, oldest first: [(bytes, source timestamp ns)].

        At most `limit` (the QoS depth bounds what can be waiting): a flood
        costs one take per queued message, a bounded amount per cycle.
        """
        taken = []
        with sub.handle:
            take = sub.handle.take_message
            for _ in range(limit):
                got = take(sub.msg_type, True)
                if got is None:
                    break
                taken.append((got[0], got[1]['source_timestamp']))
        return taken

    def wait(self, timeout):
        """Block until a subscription has data, wake() is called or `timeout` s pass."""
        if self._wait_set is None:
            with self.node.context.handle:
                self._wait_set = _rclpy.WaitSet(len(self.subscriptions), 1, 0, 0, 0, 0,
                                                self.node.context.handle)
        wait_set = self._wait_set
        wait_set.clear_entities()
        handles = [sub.handle for sub in self.subscriptions]
        for handle in handles:
            handle.__enter__()
        try:
            indices = [wait_set.add_subscription(handle) for handle in handles]
            with self.guard.handle:
                wait_set.add_guard_condition(self.guard.handle)
                wait_set.wait(int(timeout * 1e9))
            return [wait_set.is_ready('subscription', i) for i in indices]
        finally:
            for handle in handles:
                handle.__exit__(None, None, None)

    def wake(self):
        """Wake a wait() now (a stop, a pause, a step)."""
        if not self._destroyed:
            self.guard.trigger()

    def destroy(self):
        """Release the guard condition (the node destroys the subscriptions); once."""
        if not self._destroyed:
            self._destroyed = True
            self.guard.destroy()
            self._wait_set = None


def _never(_msg):
    raise RuntimeError('a loop-only subscription was run by an executor')

"""
The node's inputs: engine/torque, engine/throttle, driver/* (and /clock), taken by the loop.

The subscriptions are take.Taker's: the executor never sees them. Just
before each cycle the loop takes all that waits, oldest first, and offers it
to the Runtime (the latest wins; a refusal is counted, WARNed and recorded).
"""

import struct
import time

from . import messages as M
from ..core.inputs import THROTTLE, TORQUE
from ..core.model import ParameterError
from . import node_driver
from .take import Taker
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64


class InputsMixin:
    """DrivetrainNode's inputs: subscribed, taken and offered by the loop thread."""

    def _subscribe_inputs(self):
        """Subscribe the inputs through a Taker (and /clock in external mode)."""
        # Taken by the loop thread, never the executor (take.py).
        self.taker = Taker(self)
        self.sub_torque = self.taker.subscribe(Float64, 'engine/torque', M.INPUT_QOS)
        self.sub_throttle = self.taker.subscribe(Float64, 'engine/throttle', M.INPUT_QOS)
        self.sub_clock = (self.taker.subscribe(Clock, '/clock', M.CLOCK_IN_QOS)
                          if self.mode == 'external' else None)
        self._inputs = ((TORQUE, self.sub_torque), (THROTTLE, self.sub_throttle)) + \
            node_driver.subscribe(self)

    def _taken(self):
        """Return what waits on the input topics: (source_ns, topic, sub, data) each."""
        taken = []
        for topic, sub in self._inputs:
            taken.extend((source_ns, topic, sub, data)
                         for data, source_ns in self.taker.take(sub, M.INPUT_QOS.depth))
        return taken

    def _take_inputs(self, now):
        """Take all that waits on engine/torque and engine/throttle, oldest first; offer it."""
        taken = self._taken()
        if taken:
            self._offer(taken, now)

    def _offer(self, taken, now):
        """
        Offer inputs in their publishers' order: the latest wins; refusals are counted.

        Each is offered at `now` less 1 ns per newer one, so that of two
        arriving in one take the later wins whatever its topic, and the same
        order gives the same times (lockstep stays deterministic).
        """
        taken.sort(key=lambda item: item[0])
        count = len(taken)
        with self.lock:
            stamp_ns = self._stamp_ns()
            for k, (_, topic, sub, data) in enumerate(taken):
                try:
                    value = node_driver.decode(topic, data)
                except (struct.error, IndexError):
                    value = None
                try:
                    self.runtime.offer(topic, value, now - (count - 1 - k) * 1e-9)
                except ParameterError as error:
                    self.get_logger().warning(f'refused {topic}: {error}',
                                              throttle_duration_sec=1.0)
                # Refused inputs are recorded too: the file says what arrived.
                self._record(sub, data, stamp_ns)
        self.get_logger().debug(f'inputs taken: {count}, the latest {topic} = {value}',
                                throttle_duration_sec=1.0)

    def _input_time(self):
        return self._clock_now if self.mode == 'external' else time.monotonic()

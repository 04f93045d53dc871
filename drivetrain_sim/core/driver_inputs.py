"""
The driver's clutch pedal and gear lever of a chain with a clutch and a gearbox.

driver/clutch carries the first clutch's engagement, 0 (pedal down) … 1
(pedal up), the latest value wins; refused (one line, ParameterError) if it
is not a number in [0, 1]; older than input_timeout it is stale and the
engagement falls back to the parameter clutch.engagement (as a stale
throttle falls back to none). driver/gear carries the first gearbox's gear,
0 (neutral) … its gears; refused if it is not such a whole number, or if it
would change the gear while the clutch is engaged (engagement > 0: release
the clutch first); a gear has no timeout (a lever stays where it was put).
No ROS imports.
"""

import math

from .model import ParameterError

CLUTCH, GEAR = 'driver/clutch', 'driver/gear'


class DriverInputs:
    """The latest clutch and gear inputs of one chain and what they select now."""

    def __init__(self, clutch, gearbox, timeout):
        """clutch, gearbox: the elements driven (None: the chain has none)."""
        self.clutch, self.gearbox, self.timeout = clutch, gearbox, timeout
        self.engagement = None        # the latest driver/clutch value
        self.engagement_time = None
        self.gear = None              # the gear driver/gear selected (None: the parameter's)
        self.refused = 0

    def topics(self):
        """Return the input topics this chain takes."""
        return tuple(t for t, e in ((CLUTCH, self.clutch), (GEAR, self.gearbox))
                     if e is not None)

    def offer(self, topic, value, now, engagement_now):
        """Take a driver input at `now`; raise ParameterError (one line) if refused."""
        try:
            if topic == CLUTCH:
                self._clutch(value, now)
            else:
                self._gear(value, engagement_now)
        except ParameterError:
            self.refused += 1
            raise

    def _clutch(self, value, now):
        if self.clutch is None:
            raise ParameterError('driver/clutch: this drivetrain has no clutch')
        if (value is None or isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or not 0.0 <= value <= 1.0):
            raise ParameterError(f'driver/clutch = {value!r} is not allowed: an engagement '
                                 'from 0 (pedal down) to 1 (pedal up)')
        self.engagement, self.engagement_time = float(value), now

    def _gear(self, value, engagement_now):
        box = self.gearbox
        if box is None:
            raise ParameterError('driver/gear: this drivetrain has no gearbox')
        top = len(box.ratios)
        if (value is None or isinstance(value, bool) or not isinstance(value, (int, float))
                or value != int(value) or not 0 <= value <= top):
            raise ParameterError(f'driver/gear = {value!r} is not allowed: a whole number '
                                 f'0 (neutral) to {top}')
        gear = int(value)
        current = self.gear if self.gear is not None else box.gear
        if gear != current and engagement_now > 0.0:
            raise ParameterError(f'driver/gear {current} to {gear} refused: the clutch is '
                                 f'engaged ({engagement_now:g}); release it (driver/clutch 0) '
                                 'to change gear')
        self.gear = gear

    def engagement_at(self, now, parameter):
        """Return the engagement in force at `now`: the latest fresh input, else `parameter`."""
        if self.engagement_time is not None and now - self.engagement_time <= self.timeout:
            return self.engagement
        return parameter

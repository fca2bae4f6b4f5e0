"""
Throttle logs per kind, checked before the text is built.

rclpy's ``throttle_duration_sec`` looks up the caller (inspect, realpath) on every call, even
when the message is then dropped: at 1 kHz of rejected input that costs more than the node's
work. ``if throttle.due(kind): logger.warning(...)`` costs one dict lookup instead. (The log call
stays at its site: rclpy keys each call site to one severity.)
"""

import math
import time


class LogThrottle:
    """Say whether a log of a given kind is due: at most one per period seconds for each kind."""

    def __init__(self, period, clock=time.monotonic):
        self.period = period
        self._clock = clock
        self._last = {}   # kind -> clock reading of its last log

    def due(self, kind):
        """Return True, and start a new period for kind, when its last log is a period old."""
        now = self._clock()
        if now - self._last.get(kind, -math.inf) < self.period:
            return False
        self._last[kind] = now
        return True

    @property
    def suffix(self):
        """Return the note a throttled log ends with."""
        return f' (logged at most every {self.period:g} s)'

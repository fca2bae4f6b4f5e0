"""
What a node counts, the change over each diagnostics period, and its throttled logs (no rclpy).

Every node counts events by kind (a name, or a tuple such as (topic, reason)), reports on
/diagnostics what changed since the previous report, and logs repeated problems at most once
per period and kind. `Activity` does all three the same way for every node; periods are
measured on the monotonic wall clock, whatever clock the node runs on.
"""

from collections import Counter
from dataclasses import dataclass
import time

from vdi_common.log_throttle import LogThrottle


@dataclass(frozen=True)
class Period:
    """The change of the counts over one report period of `elapsed` s."""

    elapsed: float
    changes: Counter

    def rate(self, kind):
        """Return the count of kind in this period per second."""
        return self.changes[kind] / self.elapsed if self.elapsed > 0.0 else 0.0

    def rose(self, kinds):
        """Return the kinds whose count rose in this period, in the order given."""
        return [kind for kind in kinds if self.changes[kind] > 0]


class Activity:
    """Event counts by kind, report periods, and logs throttled per kind."""

    def __init__(self, logger, log_period, clock=time.monotonic):
        """Log through logger (an rclpy logger), each kind at most every log_period s."""
        self.counts = Counter()
        self._logger = logger
        self._throttle = LogThrottle(log_period, clock)
        self._clock = clock
        self._reported = Counter()
        self._reported_at = clock()

    def count(self, kind, n=1):
        """Add n events of kind."""
        self.counts[kind] += n

    def new_period(self):
        """Return the Period since the previous call (or since start), and start a new one."""
        now = self._clock()
        changes = Counter(self.counts)
        changes.subtract(self._reported)
        period = Period(now - self._reported_at, changes)
        self._reported = Counter(self.counts)
        self._reported_at = now
        return period

    def due(self, kind):
        """Say whether a log of kind is due, and if so start its throttle period."""
        return self._throttle.due(kind)

    @property
    def suffix(self):
        """Return the note a throttled log ends with."""
        return self._throttle.suffix

    # One call site per severity: rclpy keys a call site to one severity.
    def warning(self, kind, text):
        """Log a warning of kind, unless one was logged less than a log period ago."""
        if self._throttle.due(kind):
            self._logger.warning(text + self._throttle.suffix)

    def error(self, kind, text):
        """Log an error of kind, unless one was logged less than a log period ago."""
        if self._throttle.due(kind):
            self._logger.error(text + self._throttle.suffix)

    def count_and_warn(self, kind, text):
        """Count one event of kind and log a throttled warning of it."""
        self.counts[kind] += 1
        self.warning(kind, text)

    def count_and_error(self, kind, text):
        """Count one event of kind and log a throttled error of it."""
        self.counts[kind] += 1
        self.error(kind, text)

"""
The sim's pacing and effort policy (pure Python, no rclpy): when a sample is due, what is held.

`PacedSchedule` says when the next sample of a paced run is due on a monotonic clock;
`EffortHold` is the zero-order hold of the latest accepted effort command, with the checks a
command must pass and the timeout that drops a stale one to zero. The node (sim_node) only
feeds them clock readings and messages and logs what they report.
"""

import math

# Paced and late, at most this many samples go out back to back (the publishers' depth)...
CATCH_UP_SAMPLES = 10
# ...and further behind than this (s, or CATCH_UP_SAMPLES periods if longer), the schedule
# restarts from now.
MAX_LAG_S = 0.2


class PacedSchedule:
    """Due times of paced samples, one period apart, restarted after a long stall."""

    def __init__(self, period):
        """Pace one sample every period s of the clock the caller reads."""
        self.period = period
        self.max_lag = max(MAX_LAG_S, CATCH_UP_SAMPLES * period)
        self.due = -math.inf

    def restart(self, now):
        """Make the next sample due now."""
        self.due = now

    def is_due(self, now):
        """Return whether the next sample is due (half a period early counts as on time)."""
        # The timer grid and the schedule may be skewed by a fraction of a period.
        return now >= self.due - 0.5 * self.period

    def advance(self, now):
        """Account for a sample sent at now; return its lag if that restarted the schedule."""
        self.due += self.period
        lag = now - self.due
        if lag > self.max_lag:
            self.due = now + self.period
            return lag
        return None


# Why EffortHold.offer rejects a command (counted by the node as efforts_rejected_<reason>).
REJECT_MODE, REJECT_NON_FINITE, REJECT_STAMP = 'mode', 'non_finite', 'stamp'


def is_finite_effort(effort):
    """Return whether an effort (a number, or a tuple of the 3-D plant's torques) is finite."""
    return all(math.isfinite(e) for e in (effort if isinstance(effort, tuple) else (effort,)))


class EffortHold:
    """
    The effort applied to the plant: the latest accepted command, held until it times out.

    An effort is a number, or for the 3-D plant a (roll, pitch) tuple; `zero` is its zero.

    A command is rejected when its mode is not the plant's actuation, its effort is not finite,
    or its stamp is further than timeout_ns from the latest sample (another clock). A command
    answering a sample from before the latest restart is ignored (not an error). A held command
    older than timeout_ns at a sample (from its stamp) drops to zero.
    """

    def __init__(self, mode, timeout_ns, zero=0.0):
        """Hold efforts of EffortCommand mode code mode; timeout_ns: see the class docstring."""
        self.mode = mode
        self.zero = zero
        self.timeout_ns = timeout_ns
        self.restart(-math.inf)

    def restart(self, run_start_ns):
        """Hold zero; commands stamped before run_start_ns answer the previous run."""
        self.effort = self.zero
        self.stamp_ns = None     # None: no command held
        self.run_start_ns = run_start_ns

    def offer(self, mode, effort, stamp_ns, latest_sample_ns):
        """
        Take a command if it passes the checks; return (accepted, reason).

        reason is REJECT_* for a rejected command, '' otherwise (also for one that is ignored:
        no sample yet, or it answers the previous run).
        """
        if mode != self.mode:
            return False, REJECT_MODE
        if not is_finite_effort(effort):
            return False, REJECT_NON_FINITE
        if latest_sample_ns is None:
            return False, ''
        if abs(latest_sample_ns - stamp_ns) > self.timeout_ns:
            return False, REJECT_STAMP
        if stamp_ns < self.run_start_ns:
            return False, ''
        self.effort = effort
        self.stamp_ns = stamp_ns
        return True, ''

    def age_ns(self, sample_ns):
        """Return the age of the held command at sample_ns, None when none is held."""
        return None if self.stamp_ns is None else sample_ns - self.stamp_ns

    def for_sample(self, sample_ns):
        """Return (effort to apply over the interval after sample_ns, whether it timed out)."""
        age = self.age_ns(sample_ns)
        if age is not None and age > self.timeout_ns:
            self.effort = self.zero
            self.stamp_ns = None
            return self.zero, True
        return self.effort, False

    def drop(self):
        """Hold zero (e.g. after the integration failed with the held effort)."""
        self.effort = self.zero
        self.stamp_ns = None

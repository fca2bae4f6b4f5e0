"""
The LEFT accelerometer of the two-axis estimate, matched to the synchronized sets (pure Python).

`sync.StampSynchronizer` pairs front, rear and gyro; `LeftMatcher` then gives each of its sets
the LEFT sample of the same stamp (within `sync_tolerance`), or None when there is none to wait
for. Policy (times are sample stamps, in s):

1. LEFT stamps must increase: a stamp at or before the newest accepted one is dropped
   ('duplicate' or 'out_of_order'), a non-finite one as 'invalid_stamp'.
2. Sets are released in order. The oldest set is released with the LEFT sample nearest its
   stamp within the tolerance once a LEFT stamped at or after it has arrived; without one when
   LEFT is not expected (the caller's `left_expected`, e.g. imu/left has no publisher: the
   fallback needs no wait), when LEFT is stale (its newest stamp, or the first set's stamp
   while there was none, is more than `timeout` older than the newest set: then every waiting
   set goes, and later ones do not wait), or when more than `max_pending` sets wait.
3. LEFT samples older than the released set minus the tolerance are discarded ('unmatched' if
   they served no set).
4. `reset` forgets everything but the counters (time jumped back).
"""

from collections import deque
import math

LEFT_DROP_REASONS = ('duplicate', 'out_of_order', 'invalid_stamp', 'unmatched')


class LeftMatcher:
    """Give each synchronized set its LEFT sample; see the module docstring for the policy."""

    def __init__(self, sync_tolerance, timeout, max_pending=256):
        """Take the tolerance and timeout (s, > 0) and the bound on waiting sets."""
        for name, value in (('sync_tolerance', sync_tolerance), ('timeout', timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')
        self.sync_tolerance = float(sync_tolerance)
        self.timeout = float(timeout)
        self.max_pending = max_pending
        self.drops = dict.fromkeys(LEFT_DROP_REASONS, 0)
        self.released_without_left = 0
        self.reset()

    def reset(self):
        """Forget the waiting sets and LEFT samples (keep the counters)."""
        self._lefts = deque()      # (stamp, data, used)
        self._sets = deque()       # (stamp, sample set)
        self._newest_left = -math.inf
        self._reference = -math.inf

    def push_left(self, stamp_s, data, left_expected=True):
        """Add a LEFT sample; return the [(set stamp, set, LEFT data or None)] it releases."""
        stamp = float(stamp_s)
        if not math.isfinite(stamp):
            self.drops['invalid_stamp'] += 1
            return []
        if stamp <= self._newest_left:
            self.drops['duplicate' if stamp == self._newest_left else 'out_of_order'] += 1
            return []
        self._newest_left = self._reference = stamp
        self._lefts.append([stamp, data, False])
        return self._release(left_expected)

    def push_set(self, stamp_s, sample_set, left_expected=True):
        """Add a synchronized set stamped stamp_s; return the sets released (as push_left)."""
        stamp = float(stamp_s)
        if self._reference == -math.inf:
            self._reference = stamp
        self._sets.append((stamp, sample_set))
        return self._release(left_expected)

    def _release(self, left_expected):
        out = []
        sets, lefts, tolerance = self._sets, self._lefts, self.sync_tolerance
        while sets:
            t, sample_set = sets[0]
            while lefts and lefts[0][0] < t - tolerance:
                self._discard_left()
            if not (self._newest_left >= t or not left_expected
                    or sets[-1][0] - self._reference > self.timeout
                    or len(sets) > self.max_pending):
                break
            best = None
            for entry in lefts:
                if entry[0] > t + tolerance:
                    break
                if best is None or abs(entry[0] - t) < abs(best[0] - t):
                    best = entry
            sets.popleft()
            if best is None:
                self.released_without_left += 1
                out.append((t, sample_set, None))
            else:
                best[2] = True
                out.append((t, sample_set, best[1]))
        return out

    def _discard_left(self):
        if not self._lefts.popleft()[2]:
            self.drops['unmatched'] += 1

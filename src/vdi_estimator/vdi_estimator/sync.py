"""
Stamp synchronizer of the front, rear and gyro streams (message_filters is not available here).

Policy (all times are the samples' stamps, in s; no wall clock is read):

1. Per source, stamps must increase. A stamp equal to the source's last accepted one is dropped
   as 'duplicate', an older one as 'out_of_order', a non-finite one as 'invalid_stamp'. A stamp
   more than `future_tolerance` ahead of the newest stamp accepted from the other two sources is
   held back (a clock glitch would otherwise block that source for good): a later sample of
   another source within the tolerance of it confirms it and it is accepted (after a pause of
   every input, the first stream to resume); a later sample of its own source drops it as
   'future'. Before any other source has delivered there is no reference and the stamp is
   accepted. Dropped samples are never used.
2. front and rear pair when their stamps differ by at most `sync_tolerance`. The streams are
   merged oldest first: a head that can no longer pair (it is older than the other head by more
   than the tolerance) is dropped as 'unmatched'. Keep the tolerance below half the sample
   period, so that each sample has at most one partner.
3. The set's stamp is the front stamp; its gyro is the gyro sample nearest to it within
   `sync_tolerance` (gyro_valid True). A pair waits for its gyro until a gyro stamped at or after
   it has arrived (later ones cannot be nearer), or the gyro is stale (its newest stamp, or the
   first stamp of any source while there is no gyro yet, is more than `gyro_timeout` older than
   the pair), or both accelerometer stamps have moved more than `gyro_timeout` past the pair.
   A pair released without a matching gyro is still emitted, with gyro_valid False and the
   newest earlier gyro sample, if any, as its gyro: the estimator then reports DEGRADED instead
   of losing the sample. A gyro sample may serve
   several pairs; one that served none is dropped as 'unmatched' once it is too old.
4. Sets are emitted in stamp order. Memory is bounded: at most `max_pending` samples wait per
   source (the oldest is dropped as 'overflow') and at most `max_pending` pairs wait for a gyro
   (the oldest is then released as in 3). Each push is O(1) amortised: every sample is appended
   and removed once, and the nearest-gyro scan only passes samples that are removed right after.
5. `reset` forgets everything but the counters; call it when time jumps back (a simulator reset).
"""

from collections import deque
import math
from typing import NamedTuple

SOURCES = ('front', 'rear', 'gyro')
DROP_REASONS = ('duplicate', 'out_of_order', 'invalid_stamp', 'future', 'unmatched', 'overflow')
_OTHERS = {source: tuple(other for other in SOURCES if other != source) for source in SOURCES}
_NO_STAMP = -math.inf


class SampleSet(NamedTuple):
    """
    One synchronized sample: the data pushed for each source, as given.

    A NamedTuple: as immutable as a frozen dataclass, and built in a third of its time (1.5 us
    less a set, in the node and in reprocess).
    """

    stamp: float        # the front stamp, s
    front: object
    rear: object
    gyro: object        # matched gyro, or the newest earlier one when gyro_valid is False, or None
    gyro_valid: bool
    gyro_stamp: float   # stamp of `gyro`, NaN when gyro is None


class StampSynchronizer:
    """Match front, rear and gyro samples by stamp; see the module docstring for the policy."""

    def __init__(self, sync_tolerance, gyro_timeout, max_pending=256, future_tolerance=1.0):
        for name, value in (('sync_tolerance', sync_tolerance), ('gyro_timeout', gyro_timeout),
                            ('future_tolerance', future_tolerance)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')
        if not (isinstance(max_pending, int) and max_pending >= 1):
            raise ValueError(f'max_pending must be an integer >= 1, got {max_pending!r}')
        self.sync_tolerance = float(sync_tolerance)
        self.gyro_timeout = float(gyro_timeout)
        self.max_pending = max_pending
        self.future_tolerance = float(future_tolerance)
        self.drops = {source: dict.fromkeys(DROP_REASONS, 0) for source in SOURCES}
        self.emitted = 0
        self.emitted_without_gyro = 0
        self.reset()

    def reset(self):
        """Forget all pending samples and stamps (keep the counters)."""
        self._queues = {source: deque() for source in SOURCES}
        self._last = dict.fromkeys(SOURCES, -math.inf)
        self._held = {}   # source -> (stamp, data) ahead of the others, waiting for confirmation
        self._gyro_reference = -math.inf  # newest gyro stamp, or the first stamp of all
        self._pairs = deque()
        self._gyro_before = None    # newest gyro entry removed as too old: the stale rate
        self._gyro_used = math.nan  # stamp of the last gyro that served a pair

    def pending(self):
        """Return the number of waiting samples per source and of pairs waiting for a gyro."""
        counts = {source: len(queue) for source, queue in self._queues.items()}
        counts['pairs'] = len(self._pairs)
        return counts

    def push(self, source, stamp_s, data):
        """Add one sample of source ('front', 'rear', 'gyro'); return the sets it completes."""
        others = _OTHERS.get(source)
        if others is None:
            raise ValueError(f'source must be one of {SOURCES}, got {source!r}')
        stamp = float(stamp_s)
        last = self._last
        if not stamp > last[source]:
            reason = ('invalid_stamp' if not math.isfinite(stamp) else
                      'duplicate' if stamp == last[source] else 'out_of_order')
            self.drops[source][reason] += 1
            return []
        if stamp == math.inf:
            self.drops[source]['invalid_stamp'] += 1
            return []
        held = self._held
        if held and source in held:
            del held[source]   # not confirmed before its source went on
            self.drops[source]['future'] += 1
        first, second = others
        reference = max(last[first], last[second])
        if reference > _NO_STAMP and stamp - reference > self.future_tolerance:
            confirmed = [other for other in others
                         if other in held and abs(stamp - held[other][0]) <= self.future_tolerance]
            if not confirmed:
                held[source] = (stamp, data)
                return []
            for other in confirmed:
                self._accept(other, *held.pop(other))
        self._accept(source, stamp, data)
        self._pair()
        return self._release() if self._pairs else []

    def _accept(self, source, stamp, data):
        self._last[source] = stamp
        if source == 'gyro' or self._gyro_reference == _NO_STAMP:
            self._gyro_reference = stamp
        queue = self._queues[source]
        if len(queue) >= self.max_pending:
            queue.popleft()
            self.drops[source]['overflow'] += 1
        queue.append((stamp, data))

    def _pair(self):
        """Move front/rear pairs from the source queues to the pair queue."""
        front, rear, pairs = self._queues['front'], self._queues['rear'], self._pairs
        tolerance = self.sync_tolerance
        while front and rear:
            t_front, t_rear = front[0][0], rear[0][0]
            if t_front < t_rear - tolerance:
                front.popleft()
                self.drops['front']['unmatched'] += 1
            elif t_rear < t_front - tolerance:
                rear.popleft()
                self.drops['rear']['unmatched'] += 1
            else:
                pairs.append((t_front, front.popleft()[1], rear.popleft()[1]))

    def _release(self):
        """Return the pairs whose gyro can be decided, as SampleSets in stamp order."""
        out = []
        pairs, gyros = self._pairs, self._queues['gyro']
        tolerance, timeout = self.sync_tolerance, self.gyro_timeout
        last_gyro, gyro_reference = self._last['gyro'], self._gyro_reference
        newest_accel = min(self._last['front'], self._last['rear'])
        while pairs:
            t = pairs[0][0]
            while gyros and gyros[0][0] < t - tolerance:
                self._drop_gyro()
            if not (last_gyro >= t or t - gyro_reference > timeout or newest_accel - t > timeout
                    or len(pairs) > self.max_pending):
                break
            best = None
            for entry in gyros:
                if entry[0] > t + tolerance:
                    break
                if best is None or abs(entry[0] - t) < abs(best[0] - t):
                    best = entry
                if entry[0] >= t:
                    break
            _, front, rear = pairs.popleft()
            if best is None:
                gyro = self._gyro_before
                out.append(SampleSet(t, front, rear, None if gyro is None else gyro[1], False,
                                     math.nan if gyro is None else gyro[0]))
                self.emitted_without_gyro += 1
            else:
                while gyros[0] is not best:
                    self._drop_gyro()
                self._gyro_used = best[0]
                out.append(SampleSet(t, front, rear, best[1], True, best[0]))
        self.emitted += len(out)
        return out

    def _drop_gyro(self):
        entry = self._queues['gyro'].popleft()
        if entry[0] != self._gyro_used:
            self.drops['gyro']['unmatched'] += 1
        self._gyro_before = entry

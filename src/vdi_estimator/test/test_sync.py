"""
Stamp synchronizer: pairing, drops and their counts, stale gyro, bounded memory, future stamps.

Run this file as a script for the per-push cost.
"""

import math
import timeit

import numpy as np
import pytest
from vdi_estimator.sync import DROP_REASONS, SOURCES, StampSynchronizer

PERIOD = 0.01
TOL = 0.0004
TIMEOUT = 0.1


def make(**kwargs):
    return StampSynchronizer(kwargs.pop('sync_tolerance', TOL),
                             kwargs.pop('gyro_timeout', TIMEOUT), **kwargs)


def push_all(sync, events):
    """Push (source, stamp, data) events; return the emitted sets."""
    out = []
    for source, stamp, data in events:
        out.extend(sync.push(source, stamp, data))
    return out


def triples(n, start=0, jitter=None, rng=None, sources=SOURCES):
    """Return the events of n samples, each source stamped k * PERIOD (+ jitter)."""
    events = []
    for k in range(start, start + n):
        for source in sources:
            offset = 0.0 if jitter is None else rng.uniform(-jitter, jitter)
            events.append((source, k * PERIOD + offset, (source, k)))
    return events


def total_drops(sync, reason):
    return sum(sync.drops[source][reason] for source in SOURCES)


def test_pairs_triples_in_stamp_order():
    sync = make()
    sets = push_all(sync, triples(50))
    assert [s.stamp for s in sets] == [k * PERIOD for k in range(50)]
    for k, s in enumerate(sets):
        assert (s.front, s.rear, s.gyro, s.gyro_valid) == (
            ('front', k), ('rear', k), ('gyro', k), True)
        assert s.gyro_stamp == s.stamp
    assert sync.emitted == 50 and sync.emitted_without_gyro == 0
    assert all(n == 0 for source in SOURCES for n in sync.drops[source].values())


@pytest.mark.parametrize('order', [('gyro', 'rear', 'front'), ('rear', 'gyro', 'front'),
                                   ('front', 'rear', 'gyro')])
def test_arrival_order_within_a_sample_does_not_matter(order):
    sync = make()
    events = [(source, k * PERIOD, (source, k)) for k in range(20) for source in order]
    sets = push_all(sync, events)
    assert [(s.front[1], s.rear[1], s.gyro[1], s.gyro_valid) for s in sets] == \
        [(k, k, k, True) for k in range(20)]


def test_random_delays_and_jitter_pair_every_sample():
    # Each source arrives in its own order with its own delay (up to 5 samples), stamps jitter
    # by up to tol/2: every sample still pairs exactly once, in stamp order.
    rng = np.random.default_rng(0)
    n = 2000
    events = triples(n, jitter=TOL / 2, rng=rng)
    arrival = [stamp + rng.uniform(0.0, 5 * PERIOD) for _, stamp, _ in events]
    per_source = {}
    for source in SOURCES:        # keep each source's own order: its arrivals sorted by stamp
        mine = [i for i, e in enumerate(events) if e[0] == source]
        times = sorted(arrival[i] for i in mine)
        per_source.update(zip(mine, times))
    ordered = [events[i] for i in sorted(per_source, key=per_source.get)]
    sync = make()
    sets = push_all(sync, ordered)
    assert [(s.front[1], s.rear[1], s.gyro[1]) for s in sets] == [(k, k, k) for k in range(n)]
    assert all(s.gyro_valid for s in sets)
    assert np.all(np.diff([s.stamp for s in sets]) > 0)


def test_front_rear_too_far_apart_are_unmatched():
    sync = make()
    assert sync.push('gyro', 1.0 + 2.5 * TOL, 'g') == []
    assert sync.push('front', 1.0, 'f') == []
    assert sync.push('rear', 1.0 + 2 * TOL, 'r') == []
    assert sync.drops['front']['unmatched'] == 1
    sets = sync.push('front', 1.0 + 2.5 * TOL, 'f2')
    assert [(s.front, s.rear, s.gyro, s.gyro_valid) for s in sets] == [('f2', 'r', 'g', True)]


def test_gyro_nearest_within_tolerance_is_chosen():
    sync = make()
    push_all(sync, [('gyro', 1.0 - 0.9 * TOL, 'g_early'), ('gyro', 1.0 + 0.2 * TOL, 'g_near'),
                    ('front', 1.0, 'f')])
    sets = sync.push('rear', 1.0, 'r')
    assert [(s.gyro, s.gyro_valid) for s in sets] == [('g_near', True)]
    assert sync.drops['gyro']['unmatched'] == 1


@pytest.mark.parametrize('source', SOURCES)
def test_out_of_order_and_duplicates_are_dropped_counted_and_unused(source):
    sync = make()
    events = triples(10)
    events.insert(13, (source, 2 * PERIOD, 'stale'))       # after front 4 was pushed
    events.insert(20, (source, 1 * PERIOD, 'old'))
    events.append((source, 5 * PERIOD, 'older'))
    sets = push_all(sync, events)
    assert sync.drops[source]['duplicate'] == 0
    assert sync.drops[source]['out_of_order'] == 3
    used = {value for s in sets for value in (s.front, s.rear, s.gyro)}
    assert not used & {'stale', 'old', 'older'}
    assert len(sets) == 10
    sync.push(source, 9 * PERIOD, 'again')
    assert sync.drops[source]['duplicate'] == 1


def test_missing_gyro_from_start_waits_once_then_flags_sets():
    sync = make()
    wait = round(TIMEOUT / PERIOD) + 1
    assert push_all(sync, triples(wait - 1, sources=('front', 'rear'))) == []
    sets = push_all(sync, triples(30, start=wait - 1, sources=('front', 'rear')))
    assert [s.stamp for s in sets] == [k * PERIOD for k in range(30 + wait - 1)]
    assert sync.pending()['pairs'] == 0
    assert all(not s.gyro_valid and s.gyro is None and math.isnan(s.gyro_stamp) for s in sets)
    assert sync.emitted_without_gyro == len(sets)
    # past the timeout from the first stamp, a pair without a gyro comes out at once
    assert len(sync.push('rear', 1.0, 'r') + sync.push('front', 1.0, 'f')) == 1


def test_gyro_stopping_gives_flagged_sets_with_the_latest_rate():
    sync = make()
    sets = push_all(sync, triples(10))
    assert all(s.gyro_valid for s in sets)
    first = push_all(sync, triples(10, start=10, sources=('front', 'rear')))
    assert first == []     # the last gyro (9 * PERIOD) is recent: they wait for theirs
    gap = push_all(sync, triples(20, start=20, sources=('front', 'rear')))
    # past the timeout they and the later ones come out in stamp order, flagged, each with
    # the latest gyro sample
    assert [s.stamp for s in gap] == [k * PERIOD for k in range(10, 40)]
    assert all(not s.gyro_valid and s.gyro == ('gyro', 9) for s in gap)
    assert all(s.gyro_stamp == 9 * PERIOD for s in gap)
    # the gyro returns; the first pair after the gap does not wait for a stale gyro
    back = push_all(sync, triples(5, start=40))
    assert [s.gyro_valid for s in back] == [False, True, True, True, True]


def test_single_missing_gyro_flags_only_its_set():
    sync = make()
    events = [e for e in triples(10) if e != ('gyro', 4 * PERIOD, ('gyro', 4))]
    sets = push_all(sync, events)
    assert [s.gyro_valid for s in sets] == [k != 4 for k in range(10)]
    assert sets[4].gyro == ('gyro', 3)


def test_late_gyro_is_waited_for_within_the_timeout():
    sync = make()
    sync.push('gyro', 0.0, 'g0')
    assert push_all(sync, triples(5, start=1, sources=('front', 'rear'))) == []
    sets = push_all(sync, triples(5, start=1, sources=('gyro',)))
    assert [s.gyro_valid for s in sets] == [True] * 5


def test_burst_from_one_source_is_bounded():
    sync = make(max_pending=64)
    burst = push_all(sync, (('front', k * PERIOD, k) for k in range(10000)))
    assert burst == []
    assert sync.pending()['front'] == 64
    assert sync.drops['front']['overflow'] == 10000 - 64
    for source in ('rear', 'gyro'):
        push_all(sync, ((source, k * PERIOD, k) for k in range(10000)))
        assert max(sync.pending().values()) <= 64
    assert sync.drops['gyro']['overflow'] == 10000 - 64
    assert sync.emitted == 64 and total_drops(sync, 'overflow') == 2 * (10000 - 64)


def test_burst_of_pairs_waiting_for_a_late_gyro_is_bounded():
    sync = make(max_pending=64, gyro_timeout=1e6)
    sync.push('gyro', 0.0, 'g')
    sets = push_all(sync, triples(10000, start=1, sources=('front', 'rear')))
    assert sync.pending()['pairs'] <= 64
    assert len(sets) == 10000 - sync.pending()['pairs']
    assert all(not s.gyro_valid for s in sets)


def test_far_future_stamp_is_dropped_and_does_not_block_the_source():
    sync = make()
    push_all(sync, triples(5))
    assert sync.push('front', 1e9, 'glitch') == []
    sets = push_all(sync, triples(5, start=5))
    assert sync.drops['front']['future'] == 1
    assert len(sets) == 5 and all(s.gyro_valid for s in sets)
    assert 'glitch' not in {s.front for s in sets}


def test_sets_resume_after_all_inputs_pause_longer_than_the_future_tolerance():
    sync = make(future_tolerance=1.0)
    push_all(sync, triples(5))
    # All three resume 2 s later: the first sample of the first one is held until rear confirms.
    sets = push_all(sync, triples(20, start=205))
    assert total_drops(sync, 'future') == 0
    assert [s.stamp for s in sets] == pytest.approx([k * PERIOD for k in range(205, 225)])
    # The first pair finds only the 2 s old gyro: released without one, as documented.
    assert all(s.gyro_valid for s in sets[1:])


def test_a_glitch_does_not_confirm_itself():
    sync = make(future_tolerance=1.0)
    push_all(sync, triples(5))
    assert sync.push('front', 100.0, 'glitch') == []
    assert sync.push('front', 100.01, 'glitch') == []   # still ahead of rear and gyro
    sets = push_all(sync, triples(5, start=5))
    assert sync.drops['front']['future'] == 2
    assert len(sets) == 5 and 'glitch' not in {s.front for s in sets}
    # Nor does a later jump of another input confirm a glitch far from it.
    assert sync.push('front', 100.0, 'glitch') == []
    sets = push_all(sync, triples(5, start=300, sources=('rear', 'gyro', 'front')))
    assert 'glitch' not in {s.front for s in sets} and len(sets) == 5


def test_future_check_needs_a_reference():
    # Documented: the very first stamp of all cannot be judged and is accepted.
    sync = make()
    assert sync.push('gyro', 1e9, 'g') == []
    assert sync.drops['gyro']['future'] == 0
    assert sync.push('front', 0.0, 'f') == []
    assert sync.drops['front']['future'] == 0


@pytest.mark.parametrize('stamp', [math.nan, math.inf, -math.inf])
def test_non_finite_stamp_is_dropped(stamp):
    sync = make()
    assert sync.push('rear', stamp, 'x') == []
    assert sync.drops['rear']['invalid_stamp'] == 1


def test_reset_accepts_time_going_back():
    sync = make()
    push_all(sync, triples(5, start=100))
    sync.reset()
    assert len(push_all(sync, triples(5))) == 5
    assert set(sync.drops['front']) == set(DROP_REASONS)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match='source'):
        make().push('magnetometer', 0.0, None)
    for kwargs in ({'sync_tolerance': 0.0}, {'gyro_timeout': -1.0}, {'max_pending': 0},
                   {'max_pending': 0.5}, {'future_tolerance': math.nan}):
        with pytest.raises(ValueError):
            make(**kwargs)


def benchmark(n=20000):
    """Print the cost of one push at 1 kHz-like traffic (not a test: timings vary)."""
    events = [(source, k * 0.001, k) for k in range(n) for source in SOURCES]

    def run():
        sync = make()
        for source, stamp, data in events:
            sync.push(source, stamp, data)
    seconds = min(timeit.repeat(run, number=1, repeat=3))
    print(f'StampSynchronizer.push: {seconds / len(events) * 1e6:.2f} us per message')


if __name__ == '__main__':
    benchmark()

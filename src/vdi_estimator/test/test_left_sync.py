"""LeftMatcher: each synchronized set gets the LEFT sample of its stamp, or none to wait for."""

import math

import pytest
from vdi_estimator.left_sync import LeftMatcher

TOLERANCE = 0.0004
TIMEOUT = 0.105


def released(items):
    """Return [(set stamp, LEFT data)] of released items."""
    return [(t, left) for t, _, left in items]


def test_a_set_waits_for_its_left_and_gets_the_nearest_within_the_tolerance():
    matcher = LeftMatcher(TOLERANCE, TIMEOUT)
    assert released(matcher.push_left(0.0, 'L0')) == []
    assert released(matcher.push_set(0.0, 'S0')) == [(0.0, 'L0')]
    assert matcher.push_set(0.0101, 'S1') == []             # its LEFT is still on its way
    assert matcher.push_left(0.01, 'L1') == []              # a later one may be nearer
    assert released(matcher.push_left(0.02, 'L2')) == [(0.0101, 'L1')]
    assert matcher.drops['unmatched'] == 0 and matcher.released_without_left == 0


def test_without_left_expected_a_set_is_released_at_once():
    matcher = LeftMatcher(TOLERANCE, TIMEOUT)
    assert released(matcher.push_set(0.0, 'S0', left_expected=False)) == [(0.0, None)]
    assert matcher.released_without_left == 1


def test_a_missing_left_releases_the_set_when_a_later_left_or_the_timeout_comes():
    matcher = LeftMatcher(TOLERANCE, TIMEOUT)
    matcher.push_left(0.0, 'L0')
    assert released(matcher.push_set(0.0, 'S0')) == [(0.0, 'L0')]
    assert matcher.push_set(0.01, 'S1') == []
    # The LEFT of 0.01 was lost: the next one tells that none will come.
    assert released(matcher.push_left(0.02, 'L2')) == [(0.01, None)]
    # LEFT stops: sets wait until the newest is more than TIMEOUT past the newest LEFT (0.02),
    # then all go, and later ones at once.
    assert released(matcher.push_set(0.02, 'S2')) == [(0.02, 'L2')]
    for k in range(3, 13):
        assert matcher.push_set(0.01 * k, f'S{k}') == []
    out = released(matcher.push_set(0.13, 'S13'))
    assert [t for t, _ in out] == pytest.approx([0.01 * k for k in range(3, 14)])
    assert {left for _, left in out} == {None}
    assert released(matcher.push_set(0.14, 'S14')) == [(0.14, None)]
    assert matcher.released_without_left == 13


def test_bad_left_stamps_are_dropped_and_counted():
    matcher = LeftMatcher(TOLERANCE, TIMEOUT)
    matcher.push_left(1.0, 'a')
    matcher.push_left(1.0, 'b')
    matcher.push_left(0.5, 'c')
    matcher.push_left(math.nan, 'd')
    matcher.push_left(1.01, 'e')
    assert released(matcher.push_set(1.02, 'S')) == []
    assert matcher.drops == {'duplicate': 1, 'out_of_order': 1, 'invalid_stamp': 1,
                             'unmatched': 2}
    matcher.reset()
    assert released(matcher.push_set(0.0, 'S0', left_expected=False)) == [(0.0, None)]


def test_bad_construction_is_refused():
    with pytest.raises(ValueError, match='timeout'):
        LeftMatcher(TOLERANCE, 0.0)

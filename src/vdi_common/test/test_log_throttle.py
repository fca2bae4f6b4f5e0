"""LogThrottle lets one log per kind through per period."""

from vdi_common.log_throttle import LogThrottle


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_one_log_per_kind_per_period():
    clock = FakeClock()
    throttle = LogThrottle(2.0, clock)
    assert throttle.due('stale')
    assert not throttle.due('stale')
    assert throttle.due('mode')          # another kind has its own period
    clock.now += 1.999
    assert not throttle.due('stale')
    clock.now += 0.001
    assert throttle.due('stale')
    assert not throttle.due('stale')


def test_suffix_names_the_period():
    assert LogThrottle(5.0).suffix == ' (logged at most every 5 s)'

"""EffortHistory: the command held before each sample, whatever the order of arrival."""

import math

import pytest
from vdi_common.actuation import MODE_ACCELERATION, MODE_TORQUE
from vdi_estimator.applied_effort import EffortHistory, REJECT_MODE, REJECT_NON_FINITE

MS = 1_000_000   # ns


def test_the_newest_command_stamped_before_the_sample_is_held():
    history = EffortHistory('torque')
    assert history.held_before(10 * MS) == 0.0   # the plant idles before the first command
    assert not history.commanded
    for k, effort in enumerate((5.0, -3.0, 7.0)):
        assert history.offer(MODE_TORQUE, effort, 10 * k * MS) == ''
    assert history.commanded
    # A sample at 20 ms was answered by the command stamped 20 ms: held after it, not before.
    assert history.held_before(20 * MS) == -3.0
    assert history.held_before(20 * MS + 1) == 7.0
    assert history.held_before(1000 * MS) == 7.0
    assert history.answered(20 * MS) and not history.answered(20 * MS + 1)


def test_a_second_answer_to_a_sample_replaces_the_first_and_what_followed():
    history = EffortHistory('acceleration')
    for stamp, effort in ((0, 1.0), (10, 2.0), (20, 3.0), (10, 9.0)):
        assert history.offer(MODE_ACCELERATION, effort, stamp * MS) == ''
    assert history.held_before(15 * MS) == 9.0
    assert history.held_before(30 * MS) == 9.0
    assert not history.answered(20 * MS)


@pytest.mark.parametrize('mode, effort, reason', [
    (MODE_ACCELERATION, 1.0, REJECT_MODE), (MODE_TORQUE, math.nan, REJECT_NON_FINITE),
    (MODE_TORQUE, math.inf, REJECT_NON_FINITE)])
def test_bad_commands_are_rejected_and_change_nothing(mode, effort, reason):
    history = EffortHistory('torque')
    history.offer(MODE_TORQUE, 4.0, 0)
    assert history.offer(mode, effort, 10 * MS) == reason
    assert history.held_before(20 * MS) == 4.0 and not history.answered(10 * MS)
    history.reset()
    assert history.offer(mode, effort, 10 * MS) == reason and not history.commanded


def test_reset_forgets_every_command():
    history = EffortHistory('torque')
    history.offer(MODE_TORQUE, 4.0, 0)
    history.reset()
    assert history.held_before(MS) == 0.0 and not history.answered(0)


def test_unknown_actuation_is_refused():
    with pytest.raises(ValueError):
        EffortHistory('none')

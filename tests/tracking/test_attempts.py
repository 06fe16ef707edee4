"""Attempts as the paper counts them, from cycles."""

from juggle.tracking.attempts import scored, split_attempts
from juggle.tracking.metrics import Cycle


def cyc(t0, t1, ok):
    return Cycle(1, t0, t1, ok, ok, None if ok else "missed_catch")


def test_one_ball_every_cycle_is_an_attempt():
    cycles = [cyc(0, 3, True), cyc(4, 7, False), cyc(8, 11, True)]
    a = split_attempts(cycles, 1)
    assert [x.throws for x in a] == [1, 1, 1] and [x.index for x in a] == [1, 2, 3]
    assert [x.dropped for x in a] == [False, True, False]


def test_more_balls_run_until_a_drop_with_the_balls_still_in_the_air():
    cycles = [cyc(0, 3, True), cyc(1, 4, True), cyc(2, 2.5, False),  # the drop at 2.5
              cyc(2.2, 5, True),  # thrown before the drop: the same attempt
              cyc(2.51, 4.7, True),  # under way as the drop was seen: the same attempt
              cyc(8, 11, True), cyc(9, 9.5, False), cyc(12, 15, True)]
    a = split_attempts(cycles, 3)
    assert [x.throws for x in a] == [5, 2, 1]
    assert [x.successes for x in a] == [4, 1, 1]
    assert [x.dropped for x in a] == [True, True, False]  # the last one ended on the stop


def test_the_first_attempts_are_not_scored():
    a = split_attempts([cyc(i * 4, i * 4 + 3, i % 2 == 0) for i in range(12)], 1)
    s = scored(a, 10)
    assert [x.index for x in s] == [11, 12]
    assert scored(a, 0) == a

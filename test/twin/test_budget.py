"""The compute budget of live ticks: a twin alone, and twins sharing one wake-up.

The clock is driven by hand; every expected value is worked out in the test.
"""

from __future__ import annotations

import pytest

from planetary_twin.twin.budget import SharedBudget, budget_window, tick_budget

MS = 1e-3


def test_the_window_is_the_time_since_the_last_tick_bounded_to_a_period_and_half_a_second():
    assert budget_window(None, 0.01) == 0.01  # the first tick: one period
    assert budget_window(0.004, 0.01) == 0.01  # early: still a period
    assert budget_window(0.037, 0.01) == 0.037
    assert budget_window(3.0, 0.01) == 0.5  # starved for seconds: half a second at most
    assert budget_window(3.0, 2.0) == 2.0  # a period longer than 0.5 s: the period
    # a twin alone: 0.8 x share 1/4 x 37 ms = 7.4 ms
    assert tick_budget(0.8, 0.25, 0.037, 0.01) == pytest.approx(7.4 * MS)


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _run(budget: SharedBudget, need_s, fraction=0.8, period=0.01):
    """One wake-up: each twin's model computes min(its need, its budget)."""
    budget.start([fraction / len(need_s)] * len(need_s), period)
    given = []
    for i, need in enumerate(need_s):
        given.append(budget.next(len(need_s) - i))
        budget.done(min(need, given[-1]))
    return given


def test_the_pool_is_the_process_budget_and_a_late_wake_up_brings_two_periods_at_most():
    clock = _Clock()
    b = SharedBudget(clock=clock)
    # 4 twins of a process of 5 (one on sim time with its own timer): 4 x 0.8 / 5
    assert b.start([0.8 / 5] * 4, 0.01) == pytest.approx(0.64 * 10 * MS)  # first: a period
    clock.t += 0.015  # the next wake-up 15 ms later (the thread was busy): 15 ms of pool
    assert b.start([0.8 / 5] * 4, 0.01) == pytest.approx(0.64 * 15 * MS)
    clock.t += 0.03  # 30 ms later: two periods, not 30 ms (a pool that grows with the
    assert b.start([0.8 / 5] * 4, 0.01) == pytest.approx(0.64 * 20 * MS)  # lateness ran away)


def test_identical_twins_that_need_more_than_the_pool_get_equal_parts():
    # 4 twins, 10 ms period, 0.8: pool 8 ms; each needs 3 ms: 2 ms each, the last too
    given = _run(SharedBudget(clock=_Clock()), [3 * MS] * 4)
    assert given == pytest.approx([2 * MS] * 4)


def test_a_twin_that_needs_less_leaves_its_time_to_the_twins_after_it():
    # pool 8 ms; "a" needs 0.5 ms: "b" and "c" get (8 - 0.5) / 2 = 3.75 ms each,
    # which covers their 3.5 ms (with 1/3 each, 2.67 ms, they would have skipped)
    given = _run(SharedBudget(clock=_Clock()), [0.5 * MS, 3.5 * MS, 3.5 * MS])
    assert given[0] == pytest.approx(8 / 3 * MS)
    assert given[1] == pytest.approx(3.75 * MS)
    assert given[2] == pytest.approx(8 * MS - 0.5 * MS - 3.5 * MS)  # 4 ms, all that is left
    assert min(given[1:]) > 3.5 * MS  # nothing of their model time is skipped


def test_a_twin_never_gets_less_than_its_equal_share_when_one_before_it_overran():
    # pool 8 ms for 2 twins; the first's model overran to 12 ms (a preempted thread, a
    # cost underestimated): the second still gets 4 ms, what a timer of its own gave it
    b = SharedBudget(clock=_Clock())
    b.start([0.4, 0.4], 0.01)
    assert b.next(2) == pytest.approx(4 * MS)
    b.done(0.012)
    assert b.next(1) == pytest.approx(4 * MS)

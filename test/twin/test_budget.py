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


def _run(budget: SharedBudget, clock: _Clock, keys, model_s, overhead_s, period=0.01):
    """One wake-up at the next multiple of the period (wake-ups a period apart): each twin
    computes min(its need, its budget), then its overhead."""
    clock.t = (int(clock.t / period + 1e-9) + 1) * period
    budget.start(keys, [0.8 / len(keys)] * len(keys), period)
    given = []
    for i, _ in enumerate(keys):
        b = budget.next(i)
        given.append(b)
        used = min(model_s[i], b)
        clock.t += used + overhead_s[i]
        budget.done(i, model_s=used)
    return given


def test_identical_twins_that_need_more_than_the_pool_get_equal_budgets_whatever_their_place():
    # 4 twins, 10 ms period, 0.8: pool 8 ms. Each needs 3 ms of model and 0.5 ms besides.
    # Once the overheads are known (after the first wake-up), each gets
    # (8 - 4 x 0.5) / 4 = 1.5 ms for its model, the last as the first.
    clock = _Clock()
    b = SharedBudget(clock=clock)
    keys = ["a", "b", "c", "d"]
    for _ in range(3):
        given = _run(b, clock, keys, [3 * MS] * 4, [0.5 * MS] * 4)
    assert given == pytest.approx([1.5 * MS] * 4)
    assert b.pool_s == pytest.approx(8 * MS)
    assert b.overhead_s == pytest.approx(dict.fromkeys(keys, 0.5 * MS))


def test_in_the_first_wake_up_the_twins_after_the_first_are_reserved_its_overhead():
    # no overhead known at first: the first twin gets 8 / 4 = 2 ms; its 0.5 ms overhead
    # then stands for the others': (8 - 2.5 - 3 x 0.5) / 3 = 4/3 ms each. Without the
    # reservation the others would get (8 - 2.5) / 3 = 1.83, then 1.58, then 1.08 ms:
    # each one's overhead paid by the twins after it.
    clock = _Clock()
    b = SharedBudget(clock=clock)
    given = _run(b, clock, ["a", "b", "c", "d"], [3 * MS] * 4, [0.5 * MS] * 4)
    assert given == pytest.approx([2 * MS, 4 / 3 * MS, 4 / 3 * MS, 4 / 3 * MS])


def test_a_twin_that_needs_less_leaves_its_time_to_the_twins_after_it():
    # pool 8 ms, overheads 0.2 ms each (known); "a" needs 0.3 ms of model: "b" and "c"
    # share 8 - 0.5 - 2 x 0.2 = 7.1 ms, 3.55 ms each, which covers their 3 ms needs
    clock = _Clock()
    b = SharedBudget(clock=clock)
    keys, need, over = ["a", "b", "c"], [0.3 * MS, 3 * MS, 3 * MS], [0.2 * MS] * 3
    _run(b, clock, keys, need, over)
    given = _run(b, clock, keys, need, over)
    assert given[0] == pytest.approx((8 - 0.6) / 3 * MS)
    assert given[1] == pytest.approx((8 - 0.5 - 0.4) / 2 * MS)
    assert given[2] == pytest.approx(8 * MS - 0.5 * MS - 3.2 * MS - 0.2 * MS)
    assert min(given[1:]) > 3 * MS  # nothing of their model time is skipped


def test_an_exhausted_pool_still_gives_each_twin_a_tenth_of_its_equal_share():
    clock = _Clock()
    b = SharedBudget(clock=clock)
    b.start(["a", "b"], [0.4, 0.4], 0.01)
    clock.t += 0.02  # the first twin's tick took 20 ms (a preempted thread)
    assert b.next(1) == pytest.approx(0.1 * 8 * MS / 2)


def test_an_overhead_spike_raises_the_reservation_slowly_and_it_falls_back_quickly():
    clock = _Clock()
    b = SharedBudget(clock=clock)
    over = [0.2 * MS]
    for o in (0.2, 5.0, 0.2):  # once a window: 5 ms besides the model
        b.start(["a"], [0.8], 0.01)
        b.next(0)
        clock.t += o * MS
        b.done(0, model_s=0.0)
        over.append(b.overhead_s["a"])
    # 0.2; then 0.95 x 0.2 + 0.05 x 5 = 0.44; then 0.7 x 0.44 + 0.3 x 0.2 = 0.368 ms
    assert over[1:] == pytest.approx([0.2 * MS, 0.44 * MS, 0.368 * MS])


def test_a_new_twin_is_reserved_the_mean_overhead_of_the_others_and_a_late_wake_up_more():
    clock = _Clock()
    b = SharedBudget(clock=clock)
    _run(b, clock, ["a", "b"], [1 * MS, 1 * MS], [0.2 * MS, 0.6 * MS])
    first = (int(100.0 / 0.01 + 1e-9) + 1) * 0.01  # its wake-up
    clock.t = first + 0.04  # the next one 30 ms late: 0.8 x 40 ms, not 8 ms
    pool = b.start(["a", "b", "c"], [0.8 / 3] * 3, 0.01)
    assert pool == pytest.approx(0.8 * 0.04)
    # reserved: 0.2 + 0.6 + 0.4 (c, the mean) ms
    assert b.next(0) == pytest.approx((pool - 1.2 * MS) / 3)

"""The compute budget of a live tick: how long the model may compute before it skips.

A twin alone (:func:`tick_budget`): ``max_compute_fraction`` x ``share`` of the wall time
since its previous tick (at least one output period, at most 0.5 s, or one period when
that is longer). The runner skips model time when its measured cost times the interval
to simulate exceeds it (:meth:`planetary_twin.twin.runner.TwinRunner.advance_to`).

Twins ticked one after another in one wake-up (:class:`SharedBudget`, the fleet host's
shared tick): they pool their budgets. At the wake-up the pool is the sum of the twins'
entitlements (each ``max_compute_fraction / n`` of the thread, ``n`` the twins of the
process) times the wall time since the group's previous wake-up (at least one
period, at most :data:`MAX_SHARED_WINDOW_PERIODS`):
with the defaults, the model may compute for 0.8 of the process's wall time, as a twin
alone for 0.8 of its own. Each twin in turn gets what is left of the pool (the model
time of the twins before it in this wake-up taken off) divided by the twins still to
tick, it included, and at least its equal share (the pool over the twins of the
wake-up: what it had with a timer of its own). A twin that needs less than its part
leaves the rest to the twins after it; one that needs more takes only its part, and
one that overruns it (a tick's model is not cut off inside one slice) takes nothing
from the equal shares of the twins after it; model time is skipped only when no twin
left any time over, i.e. when the process as a whole cannot keep up. As for a twin
alone, the budget bounds the model (the stepper and its step listeners: the runner's
``compute_s``); the rest of each tick (taking the inputs, encoding, publishing,
recording) comes on top, and is not taken off the pool (counting it there, the twins
after each one paid for its overhead: the last of 8 skipped up to five times what the
first did on a loaded machine). The rule is ROS-free: ``clock`` is injectable and the
tests drive it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

#: Longest wall time a tick's budget counts since the previous tick [s] (a twin that
#: was starved for seconds does not get seconds at once).
MAX_WINDOW_S = 0.5
#: Longest wall time a shared wake-up's pool counts since the previous one, in output
#: periods [-]. Without a bound tighter than 0.5 s, a process that cannot keep up ran
#: away: each wake-up that overran (the model dearer than its measured cost, and the
#: rest of the ticks on top) brought the next a larger pool and took longer still, and
#: 16 twins published mesh_forces at 3.5 Hz; bounded, the ticks keep coming and what
#: the process cannot simulate is skipped, as it would be anyway.
MAX_SHARED_WINDOW_PERIODS = 2.0


def budget_window(since_s: float | None, period_s: float) -> float:
    """The wall time a budget is a fraction of [s]: ``since_s`` bounded to
    [period, max(period, 0.5 s)]; one period for the first tick (``since_s`` None)."""
    if since_s is None:
        return period_s
    return min(max(since_s, period_s), max(period_s, MAX_WINDOW_S))


def tick_budget(fraction: float, share: float, since_s: float | None, period_s: float) -> float:
    """A twin's budget for one tick [s]: ``fraction x share x budget_window(since_s)``.

    Parameters
    ----------
    fraction : float
        ``max_compute_fraction`` [-].
    share : float
        The twin's share of its thread [-] (1 alone, 1/n for n twins on one thread that
        keep their own timers).
    since_s : float or None
        Wall time since the twin's previous tick [s]; None for the first.
    period_s : float
        Output period [s].
    """
    return fraction * share * budget_window(since_s, period_s)


class SharedBudget:
    """The pooled budget of the twins ticked together in one wake-up.

    Parameters
    ----------
    clock : callable, optional
        Monotonic wall clock [s] (default ``time.perf_counter``).

    Examples
    --------
    Three twins, each entitled to 0.8 / 3 of the thread, a 10 ms period: the pool is
    8 ms and the first twin gets 8 / 3 ms. If its model computes for 1 ms, the second
    gets (8 - 1) / 2 ms; if the second then overruns to 5 ms, the third still gets its
    equal share, 8 / 3 ms.

    >>> b = SharedBudget(clock=lambda: 0.0)
    >>> round(b.start([0.8 / 3] * 3, 0.01) * 1e3, 6)
    8.0
    >>> round(b.next(3) * 1e3, 6)
    2.666667
    >>> b.done(0.001)
    >>> round(b.next(2) * 1e3, 6)
    3.5
    >>> b.done(0.005)
    >>> round(b.next(1) * 1e3, 6)
    2.666667
    """

    #: The least budget of a twin, as a part of its equal share of the pool [-]: 1, so
    #: that a twin never gets less than with a timer of its own (``max_compute_fraction
    #: / n``). With less (a tenth was tried), the twins late in the order paid for the
    #: overruns of those before them (a tick's model is not cut off inside one slice,
    #: and the cost estimate lags the real cost on a loaded machine): on a loaded machine
    #: the last four of 8 skipped 10-11.6 s of 11, against 4.5-5.7 s for the first four.
    FLOOR = 1.0

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self._clock = clock
        self._last_start: float | None = None
        self._n = 1
        #: The pool of the current wake-up [s], and the model time spent from it [s].
        self.pool_s = 0.0
        self.spent_s = 0.0

    def start(self, entitlements: Sequence[float], period_s: float) -> float:
        """Open a wake-up; return its pool [s].

        Parameters
        ----------
        entitlements : sequence of float
            Each twin's share of the thread its model may compute for,
            ``max_compute_fraction / n`` (``n``: the twins of the process) [-].
        period_s : float
            The group's output period [s].
        """
        now = self._clock()
        since = None if self._last_start is None else now - self._last_start
        self._last_start = now
        self._n = max(len(entitlements), 1)
        window = min(budget_window(since, period_s), MAX_SHARED_WINDOW_PERIODS * period_s)
        self.pool_s = sum(entitlements) * window
        self.spent_s = 0.0
        return self.pool_s

    def next(self, left: int) -> float:
        """The budget of the next twin [s], ``left`` twins still to tick (it included):
        what is left of the pool over ``left``, at least its equal share of the pool
        (:data:`FLOOR` x the pool over the twins of the wake-up)."""
        share = (self.pool_s - self.spent_s) / max(left, 1)
        return max(share, self.FLOOR * self.pool_s / self._n)

    def done(self, model_s: float) -> None:
        """A twin has ticked, its model computing for ``model_s`` [s] of wall time."""
        self.spent_s += max(model_s, 0.0)

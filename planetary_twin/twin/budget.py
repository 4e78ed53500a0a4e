"""The compute budget of a live tick: how long the model may compute before it skips.

A twin alone (:func:`tick_budget`): ``max_compute_fraction`` x ``share`` of the wall time
since its previous tick (at least one output period, at most 0.5 s, or one period when
that is longer). The runner skips model time when its measured cost times the interval
to simulate exceeds it (:meth:`planetary_twin.twin.runner.TwinRunner.advance_to`).

Twins ticked one after another in one wake-up (:class:`SharedBudget`, the fleet host's
shared tick): they pool their budgets. At the wake-up the pool is the sum of the twins'
entitlements (each ``max_compute_fraction / n`` of the thread, ``n`` the twins of the
process) times the wall time since the group's previous wake-up (bounded as above).
Everything the thread does in the wake-up is paid from the pool, since it is the
thread's time that is shared: the model and its step listeners (what the budget
bounds) and the rest of each tick (taking the inputs, window outputs, encoding,
publishing, recording: each twin's *overhead*, measured at every tick, a moving
average slow to rise). Each twin in turn gets for its model what is left of the pool, less the
overheads of the twins still to tick (it included), divided by their number. A twin
that needs less than its part leaves the rest to the twins after it; one that needs
more takes only its part; model time is skipped only when the pool runs out, i.e. when
the process as a whole cannot keep up, and then every twin of the wake-up skips alike
whatever its place in the order (each still simulates a tenth of its equal share, so
that none stops) (without the overheads reserved, each twin's overhead
came out of the budgets of the twins after it: the last of 8 skipped three times what
the first did). The rule is ROS-free: ``clock`` is injectable and the tests drive it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence

#: Longest wall time a tick's budget counts since the previous tick [s] (a twin that
#: was starved for seconds does not get seconds at once).
MAX_WINDOW_S = 0.5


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
    Three twins, each entitled to 0.8 / 3 of the thread, a 10 ms period, no overhead
    measured yet: the pool is 8 ms and the first twin's model gets 8 / 3 ms. If its tick
    takes 1 ms, of which 0.2 ms besides the model, the second gets (8 - 1 - 2 x 0.2) / 2
    ms (the second's and third's overheads estimated as the first's).

    >>> t = [0.0]
    >>> b = SharedBudget(clock=lambda: t[0])
    >>> round(b.start(["a", "b", "c"], [0.8 / 3] * 3, 0.01) * 1e3, 6)
    8.0
    >>> round(b.next(0) * 1e3, 6)
    2.666667
    >>> t[0] += 0.001
    >>> b.done(0, model_s=0.0008)
    >>> round(b.next(1) * 1e3, 6)
    3.3
    """

    #: Weights of the newest measurement in the overheads' moving average [-]: slow to
    #: rise (the once-a-window outputs, a preempted thread: spikes that would reserve
    #: the pool away from the twins' models), quick to fall.
    RISE_WEIGHT = 0.05
    FALL_WEIGHT = 0.3
    #: The least model budget of a twin, as a part of its equal share of the pool [-]:
    #: even when the pool has run out, each twin simulates a little of its interval, so
    #: that its time line goes on and its measured cost stays current (with no budget
    #: at all the runner simulates nothing and never measures its cost again).
    FLOOR = 0.1

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self._clock = clock
        self._last_start: float | None = None
        self._started = 0.0
        self._turn_started = 0.0
        self._keys: list = []
        #: The overhead of each twin per tick [s] (moving average), by key.
        self.overhead_s: dict = {}
        #: The pool of the current wake-up [s].
        self.pool_s = 0.0

    def start(self, keys: Sequence, entitlements: Iterable[float], period_s: float) -> float:
        """Open a wake-up; return its pool [s].

        Parameters
        ----------
        keys : sequence
            The twins in tick order (any hashable: their overheads are kept by key).
        entitlements : iterable of float
            Each twin's share of the thread it may compute for, ``max_compute_fraction /
            n`` (``n``: the twins of the process) [-].
        period_s : float
            The group's output period [s].
        """
        now = self._clock()
        since = None if self._last_start is None else now - self._last_start
        self._last_start = self._started = now
        self._keys = list(keys)
        self.pool_s = sum(entitlements) * budget_window(since, period_s)
        return self.pool_s

    def _overhead(self, key) -> float:
        if key in self.overhead_s:
            return self.overhead_s[key]
        known = self.overhead_s.values()
        return sum(known) / len(known) if known else 0.0  # a new twin: as the others

    def next(self, index: int) -> float:
        """The model budget of the twin at ``index`` of the wake-up's order [s]: what is
        left of the pool, less the overheads of the twins still to tick (it included),
        over their number; at least :data:`FLOOR` of the pool over the twins of the
        wake-up. Call it just before that twin's tick."""
        now = self._turn_started = self._clock()
        left = self._keys[index:]
        reserved = sum(self._overhead(k) for k in left)
        share = (self.pool_s - (now - self._started) - reserved) / max(len(left), 1)
        return max(share, self.FLOOR * self.pool_s / max(len(self._keys), 1))

    def done(self, index: int, model_s: float) -> None:
        """The twin at ``index`` has ticked, its model computing for ``model_s`` [s]:
        the rest of its tick's wall time is its overhead."""
        key = self._keys[index]
        overhead = max(self._clock() - self._turn_started - model_s, 0.0)
        old = self.overhead_s.get(key)
        if old is None:
            self.overhead_s[key] = overhead
            return
        w = self.RISE_WEIGHT if overhead > old else self.FALL_WEIGHT
        self.overhead_s[key] = (1 - w) * old + w * overhead

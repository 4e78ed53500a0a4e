"""One wake-up for all the twins of a fleet process: the shared output tick.

With a timer per twin, the n twins of a process wake its thread n times per output
period at unrelated phases, and on this kind of machine each wake-up after a sleep pays
for cold caches (the same pipeline tick: 134-236 us back to back, 772-939 us when the
ticks are 10 ms apart; README, "Why a periodic node costs more here than its work").
:class:`SharedTick` gives the wall-clock twins of a process one timer per output period
(in a fleet of default twins: one timer), created on the first twin of the group, whose
callback ticks every twin of the group with the one clock reading taken at the
wake-up, in the order of the namespaces turned by one at each wake-up (the pool below
favours the twins ticked last; turning the order shares that out). Each twin's tick is its own
(:meth:`planetary_twin.ros.node.TwinNode.tick`): the same inputs taken, the same
messages, stamps, recording and diagnostics as with its own timer; a tick that raises
takes that twin out alone (its ``on_error``), the others of the wake-up go on.

The twins of a wake-up share its compute budget
(:class:`planetary_twin.twin.budget.SharedBudget`): a pool of the sum of their
entitlements (``max_compute_fraction / n`` each, n the twins of the process) times the
wall time since the group's last wake-up; each twin's model gets what is left of it
over the twins still to tick, and at least its equal share, so that a twin that needs
less leaves its time to the others and model time is skipped only when the process as
a whole cannot keep up.

Twins on sim time keep their own timers (on their /clock, which each twin's node
follows by itself; their first /clock runs their first tick at once) and their share
``1 / n`` of the thread, as before; so does a twin alone in ``ros2 run planetary_twin
node``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from planetary_twin.twin.budget import SharedBudget


@dataclass
class _Group:
    """The twins of one output period and their timer (on ``owner``, the first twin)."""

    period_s: float
    twins: list
    owner: Any = None
    timer: Any = None
    budget: SharedBudget = field(default_factory=SharedBudget)


class SharedTick:
    """The shared output tick of the wall-clock twins of one process.

    Parameters
    ----------
    skip : callable, optional
        ``skip(twin)`` True for a twin not to tick any more (taken out, waiting for the
        host to remove it).
    """

    def __init__(self, skip: Callable[[Any], bool] | None = None) -> None:
        self._skip = skip or (lambda _twin: False)
        self._groups: list[_Group] = []
        #: Each twin's share of the process's thread, 1 / n for its n twins.
        self._share = 1.0
        #: Wake-ups of the shared timers so far (all groups).
        self.wakeups = 0

    @property
    def groups(self) -> list[tuple[float, list]]:
        """Each group's output period [s] and twins in tick order (for callers, tests)."""
        return [(g.period_s, list(g.twins)) for g in self._groups]

    def arrange(self, twins: Sequence) -> None:
        """(Re)build the groups from ``twins`` (in tick order).

        Parameters
        ----------
        twins : sequence of TwinNode
            The running twins of the process. Those on the wall clock are grouped by
            output period and handed over to the shared timers; those on sim time keep
            their own timers.

        Call it again when the twins change (one taken out) or a twin's output rate
        changes (its ``on_period_change``); outside a timer callback of the groups.
        """
        self.close()
        self._share = 1.0 / max(len(twins), 1)
        by_period: dict[float, _Group] = {}
        for twin in twins:
            if twin.uses_sim_time:
                twin.compute_share = self._share
                continue
            twin.hand_over_tick()
            period = twin.output_period_s
            group = by_period.setdefault(period, _Group(period, []))
            group.twins.append(twin)
        for group in by_period.values():
            owner = group.owner = group.twins[0]
            group.timer = owner.create_timer(group.period_s, lambda g=group: self._tick(g))
            self._groups.append(group)

    def _tick(self, group: _Group) -> None:
        """The group's timer: every twin of the group, in order, in one wake-up."""
        self.wakeups += 1
        twins = [t for t in group.twins if not self._skip(t)]
        if not twins:
            return
        now_ns = group.owner.get_clock().now().nanoseconds
        budget = group.budget
        budget.start([t.compute_fraction * self._share for t in twins], group.period_s)
        # the first twin of a wake-up turns: what a twin leaves of the pool goes to the
        # twins after it, so a fixed order would favour the last ones every time
        first = self.wakeups % len(twins)
        twins = twins[first:] + twins[:first]
        left = len(twins)
        for twin in twins:
            if not self._skip(twin):  # (one taken out during this wake-up: not ticked)
                counters = twin.runner.counters
                model_before = counters.compute_s
                twin.tick(now_ns, budget.next(left))
                budget.done(counters.compute_s - model_before)
            left -= 1

    def close(self) -> None:
        """Destroy the shared timers (the twins' nodes stay)."""
        for group in self._groups:
            try:
                group.owner.destroy_timer(group.timer)
            except Exception:  # the owner's node is being destroyed: its timers with it
                pass
        self._groups = []

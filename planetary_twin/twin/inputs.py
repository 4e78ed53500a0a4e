"""Validation, staleness and counting of the twin's scalar inputs (no rclpy here).

The node and the offline replay both pass every received speed or torque sample
through an :class:`InputMonitor` before it reaches the twin. A sample is refused when
it is not finite, negative, above the configured maximum, or older than the last
accepted sample of the same input. Refusals are counted per kind; the first refusal
of each kind is flagged so that the caller can log it once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

#: Margins of the node's input limits over the rated duty (speed, torque).
LIMIT_MARGINS = (1.5, 2.0)


def input_limits(rated_speed: float, rated_torque: float) -> tuple[float, float]:
    """Largest accepted input speed [rad/s] and torque [N m] for a rated duty.

    1.5 times the rated speed (over-speed trips of wind turbines sit near 1.2 to 1.3
    times rated) and twice the rated torque (transient peaks of the drive train).
    """
    return LIMIT_MARGINS[0] * rated_speed, LIMIT_MARGINS[1] * rated_torque


#: Input limits of a gearbox without a rated duty: speed [rad/s], torque [N·m] (the
#: defaults of the node's ``max_speed_rad_s`` and ``max_torque_nm``).
DEFAULT_LIMITS = (3000.0, 5000.0)


def config_limits(cfg, default: tuple[float, float] = DEFAULT_LIMITS) -> tuple[float, float]:
    """Input limits of a config: :func:`input_limits` of its rated duty, else ``default``
    (:data:`DEFAULT_LIMITS`, the node's own)."""
    if getattr(cfg, "rated_speed", None) is None or getattr(cfg, "rated_torque", None) is None:
        return default
    return input_limits(cfg.rated_speed, cfg.rated_torque)


#: Kinds of refused samples, in the order they are checked.
REFUSAL_KINDS = ("non_finite", "negative", "too_large", "out_of_order")


@dataclass(frozen=True)
class Verdict:
    """Outcome of checking one sample.

    Attributes
    ----------
    accepted : bool
        True when the sample may be passed on to the twin.
    kind : str or None
        One of :data:`REFUSAL_KINDS` when refused, else None.
    first_of_kind : bool
        True for the first refusal of this kind since the monitor was created
        (the caller logs it; later ones are only counted).
    reason : str
        Human-readable explanation ("" when accepted).
    """

    accepted: bool
    kind: str | None = None
    first_of_kind: bool = False
    reason: str = ""


#: The verdict of every accepted sample (one object: it is read, never changed).
ACCEPTED = Verdict(True)


@dataclass
class InputMonitor:
    """Check, count and time one scalar input.

    Parameters
    ----------
    name : str
        Name used in messages, e.g. ``"input_speed"``.
    unit : str
        Unit used in messages, e.g. ``"rad/s"``.
    max_value : float
        Largest accepted value (inclusive), in the input's SI unit.
    staleness_timeout_s : float
        An input whose last accepted sample is older than this is stale.
    """

    name: str
    unit: str
    max_value: float
    staleness_timeout_s: float
    accepted: int = 0
    refused: dict = field(default_factory=lambda: {k: 0 for k in REFUSAL_KINDS})
    last_value: float | None = None
    last_time_ns: int | None = None
    _logged: set = field(default_factory=set)

    def check(self, value: float, t_ns: int) -> Verdict:
        """Check one sample received at time ``t_ns`` and update the counters.

        Parameters
        ----------
        value : float
            The received value.
        t_ns : int
            Receive time [ns] on the clock that drives the twin.

        Returns
        -------
        Verdict
            Whether the sample is accepted and, if not, why.
        """
        if (
            value.__class__ is float  # the common case, checked without _classify's strings
            and 0.0 <= value <= self.max_value  # False for NaN
            and value != math.inf
            and (self.last_time_ns is None or t_ns >= self.last_time_ns)
        ):
            kind = None
        else:
            kind, reason = self._classify(value, t_ns)
        if kind is None:
            self.accepted += 1
            self.last_value = float(value)
            self.last_time_ns = int(t_ns)
            return ACCEPTED
        self.refused[kind] += 1
        first = kind not in self._logged
        self._logged.add(kind)
        return Verdict(False, kind, first, reason)

    def _classify(self, value: float, t_ns: int) -> tuple[str | None, str]:
        try:
            value = float(value)
        except (TypeError, ValueError):
            return "non_finite", f"{self.name}: {value!r} is not a number"
        if not math.isfinite(value):
            return "non_finite", f"{self.name}: {value} is not finite"
        if value < 0.0:
            return "negative", f"{self.name}: {value:g} {self.unit} is negative"
        if value > self.max_value:
            return "too_large", (
                f"{self.name}: {value:g} {self.unit} exceeds the maximum "
                f"{self.max_value:g} {self.unit}"
            )
        if self.last_time_ns is not None and t_ns < self.last_time_ns:
            return "out_of_order", (
                f"{self.name}: sample at {t_ns} ns is older than the "
                f"last accepted one at {self.last_time_ns} ns"
            )
        return None, ""

    def age_s(self, now_ns: int) -> float | None:
        """Return the age [s] of the last accepted sample, or None if there was none."""
        if self.last_time_ns is None:
            return None
        return (now_ns - self.last_time_ns) * 1e-9

    def is_stale(self, now_ns: int) -> bool:
        """Return True if no sample was accepted yet or the last one is too old."""
        last = self.last_time_ns  # age_s, inline: this runs twice at every tick
        return last is None or (now_ns - last) * 1e-9 > self.staleness_timeout_s

    def total_refused(self) -> int:
        """Return the number of refused samples of all kinds."""
        return sum(self.refused.values())

    def restart(self) -> None:
        """Forget the last sample (after a time jump); counters are kept."""
        self.last_value = None
        self.last_time_ns = None

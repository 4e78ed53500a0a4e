"""Inputs at time t -> advance the twin -> outputs at output ticks (no rclpy here).

:class:`TwinRunner` is the one piece of logic shared by the ROS node (live or with
sim time) and by the offline replay, so that both drive the twin the same way:

* validated input samples are pushed with their time stamp (receive time on the
  clock that drives the twin) and held in a bounded queue;
* :meth:`TwinRunner.advance_to` advances the stepper to a time ``t``, applying each
  queued sample at its own time (zero-order hold between samples), and returns the
  instantaneous state at ``t`` plus, when a statistics window has closed, the window
  statistics;
* every listener of :attr:`TwinRunner.step_listeners` (the one per-step feed: the
  fatigue life, the vibration sensor) is given the recorded steps of each advance, as a
  :class:`StepRows`, before anything else reads them;
* with a compute budget (live use) an interval that would take longer than the budget
  to simulate is shortened: the runner skips ahead, simulates only the most recent
  part, applies the skipped samples without simulating them and counts the skipped
  model time as lag. Without a budget (offline replay) everything is simulated and the
  result is deterministic.

All times are integer nanoseconds on the driving clock; the model itself works in
seconds.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from planetary_twin.bag.reader import SPEED, TORQUE  # the input channels' one home

_CHANNELS = (SPEED, TORQUE)
#: The stepper is advanced in slices of at most this many time steps, so that the
#: budget and a pending shutdown are checked every few milliseconds of computation
#: whatever the speed (Stepper.time_step shrinks as the speed grows).
SLICE_STEPS = 2000
#: Wall time one slice should take [s]: when the steps get dearer (a diverging model
#: iterates more per step), the next slice has fewer steps, down to one.
SLICE_TARGET_S = 0.02
#: Longest model time simulated on one held input [s]: when the next sample (or the
#: tick) is further away, the twin skips ahead to this much before it (a gap in a bag,
#: a driving clock that jumps; the inputs are STALE long before and no damage accrues).
#: Ten seconds is what the pipeline's catch-up of 1000 ticks at 100 Hz publishes.
MAX_HELD_S = 10.0
#: Rows the stepper records between two drains while step listeners are attached: 10 ms
#: at 18 000 rpm is about 3 300 steps; a longer advance is cut into pieces of this size
#: (cutting an interval into calls does not change the stepper's result).
RECORD_CAPACITY = 16384


class StepRows(NamedTuple):
    """The recorded steps of one piece of an advance, as each step listener gets them.

    A named tuple (read-only, made at every advance: cheaper than a frozen dataclass).

    Attributes
    ----------
    rows : numpy.ndarray
        ``Stepper.record_rows()``: one row per step, ``[t, x (ndof), force (2N),
        contact_length (2N)]`` (``dynamics.kernels.REC_*``), model time ``t`` [s]. A view
        into the stepper's buffer, valid only during the call: copy what you keep.
    sun_speed, torque : float
        The (constant) sun speed [rad/s] and sun torque [N·m] of these steps.
    t_start : float
        Model time before the first of these steps [s] (its interval starts there).
    origin_ns : int
        Time on the driving clock of model time 0 [ns]: a row at model time ``t`` lies
        at ``origin_ns + t * 1e9`` on the driving clock.
    epoch : int
        Counts the breaks in the model's time line (start, restart, failure, skip
        ahead): rows of different epochs do not continue each other.
    """

    rows: np.ndarray
    sun_speed: float
    torque: float
    t_start: float
    origin_ns: int
    epoch: int


@dataclass
class WindowOutput:
    """Statistics of one closed window.

    Attributes
    ----------
    start_ns, end_ns : int
        Window limits on the driving clock [ns].
    stats : object
        The stepper's window statistics (``Stepper.window_stats``): max_force,
        max_dlr, planet_share, kgamma, contact_loss, ...
    model_s, compute_s : float
        Model time simulated and wall time spent simulating in the window [s].
    lag_s : float
        Model time skipped in the window because the model could not keep up [s].
    """

    start_ns: int
    end_ns: int
    stats: Any
    model_s: float
    compute_s: float
    lag_s: float

    @property
    def rtf(self) -> float:
        """Model seconds simulated per second of computation (inf if no cost)."""
        return self.model_s / self.compute_s if self.compute_s > 0 else math.inf


@dataclass
class TickOutput:
    """What the twin has to say at one output tick.

    Attributes
    ----------
    stamp_ns : int
        Model time of the values, on the driving clock [ns].
    snapshot : object or None
        Instantaneous state (``Stepper.snapshot``); None after a failure.
    window : WindowOutput or None
        Set when a statistics window closed at this tick.
    failure : str
        Non-empty when the stepper failed (non-finite state) and was reset at this tick.
    """

    stamp_ns: int
    snapshot: Any
    window: WindowOutput | None = None
    failure: str = ""


@dataclass
class RunnerCounters:
    """Work and trouble counters of a :class:`TwinRunner` since it was created."""

    model_s: float = 0.0
    compute_s: float = 0.0
    lag_s: float = 0.0
    skips: int = 0
    #: Of ``skips``: silences longer than MAX_HELD_S skipped (not the wall clock).
    held_skips: int = 0
    failures: int = 0
    restarts: int = 0
    late_samples: int = 0
    collapsed_samples: int = 0
    ticks: int = 0
    windows: int = 0
    #: Intervals cut short inside a tick (budget spent or shutdown pending).
    interrupted: int = 0
    #: Calls of a step listener that raised (the twin goes on; see step_listener_error).
    step_listener_failures: int = 0


def build_twin(config_file: str = "", geometry: str = "varying", **stepper_options):
    """Load a gearbox config and build its model and stepper.

    Parameters
    ----------
    config_file : str or path
        Gearbox YAML; empty = ``planetary_twin.model.config.default_config_path()``.
    geometry : {"varying", "constant"}
        Mesh geometry hypothesis of the stepper.
    **stepper_options
        Passed on to ``Stepper`` (e.g. ``steps_per_mesh_period``).

    Returns
    -------
    model, stepper
        The lumped model and a stepper at its static state.

    Raises
    ------
    planetary_twin.model.config.ConfigError
        When the config file is invalid (the message names the key).
    """
    from planetary_twin.dynamics.stepper import Stepper
    from planetary_twin.model.config import default_config_path, load_config
    from planetary_twin.model.lumped import build_model

    cfg = load_config(config_file or default_config_path())
    model = build_model(cfg)
    return model, Stepper(model, geometry=geometry, **stepper_options)


class TwinRunner:
    """Drive a twin stepper from timed input samples.

    Parameters
    ----------
    stepper : planetary_twin.dynamics.stepper.Stepper
        The twin; only ``advance``, ``reset``, ``snapshot``, ``window_stats`` and
        ``status`` / ``message`` are used.
    window_s : float
        Length of the statistics windows [s].
    max_queue : int
        Largest number of queued samples; beyond it the oldest sample is applied
        at once without simulating up to its time (counted as collapsed).
    clock : callable
        Wall clock used to measure the cost of the model (default time.perf_counter).
    """

    def __init__(
        self, stepper: Any, window_s: float = 1.0, max_queue: int = 10000, clock=time.perf_counter
    ) -> None:
        if not window_s > 0:
            raise ValueError(f"window_s must be > 0, got {window_s}")
        self.stepper = stepper
        self.window_ns = int(round(window_s * 1e9))
        self.max_queue = int(max_queue)
        self._clock = clock
        #: Called between slices; True abandons the rest of the tick (e.g. shutdown).
        self.should_stop: Any = None
        self._deadline: float | None = None
        self._progressed = False
        self._slice_steps = float(SLICE_STEPS)
        self.counters = RunnerCounters()
        #: Called with every piece of every advance (:class:`StepRows`), in order: the one
        #: per-step feed (the stepper records each step while the list is not empty; a
        #: second reader of ``Stepper.record_rows`` would steal the rows).
        self.step_listeners: list[Callable[[StepRows], None]] = []
        self._recording = False
        #: The last exception a step listener raised ("" if none): a failing listener
        #: loses those rows, the twin goes on (counted in ``step_listener_failures``).
        self.step_listener_error = ""
        #: See :attr:`StepRows.epoch` and :attr:`StepRows.origin_ns`.
        self.epoch = 0
        self.origin_ns: int | None = None
        self._queue: deque = deque()
        self._cost = 0.0  # wall seconds per model second (moving average)
        self._max_held_ns = int(MAX_HELD_S * 1e9)
        self.restart()
        self.counters.restarts = 0

    # -- state -------------------------------------------------------------------------
    @property
    def started(self) -> bool:
        """True once both inputs are known and the twin advances."""
        return self._t_ns is not None

    @property
    def t_ns(self) -> int | None:
        """Time the twin has been advanced to [ns], or None before the start."""
        return self._t_ns

    @property
    def current_inputs(self) -> dict:
        """The inputs held now: ``{"speed": rad/s or None, "torque": N·m or None}``."""
        return dict(self._value)

    def set_window(self, window_s: float) -> None:
        """Change the statistics window length; takes effect from the next window."""
        if not window_s > 0:
            raise ValueError(f"window_s must be > 0, got {window_s}")
        self.window_ns = int(round(window_s * 1e9))

    def restart(self) -> None:
        """Forget inputs and state and reset the stepper (e.g. after a time jump back)."""
        self.stepper.reset()
        self._queue.clear()
        self._value = {SPEED: None, TORQUE: None}
        self._t_ns: int | None = None
        self._last_push_ns: int | None = None
        self._start_window(None)
        self.counters.restarts += 1
        self._new_epoch(None)

    def _new_epoch(self, origin_ns: int | None) -> None:
        """A break in the model's time line: model time 0 now lies at ``origin_ns``."""
        self.epoch += 1
        self.origin_ns = origin_ns

    def _start_window(self, t_ns: int | None) -> None:
        self._win_start_ns: int | None = t_ns
        self._win_model_s = 0.0
        self._win_compute_s = 0.0
        self._win_lag_s = 0.0
        if t_ns is not None:
            self.stepper.window_stats(reset=True)

    # -- inputs ------------------------------------------------------------------------
    def push(self, channel: str, t_ns: int, value: float) -> None:
        """Queue one validated sample.

        Parameters
        ----------
        channel : {"speed", "torque"}
            Which input: sun speed [rad/s] or input torque [N·m].
        t_ns : int
            Time of the sample on the driving clock [ns].
        value : float
            The value, already validated (finite, in range).
        """
        if channel not in _CHANNELS:
            raise ValueError(f"unknown channel {channel!r}")
        t_ns = int(t_ns)
        if self._t_ns is not None and t_ns < self._t_ns:
            self.counters.late_samples += 1
            t_ns = self._t_ns
        if self._last_push_ns is not None and t_ns < self._last_push_ns:
            t_ns = self._last_push_ns  # keep the queue in time order
        self._last_push_ns = t_ns
        if len(self._queue) >= self.max_queue:
            _, old_channel, old_value = self._queue.popleft()
            self._value[old_channel] = old_value
            self.counters.collapsed_samples += 1
        self._queue.append((t_ns, channel, float(value)))

    # -- stepping ----------------------------------------------------------------------
    def advance_to(self, t_ns: int, budget_s: float | None = None) -> TickOutput | None:
        """Advance the twin to ``t_ns`` and return its outputs there.

        Parameters
        ----------
        t_ns : int
            Target time on the driving clock [ns].
        budget_s : float, optional
            Largest wall time to spend [s]. When simulating the whole interval would
            take longer (estimated from the measured cost of the model), the runner
            skips ahead and counts the skipped model time as lag. None: simulate all.

        Returns
        -------
        TickOutput or None
            None while the twin waits for its first speed and torque, or when
            ``t_ns`` is not later than the time already reached.
        """
        t_ns = int(t_ns)
        if self._t_ns is None:
            self._consume_until_start(t_ns)
            if self._t_ns is None:
                return None
        if t_ns <= self._t_ns:
            return None
        self._deadline = None if budget_s is None else self._clock() + budget_s
        self._progressed = False
        if budget_s is not None:
            self._skip_if_needed(t_ns, budget_s)
        queue, held_ns = self._queue, self._max_held_ns
        while queue and queue[0][0] <= t_ns:
            s_ns, channel, value = queue.popleft()
            if s_ns - self._t_ns > held_ns:
                self._skip_long_hold(s_ns)
            if s_ns > self._t_ns and not self._simulate(s_ns):
                return self._fail(t_ns)
            self._value[channel] = value
        if t_ns - self._t_ns > held_ns:
            self._skip_long_hold(t_ns)
        if t_ns > self._t_ns and not self._simulate(t_ns):
            return self._fail(t_ns)
        snap = self.stepper.snapshot()
        if not _finite(snap.force, snap.deflection, snap.deflection_rate):
            return self._fail(t_ns, "non-finite snapshot")
        self.counters.ticks += 1
        start = self._win_start_ns  # a window closes when it is due
        window = (
            None if start is None or t_ns - start < self.window_ns else self._close_window(t_ns)
        )
        return TickOutput(t_ns, snap, window)

    def _consume_until_start(self, t_ns: int) -> None:
        while self._queue and self._queue[0][0] <= t_ns:
            s_ns, channel, value = self._queue.popleft()
            self._value[channel] = value
            if all(v is not None for v in self._value.values()):
                self._t_ns = s_ns
                self._new_epoch(s_ns - round(float(getattr(self.stepper, "t", 0.0)) * 1e9))
                self._start_window(s_ns)
                return

    @property
    def _now_ns(self) -> int:
        """The time reached [ns], once started (every caller runs after the start)."""
        if self._t_ns is None:
            raise RuntimeError("the twin has not started")
        return self._t_ns

    def _skip_if_needed(self, t_ns: int, budget_s: float) -> None:
        interval_s = (t_ns - self._now_ns) * 1e-9
        if self._cost <= 0.0 or interval_s * self._cost <= budget_s:
            return
        keep_ns = max(int(budget_s / self._cost * 1e9), 0)
        skip_to = t_ns - keep_ns
        while self._queue and self._queue[0][0] <= skip_to:
            _, channel, value = self._queue.popleft()
            self._value[channel] = value
        lag_s = (skip_to - self._now_ns) * 1e-9
        self._break_time_line(skip_to - self._now_ns)
        self._t_ns = skip_to
        self.counters.lag_s += lag_s
        self.counters.skips += 1
        self._win_lag_s += lag_s

    def _break_time_line(self, skipped_ns: int) -> None:
        """Model time stops while the clock goes on by ``skipped_ns``: a new epoch."""
        if self.origin_ns is not None and skipped_ns > 0:
            self._new_epoch(self.origin_ns + skipped_ns)

    def _skip_long_hold(self, to_ns: int) -> None:
        """Simulate at most :data:`MAX_HELD_S` of one held input: a longer silence (a gap
        in a bag, a clock that jumps ahead) is skipped up to that much before ``to_ns``
        and counted as lag. It depends on the stamps alone, so live equals replay."""
        keep_ns = self._max_held_ns
        if to_ns - self._now_ns <= keep_ns:
            return
        lag_s = (to_ns - keep_ns - self._now_ns) * 1e-9
        self._break_time_line(to_ns - keep_ns - self._now_ns)
        self._t_ns = to_ns - keep_ns
        self.counters.lag_s += lag_s
        self.counters.skips += 1
        self.counters.held_skips += 1
        self._win_lag_s += lag_s

    def _simulate(self, to_ns: int) -> bool:
        """Advance the stepper from the time reached to ``to_ns`` under the held inputs.

        In slices of at most :data:`SLICE_STEPS` steps, fewer when the last slice took
        longer than :data:`SLICE_TARGET_S` (cutting an interval into calls does not change
        the stepper's result). Before each slice: when
        :attr:`should_stop` says so (shutdown pending), or when the budget of the tick
        is spent (after its first slice, so that the twin always progresses), the rest
        is skipped and counted as lag.
        """
        speed, torque = self._value[SPEED], self._value[TORQUE]
        assert speed is not None and torque is not None  # the runner starts with both
        dt_ns = self._step_ns(speed)
        clock = self._clock
        t0 = clock()
        start_ns = a_ns = self._now_ns
        while a_ns < to_ns:
            slice_ns = None if dt_ns is None else max(1, int(self._slice_steps * dt_ns))
            if (self.should_stop is not None or self._deadline is not None) and (
                self._interrupted()
            ):
                lag_s = (to_ns - a_ns) * 1e-9
                self.counters.lag_s += lag_s
                self.counters.interrupted += 1
                self._win_lag_s += lag_s
                self._break_time_line(to_ns - a_ns)
                break
            b_ns = to_ns if slice_ns is None else min(to_ns, a_ns + slice_ns)
            started = clock()
            try:
                self._advance((b_ns - a_ns) * 1e-9, speed, torque)
            except Exception as exc:  # StepperError, or anything a failing model raises
                if self.stepper.status != "failed":
                    self.stepper.status = "failed"
                    self.stepper.message = f"{type(exc).__name__}: {exc}"
            if dt_ns is not None:
                per_step = (clock() - started) / max((b_ns - a_ns) / dt_ns, 1.0)
                self._slice_steps = float(
                    min(SLICE_STEPS, max(1.0, SLICE_TARGET_S / per_step))
                    if per_step > 0
                    else SLICE_STEPS
                )
            a_ns = b_ns
            self._progressed = True
            if self.stepper.status == "failed":
                break
        spent = clock() - t0
        interval_s = (a_ns - start_ns) * 1e-9
        self._t_ns = to_ns
        self.counters.model_s += interval_s
        self.counters.compute_s += spent
        self._win_model_s += interval_s
        self._win_compute_s += spent
        if interval_s > 1e-4:
            cost = spent / interval_s
            self._cost = cost if self._cost == 0.0 else 0.7 * self._cost + 0.3 * cost
        return self.stepper.status != "failed"

    def _advance(self, interval: float, speed: float, torque: float) -> None:
        """``stepper.advance``, and the recorded steps to every step listener."""
        st = self.stepper
        if not self.step_listeners:
            st.advance(interval, speed, torque)
            return
        if not self._recording:  # every step, in a buffer that one piece fills at most
            st.set_recording(1, RECORD_CAPACITY)
            self._recording = True
        dt = st.time_step(speed) if interval > 0 else 0.0
        piece = dt * (RECORD_CAPACITY - 2) if dt and math.isfinite(dt) else interval
        left = interval
        origin = self._now_ns if self.origin_ns is None else self.origin_ns
        while True:
            step = min(left, piece) if piece > 0 else left
            t0 = st.t
            st.advance(step, speed, torque)
            rows = st.record_rows()  # a view, no copy; valid until the next advance
            if len(rows):
                feed = StepRows(rows, speed, torque, t0, origin, self.epoch)
                for listener in self.step_listeners:
                    try:
                        listener(feed)
                    except Exception as exc:  # an extension must not fail the twin
                        self.counters.step_listener_failures += 1
                        name = getattr(listener, "__qualname__", repr(listener))
                        self.step_listener_error = f"{name}: {exc!r}"
            left -= step
            if left <= 0 or step <= 0:
                break

    def _step_ns(self, speed: float) -> float | None:
        """The stepper's time step at ``speed`` [ns], None when it has none."""
        try:
            dt = float(self.stepper.time_step(speed))
        except Exception:  # no time scale: one call, as before
            return None
        if not (math.isfinite(dt) and dt > 0):
            return None
        return dt * 1e9

    def _interrupted(self) -> bool:
        if self.stop_requested():
            return True
        return self._progressed and self._deadline is not None and self._clock() > self._deadline

    def stop_requested(self) -> bool:
        """True when :attr:`should_stop` says that the work should end (shutdown)."""
        return self.should_stop is not None and bool(self.should_stop())

    def _fail(self, t_ns: int, message: str = "") -> TickOutput:
        message = message or getattr(self.stepper, "message", "") or "stepper failed"
        self.counters.failures += 1
        self.stepper.reset()
        now = max(t_ns, self._now_ns)
        self._new_epoch(now)
        self._t_ns = now
        self._start_window(now)
        return TickOutput(now, None, None, message)

    def close_window(self) -> WindowOutput | None:
        """Close the current window early (at the end of the data), as a partial window.

        Returns
        -------
        WindowOutput or None
            Statistics from the window start to the time reached; None when nothing
            was simulated since the window started.
        """
        if self._t_ns is None or self._win_start_ns is None or self._t_ns <= self._win_start_ns:
            return None
        return self._close_window(self._t_ns)

    def _close_window(self, t_ns: int) -> WindowOutput:
        start = self._win_start_ns
        if start is None:  # not reached: both callers check that a window is open
            raise RuntimeError("no statistics window is open")
        out = WindowOutput(
            start,
            t_ns,
            self.stepper.window_stats(reset=True),
            self._win_model_s,
            self._win_compute_s,
            self._win_lag_s,
        )
        self.counters.windows += 1
        self._win_start_ns = t_ns
        self._win_model_s = self._win_compute_s = self._win_lag_s = 0.0
        return out


def _finite(*arrays) -> bool:
    """True when every value of the arrays is finite.

    The sum of their values is finite only when each value is (a NaN or an infinity
    makes it non-finite), so a finite sum answers at once; a non-finite one (a
    non-finite value, or finite values whose sum overflows) is checked value by value.
    """
    try:
        total = 0.0
        for a in arrays:
            total += sum(a.tolist())
        if math.isfinite(total):
            return True
    except (AttributeError, TypeError):  # not numpy arrays of numbers: the check below
        pass
    return bool(np.isfinite(np.concatenate(arrays)).all())

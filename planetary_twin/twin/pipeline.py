"""One twin, end to end: raw input samples in, serialized output messages out (no rclpy).

:class:`TwinPipeline` owns the whole chain for one gearbox twin:

1. :meth:`TwinPipeline.on_input` takes a raw input message (CDR bytes, as a raw
   subscription receives it: ``std_msgs/Float64`` by default, or a ``JointState``,
   ``TwistStamped``, ``WrenchStamped``, ... by the settings' input formats) with its
   receive time on the driving clock and decodes it with
   :class:`planetary_twin.bag.input_decoder.InputDecoder` (field path or joint, unit to
   SI, header stamp); :meth:`TwinPipeline.on_value` takes a value the bag reader decoded
   with the same class. The sample time is the header stamp when the message has one
   (``use_receive_time`` False, the default, and the stamp within
   :data:`MAX_STAMP_OFFSET_NS` of the receive time), else the receive time. The sample is
   checked (:class:`planetary_twin.twin.inputs.InputMonitor`: counted, first refusal of
   each kind logged) and queued in time order;
2. :meth:`TwinPipeline.tick` is called by the driver (the node's timer, the replay's
   loop) with the time of the driving clock; it runs every output tick due by then,
   on whole multiples of the output period: queued samples stamped *before* the tick
   are applied in time order (checked again in that order for the diagnostics, mapped to
   the model's inputs by :meth:`TwinPipeline.model_input`, pushed into the
   :class:`planetary_twin.twin.runner.TwinRunner`), the twin is advanced to the tick,
   and the outputs are encoded (:mod:`planetary_twin.twin.messages`), diagnostics included
   (:mod:`planetary_twin.twin.diagnostics`, decided here).

Because a tick only ever sees the samples stamped before it, and ticks fall on the
multiples of the period of the driving clock, what the pipeline returns depends only
on the sequence of stamped samples and the clock: the live node (sim time) and the
offline replay of the same bag produce byte-identical messages by construction, not
within a tolerance (test/ros/test_node_replay.py). A sample stamped exactly at a tick
belongs to the next tick; the twin still applies it at its own time (zero-order hold),
so the physics is unchanged.

Extension points (documented, used by later work):

* :attr:`TwinPipeline.window_listeners`: callables given each closed
  :class:`~planetary_twin.twin.runner.WindowOutput`; what they return (an iterable of
  ``(key, bytes)`` or None) is published and recorded at that tick. A fatigue ("life")
  accumulator hooks here; the per-step mesh forces of the window are available from the
  stepper (``pipeline.runner.stepper``) when it records them.
* :attr:`TwinPipeline.step_listeners` (the runner's
  :attr:`~planetary_twin.twin.runner.TwinRunner.step_listeners`): the one per-step feed.
  Each listener is given every recorded step of every advance
  (:class:`~planetary_twin.twin.runner.StepRows`: the rows of ``Stepper.record_rows``, the
  speed and torque of those steps, where model time lies on the driving clock); the
  stepper records every step while a listener is attached. The life hook
  (:mod:`planetary_twin.life.hook`) and the vibration hook both read the steps here, so
  neither steals the other's rows.
* :attr:`TwinPipeline.tick_listeners`: callables given the time of each output tick at
  which the twin advanced [ns], after the tick's own outputs; what they return (an
  iterable of ``(key, bytes)`` or None) is published and recorded at that tick (e.g.
  the vibration signal of the tick, in one block).
* :meth:`TwinPipeline.model_input`: the one place where a measured input (its channel
  and value, in the input member's SI unit) becomes the model's input (sun speed [rad/s]
  or sun torque [N·m]), by the config's ``input_member`` (sun or carrier,
  :mod:`planetary_twin.model.kinematics`).
"""

from __future__ import annotations

import bisect
import logging
import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from planetary_twin.bag.input_decoder import InputDecoder, InputFormat
from planetary_twin.dynamics.options import StepControl
from planetary_twin.model.kinematics import sun_per_input
from planetary_twin.twin import diagnostics, messages
from planetary_twin.twin.input_loss import LossCounter
from planetary_twin.twin.inputs import InputMonitor, config_limits
from planetary_twin.twin.runner import SPEED, TORQUE, TwinRunner, WindowOutput, build_twin

#: Output keys (:data:`planetary_twin.twin.messages.OUTPUTS`, ``life`` only with the
#: life hook attached).
OUTPUT_KEYS = tuple(messages.OUTPUT_TOPICS)
#: ROS type of each output key.
OUTPUT_TYPES = {o.key: o.type_name for o in messages.OUTPUTS}
#: Bounds of output_rate_hz [Hz] and statistics_window_s [s] for the replay's options,
#: the same as the node's parameters (planetary_twin.twin.node_params).
OUTPUT_RATE_RANGE_HZ = (1.0, 1000.0)
WINDOW_RANGE_S = (0.01, 3600.0)
#: Largest number of output ticks one :meth:`TwinPipeline.tick` call catches up on
#: (a driving clock that jumps ahead further gets outputs at the last ones only; the
#: twin still simulates the whole interval).
MAX_CATCH_UP_TICKS = 1000
#: Largest distance of a header stamp from the sample's receive time on the driving
#: clock for the stamp to be the sample time [ns]: a driver on another clock (wall time
#: stamps into a sim-time twin, or a bag whose stamps and log times differ by years)
#: gets the receive time instead, counted in ``stamps_off_clock`` and logged once.
MAX_STAMP_OFFSET_NS = 5_000_000_000
#: Largest number of queued, not yet applied samples; beyond it the oldest is applied.
MAX_PENDING = 100_000
#: The twin's steps per mesh period where the mesh excites the highest modes (see
#: PipelineSettings.excited_steps_per_mesh_period): real time first, the studies keep
#: the Stepper's accurate 96.
TWIN_EXCITED_STEPS_PER_MESH_PERIOD = 32.0
#: The twin's speed levels for the step and its operator (StepControl.speed_quantum):
#: inputs change at every sample, and the operator is then taken from the Stepper's
#: cache instead of rebuilt (docs/dynamics.md, "Operator cache").
TWIN_SPEED_QUANTUM = 1.0 / 128.0
#: Where the step resolves the top modes with at least this many steps per period
#: (from about 2400 rpm up on the default gearbox), the twin takes Fox-Goodwin steps
#: (StepControl.fox_goodwin_steps_per_mode_period; docs/dynamics.md).
TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD = 4.5
#: Where the mesh harmonics are far below the top modes (below about 350 rpm on the
#: default gearbox, tapering to the usual 24 by about 465 rpm), the twin's least steps
#: per mesh period (StepControl.low_speed_steps_per_mesh_period; docs/dynamics.md,
#: "Fewer steps at low speed").
TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD = 16.0


@dataclass
class PipelineSettings:
    """What the node's parameters and the replay's options set for one twin.

    Attributes
    ----------
    config_file : str
        Gearbox YAML; "" = the bundled default.
    geometry : {"varying", "constant"}
        Mesh geometry hypothesis.
    statistics_window_s : float
        Length of the statistics windows [s].
    output_rate_hz : float
        Rate of ``mesh_forces`` [Hz]; ticks fall on whole multiples of the period.
    max_speed_rad_s, max_torque_nm : float or None
        Largest accepted input speed [rad/s] and torque [N·m] of the input member;
        None: from the config's rated duty
        (:func:`planetary_twin.twin.inputs.config_limits`), else 3000 rad/s and
        5000 N·m.
    staleness_timeout_s : float
        An input silent for longer than this is STALE [s].
    thresholds : planetary_twin.twin.diagnostics.Thresholds
        Alarm thresholds of the diagnostics.
    hardware_id : str
        hardware_id of the diagnostic statuses; "" = the gearbox config's name.
    status_prefix : str
        Prefix of the diagnostic status names (``"<prefix>: <task>"``): the node's fully
        qualified name (``/gb3/planetary_twin``), as diagnostic_updater names them.
    diagnostics_period_s : float
        Diagnostics are reported at the first tick after each whole multiple of this
        period on the driving clock, whatever the window and whatever happens (a
        failing model is reported in the next report, never more often).
    speed_name, torque_name : str
        Names of the inputs in messages and diagnostics keys.
    speed_format, torque_format : planetary_twin.bag.input_decoder.InputFormat
        Message type, field path or joint, and unit of each input as received by
        :meth:`TwinPipeline.on_input` (default: std_msgs/Float64 in rad/s and N·m).
    use_receive_time : bool
        Stamp samples with their receive time even when the message has a header
        stamp (a driver whose clock is not the twin's). Default False: the header stamp.
    speed_rate_hz, torque_rate_hz : float
        The rate each input is published at [Hz] (0: unknown): samples missing against
        it are counted as lost (:mod:`planetary_twin.twin.input_loss`).
    input_loss_warn : float
        Share of an input's samples lost in a report period above which the inputs
        diagnostic is WARN [-].
    excited_steps_per_mesh_period : float
        Steps per mesh period of the twin's step rule where the mesh harmonics excite
        the highest modes (``StepControl(excited_steps_per_mesh_period=...)``). The twin's
        default, :data:`TWIN_EXCITED_STEPS_PER_MESH_PERIOD` (32), keeps the node real
        time at middle speeds (1000-3000 rpm on the default gearbox: max and min DLR
        within 1.3 % and 2.7 % of a fine reference, better than the fixed step it
        replaced); the studies' default (96, the Stepper's) is within 1 % everywhere
        at three times the cost there (docs/dynamics.md).
    fox_goodwin_steps_per_mode_period : float
        ``StepControl(fox_goodwin_steps_per_mode_period=...)``: Fox-Goodwin steps where
        the step resolves the top modes with this many steps per period; default
        :data:`TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD` (4.5), 0: off.
    low_speed_steps_per_mesh_period : float
        ``StepControl(low_speed_steps_per_mesh_period=...)``: the least steps per mesh
        period where the mesh harmonics are far below the top modes (low speed);
        default :data:`TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD` (16), 0: off (24 at every
        speed, as before).
    """

    config_file: str = ""
    geometry: str = "varying"
    statistics_window_s: float = 1.0
    output_rate_hz: float = 100.0
    max_speed_rad_s: float | None = None
    max_torque_nm: float | None = None
    staleness_timeout_s: float = 0.5
    thresholds: diagnostics.Thresholds = field(default_factory=diagnostics.Thresholds)
    hardware_id: str = ""
    status_prefix: str = diagnostics.DEFAULT_PREFIX
    speed_name: str = "input_speed"
    torque_name: str = "input_torque"
    diagnostics_period_s: float = 1.0
    excited_steps_per_mesh_period: float = TWIN_EXCITED_STEPS_PER_MESH_PERIOD
    fox_goodwin_steps_per_mode_period: float = TWIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD
    low_speed_steps_per_mesh_period: float = TWIN_LOW_SPEED_STEPS_PER_MESH_PERIOD
    speed_format: InputFormat = field(default_factory=InputFormat)
    torque_format: InputFormat = field(default_factory=InputFormat)
    use_receive_time: bool = False
    speed_rate_hz: float = 0.0
    torque_rate_hz: float = 0.0
    input_loss_warn: float = 0.01

    def __post_init__(self) -> None:
        for name in (
            "statistics_window_s",
            "output_rate_hz",
            "staleness_timeout_s",
            "diagnostics_period_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("speed_rate_hz", "torque_rate_hz", "input_loss_warn"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if int(round(1e9 / self.output_rate_hz)) < 1:
            raise ValueError(f"output_rate_hz must be <= 1e9, got {self.output_rate_hz!r}")

    def fill_limits(self, config: Any) -> None:
        """Set the input limits left at None to the rated limits of ``config``
        (:func:`planetary_twin.twin.inputs.config_limits`): the one place where a
        limit left at its default follows the gearbox."""
        rated = config_limits(config)
        if self.max_speed_rad_s is None:
            self.max_speed_rad_s = rated[0]
        if self.max_torque_nm is None:
            self.max_torque_nm = rated[1]


class TwinPipeline:
    """Input checks, twin, message encoding and diagnostics of one gearbox twin.

    Parameters
    ----------
    settings : PipelineSettings
        Options (see there).
    model, stepper : optional
        An already built twin (``build_twin``); None: built from the settings.
    logger : object, optional
        Anything with ``info``, ``warning`` and ``error`` methods taking one string
        (an rclpy logger or a ``logging.Logger``); default this module's logger.

    Raises
    ------
    planetary_twin.model.config.ConfigError
        When the gearbox config is invalid.
    """

    def __init__(
        self,
        settings: PipelineSettings | None = None,
        model: Any = None,
        stepper: Any = None,
        logger: Any = None,
    ) -> None:
        self.settings = s = settings or PipelineSettings()
        if model is None or stepper is None:
            model, stepper = build_twin(
                s.config_file,
                s.geometry,
                stepping=StepControl(
                    excited_steps_per_mesh_period=s.excited_steps_per_mesh_period,
                    speed_quantum=TWIN_SPEED_QUANTUM,
                    fox_goodwin_steps_per_mode_period=s.fox_goodwin_steps_per_mode_period,
                    low_speed_steps_per_mesh_period=s.low_speed_steps_per_mesh_period,
                ),
            )
        self.model = model
        # the inputs are the config's input member's (sun or carrier); the model is
        # driven on the sun: speed x g, torque / g (planetary_twin.model.kinematics, power kept)
        g = sun_per_input(model)
        self._to_sun = {SPEED: g, TORQUE: 1.0 / g}
        s.fill_limits(model.config)
        if not s.hardware_id:
            s.hardware_id = str(getattr(model.config, "name", "") or "planetary_gearbox")
        self.mesh_names = list(model.mesh_names)
        self.log = logger or logging.getLogger(__name__)
        self.runner = TwinRunner(stepper, s.statistics_window_s)
        #: How each input's messages are read (on_input); the bag reader uses the same class.
        self.decoders = {
            SPEED: InputDecoder(SPEED, s.speed_format, prefix="input_"),
            TORQUE: InputDecoder(TORQUE, s.torque_format, prefix="input_"),
        }
        #: Input checks at arrival (counters and first-refusal logging).
        self.monitors = self._new_monitors()
        # The same checks, applied tick by tick: what the diagnostics report.
        self._applied = self._new_monitors()
        #: The samples each input provably lost on the way, counted as applied.
        self.losses = {
            SPEED: LossCounter(s.speed_name, s.speed_rate_hz),
            TORQUE: LossCounter(s.torque_name, s.torque_rate_hz),
        }
        #: Called with each closed window; may return extra (key, bytes) outputs.
        self.window_listeners: list[Callable[[WindowOutput], Iterable | None]] = []
        #: Called with the time of each tick the twin advanced to [ns], after its outputs;
        #: may return extra (key, bytes) outputs.
        self.tick_listeners: list[Callable[[int], Iterable | None]] = []
        #: Called at each diagnostics report; return extra diagnostics.Status items.
        self.status_providers: list[Callable[[], Iterable]] = []
        #: Window listeners that raised (logged, their outputs of that window lost).
        self.listener_failures = 0
        #: Input samples stamped after the last time a message header holds (refused).
        self.stamps_refused = 0
        #: Every input fresh at the last tick: the advance to it is driven by evidence.
        self.inputs_fresh = True
        #: Outputs produced so far, per key.
        self.produced = dict.fromkeys(OUTPUT_KEYS, 0)
        self._pending: deque = deque()
        self._period_ns = int(round(1e9 / s.output_rate_hz))
        self._diag_period_ns = int(round(s.diagnostics_period_s * 1e9))
        self._last_tick_ns: int | None = None
        self._last_window: WindowOutput | None = None
        self._last_diag_ns: int | None = None
        self._pending_failure = ""
        self._refused_since_report = 0
        self._last_failure_log_ns: int | None = None
        self._decode_warned = False
        #: Samples whose header stamp was more than MAX_STAMP_OFFSET_NS from their
        #: receive time, per channel: stamped with the receive time instead.
        self.stamps_off_clock = dict.fromkeys((SPEED, TORQUE), 0)
        #: Samples stamped before the clock started, per channel; the latest of each is
        #: applied as if it had arrived at the first tick (the twin never starts at 0).
        self.before_clock = dict.fromkeys(self.monitors, 0)
        self._pre_clock: dict = {}

    # -- settings ----------------------------------------------------------------------
    def _new_monitors(self) -> dict:
        s = self.settings
        if s.max_speed_rad_s is None or s.max_torque_nm is None:  # filled in __init__
            raise RuntimeError("the input limits are not set")
        return {
            SPEED: InputMonitor(s.speed_name, "rad/s", s.max_speed_rad_s, s.staleness_timeout_s),
            TORQUE: InputMonitor(s.torque_name, "N m", s.max_torque_nm, s.staleness_timeout_s),
        }

    @property
    def step_listeners(self) -> list:
        """The per-step feed (:attr:`planetary_twin.twin.runner.TwinRunner.step_listeners`)."""
        return self.runner.step_listeners

    @property
    def period_ns(self) -> int:
        """Output period [ns] (of the settings' rate; kept current by :meth:`update`)."""
        return self._period_ns

    def update(self, **changes: Any) -> None:
        """Change settings at run time (window, rate, limits, thresholds).

        The window takes effect from the next window, the rate from the next tick.
        """
        s = self.settings
        for key, value in changes.items():
            if not hasattr(s, key):
                raise AttributeError(f"no setting {key!r}")
            setattr(s, key, value)
        s.__post_init__()
        self._period_ns = int(round(1e9 / s.output_rate_hz))
        self._diag_period_ns = int(round(s.diagnostics_period_s * 1e9))
        self.runner.set_window(s.statistics_window_s)
        for group in (self.monitors, self._applied):
            group[SPEED].max_value = s.max_speed_rad_s
            group[TORQUE].max_value = s.max_torque_nm
            for mon in group.values():
                mon.staleness_timeout_s = s.staleness_timeout_s
        self.losses[SPEED].expected_rate_hz = s.speed_rate_hz
        self.losses[TORQUE].expected_rate_hz = s.torque_rate_hz

    # -- inputs ------------------------------------------------------------------------
    def on_input(
        self,
        channel: str,
        t_ns: int,
        payload: bytes,
        sequence: int | None = None,
        reception: int | None = None,
    ) -> bool:
        """Take one raw input message.

        Parameters
        ----------
        channel : {"speed", "torque"}
            Which input.
        t_ns : int
            Its receive time on the driving clock [ns]: the node clock at receipt (with
            sim time, the last /clock value), the log time in a bag. A header stamp in
            the message replaces it (unless ``use_receive_time``).
        payload : bytes
            The CDR payload, of the type of the settings' input format (default
            std_msgs/Float64; a payload that does not decode counts as a non-finite
            sample).
        sequence, reception : int, optional
            The message info's ``publication_sequence_number`` and
            ``reception_sequence_number`` when the middleware fills them: their gaps are
            samples lost on the way (:mod:`planetary_twin.twin.input_loss`).

        Returns
        -------
        bool
            True when the sample passed the input checks.
        """
        if channel not in self.monitors:
            raise ValueError(f"unknown channel {channel!r}")
        try:
            value, stamp = self.decoders[channel].decode(payload)
        except ValueError as exc:
            value, stamp = math.nan, None
            if not self._decode_warned:
                self._decode_warned = True
                self.log.warning(str(exc))
        return self.on_value(channel, t_ns, value, stamp, sequence, reception)

    def on_value(  # noqa: PLR0913 - one sample and what the driver knows of it
        self,
        channel: str,
        t_ns: int,
        value: float,
        stamp_ns: int | None = None,
        sequence: int | None = None,
        reception: int | None = None,
    ) -> bool:
        """Take one decoded input sample (what :meth:`on_input` does after decoding).

        Parameters
        ----------
        channel : {"speed", "torque"}
            Which input.
        t_ns : int
            Receive time on the driving clock [ns].
        value : float
            The value in SI (rad/s, N·m) of the input member.
        stamp_ns : int, optional
            The message's header stamp [ns]; the sample time unless
            ``use_receive_time`` (None: the receive time).
        sequence, reception : int, optional
            Sequence numbers of the message (see :meth:`on_input`).

        Returns
        -------
        bool
            True when the sample passed the input checks.
        """
        if channel not in self.monitors:
            raise ValueError(f"unknown channel {channel!r}")
        if stamp_ns is not None and not self.settings.use_receive_time:
            if abs(int(stamp_ns) - int(t_ns)) <= MAX_STAMP_OFFSET_NS or int(t_ns) <= 0:
                t_ns = stamp_ns
            else:  # a header stamp on another clock than the driving one
                self.stamps_off_clock[channel] += 1
                if self.stamps_off_clock[channel] == 1:
                    self.log.warning(
                        f"{self.monitors[channel].name}: header stamp "
                        f"{(int(stamp_ns) - int(t_ns)) * 1e-9:+.3g} s from the clock: "
                        "the receive time is used for such samples (are the driver and "
                        "the twin on the same clock? use_receive_time silences this)"
                    )
        t_ns = int(t_ns)
        if t_ns > messages.STAMP_MAX_NS:  # no output could carry its time
            self.stamps_refused += 1
            if self.stamps_refused == 1:
                self.log.warning(
                    f"{self.monitors[channel].name}: sample stamped {t_ns} ns, after "
                    "2038-01-19T03:14:07Z, the last time a ROS 2 header holds (int32 "
                    "seconds): refused (counted in stamps_refused)"
                )
            return False
        if t_ns <= 0:  # a sim-time clock that has not started: the twin would start at 0
            self.before_clock[channel] += 1
            self._pre_clock[channel] = value  # the latest one, applied at the first tick
            if self.before_clock[channel] == 1:
                self.log.warning(
                    f"{self.monitors[channel].name}: sample received before the clock "
                    "started (t = 0; with use_sim_time, /clock comes first): held until "
                    "the first tick on the running clock, not applied at t = 0"
                )
            return False
        verdict = self.monitors[channel].check(value, t_ns)
        if not verdict.accepted and verdict.first_of_kind:
            self.log.warning(
                f"refused {verdict.reason}; further {verdict.kind} samples on "
                f"{self.monitors[channel].name} are only counted (see /diagnostics)"
            )
        if self._pending and t_ns < self._pending[-1][0]:
            # header stamps of two sensors need not arrive in time order: keep the queue
            # sorted (equal stamps keep their arrival order)
            at = bisect.bisect_right(self._pending, t_ns, key=lambda item: item[0])
            self._pending.insert(at, (t_ns, channel, value, sequence, reception))
        else:
            self._pending.append((t_ns, channel, value, sequence, reception))
        if len(self._pending) > MAX_PENDING:
            self._apply(self._pending.popleft())
        return verdict.accepted

    def model_input(self, channel: str, value: float) -> tuple[str, float]:
        """Map a checked input sample to the model's input.

        The one place where a measured input becomes a model input: the checked value
        of ``channel`` (speed [rad/s] or torque [N·m] of the config's
        ``input_member``, sun or carrier) becomes the sun speed (channel ``"speed"``)
        or the sun torque (``"torque"``), by :func:`planetary_twin.model.kinematics.input_to_sun`
        (``Ω_S = g Ω_in``, ``T_S = T_in / g``, power preserved; ``g = 1`` for sun input).
        The input checks (``max_speed_rad_s``, ...) apply to the measured value.

        Parameters
        ----------
        channel : {"speed", "torque"}
            The measured input.
        value : float
            Its checked value.

        Returns
        -------
        (channel, value)
            The model input it sets and its value.
        """
        return channel, value * self._to_sun[channel]

    def _apply(self, sample: tuple) -> None:
        t_ns, channel, value, sequence, reception = sample
        self.losses[channel].observe(t_ns, sequence, reception)
        verdict = self._applied[channel].check(value, t_ns)
        if verdict.accepted:
            model_channel, model_value = self.model_input(channel, value)
            self.runner.push(model_channel, t_ns, model_value)
        else:
            self._refused_since_report += 1

    # -- ticks -------------------------------------------------------------------------
    @property
    def last_tick_ns(self) -> int | None:
        """Time of the last output tick run [ns], None before the first."""
        return self._last_tick_ns

    def next_tick_ns(self, now_ns: int) -> int | None:
        """The earliest output tick due at ``now_ns`` on the driving clock, or None
        (the first of :meth:`_due`, without the list: the replay asks at every sample)."""
        now_ns = int(now_ns)
        if now_ns <= 0:
            return None
        p = self._period_ns
        last_k = min(now_ns, messages.STAMP_MAX_NS) // p
        if self._last_tick_ns is None:
            return last_k * p if last_k > 0 else None
        first_k = self._last_tick_ns // p + 1
        if first_k > last_k:
            return None
        return max(first_k, last_k - MAX_CATCH_UP_TICKS + 1) * p

    def _due(self, now_ns: int) -> list[int]:
        if now_ns <= 0:  # a sim-time clock that has not started
            return []
        now_ns = min(now_ns, messages.STAMP_MAX_NS)  # no tick a header cannot stamp
        p = self._period_ns
        last_k = now_ns // p
        if self._last_tick_ns is None:
            return [last_k * p] if last_k > 0 else []
        first_k = self._last_tick_ns // p + 1
        if first_k > last_k:
            return []
        first_k = max(first_k, last_k - MAX_CATCH_UP_TICKS + 1)
        return [k * p for k in range(first_k, last_k + 1)]

    def tick(self, now_ns: int, budget_s: float | None = None) -> list[tuple[str, bytes]]:
        """Run the output ticks due at ``now_ns`` and return what to publish and record.

        Parameters
        ----------
        now_ns : int
            Time of the driving clock [ns]. Every whole multiple of the output period
            after the last tick and up to ``now_ns`` is a tick (the first tick is the
            last multiple at or before ``now_ns``).
        budget_s : float, optional
            Wall time the model may spend [s] (live use): when several ticks are due,
            only the latest runs, and the runner skips ahead when the model cannot keep
            up. None: run every due tick and simulate everything (deterministic).

        Returns
        -------
        list of (key, bytes)
            Keys of :data:`OUTPUT_KEYS` (and of the window listeners) with the
            serialized message, in the order to publish them.
        """
        due = self._due(int(now_ns))
        if budget_s is not None and len(due) > 1:
            due = due[-1:]
        if len(due) == 1:  # the common case: one tick, its outputs as they are
            return self._tick_at(due[0], budget_s)
        out: list[tuple[str, bytes]] = []
        for t_ns in due:
            out += self._tick_at(t_ns, budget_s)
            if self.runner.stop_requested():  # shutdown pending: no catching up
                break
        return out

    def _tick_at(self, t_ns: int, budget_s: float | None) -> list[tuple[str, bytes]]:
        if self._pre_clock and self._last_tick_ns is None:
            for channel in sorted(self._pre_clock, reverse=True):  # speed first
                self._pending.appendleft((t_ns, channel, self._pre_clock[channel], None, None))
            self._pre_clock.clear()
        while self._pending and self._pending[0][0] < t_ns:
            self._apply(self._pending.popleft())
        self._last_tick_ns = t_ns
        # evidence for the advance to t_ns: every input fresh (accepted within the
        # staleness timeout); a window listener may refuse to age the machine otherwise
        applied = self._applied
        self.inputs_fresh = not (applied[SPEED].is_stale(t_ns) or applied[TORQUE].is_stale(t_ns))
        counters = self.runner.counters
        failed_before = counters.step_listener_failures
        res = self.runner.advance_to(t_ns, budget_s=budget_s)
        if counters.step_listener_failures != failed_before:
            self._log_step_listener_failures(failed_before)
        out: list[tuple[str, bytes]] = []
        if res is not None and res.failure:
            self._pending_failure = res.failure
            if self._last_failure_log_ns is None or t_ns - self._last_failure_log_ns >= 5e9:
                self._last_failure_log_ns = t_ns
                self.log.error(
                    f"model failed at t = {res.stamp_ns * 1e-9:.6f} s ({res.failure}); twin reset"
                )
        elif res is not None:
            out.append(
                ("mesh_forces", messages.mesh_forces(res.stamp_ns, self.mesh_names, res.snapshot))
            )
            if res.window is not None:
                self._last_window = res.window
                out.append(
                    ("mesh_forces_max", messages.mesh_forces_max(res.window, self.mesh_names))
                )
                out.append(
                    ("load_sharing", messages.load_sharing(res.window, self.model.n_planets))
                )
                for listener in self.window_listeners:
                    out += self._listen(listener, res.window)
            for tick_listener in self.tick_listeners:
                out += self._listen(tick_listener, res.stamp_ns)
        if self._diagnostics_due(t_ns):
            out.append(self._diagnostics(t_ns))
        produced = self.produced
        for key, _ in out:
            produced[key] = produced.get(key, 0) + 1
        return out

    def _log_step_listener_failures(self, before: int) -> None:
        """Log the step listeners' failures of a tick: the first, then every 100th."""
        now = self.runner.counters.step_listener_failures
        if now > before and (before == 0 or now // 100 > before // 100):
            self.log.error(
                f"step listener failed ({now} so far): {self.runner.step_listener_error}"
            )

    def _listen(self, listener: Callable, arg: Any) -> list[tuple[str, bytes]]:
        """One window (or tick) listener's outputs; its failure is logged and counted, not
        raised (an extension must not stop the twin's own outputs)."""
        try:
            return list(listener(arg) or ())
        except Exception as exc:  # noqa: BLE001 - any extension failure, reported
            self.listener_failures += 1
            if self.listener_failures % 100 == 1:  # the first, then every 100th
                name = getattr(listener, "__qualname__", repr(listener))
                self.log.error(
                    f"window listener {name} failed ({self.listener_failures} so far): {exc!r}"
                )
            return []

    # -- diagnostics -------------------------------------------------------------------
    def _diagnostics_due(self, t_ns: int) -> bool:
        if self._last_diag_ns is None:
            return True
        period = self._diag_period_ns
        return t_ns // period > self._last_diag_ns // period

    def diagnostic_statuses(self, now_ns: int) -> list:
        """Grade the twin's state at ``now_ns`` (see planetary_twin.twin.diagnostics.evaluate)."""
        window = self._last_window if self.runner.started else None
        statuses = diagnostics.evaluate(
            window,
            self.mesh_names,
            self.model.n_planets,
            list(self._applied.values()),
            now_ns,
            self.runner.counters,
            self.settings.thresholds,
            self._pending_failure,
            self._refused_since_report,
            prefix=self.settings.status_prefix,
            losses=[loss.report(now_ns) for loss in self.losses.values()],
            loss_warn=self.settings.input_loss_warn,
        )
        for provider in self.status_providers:
            statuses += list(provider())
        return statuses

    def _diagnostics(self, t_ns: int) -> tuple[str, bytes]:
        statuses = self.diagnostic_statuses(t_ns)
        self._pending_failure = ""
        self._refused_since_report = 0
        for loss in self.losses.values():
            loss.mark(t_ns)
        self._last_diag_ns = t_ns
        data = messages.encode_diagnostic_array(t_ns, statuses, self.settings.hardware_id)
        return "diagnostics", data

    # -- time --------------------------------------------------------------------------
    def restart(self) -> None:
        """Reset the twin and forget the inputs (after a time jump back, a bag loop)."""
        self.runner.restart()
        for group in (self.monitors, self._applied):
            for mon in group.values():
                mon.restart()
        for loss in self.losses.values():
            loss.restart()
        self._pending.clear()
        self._pre_clock.clear()
        self._last_tick_ns = None
        self._last_window = None
        self._last_diag_ns = None

    def warm_up(self, budget_s: float = 5.0) -> float:
        """Run a short step so that compiling the kernel does not delay the first tick.

        Bounded like a tick: 0.1 ms of model time at 100 rad/s and 100 N·m, in slices
        of at most ``twin_runner.SLICE_STEPS`` steps, stopped when ``budget_s`` is spent
        (after the first slice, which includes the compilation) or when
        ``runner.should_stop`` says so. The stepper is reset afterwards.

        Returns
        -------
        float
            Model time simulated [s].
        """
        import time

        from planetary_twin.twin.runner import SLICE_STEPS

        stepper = self.runner.stepper
        t0 = time.perf_counter()
        done = 0.0
        try:
            dt = float(stepper.time_step(100.0))
            step = 1e-4 if not (math.isfinite(dt) and dt > 0) else min(1e-4, SLICE_STEPS * dt)
            while done < 1e-4:
                stepper.advance(min(step, 1e-4 - done), 100.0, 100.0)
                done += step
                stop = self.runner.should_stop
                if time.perf_counter() - t0 > budget_s or (stop is not None and stop()):
                    break
        except Exception:  # a failure here shows again, reported, at run time
            pass
        stepper.reset()
        return min(done, 1e-4)

"""The live vibration of a twin, hooked into :class:`~planetary_twin.twin.TwinPipeline`.

:func:`attach_vibration` listens to the pipeline's per-step feed
(:attr:`~planetary_twin.twin.runner.TwinRunner.step_listeners`): every advance's rows go
through the sensor model (:class:`~planetary_twin.vibration.sensor.SensorModel`), whose
samples are order-tracked on the order-base angle of the held input speed
(:class:`~planetary_twin.vibration.orders.OrderTracker`). Outputs (layouts in
:mod:`planetary_twin.vibration.messages` and msg_schemas/topics.md):

* at every output tick, the predicted samples of that tick in one block
  (``vibration_signal``);
* at every closed window, the order spectrum of the synchronous average of the last
  ``revolutions`` whole revolutions (``vibration_orders``; none before the first whole
  revolution) and the indicators of the window's samples and of that average
  (``vibration_indicators``);
* with a measured accelerometer (:mod:`planetary_twin.vibration.accelerometer`), the same
  for the measured samples, order-tracked on the same angle (``vibration_measured_*``),
  the residual per order band against the predicted sensor it stands for
  (``vibration_residual``), and a ``vibration`` diagnostic status that warns when the
  measured sideband energy around the first mesh harmonics exceeds the predicted
  baseline by the thresholds [dB].

No rclpy: the node and the replay attach the same hook, so live equals replay.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from planetary_twin.twin import diagnostics
from planetary_twin.twin.runner import StepRows
from planetary_twin.vibration import messages as vmsg
from planetary_twin.vibration.accelerometer import MeasuredAccelerometer
from planetary_twin.vibration.indicators import INDICATOR_KEYS, window_analysis
from planetary_twin.vibration.orders import SIDEBANDS, OrderTracker, sideband_families
from planetary_twin.vibration.sensor import SensorModel, order_base_speed, settings_from_config
from planetary_twin.vibration.sensor_kernel import pick_columns_into

__all__ = [
    "VibrationSettings",
    "VibrationHook",
    "attach_vibration",
    "output_topics",
    "OUTPUT_KEYS",
    "BANDS",
    "History",
]

SIGNAL, ORDERS, INDICATORS = "vibration_signal", "vibration_orders", "vibration_indicators"
M_ORDERS, M_INDICATORS = "vibration_measured_orders", "vibration_measured_indicators"
RESIDUAL = "vibration_residual"
#: Output keys of the hook, in the order they are produced.
OUTPUT_KEYS = (SIGNAL, ORDERS, INDICATORS, M_ORDERS, M_INDICATORS, RESIDUAL)
#: Topic of each output key under the prefix (``vibration_topic_prefix``, "vibration").
TOPIC_SUFFIXES = {
    SIGNAL: "signal",
    ORDERS: "orders",
    INDICATORS: "indicators",
    M_ORDERS: "measured/orders",
    M_INDICATORS: "measured/indicators",
    RESIDUAL: "residual",
}


def output_topics(prefix: str = "vibration", measured: bool = False) -> dict[str, str]:
    """Output key -> topic name under ``prefix`` (the measured ones only if ``measured``)."""
    keys = OUTPUT_KEYS if measured else OUTPUT_KEYS[:3]
    return {k: f"{prefix.rstrip('/')}/{TOPIC_SUFFIXES[k]}" for k in keys}


#: Mesh harmonics whose families make the residual bands (and the SER's).
HARMONICS = 3
#: The residual's order bands: the low orders (1..6: carrier and planet-pass lines),
#: then each mesh harmonic and its ±6 sidebands.
BANDS = ("low_orders",) + tuple(
    f"{part}_{h}" for h in range(1, HARMONICS + 1) for part in ("mesh", "sidebands")
)
#: Residual variances of the synchronous average kept for NA4's run mean (windows).
NA4_HISTORY = 3600
#: Model time of order-base angle kept for the measured samples [s].
ANGLE_HISTORY_S = 10.0


@dataclass
class VibrationSettings:
    """Options of the live vibration (node parameters ``vibration_*``, docs/node.md).

    Attributes
    ----------
    revolutions : int
        Whole order-base revolutions in the synchronous average.
    block_s : float
        Length of the signal blocks on the driving clock [s]: the sensor model and the
        order tracking run once per block (and at each change of the held speed), so
        that their cost does not grow with the output rate.
    measured : {"none", "imu", "block"}
        The measured accelerometer's message type (none: predicted only).
    axis : {"x", "y", "z"}
        Axis of an Imu's ``linear_acceleration``.
    sensor : int
        Index of the predicted sensor (config ``vibration.sensors``) the measured
        accelerometer stands for.
    warn_db, error_db : float
        Excess of the measured sideband energy over the predicted one [dB] at or above
        which the ``vibration`` diagnostic is WARN / ERROR.
    noise_floor_m_s2 : float
        Amplitude per order line added to both energies before their ratio [m/s²]: the
        measurement's noise floor, below which an excess means nothing.
    """

    revolutions: int = 8
    block_s: float = 0.25
    measured: str = "none"
    axis: str = "x"
    sensor: int = 0
    warn_db: float = 6.0
    error_db: float = 12.0
    noise_floor_m_s2: float = 0.01

    @classmethod
    def from_parameters(cls, v: Mapping[str, Any]) -> VibrationSettings:
        """The settings from the node's ``vibration_*`` parameter values (by name; the
        node and ``replay --vibration-*`` both give them so)."""
        return cls(
            revolutions=v["vibration_revolutions"],
            block_s=v["vibration_block_s"],
            measured=v["vibration_measured_type"],
            axis=v["vibration_measured_axis"],
            sensor=v["vibration_measured_sensor"],
            warn_db=v["vibration_sideband_warn_db"],
            error_db=v["vibration_sideband_error_db"],
            noise_floor_m_s2=v["vibration_noise_floor_m_s2"],
        )


class History:
    """The last ``size`` values appended, in order, as one contiguous array.

    NA4's run of residual variances (up to :data:`NA4_HISTORY`): a deque turned into a
    list at every window cost 0.5 ms per window and channel after an hour; the values
    here are a view of a buffer of twice the size, moved to its front when full.
    """

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self._buf = np.empty(2 * self.size)
        self._start = 0
        self._end = 0

    def append(self, value: float) -> None:
        """Add ``value``; the oldest goes beyond ``size`` values."""
        if self._end == self._buf.size:
            kept = self._end - self._start
            self._buf[:kept] = self._buf[self._start : self._end]
            self._start, self._end = 0, kept
        self._buf[self._end] = value
        self._end += 1
        if self._end - self._start > self.size:
            self._start += 1

    def values(self) -> np.ndarray:
        """The values kept, oldest first (a read-only view until the next append)."""
        view = self._buf[self._start : self._end]
        view.flags.writeable = False
        return view

    def __len__(self) -> int:
        return self._end - self._start


class _Channel:
    """Order tracker, window record and NA4 history of one signal (predicted or measured)."""

    def __init__(self, mesh_order: float, revolutions: int, channels: int) -> None:
        self.tracker = OrderTracker(mesh_order, revolutions, channels=channels)
        self.mesh_order = mesh_order
        self.record: list[np.ndarray] = []
        self.na4 = [History(NA4_HISTORY) for _ in range(channels)]
        self.samples = 0

    def push(self, samples: np.ndarray, angles: np.ndarray) -> None:
        if samples.shape[-1]:
            self.tracker.push(samples, angles)
            self.record.append(samples)
            self.samples += samples.shape[-1]

    def reset(self) -> None:
        self.tracker.reset()

    def close(self, top_order: int) -> tuple[list, list, list]:
        """Spectra, indicators (dicts) and residual-band spectra of the window."""
        rec = (
            np.concatenate(self.record, axis=-1)
            if self.record
            else np.zeros((self.tracker.channels, 0))
        )
        self.record = []
        avg = self.tracker.average() if self.tracker.completed else None
        spectra: list[tuple[np.ndarray, np.ndarray] | None] = []
        values = []
        for c in range(self.tracker.channels):
            a = avg[c] if avg is not None else None
            hist = self.na4[c].values()  # a view: no list of up to 3 600 per window
            found = window_analysis(rec[c], a, self.mesh_order, hist)
            if found.orders is not None and found.amplitudes is not None:
                spectra.append((found.orders[: top_order + 1], found.amplitudes[: top_order + 1]))
                self.na4[c].append(found.residual_variance)
            else:
                spectra.append(None)
            values.append(found.indicators)
        return spectra, values, [rec.shape[-1]]


class VibrationHook:
    """The live vibration attached to one pipeline (see :func:`attach_vibration`)."""

    def __init__(self, pipeline: Any, settings: VibrationSettings) -> None:
        model = pipeline.model
        if model.teeth is None:
            raise ValueError("vibration needs a gearbox with tooth geometry (gears: section)")
        self.pipeline = pipeline
        self.settings = settings
        self.model = model
        self.sensor_settings = settings_from_config(model.config)
        self.sensor = SensorModel(model, self.sensor_settings)
        self.sample_rate = float(self.sensor.sample_rate)
        n_sensors = self.sensor.n_sensors
        if not 0 <= settings.sensor < n_sensors:
            raise ValueError(
                f"vibration_measured_sensor {settings.sensor} is not a sensor index "
                f"(the config has {n_sensors}: 0..{n_sensors - 1})"
            )
        self.mesh_order = float(model.teeth["ring"])
        #: Highest order published: three mesh harmonics and their sidebands.
        self.top_order = HARMONICS * int(self.mesh_order) + SIDEBANDS
        self.names = [f"sensor_{i + 1}" for i in range(n_sensors)]
        self._order_names: dict[tuple[int, ...], list[str]] = {}
        self._indicator_names = [f"{n}/{k}" for n in self.names for k in INDICATOR_KEYS]
        self.predicted = _Channel(self.mesh_order, settings.revolutions, n_sensors)
        self.accelerometer = (
            MeasuredAccelerometer(settings.measured, settings.axis)
            if settings.measured != "none"
            else None
        )
        self.measured = _Channel(self.mesh_order, settings.revolutions, 1)
        prefix = getattr(pipeline.settings, "status_prefix", diagnostics.DEFAULT_PREFIX)
        self.name = f"{prefix}: vibration"
        self._epoch: int | None = None
        self._origin_ns = 0
        self._measured_from_ns: int | None = None  # after a skip: measured samples from here
        # the record columns the sensor model reads of the steps kept (all of one speed),
        # appended in place: _row_buf[:_n_rows]
        self._row_buf = np.empty((1024, self.sensor.columns.size))
        self._n_rows = 0
        self._rows_speed = 0.0
        self._speed_key = math.nan  # the last sun speed and its order-base speed
        self._speed_base = 0.0
        self._block_ns = max(1, round(settings.block_s * 1e9))
        self._last_block_ns: int | None = None
        self._block: list[np.ndarray] = []
        self._block_n0: int | None = None  # index of the block's first sample (t = n / fs)
        self._done_blocks: list[tuple[int, np.ndarray]] = []
        # the order-base angle as segments of constant speed (model time t [s], angle at
        # t, speed): a new segment only where the speed changes, so that the angles do
        # not depend on how the advances were cut (live equals replay to the bit)
        self._seg_t: list[float] = []
        self._seg_a: list[float] = []
        self._seg_w: list[float] = []
        self._t_reached = 0.0
        self._last_tick_ns: int | None = None
        self._status = diagnostics.Status(self.name, diagnostics.STALE, "no window yet", [])
        self._predicted_values: dict[str, float] = dict.fromkeys(INDICATOR_KEYS, math.nan)
        self._measured_values: dict[str, float] = dict.fromkeys(INDICATOR_KEYS, math.nan)
        self._excess: dict[str, float | None] = {}
        #: Noise floor per order line used by the last residual [m/s²].
        self.noise_floor_m_s2 = settings.noise_floor_m_s2
        self.windows = 0

    # -- steps -------------------------------------------------------------------------
    def on_steps(self, feed: StepRows) -> None:
        """Step listener: keep a copy of the rows; the sensor model runs per block."""
        if feed.epoch != self._epoch:
            if self._epoch is not None and feed.t_start == self._t_reached > 0.0:
                self._shift_origin(feed)  # a skip: model time goes on, the clock jumped
            else:
                self._new_epoch(feed)
        if feed.sun_speed != self._speed_key:  # the model's kinematics, once per speed
            self._speed_key = feed.sun_speed
            self._speed_base = order_base_speed(self.model, feed.sun_speed)
        w = self._speed_base
        if not self._seg_w or w != self._seg_w[-1]:
            self._feed_sensor()  # the sensor model takes rows of one speed at a time
            self._seg_a.append(self._angle(np.array([feed.t_start]))[0] if self._seg_w else 0.0)
            self._seg_t.append(feed.t_start if self._seg_w else 0.0)
            self._seg_w.append(w)
            if len(self._seg_t) > 2 and self._seg_t[1] < feed.t_start - ANGLE_HISTORY_S:
                del self._seg_t[0], self._seg_a[0], self._seg_w[0]
        # a view into the stepper's buffer: copied, only the columns the sensor reads
        rows = feed.rows
        if self._n_rows + rows.shape[0] > self._row_buf.shape[0]:
            grown = np.empty((2 * (self._n_rows + rows.shape[0]), self._row_buf.shape[1]))
            grown[: self._n_rows] = self._row_buf[: self._n_rows]
            self._row_buf = grown
        self._n_rows = pick_columns_into(rows, self.sensor.columns, self._row_buf, self._n_rows)
        self._rows_speed = feed.sun_speed
        self._t_reached = float(feed.rows[-1, 0])

    def _feed_sensor(self) -> None:
        """Run the sensor model on the rows kept (all of one speed) in one call."""
        if not self._n_rows:
            return
        rows = self._row_buf[: self._n_rows]  # the sensor model copies what it keeps
        self._n_rows = 0
        samples = self.sensor.feed(rows, self._rows_speed, compact=True)
        if samples.shape[1] == 0:
            return
        if self._block_n0 is None:  # the first sample's index: n / fs of model time
            self._block_n0 = round(self.sensor.next_sample_t * self.sample_rate) - samples.shape[1]
        self._block.append(samples)

    def _angle(self, t: np.ndarray) -> np.ndarray:
        """The order-base angle at model times ``t`` [rad] (0 at the epoch's start)."""
        if self._seg_t and t.size and float(np.min(t)) >= self._seg_t[-1]:
            # all in the last segment (the usual case): the same arithmetic on scalars
            return self._seg_a[-1] + self._seg_w[-1] * (t - self._seg_t[-1])
        i = np.clip(np.searchsorted(self._seg_t, t, side="right") - 1, 0, None)
        a0, t0, w = (np.asarray(x)[i] for x in (self._seg_a, self._seg_t, self._seg_w))
        return a0 + w * (t - t0)

    def _new_epoch(self, feed: StepRows) -> None:
        """The model's time line broke (start, restart, failure, skip): start afresh."""
        self._flush_block()
        self._epoch = feed.epoch
        self._origin_ns = int(feed.origin_ns)
        self._measured_from_ns = None
        self.sensor.reset()
        self.predicted.reset()
        self.measured.reset()
        self._seg_t, self._seg_a, self._seg_w = [], [], []

    def _shift_origin(self, feed: StepRows) -> None:
        """The clock skipped ahead while model time stood (a twin that fell behind, a long
        silence of the inputs): the model's signal goes on, so its analysis does (the
        synchronous average keeps its revolutions); the block so far closes at the old
        clock times, later ones start at the new. The measured analysis, timed on the
        clock, starts afresh from the skip's end (samples stamped before it: ``late``)."""
        self._flush_block()
        self._epoch = feed.epoch
        self._origin_ns = int(feed.origin_ns)
        self.measured.reset()
        # the measured samples stamped before the skip's end are refused as late (counted)
        self._measured_from_ns = self._origin_ns + int(math.ceil(self._t_reached * 1e9))

    def _flush_block(self) -> None:
        """Close the samples kept into a block and order-track them (and the measured
        samples the twin has reached)."""
        self._feed_sensor()
        if self._block and self._block_n0 is not None:
            samples = np.concatenate(self._block, axis=1)
            n = self._block_n0 + np.arange(samples.shape[1])
            self.predicted.push(samples, self._angle(n / self.sample_rate))
            t0 = self._origin_ns + round(self._block_n0 * 1e9 / self.sample_rate)
            self._done_blocks.append((t0, samples))
        self._block, self._block_n0 = [], None
        acc = self.accelerometer
        if acc is not None and self._seg_t:
            start = self._origin_ns + int(math.ceil(self._seg_t[0] * 1e9))
            if self._measured_from_ns is not None:
                start = max(start, self._measured_from_ns)
            reached = self._origin_ns + int(self._t_reached * 1e9)
            times, values = acc.take(start, reached)
            if times.size:
                self.measured.push(values[None, :], self._angle((times - self._origin_ns) * 1e-9))

    # -- ticks -------------------------------------------------------------------------
    def _release(self, t_ns: int) -> None:
        """The measured messages that arrived before the tick at ``t_ns``."""
        acc = self.accelerometer
        if acc is not None:
            if self._last_tick_ns is not None and t_ns < self._last_tick_ns:
                acc.restart()  # the driving clock went back
            acc.release(t_ns)
        self._last_tick_ns = t_ns

    def on_tick(self, t_ns: int) -> list[tuple[str, bytes]]:
        """Tick listener: at the end of each block (``block_s`` on the driving clock), the
        predicted samples in one message, the measured ones the twin has reached."""
        self._release(t_ns)
        block_ns = self._block_ns
        due = self._last_block_ns is None or t_ns // block_ns > self._last_block_ns // block_ns
        if due:
            self._flush_block()
            self._last_block_ns = t_ns
        out = [
            (SIGNAL, vmsg.encode_block(t0, self.sample_rate, block))
            for t0, block in self._done_blocks
        ]
        self._done_blocks = []
        return out

    def on_message(self, arrival_ns: int, payload: bytes) -> None:
        """A measured accelerometer message as received (queued until the next tick)."""
        if self.accelerometer is not None:
            self.accelerometer.on_message(arrival_ns, payload)

    # -- windows -----------------------------------------------------------------------
    def on_window(self, window: Any) -> list[tuple[str, bytes]]:
        """Window listener: spectra, indicators, residual and the diagnostic's grade."""
        stamp = window.end_ns
        self._release(stamp)  # the window closes at this tick: everything up to it
        self._flush_block()
        self.windows += 1
        out: list[tuple[str, bytes]] = []
        spectra, values, _ = self.predicted.close(self.top_order)
        if all(s is not None for s in spectra):
            orders = np.concatenate([s[0] for s in spectra])
            amps = np.concatenate([s[1] for s in spectra])
            key = tuple(len(s[0]) for s in spectra)
            if key not in self._order_names:  # built once (the lengths are fixed per run)
                self._order_names[key] = [
                    f"{n}/order_{int(k)}" for n, s in zip(self.names, spectra) for k in s[0]
                ]
            out.append((ORDERS, _joint(stamp, self._order_names[key], amps)))
            del orders
        ind_names = self._indicator_names
        ind_vals = [v[k] for v in values for k in INDICATOR_KEYS]
        out.append((INDICATORS, _joint(stamp, ind_names, ind_vals)))
        self._predicted_values = values[self.settings.sensor]
        if self.accelerometer is None:
            self._status = self._predicted_only_status(values)
            return out
        m_spectra, m_values, (count,) = self.measured.close(self.top_order)
        m_ind = m_values[0]
        self._measured_values = m_ind
        if m_spectra[0] is not None:
            k, a = m_spectra[0]
            out.append((M_ORDERS, _joint(stamp, [f"measured/order_{int(i)}" for i in k], a)))
        out.append(
            (
                M_INDICATORS,
                _joint(stamp, [f"measured/{k}" for k in INDICATOR_KEYS], list(m_ind.values())),
            )
        )
        pred = spectra[self.settings.sensor]
        meas = m_spectra[0]
        if pred is not None and meas is not None:
            bands = self._residual(pred, meas)
            self._excess = {n: (b[2] if b[3] else None) for n, b in zip(BANDS, bands)}
            out.append(
                (
                    RESIDUAL,
                    vmsg.encode_residual(
                        stamp,
                        BANDS,
                        [b[0] for b in bands],
                        [b[1] for b in bands],
                        [b[2] for b in bands],
                    ),
                )
            )
            self._status = self._graded_status(bands, m_ind, count)
        else:
            self._status = self._waiting_status(count)
        return out

    def _residual(self, pred, meas) -> list[tuple[float, float, float, bool]]:
        """Per band: measured energy, predicted energy, excess [dB], within the band."""
        fam_p = sideband_families(pred[0], pred[1], self.mesh_order, self.model.n_planets)
        fam_m = sideband_families(meas[0], meas[1], self.mesh_order, self.model.n_planets)
        top = self._measured_top_order()
        # the noise floor per line: the parameter, or the median line of the measured
        # spectrum within its band when higher (most orders carry no gear line)
        amps = np.asarray(meas[1], dtype=float)
        upto = int(min(top, amps.size - 1))
        median = float(np.median(amps[1 : upto + 1])) if upto >= 1 else 0.0
        self.noise_floor_m_s2 = max(self.settings.noise_floor_m_s2, median)
        floor_line = 0.5 * self.noise_floor_m_s2**2  # a line's energy (A²/2)
        out = []
        for h in range(HARMONICS + 1):
            parts = ("sideband",) if h == 0 else ("mesh", "sideband")
            for part in parts:
                lines = 1 if part == "mesh" else 2 * SIDEBANDS - (SIDEBANDS if h == 0 else 0)
                key = f"{part}_energy_m2_s4"
                inside = (
                    h < len(fam_p) and h < len(fam_m) and (h * self.mesh_order + SIDEBANDS) <= top
                )
                e_m = fam_m[h][key] if inside else 0.0
                e_p = fam_p[h][key] if inside else 0.0
                floor = floor_line * lines
                excess = 10.0 * math.log10((e_m + floor) / (e_p + floor)) if inside else 0.0
                out.append((e_m, e_p, excess, inside))
        return out

    def _measured_top_order(self) -> float:
        """Highest order within the measured usable band (0.4 of its sample rate)."""
        acc = self.accelerometer
        speed = self.pipeline.runner.current_inputs.get("speed")
        if acc is None or not math.isfinite(acc.rate_hz) or not speed:
            return math.inf
        base_hz = order_base_speed(self.model, float(speed)) / (2 * math.pi)
        return 0.4 * acc.rate_hz / base_hz if base_hz > 0 else math.inf

    # -- diagnostics -------------------------------------------------------------------
    def _common_values(self, count: int | None = None) -> list[tuple[str, str]]:
        values = [
            ("sample_rate_hz", _fmt(self.sample_rate)),
            ("revolutions", str(self.predicted.tracker.completed)),
            ("mesh_order", _fmt(self.mesh_order)),
        ]
        for k, v in self._predicted_values.items():
            values.append((f"predicted {k}", _fmt_or_undefined(v)))
        acc = self.accelerometer
        if acc is not None:
            values += [
                ("measured_accepted", str(acc.accepted)),
                ("measured_refused", str(acc.total_refused())),
                *((f"measured_refused_{k}", str(n)) for k, n in acc.refused.items() if n),
                ("measured_rate_hz", _fmt_or_undefined(acc.rate_hz)),
                ("measured_revolutions", str(self.measured.tracker.completed)),
            ]
            if count is not None:
                values.append(("measured_samples_in_window", str(count)))
        return values

    def _predicted_only_status(self, values: list) -> diagnostics.Status:
        return diagnostics.Status(
            self.name,
            diagnostics.OK,
            "predicted only (no measured accelerometer)",
            self._common_values(),
        )

    def _waiting_status(self, count: int) -> diagnostics.Status:
        if count == 0:
            return diagnostics.Status(
                self.name,
                diagnostics.STALE,
                "no measured accelerometer samples in the window",
                self._common_values(count),
            )
        return diagnostics.Status(
            self.name,
            diagnostics.OK,
            "waiting for a whole revolution of measured and predicted samples",
            self._common_values(count),
        )

    def _graded_status(self, bands: list, m_ind: dict, count: int) -> diagnostics.Status:
        s = self.settings
        graded = [
            (name, b[2]) for name, b in zip(BANDS, bands) if name.startswith("sidebands_") and b[3]
        ]
        values = [
            ("warn_db", _fmt(s.warn_db)),
            ("error_db", _fmt(s.error_db)),
            ("noise_floor_m_s2", _fmt(self.noise_floor_m_s2)),
        ]
        if graded:
            worst, excess = max(graded, key=lambda x: x[1])
            level = (
                diagnostics.ERROR
                if excess >= s.error_db
                else (diagnostics.WARN if excess >= s.warn_db else diagnostics.OK)
            )
            msg = f"sideband energy {excess:+.1f} dB against the prediction ({worst})"
            values += [("worst_band", worst), ("worst_excess_db", _fmt(excess))]
        else:
            level, msg = diagnostics.OK, "no sideband band within the measured band"
        for name, b in zip(BANDS, bands):
            values.append(
                (f"{name} excess_db", _fmt(b[2]) if b[3] else "beyond the measured band")
            )
        for k, v in m_ind.items():
            values.append((f"measured {k}", _fmt_or_undefined(v)))
        return diagnostics.Status(self.name, level, msg, values + self._common_values(count))

    def update(self, settings: VibrationSettings) -> None:
        """Apply changed thresholds and noise floor (from the next window)."""
        self.settings.warn_db, self.settings.error_db = settings.warn_db, settings.error_db
        self.settings.noise_floor_m_s2 = settings.noise_floor_m_s2

    def summary(self) -> dict:
        """The replay's summary of the vibration (strict-JSON friendly but for NaN)."""
        st = self._status
        out: dict[str, Any] = {
            "windows": self.windows,
            "sample_rate_hz": self.sample_rate,
            "mesh_order": self.mesh_order,
            "revolutions": self.predicted.tracker.completed,
            "level": diagnostics.LEVEL_NAMES.get(st.level, str(st.level)),
            "message": st.message,
            "predicted": dict(self._predicted_values),
        }
        acc = self.accelerometer
        if acc is not None:
            out["measured"] = {
                "accepted": acc.accepted,
                "refused": dict(acc.refused),
                "rate_hz": acc.rate_hz,
                "revolutions": self.measured.tracker.completed,
                "indicators": dict(self._measured_values),
                "excess_db": dict(self._excess),
            }
        return out

    def statuses(self) -> list:
        """The ``vibration`` diagnostic status (a pipeline status provider)."""
        return [self._status]


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _fmt_or_undefined(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else "undefined"


#: Encoders of the JointState outputs by their names (the names are fixed per run).
_TEMPLATES: dict[tuple[str, ...], vmsg.EffortTemplate] = {}


def _joint(stamp_ns: int, names: list[str], effort) -> bytes:
    key = tuple(names)
    template = _TEMPLATES.get(key)
    if template is None:
        if len(_TEMPLATES) >= 64:  # a few name sets per run; never grow without bound
            _TEMPLATES.clear()
        template = _TEMPLATES[key] = vmsg.EffortTemplate(key)
    return template.encode(stamp_ns, effort)


def attach_vibration(pipeline: Any, settings: VibrationSettings | None = None) -> VibrationHook:
    """Hook the live vibration into a pipeline.

    Parameters
    ----------
    pipeline : TwinPipeline
    settings : VibrationSettings, optional

    Returns
    -------
    VibrationHook
        Feed measured accelerometer messages to :meth:`VibrationHook.on_message`.

    Raises
    ------
    ValueError
        The gearbox has no tooth geometry, or a setting is out of range.
    """
    hook = VibrationHook(pipeline, settings or VibrationSettings())
    pipeline.step_listeners.append(hook.on_steps)
    pipeline.tick_listeners.append(hook.on_tick)
    pipeline.window_listeners.append(hook.on_window)
    pipeline.status_providers.append(hook.statuses)
    return hook

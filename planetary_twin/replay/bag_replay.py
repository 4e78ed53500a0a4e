"""Offline replay of a bag through the twin, without DDS and without rclpy.

The recorded speed and torque (read by :mod:`planetary_twin.bag.reader` from any rosbag2
or ROS 1 bag, converted to SI; by default ``input_speed`` and ``input_torque``) are fed,
stamped with their header stamps (when their messages have one) or their log times,
into the same :class:`planetary_twin.twin.pipeline.TwinPipeline` as the node's,
as fast as the model allows and deterministically (no compute budget, nothing
skipped). The bag's log times are the driving clock: output ticks fall on its whole
multiples of the output period, like the node's timer on sim time, so the output
messages are byte for byte those of the node fed the same bag. The outputs (and a
copy of the inputs) are written to an MCAP file, with log_time = the tick's time.

This module feeds the pipeline with a bag's inputs (read by
:func:`planetary_twin.bag.reader.open_inputs`; :func:`read_inputs` lists them) in
:func:`replay_bag`; it holds no twin logic of its own.

Command line: ``planetary-twin replay BAG [-o OUTPUT.mcap] [--expect ...]``
(:mod:`planetary_twin.cli.replay`), or ``python -m planetary_twin.replay.bag_replay BAG
...``; the checks: :mod:`planetary_twin.replay.checks`.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from planetary_twin.bag import Recording
from planetary_twin.bag.reader import (
    RAW,
    SPEED,
    TORQUE,
    TWIN_TOPICS,
    BagError,
    BagInputs,
    InputSelection,
    open_inputs,
)
from planetary_twin.bag.recorder import resolve_topic
from planetary_twin.base.output_paths import check_output_path
from planetary_twin.base.progress import bar as progress_bar
from planetary_twin.life.hook import LifeSettings
from planetary_twin.replay.calibration_records import calibration_feed
from planetary_twin.twin import messages
from planetary_twin.twin.pipeline import (
    OUTPUT_RATE_RANGE_HZ,
    OUTPUT_TYPES,
    WINDOW_RANGE_S,
    PipelineSettings,
    TwinPipeline,
)
from planetary_twin.vibration.accelerometer import MESSAGE_TYPES as ACCELEROMETER_TYPES
from planetary_twin.vibration.hook import VibrationSettings, attach_vibration

log = logging.getLogger(__name__)

#: The replay records the outputs in the root namespace (/mesh_forces, /life, ...).
_RECORDED_AS = {o.key: resolve_topic(o.topic) for o in messages.OUTPUTS}


class ReplayError(RuntimeError):
    """The input bag cannot be replayed (missing topics, wrong types, unreadable)."""


def read_inputs(path: str | Path, inputs: InputSelection | None = None) -> list:
    """Read the speed and torque samples of a bag in log-time order.

    Parameters
    ----------
    path : str or Path
        rosbag2 directory, ``.mcap`` or ``.db3`` file, or ROS 1 ``.bag``.
    inputs : planetary_twin.bag.reader.InputSelection, optional
        Topics, field paths and units; None: std_msgs/Float64 ``input_speed`` [rad/s]
        and ``input_torque`` [N·m].

    Returns
    -------
    list of (log_time_ns, channel, value, topic, data)
        ``channel`` is ``"speed"`` or ``"torque"``; ``value`` in SI; ``data`` the value
        as a std_msgs/Float64 CDR payload (what :func:`replay_bag` streams).

    Raises
    ------
    ReplayError
        When the bag cannot be read, an input topic is missing (the message lists the
        bag's topics) or its messages hold no number there.
    """
    try:
        with open_inputs(path, inputs) as bag:
            return list(bag)
    except BagError as exc:
        raise ReplayError(str(exc)) from None


def replay_bag(  # noqa: PLR0913 - the vibration's two options, as the node's parameters
    input_path: str | Path,
    output: str | Path | None = None,
    settings: PipelineSettings | None = None,
    inputs: InputSelection | None = None,
    life: LifeSettings | bool = True,
    calibration: Any = None,
    overwrite: bool = False,
    progress: bool = False,
    vibration: VibrationSettings | None = None,
    accelerometer_topic: str = "accelerometer",
) -> dict:
    """Replay a bag's speed and torque through the twin.

    Parameters
    ----------
    input_path : str or Path
        The bag: rosbag2 directory, ``.mcap`` or ``.db3`` file, or ROS 1 ``.bag``.
    output : str or Path, optional
        MCAP file to write the outputs (and a copy of the inputs) to; None: none.
    settings : planetary_twin.twin.pipeline.PipelineSettings, optional
        The twin's settings, as the node's parameters of the same names: config file,
        geometry, output rate, statistics window, input limits (at None they follow
        the config's rated duty, :func:`planetary_twin.twin.inputs.config_limits`),
        staleness, thresholds, hardware_id ("" = the config's name), status prefix (by
        default the name of a node in the root namespace, so that the replay's bytes
        are the node's), diagnostics period and ``use_receive_time`` (stamp the
        samples with their log time even when their messages have a header stamp;
        default False: the header stamp, as the node). Their ``speed_name`` and
        ``torque_name`` are taken from ``inputs``. None: the defaults. Not modified.
    inputs : planetary_twin.bag.reader.InputSelection, optional
        Where the speed and torque are in the bag (topics, field paths or JointState
        joints, :class:`planetary_twin.bag.input_decoder.InputFormat`) and their
        units; None: std_msgs/Float64 ``input_speed`` [rad/s] and ``input_torque``
        [N·m].
    life : LifeSettings or bool
        Accumulate the fatigue life as the node does (``life_enabled``): the ``/life``
        output and the summary's ``life`` (damage, damage rate and remaining life per
        gear and mode, docs/fatigue.md). True: with the default
        :class:`planetary_twin.life.hook.LifeSettings` (design life 20 000 h); False:
        off.
    calibration : planetary_twin.calibration.hook.CalibrationSettings, optional
        When the bag holds ``/planet_loads`` (or ``/calibration/adopted``), the live
        calibration runs as the node's (docs/calibration.md) with these settings (None:
        the node's defaults) and the summary has ``calibration``.
    overwrite : bool
        Replace an existing ``output`` (never the input: refused in any case).
    progress : bool
        Show a progress bar over the bag's time on stderr (tqdm; only on a terminal).

    vibration : planetary_twin.vibration.hook.VibrationSettings, optional
        Predict the vibration as the node does (``vibration_enabled`` and the
        ``vibration_*`` parameters): the ``/vibration/*`` outputs, the ``vibration``
        diagnostic and the summary's ``vibration``; with ``vibration.measured`` imu or
        block, the measured accelerometer is read from ``accelerometer_topic`` (the
        node's ``vibration_measured_topic``) and recorded as received.
    accelerometer_topic : str
        Topic of the measured accelerometer in the bag.

    Returns
    -------
    dict
        ``planet_share`` (list, duration-weighted mean over the windows), ``kgamma``
        (of that mean share), ``kgamma_max`` (worst window), ``max_dlr`` (largest
        dynamic load ratio of any mesh and window), ``windows`` (list of
        {end_s, kgamma, planet_share}), ``model_s``, ``compute_s``, ``rtf`` (model
        seconds per compute second), ``wall_s``, ``ticks``, ``failures``,
        ``inputs`` (accepted/refused counts per input), ``output`` (path or None),
        ``messages_written``. Each window also has ``start_s``, ``max_dlr``,
        ``partial`` (the last, shorter window at the end of the data) and, with
        ``life``, ``life`` (names, damage, damage_per_hour, remaining_life_h per gear
        and mode after that window, as the ``life`` topic); the summary
        values come from the complete windows, or from the partial one when there is
        no complete window (``partial`` true). ``reasons`` says why a value is NaN
        (shown as null in JSON) or comes from a partial window.

    Raises
    ------
    ReplayError
        When the bag cannot be replayed or the output cannot be written.
    ValueError
        An output rate or statistics window outside the node's ranges.
    planetary_twin.model.config.ConfigError
        When the config is invalid.
    """
    settings = dataclasses.replace(settings or PipelineSettings())  # ours to fill in
    for key, v, (lo, hi) in (
        ("output_rate_hz", settings.output_rate_hz, OUTPUT_RATE_RANGE_HZ),
        ("statistics_window_s", settings.statistics_window_s, WINDOW_RANGE_S),
    ):
        if not lo <= v <= hi:
            raise ValueError(f"{key}: {v} is outside [{lo:g}, {hi:g}]")
    config = settings.config_file
    if output:
        check_output_path(output, [input_path] + ([config] if config else []), overwrite)
    if life is True:
        life = LifeSettings()
    wall0 = time.perf_counter()
    try:
        measured = vibration is not None and vibration.measured != "none"
        raw = {accelerometer_topic: "--vibration-measured-topic"} if measured else None
        bag = open_inputs(input_path, inputs, raw)
    except BagError as exc:
        raise ReplayError(str(exc)) from None
    try:
        names = {spec.channel: spec.name for spec in bag.specs}
        settings.speed_name, settings.torque_name = names[SPEED], names[TORQUE]
        return _replay(
            bag, settings, output, wall0, progress, life or None, calibration, vibration
        )
    except BagError as exc:
        raise ReplayError(str(exc)) from None
    finally:
        bag.close()


def _replay(
    bag: BagInputs,
    settings: PipelineSettings,
    output: str | Path | None,
    wall0: float,
    progress: bool,
    life: LifeSettings | None,
    calibration: Any,
    vibration: VibrationSettings | None = None,
) -> dict:
    """Feed the pipeline of ``settings`` with ``bag``'s samples (see :func:`replay_bag`)."""
    pipe = TwinPipeline(settings, logger=log)
    runner = pipe.runner
    acc = _Accumulator(pipe.model.n_planets, settings.statistics_window_s)
    pipe.window_listeners.append(acc.add)
    hook = None
    if life is not None and pipe.model.geometry is not None:
        from planetary_twin.life.hook import attach_life

        hook = attach_life(pipe, life)
        pipe.window_listeners.append(lambda _w: acc.add_life(hook.monitor.joint_state()))
    measured = _Measured(pipe, vibration)
    rec = Recording(str(output) if output else "", logger=log, overwrite=True)
    if output and not rec.active:
        raise ReplayError(rec.failed or f"cannot write {output}")

    for topic in sorted(TWIN_TOPICS.values()):
        rec.add_topic(topic, messages.FLOAT64, [])
    # the planet loads and adoptions of a calibrated twin's recording (docs/calibration.md)
    feed = calibration_feed(pipe, bag.path, calibration, rec)

    recording = rec.active

    def run_ticks(until_ns: int) -> None:
        """Every output tick due by ``until_ns``, one call each (log_time = its time);
        each tick's outputs recorded together (the twin's encoders: exact payloads)."""
        while (t_ns := pipe.next_tick_ns(until_ns)) is not None:
            out = pipe.tick(t_ns)
            if recording:
                rec.write_many(
                    [(_RECORDED_AS[k], OUTPUT_TYPES[k], data, t_ns, None) for k, data in out],
                    exact=True,
                )

    samples = bag.stamped()
    first = next(samples, None)
    if first is None:
        rec.close()
        raise ReplayError(f"{bag.path} has no input samples")
    last = first[0]
    bar = _progress_bar(bag) if progress else None
    shown_ns = first[0]
    try:
        for t_ns, channel, value, topic, data, stamp in itertools.chain([first], samples):
            last = t_ns
            if bar is not None and t_ns - shown_ns >= 100_000_000:
                bar.n = round((t_ns - first[0]) * 1e-9, 1)
                bar.update(0)  # redraws at most every mininterval
                shown_ns = t_ns
            if feed is not None:
                feed.until(t_ns, run_ticks)
            run_ticks(t_ns)
            measured.sample(pipe, rec, (t_ns, channel, value, topic, data, stamp))
        if feed is not None:
            last = max(last, feed.until(None, run_ticks) or last)
        run_ticks(last)
        partial = runner.close_window()
        if partial is not None:
            acc.add(partial, partial=True)
    finally:
        rec.close()
        if bar is not None:
            bar.close()
    if output and rec.failed:
        raise ReplayError(rec.failed)
    return measured.summary(_summary(pipe, acc, rec, wall0, output, hook, feed))


class _Measured:
    """The vibration hook of a replay and its measured accelerometer messages."""

    def __init__(self, pipe: TwinPipeline, vibration: VibrationSettings | None) -> None:
        self.hook = attach_vibration(pipe, vibration) if vibration is not None else None
        self.type_name = ACCELEROMETER_TYPES.get(vibration.measured, "") if vibration else ""
        self.topics: set[str] = set()

    def sample(self, pipe: TwinPipeline, rec: Recording, sample: tuple) -> None:
        """One message of the bag: recorded, then to the pipeline or the hook."""
        t_ns, channel, value, topic, data, stamp = sample
        if channel == RAW:  # the measured accelerometer, recorded as received
            self.take(rec, topic, data, t_ns)
            return
        rec.write(topic, messages.FLOAT64, data, t_ns, exact=True)  # encode_float64's
        # decoded by the reader with the pipeline's InputDecoder class (as the node's
        # on_input); the header stamp is the sample time unless use_receive_time
        pipe.on_value(channel, t_ns, value, stamp)

    def summary(self, summary: dict) -> dict:
        """The replay's summary, with the vibration's when the hook ran."""
        if self.hook is not None:
            summary["vibration"] = self.hook.summary()
        return summary

    def take(self, rec: Recording, topic: str, data: bytes, t_ns: int) -> None:
        """Record one message as the node does (the topic at its first message) and
        queue it in the hook."""
        if topic not in self.topics:
            self.topics.add(topic)
            rec.add_topic(topic, self.type_name, [])
        rec.write(topic, self.type_name, data, t_ns)
        if self.hook is not None:
            self.hook.on_message(t_ns, data)


def _summary(pipe, acc, rec, wall0: float, output, hook, feed) -> dict:
    """The replay's summary (see :func:`replay_bag`) from what the loop accumulated."""
    c = pipe.runner.counters
    summary = acc.summary()
    summary.update(
        {
            "model_s": c.model_s,
            "compute_s": c.compute_s,
            "rtf": c.model_s / c.compute_s if c.compute_s > 0 else math.nan,
            "wall_s": time.perf_counter() - wall0,
            "ticks": c.ticks,
            "failures": c.failures,
            "lag_s": c.lag_s,
            "stamps_refused": pipe.stamps_refused,
            "inputs": {
                m.name: {"accepted": m.accepted, **m.refused} for m in pipe.monitors.values()
            },
            "output": str(output) if output else None,
            "messages_written": rec.messages,
            "mesh_names": pipe.mesh_names,
            "geometry": pipe.settings.geometry,
        }
    )
    if not c.compute_s > 0:
        summary["reasons"]["rtf"] = "no model time was computed"
    if hook is not None:
        summary["life"] = _life_summary(hook)
    if feed is not None:
        summary["calibration"] = feed.hook.summary()
    return summary


def _life_summary(hook) -> dict:
    """The replay's fatigue life: per gear and mode over the replayed time."""
    mon = hook.monitor
    mon.actual.mark_window()  # the rate of the whole replay (not only the last window)
    rows = []
    for it in mon.actual.items(rate=mon.actual.damage / max(mon.actual.hours, 1e-300)):
        row = it.to_dict()
        if row["remaining_life_h"] is None:
            row["remaining_life_h_reason"] = "no damage accrued"
        rows.append(row)
    penalty = mon.penalty()
    out = {
        "design_life_h": mon.design_life_h,
        "hours": mon.actual.hours,
        "windows": mon.windows,
        "life_penalty": penalty,
        "gears": rows,
    }
    if any(v is None for v in penalty.values()):
        out["life_penalty_reason"] = (
            "null where the equal-share gearbox takes no damage at this duty (every stress "
            "below the endurance limit) or no window closed"
        )
    return out


def _progress_bar(bag: BagInputs):
    """A bar over the bag's seconds on stderr, shown only on a terminal (or None)."""
    total = max((bag.end_ns or 0) - (bag.start_ns or 0), 0) * 1e-9
    return progress_bar(round(total, 1), "replay", "s")


class _Accumulator:
    """Duration-weighted load sharing and worst values over the windows."""

    def __init__(self, n_planets: int, window_s: float = 1.0) -> None:
        self.n = n_planets
        self.share_sum = np.zeros(n_planets)
        self.duration = 0.0
        self.kgamma_max = math.nan
        self.max_dlr = math.nan
        self.windows: list[dict[str, Any]] = []
        self.complete = 0
        self.partial_s = 0.0
        self.window_s = window_s

    def add(self, window, partial: bool = False) -> None:
        st = window.stats
        share = np.asarray(st.planet_share, float)
        dur = (window.end_ns - window.start_ns) * 1e-9
        dlr = np.asarray(st.max_dlr, float)
        dlr = dlr[np.isfinite(dlr)]
        self.windows.append(
            {
                "start_s": window.start_ns * 1e-9,
                "end_s": window.end_ns * 1e-9,
                "kgamma": float(st.kgamma),
                "max_dlr": float(dlr.max()) if dlr.size else math.nan,
                "planet_share": [float(x) for x in share],
                "partial": partial,
            }
        )
        if partial and self.complete:
            return  # the summary comes from the complete windows
        if partial:
            self.partial_s = dur
        else:
            self.complete += 1
        if np.all(np.isfinite(share)):
            self.share_sum += share * dur
            self.duration += dur
        self.kgamma_max = float(np.nanmax([self.kgamma_max, float(st.kgamma)]))
        dlr = np.asarray(st.max_dlr, float)
        dlr = dlr[np.isfinite(dlr)]
        if dlr.size:
            self.max_dlr = float(np.nanmax([self.max_dlr, dlr.max()]))

    def add_life(self, joint_state) -> None:
        """Attach the life state after the last window (``life`` topic layout) to it."""
        names, damage, rate, remaining = joint_state
        if self.windows:
            self.windows[-1]["life"] = {
                "names": list(names),
                "damage": list(damage),
                "damage_per_hour": list(rate),
                "remaining_life_h": list(remaining),
            }

    def summary(self) -> dict:
        share = self.share_sum / self.duration if self.duration > 0 else np.full(self.n, math.nan)
        out: dict[str, Any] = {
            "planet_share": [float(x) for x in share],
            "kgamma": float(self.n * np.max(share)) if self.duration > 0 else math.nan,
            "kgamma_max": self.kgamma_max,
            "max_dlr": self.max_dlr,
            "windows": self.windows,
            "partial": self.complete == 0 and bool(self.windows),
            "reasons": {},
        }
        if self.complete == 0:
            why = (
                f"from a partial window: the replay covers {self.partial_s:.3f} s, "
                f"less than one {self.window_s:g} s statistics window"
                if self.windows
                else "no statistics window: the bag holds no simulated time "
                "(speed and torque never both known)"
            )
            for key in ("planet_share", "kgamma", "kgamma_max", "max_dlr"):
                out["reasons"][key] = why
        for key in ("planet_share", "kgamma", "kgamma_max", "max_dlr"):
            v = out[key]
            if not np.all(np.isfinite(v)) and key not in out["reasons"]:
                out["reasons"][key] = "no window with load (shares undefined)"
        return out


if __name__ == "__main__":  # python -m planetary_twin.replay.bag_replay: the replay verb
    from planetary_twin.cli.replay import main

    sys.exit(main())

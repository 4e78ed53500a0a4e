"""What the command verbs share: one-line errors, number parsing, strict JSON, tables.

Also the parser class (:class:`ArgParser`: one-line errors, exit 2), argparse types for
bounded numbers, the progress bar, the guard that writes a figure or a file and turns
a failure into a usage error naming the option, and the one declaration of each
option that several verbs take:

* the gearbox: :func:`config_arg` (positional CONFIG), :func:`config_option`
  (``--config``), :func:`geometry_option`;
* outputs: :func:`force_option` and :func:`check_outputs` (the one output-path guard,
  :func:`planetary_twin.base.output_paths.check_output_path`, as a usage error);
* Dask: :func:`dask_options` (``--workers`` or ``--scheduler``), :func:`workers_option`;
* the replay of bags (one bag or a fleet): :func:`replay_options` (``--output-rate``,
  ``--window`` and the input topics, fields and units), :func:`pipeline_settings` and
  :func:`input_selection` (what they mean to
  :func:`planetary_twin.replay.bag_replay.replay_bag`);
* :func:`json_arg`.
"""

from __future__ import annotations

import argparse
import math
import os
import stat
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from planetary_twin.base import progress as _progress
from planetary_twin.base.jsonable import dumps_strict, to_jsonable
from planetary_twin.base.output_paths import OutputPathError, check_output_path
from planetary_twin.base.usage import UsageError, number, table
from planetary_twin.model.config import bundled_configs

__all__ = [
    "UsageError",
    "ArgParser",
    "number",
    "argtype",
    "positive",
    "int_at_least",
    "inclusive_range",
    "print_json",
    "table",
    "fixed",
    "progress",
    "write_file",
    "config_arg",
    "config_option",
    "geometry_option",
    "force_option",
    "check_outputs",
    "dask_options",
    "workers_option",
    "bounded",
    "replay_options",
    "bag_input_options",
    "pipeline_settings",
    "input_selection",
    "json_arg",
    "to_jsonable",
    "RPM",
    "UM",
]

RPM = math.pi / 30.0  # rad/s per rpm
UM = 1e-6  # m per µm
GEOMETRIES = ("constant", "varying")


class ArgParser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line ``error: <key>: <reason>`` (exit 2)."""

    def error(self, message: str) -> NoReturn:
        if message.startswith("argument "):
            key, _, reason = message[len("argument ") :].partition(": ")
            key = key.split("/")[-1]
        else:
            key, reason = self.prog, message
        self.exit(2, f"error: {key}: {reason} (see '{self.prog} --help')\n")


def argtype(fn: Callable[[str], Any]) -> Callable[[str], Any]:
    """An argparse ``type`` from a parser raising :class:`UsageError`."""

    def convert(text: str) -> Any:
        try:
            return fn(text)
        except UsageError as exc:
            raise argparse.ArgumentTypeError(exc.reason) from None

    convert.__name__ = getattr(fn, "__name__", "value")
    return convert


def positive(
    key: str, allow_zero: bool = False, high: float | None = None, unit: str = ""
) -> Callable[[str], float]:
    """An argparse ``type``: a finite number > 0 (``allow_zero``: >= 0), and at most
    ``high`` [``unit``] when given."""

    def conv(text: str) -> float:
        v = number(text, key)
        if v < 0 or (v == 0 and not allow_zero):
            raise UsageError(key, f"must be {'>= 0' if allow_zero else '> 0'}, got {text}")
        if high is not None and v > high:
            u = f" {unit}" if unit else ""
            raise UsageError(key, f"{text}{u} is above the largest accepted, {high:g}{u}")
        return v

    conv.__name__ = "number"
    return argtype(conv)


def int_at_least(key: str, low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``low`` (and <= ``high`` when given)."""

    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise UsageError(key, f"{text!r} is not an integer") from None
        if v < low:
            raise UsageError(key, f"must be >= {low}, got {v}")
        if high is not None and v > high:
            raise UsageError(key, f"must be <= {high}, got {v}")
        return v

    conv.__name__ = "integer"
    return argtype(conv)


def inclusive_range(
    start: float, stop: float, step: float, key: str, limit: int = 100_000
) -> list[float]:
    """Inclusive range START..STOP by STEP (STEP's sign must lead from START to STOP)."""
    if step == 0:
        raise UsageError(key, "the step must not be zero")
    count = (stop - start) / step
    if count < -1e-9:
        raise UsageError(key, f"a step of {step:g} never goes from {start:g} to {stop:g}")
    n = int(math.floor(count + 1e-9)) + 1
    if n > limit:
        raise UsageError(key, f"{n} points is too many (at most {limit})")
    return [start + i * step for i in range(n)]


def print_json(obj: Any) -> None:
    """Print one strict JSON document (numpy values converted; NaN and inf as null with a
    ``<key>_reason``; ``allow_nan=False``, so no ``NaN`` or ``Infinity`` ever)."""
    print(dumps_strict(obj))


def fixed(v: float | None, fmt: str) -> str:
    """``v`` formatted with ``fmt`` (e.g. ``".3f"``), ``-`` when missing or not finite."""
    return "-" if v is None or not math.isfinite(float(v)) else format(float(v), fmt)


def progress(items: Sequence[Any], enabled: bool, desc: str) -> Iterable[Any]:
    """tqdm progress bar on stderr, only on a terminal and for enough points
    (:func:`planetary_twin.base.progress.over`)."""
    return _progress.over(items, enabled, desc, unit="pt")


def write_file(path: str, key: str, writer: Callable[[Path], Path], catch=(OSError,)) -> Path:
    """``writer(Path(path))``; a failure (``catch``) is a :class:`UsageError` naming ``key``,
    and the partial file it leaves (a full disk) is removed."""
    target = Path(path)
    before = _stat(target)
    try:
        return writer(target)
    except catch as exc:
        after = _stat(target)
        if after is not None and after != before:  # written to, partly: never a device
            try:
                target.unlink()
            except OSError:
                pass
        reason = getattr(exc, "strerror", None) or exc
        raise UsageError(key, f"cannot write {path!r}: {reason}") from None


def _stat(path: Path) -> tuple[int, int] | None:
    """(size, mtime) of a regular file, None for anything else (missing, a device)."""
    try:
        st = path.stat()
    except (OSError, ValueError):
        return None
    return (st.st_size, st.st_mtime_ns) if stat.S_ISREG(st.st_mode) else None


def folder_or_device(path: str | Path) -> bool:
    """Whether ``path`` is an existing folder or device (nothing there to overwrite)."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return False
    return not stat.S_ISREG(mode)


def config_arg(p: argparse.ArgumentParser) -> None:
    """The optional positional CONFIG (YAML path or bundled name, default ``default``)."""
    p.add_argument(
        "config",
        nargs="?",
        default="default",
        metavar="CONFIG",
        help="gearbox YAML file or bundled name "
        f"({', '.join(sorted(bundled_configs()))}; default: default)",
    )


def json_arg(p: argparse.ArgumentParser, text: str = "machine-readable JSON on stdout") -> None:
    """``--json``: strict JSON on stdout instead of tables."""
    p.add_argument("--json", action="store_true", help=text)


def config_option(p: Any, text: str | None = None) -> None:
    """``--config``: a gearbox YAML file or bundled name (default: the bundled default)."""
    p.add_argument(
        "--config",
        help=text
        or "gearbox YAML file or bundled name "
        f"({', '.join(sorted(bundled_configs()))}; default: default)",
    )


def geometry_option(p: Any, default: str = "varying", text: str | None = None) -> None:
    """``--geometry constant|varying``: the mesh geometry hypothesis."""
    p.add_argument(
        "--geometry",
        choices=GEOMETRIES,
        default=default,
        help=(
            text
            or "constant (errorless, undeformed) or varying (error- and "
            "deflection-dependent) mesh geometry"
        )
        + f"; default {default}",
    )


def force_option(p: Any, text: str = "overwrite existing output files") -> None:
    """``--force``: allow replacing existing output files (never an input)."""
    p.add_argument("--force", action="store_true", help=text)


def check_outputs(
    outputs: Iterable[tuple[str, str | Path | None]],
    inputs: Iterable[str | Path | None] = (),
    force: bool = False,
) -> None:
    """The output-path guard for a verb's outputs, before any work.

    Each given output (``(option, path)``, None paths skipped) goes through
    :func:`planetary_twin.base.output_paths.check_output_path`: never over one of
    ``inputs``, never over an existing file without ``--force``, and its folder must
    exist.

    Raises
    ------
    UsageError
        One line naming the option.
    """
    sources = [s for s in inputs if s]
    try:
        for key, path in outputs:
            if path is not None and not folder_or_device(path):  # those: the writer's error
                check_output_path(path, sources, force, key, need_folder=True)
    except OutputPathError as exc:
        raise UsageError(exc.key, exc.reason) from None


def workers_option(p: Any, text: str, high: int | None = 1024) -> None:
    """``--workers N``: worker processes, an integer >= 1 (default None: the cores)."""
    p.add_argument("--workers", type=int_at_least("--workers", 1, high), default=None, help=text)


def dask_options(
    p: Any,
    workers: str = "worker processes of the embedded cluster (default: the cores available)",
    scheduler: str = "a running Dask scheduler, tcp://HOST:PORT",
) -> None:
    """``--workers N`` or ``--scheduler ADDRESS`` (one of them), for
    :class:`planetary_twin.studies.dask_map.Engine`."""
    where = p.add_mutually_exclusive_group()
    workers_option(where, workers)
    where.add_argument("--scheduler", metavar="ADDRESS", help=scheduler)


def off_or_bounded(key: str, low: float, high: float) -> Callable[[str], float]:
    """An argparse ``type``: 0 (off) or a finite number in ``[low, high]``."""

    def conv(text: str) -> float:
        v = number(text, key)
        if v != 0 and not low <= v <= high:
            raise UsageError(key, f"{text} is neither 0 (off) nor in [{low:g}, {high:g}]")
        return v

    conv.__name__ = "number"
    return argtype(conv)


def bounded(key: str, low: float, high: float, unit: str) -> Callable[[str], float]:
    """An argparse ``type``: a finite number in ``[low, high]`` (``unit`` in the message)."""

    def conv(text: str) -> float:
        v = number(text, key)
        if not low <= v <= high:
            raise UsageError(key, f"{text} {unit} is outside [{low:g}, {high:g}] {unit}")
        return v

    conv.__name__ = "number"
    return argtype(conv)


def replay_options(p: Any) -> None:
    """What every replay of bags takes (one bag or a fleet): the gearbox, the rates and
    where the inputs are in the bags. :func:`pipeline_settings` and
    :func:`input_selection` turn them into the arguments of
    :func:`planetary_twin.replay.bag_replay.replay_bag`."""
    from planetary_twin.twin.pipeline import OUTPUT_RATE_RANGE_HZ, WINDOW_RANGE_S, PipelineSettings

    config_option(p)
    geometry_option(p, text="mesh geometry hypothesis of the twin")
    defaults = PipelineSettings()  # the node's defaults
    for flag, (lo, hi), unit, what, default in (
        (
            "--output-rate",
            OUTPUT_RATE_RANGE_HZ,
            "Hz",
            "rate of mesh_forces",
            defaults.output_rate_hz,
        ),
        ("--window", WINDOW_RANGE_S, "s", "statistics window", defaults.statistics_window_s),
    ):
        p.add_argument(
            flag,
            type=bounded(flag, lo, hi, unit),
            default=default,
            help=f"{what}, {unit} in [{lo:g}, {hi:g}] (default {default:g})",
        )
    step_options(p, defaults)
    g = bag_input_options(p)
    g.add_argument(
        "--receive-time",
        action="store_true",
        help="stamp samples with their log time, not their messages' header stamps",
    )
    for flag in ("--speed-rate", "--torque-rate"):  # the node's input_*_rate_hz
        g.add_argument(
            flag,
            type=bounded(flag, 0.0, 1e5, "Hz"),
            default=0.0,
            metavar="HZ",
            help="rate the input was published at, Hz; samples missing against it are "
            "counted as lost in the inputs diagnostic (default 0: unknown)",
        )
    g.add_argument(
        "--input-loss-warn",
        type=bounded("--input-loss-warn", 0.0, 1.0, "(share)"),
        metavar="SHARE",
        default=defaults.input_loss_warn,
        help="share of an input's samples lost in a diagnostics period above which inputs "
        f"is WARN (default {defaults.input_loss_warn:g}, the node's input_loss_warn)",
    )


def step_options(p: Any, defaults: Any) -> None:
    """The twin's step settings, as the node's parameters of the same names (a replay of
    a node run with other values must be given them to give the node's bytes)."""
    from planetary_twin.dynamics.options import (
        MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD,
        MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD,
    )

    g = p.add_argument_group("the twin's steps (the node's parameters of the same names)")
    g.add_argument(
        "--excited-steps-per-mesh-period",
        type=bounded("--excited-steps-per-mesh-period", 24.0, 192.0, "steps"),
        metavar="S",
        default=defaults.excited_steps_per_mesh_period,
        help="steps per mesh period where the mesh excites the highest modes, in [24, 192] "
        f"(default {defaults.excited_steps_per_mesh_period:g}; 96: the studies' accuracy)",
    )
    g.add_argument(
        "--fox-goodwin-steps-per-mode-period",
        type=off_or_bounded(
            "--fox-goodwin-steps-per-mode-period", MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD, 64.0
        ),
        metavar="Q",
        default=defaults.fox_goodwin_steps_per_mode_period,
        help="Fox-Goodwin steps per period of the highest mode where they are fewer, 0 (off) "
        f"or in [{MIN_FOX_GOODWIN_STEPS_PER_MODE_PERIOD:g}, 64] "
        f"(default {defaults.fox_goodwin_steps_per_mode_period:g})",
    )
    g.add_argument(
        "--low-speed-steps-per-mesh-period",
        type=off_or_bounded(
            "--low-speed-steps-per-mesh-period", MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD, 24.0
        ),
        metavar="S",
        default=defaults.low_speed_steps_per_mesh_period,
        help="least steps per mesh period at low speed (f_max / f_mesh >= 48), 0 (24 "
        f"everywhere) or in [{MIN_LOW_SPEED_STEPS_PER_MESH_PERIOD:g}, 24] "
        f"(default {defaults.low_speed_steps_per_mesh_period:g})",
    )


def bag_input_options(p: Any) -> Any:
    """Where the speed and torque are in a bag (topics, fields, joints, units): the
    replay's and ``play``'s options; :func:`input_selection` reads them. Returns the
    argument group, for more options of the same kind."""
    from planetary_twin.bag.reader import SPEED_UNITS, TORQUE_UNITS

    g = p.add_argument_group("inputs (any rosbag2 MCAP/sqlite3 bag or ROS 1 .bag)")
    g.add_argument(
        "--speed-topic",
        default="input_speed",
        help="speed of the config's input member (sun or carrier); default input_speed",
    )
    g.add_argument(
        "--torque-topic",
        default="input_torque",
        help="torque on the input member; default input_torque",
    )
    g.add_argument(
        "--speed-field", help="field path for a non-std_msgs speed message, e.g. velocity[0]"
    )
    g.add_argument("--torque-field", help="field path of the torque, e.g. effort[0]")
    g.add_argument(
        "--speed-unit",
        choices=tuple(SPEED_UNITS),
        default="rad/s",
        help="unit of the speed in the bag (hz = rev/s); default rad/s",
    )
    g.add_argument(
        "--torque-unit",
        choices=tuple(TORQUE_UNITS),
        default="N.m",
        help="unit of the torque in the bag (N.m = newton metres); default N.m",
    )
    g.add_argument(
        "--speed-joint",
        metavar="NAME",
        help="JointState: the joint whose --speed-field entry (e.g. velocity) is the speed",
    )
    g.add_argument(
        "--torque-joint",
        metavar="NAME",
        help="JointState: the joint whose --torque-field entry (e.g. effort) is the torque",
    )
    return g


def pipeline_settings(args: argparse.Namespace) -> Any:
    """The :class:`planetary_twin.twin.pipeline.PipelineSettings` of
    :func:`replay_options`."""
    from planetary_twin.twin.pipeline import PipelineSettings

    return PipelineSettings(
        config_file=str(args.config or ""),
        geometry=args.geometry,
        output_rate_hz=args.output_rate,
        statistics_window_s=args.window,
        use_receive_time=args.receive_time,
        speed_rate_hz=args.speed_rate,
        torque_rate_hz=args.torque_rate,
        input_loss_warn=args.input_loss_warn,
        excited_steps_per_mesh_period=args.excited_steps_per_mesh_period,
        fox_goodwin_steps_per_mode_period=args.fox_goodwin_steps_per_mode_period,
        low_speed_steps_per_mesh_period=args.low_speed_steps_per_mesh_period,
    )


def input_selection(args: argparse.Namespace) -> Any:
    """The :class:`planetary_twin.bag.reader.InputSelection` of :func:`replay_options`."""
    from planetary_twin.bag.reader import InputSelection

    return InputSelection(
        speed_topic=args.speed_topic,
        torque_topic=args.torque_topic,
        speed_field=args.speed_field,
        torque_field=args.torque_field,
        speed_unit=args.speed_unit,
        torque_unit=args.torque_unit,
        speed_joint=args.speed_joint,
        torque_joint=args.torque_joint,
    )

#!/usr/bin/env python3
"""Write a long wind-like input bag: turbulent torque around a set point, speed following.

The duty is :func:`planetary_twin.replay.input_profiles.wind_duty` (Kaimal turbulence of
IEC 61400-1,
rotor averaging, speed lagging the torque), seeded; the set point is a fraction of the
config's rated duty (``rated:`` in its YAML; default the NREL 5-MW first stage at
12.1 rpm and 4.18 MN·m on the carrier). The bag has /clock, /input_speed and
/input_torque at the given rate, like the bundled bag. Write it to a temporary folder;
it is never committed (1 h at 100 Hz is about 29 MB).

Usage (from the repository root, package importable, e.g. PYTHONPATH=.):
    python benchmarks/make_long_bag.py OUT.mcap [--config nrel5mw_stage1]
        [--duration 3600] [--rate 100] [--intensity 0.1] [--set-point 1.0]
        [--seed 0] [--speed-rpm RPM --torque-nm NM] [--force]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from planetary_twin.model.config import ConfigError, load_config
from planetary_twin.replay.input_profiles import wind_duty
from planetary_twin.twin.inputs import input_limits


def make_long_bag(  # noqa: PLR0913 - the benchmark's command-line options, each with a default
    path: str | Path,
    config: str = "nrel5mw_stage1",
    duration_s: float = 3600.0,
    rate_hz: float = 100.0,
    intensity: float = 0.1,
    set_point: float = 1.0,
    seed: int = 0,
    force: bool = False,
    progress: bool = False,
    speed_rpm: float | None = None,
    torque_nm: float | None = None,
) -> dict:
    """Write the bag; return its statistics (set point, mean, std, range, messages).

    ``speed_rpm`` and ``torque_nm`` (input member) replace the config's rated duty as
    the set point (``set_point`` still scales the torque), so that a gearbox without a
    ``rated:`` duty (the bundled default) can be given one, e.g. 300 rpm and 1000 N·m.

    Raises
    ------
    planetary_twin.model.config.ConfigError
        The config is invalid or has no rated duty.
    planetary_twin.base.output_paths.OutputPathError
        ``path`` exists and ``force`` is False (a ValueError).
    """
    from planetary_twin.replay.duty_bag import write_duty_bag

    cfg = load_config(config)
    rated_speed = cfg.rated_speed if speed_rpm is None else speed_rpm * math.pi / 30
    rated_torque = cfg.rated_torque if torque_nm is None else float(torque_nm)
    if rated_speed is None or rated_torque is None:
        raise ConfigError(
            "rated",
            f"{config!r} has no rated duty (rated: input_speed_rpm, input_torque_nm): "
            "give --speed-rpm and --torque-nm",
        )
    speed_set, torque_set = rated_speed, set_point * rated_torque
    duty = wind_duty(
        duration_s,
        speed_set,
        torque_set,
        rate_hz=rate_hz,
        intensity=intensity,
        limits=input_limits(rated_speed, rated_torque),
        seed=seed,
    )
    count = write_duty_bag(path, duty, overwrite=force, progress=progress)
    return {
        "path": str(path),
        "messages": count,
        "samples": int(duty.t.size),
        "duration_s": float(duty.t[-1] - duty.t[0]),
        "input_member": cfg.input_member,
        "speed_set_rpm": speed_set * 30 / math.pi,
        "torque_set_nm": torque_set,
        "speed_mean_rpm": float(duty.speed.mean()) * 30 / math.pi,
        "speed_std_rpm": float(duty.speed.std()) * 30 / math.pi,
        "torque_mean_nm": float(duty.torque.mean()),
        "torque_std_nm": float(duty.torque.std()),
        "torque_range_nm": [float(duty.torque.min()), float(duty.torque.max())],
    }


def main(argv=None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("output", type=Path, help="the MCAP file to write")
    ap.add_argument("--config", default="nrel5mw_stage1", help="gearbox with a rated duty")
    ap.add_argument("--duration", type=float, default=3600.0, help="seconds (default 3600)")
    ap.add_argument("--rate", type=float, default=100.0, help="Hz (default 100)")
    ap.add_argument("--intensity", type=float, default=0.1, help="turbulence intensity")
    ap.add_argument(
        "--set-point", type=float, default=1.0, help="torque set point / rated (default 1)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed-rpm", type=float, help="set point instead of the rated speed")
    ap.add_argument("--torque-nm", type=float, help="set point instead of the rated torque")
    ap.add_argument("--force", action="store_true", help="overwrite an existing file")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        st = make_long_bag(
            args.output,
            args.config,
            args.duration,
            args.rate,
            args.intensity,
            args.set_point,
            args.seed,
            args.force,
            progress=sys.stderr.isatty(),
            speed_rpm=args.speed_rpm,
            torque_nm=args.torque_nm,
        )
    except ConfigError as exc:
        print(f"error: {exc.key}: {exc.reason}", file=sys.stderr)
        return 2
    except ValueError as exc:  # an OutputPathError too
        print(f"error: {exc}", file=sys.stderr)
        return 2
    size = args.output.stat().st_size
    took = time.perf_counter() - t0
    print(
        f"{st['path']}: {st['messages']} messages, {size / 1e6:.1f} MB, "
        f"{st['duration_s']:.0f} s at {args.rate:g} Hz, written in {took:.1f} s"
    )
    print(
        f"  {st['input_member']} torque: set point {st['torque_set_nm']:.4g} N·m, mean "
        f"{st['torque_mean_nm']:.4g}, std {st['torque_std_nm']:.3g}, range "
        f"{st['torque_range_nm'][0]:.4g} .. {st['torque_range_nm'][1]:.4g} N·m"
    )
    print(
        f"  {st['input_member']} speed: set point {st['speed_set_rpm']:.4g} rpm, mean "
        f"{st['speed_mean_rpm']:.4g}, std {st['speed_std_rpm']:.3g} rpm"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

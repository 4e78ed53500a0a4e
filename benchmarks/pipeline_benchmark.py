#!/usr/bin/env python3
"""Real-time factor of the twin's pipeline, with and without the live vibration.

For each sun speed the ROS-free ``TwinPipeline`` (the node's and the replay's: 100 Hz
ticks, 1 s windows, the fatigue life attached as in the node) is driven for a few model
seconds at constant speed and torque, once as the node runs by default and once with
the vibration hook (``--vibration``: the bundled sensor at 25.6 kHz, predicted only; with
``--measured`` also a measured Imu stream at ``--measured-rate``). Runs alternate
(baseline, vibration, baseline, ...), each after a warm-up to the steady state (the
synchronous average full: 8 whole order-base revolutions and a window, 11 s of model
time at 300 rpm; it was 1.2 s before 2026-12-21, which put the first windows' one-off
costs into the figure); the figure per run is the model
time over the CPU time of the ticks (``time.process_time``: every listener included, not
only the stepper's share the node's diagnostics report). Printed per speed: best and
spread of each, the fall of the real-time factor in per cent (best against best) and
the median of the paired falls (each vibration run against the baseline run just
before it: on a shared machine the steadier figure).

Usage (package importable, e.g. PYTHONPATH=.; pin to one core for stable figures):
    taskset -c 1 python benchmarks/pipeline_benchmark.py --vibration [--rpm 300 1000 3000]
Prints a table; it asserts nothing (timings depend on the machine).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

S = 1_000_000_000
RPM = math.pi / 30
#: Ticks (10 ms) before the timed ones at least: past the first 1 s window and its outputs.
WARM_UP_TICKS = 120


def _pipeline(rpm: float, torque: float, vibration: bool, measured_rate: float):
    from planetary_twin.life.hook import attach_life
    from planetary_twin.twin import messages
    from planetary_twin.twin.pipeline import PipelineSettings, TwinPipeline
    from planetary_twin.vibration.hook import VibrationSettings, attach_vibration

    pipe = TwinPipeline(PipelineSettings(statistics_window_s=1.0))
    pipe.warm_up()
    attach_life(pipe)
    hook = None
    if vibration:
        kind = "imu" if measured_rate > 0 else "none"
        hook = attach_vibration(pipe, VibrationSettings(measured=kind))
    pipe.on_input("speed", S // 100, messages.encode_float64(rpm * RPM))
    pipe.on_input("torque", S // 100, messages.encode_float64(torque))
    return pipe, hook


def warm_up_ticks(model, rpm: float, revolutions: int = 8) -> int:
    """Ticks until the live vibration is in its steady state: ``revolutions`` whole
    order-base revolutions in the average (10.2 s at 300 rpm on the default gearbox)
    plus one window, at least :data:`WARM_UP_TICKS`; the same for both runs of a pair."""
    from planetary_twin.vibration.sensor import order_base_speed

    w = order_base_speed(model, rpm * RPM)
    seconds = (revolutions + 1) * 2 * math.pi / w + 1.0 if w > 0 else 0.0
    return max(WARM_UP_TICKS, int(math.ceil(seconds * 100)))


def measure(
    rpm: float, seconds: float, torque: float, vibration: bool, measured_rate: float = 0.0
) -> float:
    """Model seconds per CPU second of ``seconds`` of model time (after the warm-up)."""
    import numpy as np

    from planetary_twin.twin import messages

    pipe, hook = _pipeline(rpm, torque, vibration, measured_rate)
    # compilation, the first windows and the filling of the synchronous average (one-off
    # costs a twin that runs for hours does not see) stay out of the figure
    warm_up = warm_up_ticks(pipe.model, rpm)
    for k in range(2, 2 + warm_up):
        pipe.tick(k * S // 100)
    rng = np.random.default_rng(0)
    per_tick = int(round(measured_rate / 100))
    cpu = 0.0
    first = 2 + warm_up
    for k in range(first, first + int(round(seconds * 100))):
        t = k * S // 100
        payloads = []
        if hook is not None and per_tick:  # the Imu messages of the last 10 ms
            stamps = t - 10_000_000 + np.arange(per_tick) * (10_000_000 // per_tick)
            payloads = [
                messages.encode_imu(int(s), (float(a), 0.0, 0.0))
                for s, a in zip(stamps, rng.normal(0.0, 10.0, per_tick))
            ]
        c0 = time.process_time()
        for data in payloads:
            hook.on_message(t - 1, data)
        pipe.tick(t)
        cpu += time.process_time() - c0
    return seconds / cpu if cpu > 0 else math.inf


def main(argv=None) -> int:
    """Print the real-time factors with and without vibration."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rpm", type=float, nargs="+", default=[300.0, 1000.0, 3000.0])
    ap.add_argument("--seconds", type=float, default=3.0, help="model seconds per run")
    ap.add_argument("--torque", type=float, default=500.0, help="N m (default 500)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each (best-of)")
    ap.add_argument("--vibration", action="store_true", help="compare with the vibration on")
    ap.add_argument(
        "--measured-rate", type=float, default=0.0, help="also a measured Imu stream [Hz]"
    )
    args = ap.parse_args(argv)
    print(
        f"{'rpm':>6} {'rtf base':>9} {'spread':>7} {'rtf vib':>9} {'spread':>7} {'fall %':>7}"
        f" {'paired %':>9}"
    )
    for rpm in args.rpm:
        base, vib = [], []
        measure(rpm, 0.2, args.torque, args.vibration, args.measured_rate)  # warm-up
        for _ in range(args.repeat):
            base.append(measure(rpm, args.seconds, args.torque, False))
            if args.vibration:
                vib.append(measure(rpm, args.seconds, args.torque, True, args.measured_rate))
        b = max(base)
        line = f"{rpm:6.0f} {b:9.2f} {_spread(base):6.1f}%"
        if vib:
            v = max(vib)
            # each vibration run against the baseline run just before it (the same load
            # on a shared machine): the median of these falls is steadier than best-of
            paired = statistics.median(100 * (1 - x / y) for x, y in zip(vib, base))
            line += f" {v:9.2f} {_spread(vib):6.1f}% {100 * (1 - v / b):7.1f} {paired:9.1f}"
        print(line, flush=True)
    return 0


def _spread(values: list[float]) -> float:
    """(max - min) / median of the runs, in per cent."""
    return 100 * (max(values) - min(values)) / statistics.median(values) if values else 0.0


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python3
"""Bulk replay of a long recording: throughput, peak memory and wall time.

Writes a wind-like input bag (``benchmarks/make_long_bag.py``: 1 h at 100 Hz by
default, turbulent torque around the rated torque, speed following) of a gearbox
with a rated duty (default the NREL 5-MW first stage, carrier input) to a temporary
folder, then replays it through ``planetary-twin replay BAG --config CONFIG`` in a
child process and reports:

* wall_s        wall time of the replay process (start-up, bag reading, model, output);
* model_s/s     model seconds per wall second (the throughput; 3600 s in <= 60 s is 60);
* rtf           model seconds per second of model computation (the replay's own figure);
* peak_MB       peak resident memory of the replay process (VmHWM), and the resident
                memory at 25 / 50 / 75 % of the run: flat when the replay streams;

beside, from the same run, a warm-up replay of a short bag (the numba kernels
compiled or loaded, and the fixed start-up cost) and the plain baseline of reading
and decoding every input message of the long bag (the floor of any replay).
The target of issue 10: 1 h of the NREL stage at rated duty in <= 1 min on one core.

Usage (package importable, e.g. PYTHONPATH=.):
    python benchmarks/replay_benchmark.py [--duration 3600] [--config nrel5mw_stage1]
        [--geometry constant|varying] [--bag FILE] [--repeat 1] [--cpu N]
        [--baseline-root DIR] [--speed-rpm RPM --torque-nm NM]
``--speed-rpm`` / ``--torque-nm`` set the duty of a gearbox without a rated one: the
default gearbox at 300 rpm and 1000 N·m is ``--config default --speed-rpm 300
--torque-nm 1000``.
With ``--baseline-root`` (a checkout of the code before a change, e.g. a worktree of
main) the same bags are replayed with the package from DIR too, alternating with this
tree's, and both rows are printed (before / after in the same run).
Prints a table; it asserts nothing (timings depend on the machine).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_long_bag import make_long_bag  # noqa: E402


def _status_kb(pid: int, key: str) -> int | None:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def replay(bag: Path, config: str, geometry: str, env: dict) -> dict:
    """Run ``planetary-twin replay`` on a bag; its summary plus wall time and memory."""
    cmd = [
        sys.executable,
        "-m",
        "planetary_twin.cli",
        "replay",
        str(bag),
        "--config",
        config,
        "--geometry",
        geometry,
    ]
    t0 = time.perf_counter()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # stdout (the JSON summary) and stderr (a log line per model failure) go to files:
    # a pipe read only at the end would fill up and block the replay
    out_f = tempfile.TemporaryFile()
    err_f = tempfile.TemporaryFile()
    proc = subprocess.Popen(cmd, env=env, stdout=out_f, stderr=err_f)
    trace: list[tuple[float, int]] = []
    peak = 0
    while proc.poll() is None:
        rss = _status_kb(proc.pid, "VmRSS")
        hwm = _status_kb(proc.pid, "VmHWM")
        if rss is not None:
            trace.append((time.perf_counter() - t0, rss))
        if hwm is not None:
            peak = max(peak, hwm)
        time.sleep(0.2)
    proc.wait()
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
    out_f.seek(0)
    err_f.seek(0)
    out, err = out_f.read(), err_f.read()
    out_f.close()
    err_f.close()
    if proc.returncode != 0:
        raise RuntimeError(
            f"replay failed ({proc.returncode}): {err.decode(errors='replace')[-2000:]}"
        )
    summary = json.loads(out.decode())
    rss_at = {}
    for q in (0.25, 0.5, 0.75):
        later = [r for t, r in trace if t >= q * wall]
        rss_at[q] = later[0] / 1024 if later else float("nan")
    return {
        "wall_s": wall,
        "cpu_s": cpu,  # the replay process's own CPU time (on a shared machine)
        "model_s": summary["model_s"],
        "throughput": summary["model_s"] / wall,
        "rtf": summary["rtf"],
        "failures": summary["failures"],
        "refused": sum(
            sum(v for k, v in counts.items() if k != "accepted")
            for counts in summary["inputs"].values()
        ),
        "kgamma": summary["kgamma"],
        "max_dlr": summary["max_dlr"],
        "peak_mb": peak / 1024,
        "rss_mb": rss_at,
    }


def read_baseline(bag: Path) -> dict:
    """Read and decode every input message of the bag: the floor of any replay."""
    from planetary_twin.replay.bag_replay import read_inputs

    t0 = time.perf_counter()
    samples = read_inputs(bag)
    return {"wall_s": time.perf_counter() - t0, "samples": len(samples)}


def main(argv=None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="bag length [s]")
    ap.add_argument("--config", default="nrel5mw_stage1", help="gearbox with a rated duty")
    ap.add_argument(
        "--geometry",
        choices=("constant", "varying"),
        default="varying",
        help="mesh geometry of the replay (default varying)",
    )
    ap.add_argument("--bag", type=Path, help="replay this bag instead of writing one")
    ap.add_argument("--repeat", type=int, default=1, help="replays of the long bag (best-of)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed-rpm", type=float, help="duty set point instead of the rated speed")
    ap.add_argument("--torque-nm", type=float, help="duty set point instead of the rated torque")
    ap.add_argument(
        "--baseline-root",
        type=Path,
        help="also replay with the package of this checkout (before / after, same run)",
    )
    ap.add_argument(
        "--cpu",
        type=int,
        default=None,
        help="pin this process and the replays to this CPU (os.sched_setaffinity)",
    )
    args = ap.parse_args(argv)
    if args.baseline_root and not (args.baseline_root / "planetary_twin").is_dir():
        # (without the package there, the baseline would import this tree's: no baseline)
        ap.error(f"--baseline-root {args.baseline_root}: no planetary_twin package there")
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    from planetary_twin.model.config import load_config

    cfg = load_config(args.config)
    geometry = args.geometry
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in [env.get("PYTHONPATH")] if p])
    tmp = Path(tempfile.mkdtemp(prefix="planetary_twin_replay_bench_"))
    try:
        warm = tmp / "warm.mcap"
        duty = {"speed_rpm": args.speed_rpm, "torque_nm": args.torque_nm}
        make_long_bag(warm, args.config, duration_s=10.0, seed=args.seed + 1, **duty)
        if args.bag:
            bag, made = args.bag, None
        else:
            t0 = time.perf_counter()
            made = make_long_bag(
                tmp / "long.mcap", args.config, args.duration, seed=args.seed, **duty
            )
            made["write_s"] = time.perf_counter() - t0
            bag = tmp / "long.mcap"
        cpus = sorted(os.sched_getaffinity(0))
        print(
            f"replay benchmark: {cfg.name}; {geometry} geometry; CPU(s) {cpus}; "
            f"bag {bag.name} ({bag.stat().st_size / 1e6:.1f} MB)"
        )
        if made:
            print(
                f"  duty: {made['duration_s']:.0f} s at 100 Hz, {made['input_member']} torque "
                f"mean {made['torque_mean_nm']:.4g} N·m (set point {made['torque_set_nm']:.4g}, "
                f"std {made['torque_std_nm']:.3g}), speed mean {made['speed_mean_rpm']:.4g} rpm; "
                f"written in {made['write_s']:.1f} s"
            )
        base = read_baseline(bag)
        warm_run = replay(warm, args.config, geometry, env)
        before = None
        if args.baseline_root:
            env_b = dict(env)
            env_b["PYTHONPATH"] = os.pathsep.join(
                [str(args.baseline_root.resolve())]
                + [p for p in [os.environ.get("PYTHONPATH")] if p]
            )
            replay(warm, args.config, geometry, env_b)  # its kernels compiled or loaded
        runs, runs_b = [], []
        for _ in range(max(1, args.repeat)):  # alternating: the same load for both
            if args.baseline_root:
                runs_b.append(replay(bag, args.config, geometry, env_b))
            runs.append(replay(bag, args.config, geometry, env))
        best = min(runs, key=lambda r: r["wall_s"])
        if runs_b:
            before = min(runs_b, key=lambda r: r["wall_s"])
        rows = [
            ("read + decode only (baseline)", base["wall_s"], None, None, None, None),
            (
                f"warm-up replay, {warm_run['model_s']:.0f} s bag",
                warm_run["wall_s"],
                warm_run["throughput"],
                warm_run["rtf"],
                warm_run["peak_mb"],
                None,
            ),
            (
                f"replay, {best['model_s']:.0f} s bag",
                best["wall_s"],
                best["throughput"],
                best["rtf"],
                best["peak_mb"],
                best["rss_mb"],
            ),
        ]
        if before is not None:
            rows.append(
                (
                    f"baseline {args.baseline_root.name}, {before['model_s']:.0f} s bag",
                    before["wall_s"],
                    before["throughput"],
                    before["rtf"],
                    before["peak_mb"],
                    before["rss_mb"],
                )
            )
        print(
            f"{'run':34s} {'wall_s':>8s} {'model_s/s':>10s} {'rtf':>8s} {'peak_MB':>8s}"
            "  RSS at 25/50/75 % [MB]"
        )
        for name, wall, thr, rtf, peak, rss in rows:
            cells = [
                f"{name:34s}",
                f"{wall:8.2f}",
                f"{thr:10.1f}" if thr is not None else f"{'-':>10s}",
                f"{rtf:8.1f}" if rtf is not None else f"{'-':>8s}",
                f"{peak:8.0f}" if peak is not None else f"{'-':>8s}",
            ]
            if rss:
                cells.append("  " + " / ".join(f"{rss[q]:.0f}" for q in (0.25, 0.5, 0.75)))
            print(" ".join(cells))
        if len(runs) > 1:
            walls = [r["wall_s"] for r in runs]
            print(f"  {len(runs)} replays: wall {min(walls):.2f} .. {max(walls):.2f} s")
        print(
            f"  model failures {best['failures']}, refused input samples {best['refused']}, "
            f"Kγ {best['kgamma']:.4f}, max DLR {best['max_dlr']:.3f}; CPU time of the replay "
            f"{best['cpu_s']:.2f} s"
        )
        if before is not None:
            print(
                f"  baseline -> this tree: wall {before['wall_s']:.2f} -> {best['wall_s']:.2f} s "
                f"({before['wall_s'] / best['wall_s']:.2f}x), CPU {before['cpu_s']:.2f} -> "
                f"{best['cpu_s']:.2f} s ({before['cpu_s'] / best['cpu_s']:.2f}x); baseline "
                f"Kγ {before['kgamma']:.4f}, max DLR {before['max_dlr']:.3f}, "
                f"failures {before['failures']}"
            )
        target = 60.0  # model s per s: 1 h in <= 1 min
        verdict = "meets" if best["throughput"] >= target else "misses"
        print(
            f"  target 1 h of model time in <= 1 min (>= {target:.0f} "
            f"model s/s): {verdict} it ({best['throughput']:.1f})"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

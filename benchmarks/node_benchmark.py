#!/usr/bin/env python3
"""CPU share, real-time factor and peak memory of the running twin node.

For each sun speed (default 1 000 and 10 000 rpm) the node is started as a separate
process (``python -m planetary_twin.ros.node``, wall clock, outputs at 100 Hz) and this
script feeds it speed and torque at 100 Hz for a few seconds. Reported per speed:

* cpu_%     CPU time of the node process / wall time (100 % = one core);
* rtf       the twin's own real_time_factor diagnostic: model seconds per second of
            the stepper's computation (> 1: keeps up);
* lag_s     model time skipped because the model could not keep up;
* rate_hz   mesh_forces messages received per second;
* peak_MB   peak resident memory of the node process (ru_maxrss).

Usage (package importable, e.g. PYTHONPATH=.):
    python benchmarks/node_benchmark.py [--rpm 1000 10000] [--seconds 5] [--torque 500]
        [--life on|off|both] [--vibration on|off|both] [--repeat N] [--floor]
Measured after a warm-up of 4 s of inputs. With ``--floor`` every run of the node is
followed by runs of four stand-ins (``benchmarks/node_floor.py``: ``io``, the node
without its pipeline; ``bare``, a plain rclpy node with the same input and output;
``timer``, an rclpy timer alone; ``sleep``, a Python loop waking at 100 Hz), and the
medians of each are printed: what the twin's work costs, and what any rclpy node
doing its I/O, or any process waking 100 times a second, costs on this machine.
``main_%`` is the CPU of the process's main thread (the executor and the twin; the
rest is the middleware's and the EventsExecutor's threads).
With ``--vibration both`` it also prints, per speed, the fall of the whole process's
model seconds per CPU second with the vibration on (the median over the pairs).
Prints a table; it asserts nothing (timings depend on the machine).
"""

from __future__ import annotations

import argparse
import math
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time

RPM = 2 * math.pi / 60
#: The processes that take the inputs and publish outputs (the others only wake up).
OUTPUTS = ("twin", "io", "bare")
#: Seconds of inputs before the measurement starts [s].
WARM_UP_S = 4.0


def _env(domain: int) -> dict:
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
    )
    env.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="ptw_bench_log_"))
    return env


def measure(  # noqa: PLR0913 - one run's settings
    rpm: float,
    seconds: float,
    torque: float,
    domain: int,
    life: bool = True,
    vibration: bool = False,
    stand_in: str = "twin",
) -> dict:
    """Run the node (or a stand-in of ``benchmarks/node_floor.py``) and return its figures."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    env = _env(domain)
    os.environ.update(
        {k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    )
    if stand_in == "twin":
        program = ["-m", "planetary_twin.ros.node"]
    else:
        floor = os.path.join(os.path.dirname(os.path.abspath(__file__)), "node_floor.py")
        program = [floor, stand_in, "--rpm", str(rpm), "--torque", str(torque)]
    proc = subprocess.Popen(
        [
            sys.executable,
            *program,
            "--ros-args",
            "-p",
            "output_rate_hz:=100.0",
            "-p",
            "statistics_window_s:=1.0",
            "-p",
            f"life_enabled:={'true' if life else 'false'}",
            "-p",
            f"vibration_enabled:={'true' if vibration else 'false'}",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("ptw_benchmark", context=context)
    speed_pub = node.create_publisher(Float64, "input_speed", 10)
    torque_pub = node.create_publisher(Float64, "input_torque", 10)
    got = {"forces": 0, "model": None}

    def on_forces(_msg):
        got["forces"] += 1

    def on_diag(msg):
        for s in msg.status:
            if s.name == "/planetary_twin: model":
                got["model"] = {kv.key: kv.value for kv in s.values}

    node.create_subscription(JointState, "mesh_forces", on_forces, 100)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + (60 if stand_in in OUTPUTS else 3)
        while node.count_subscribers("input_speed") == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)  # (the timer and sleep stand-ins never subscribe)
        next_send = time.monotonic()

        def feed(until: float) -> None:
            nonlocal next_send
            while time.monotonic() < until:
                if time.monotonic() >= next_send:
                    speed_pub.publish(Float64(data=rpm * RPM))
                    torque_pub.publish(Float64(data=torque))
                    next_send += 0.01
                ex.spin_once(timeout_sec=max(0.0, min(0.005, next_send - time.monotonic())))

        feed(time.monotonic() + WARM_UP_S)  # (the io stand-in captures 3 s of outputs first)
        cpu0, main0 = _cpu(proc.pid), _cpu(proc.pid, proc.pid)
        t0 = time.monotonic()
        count0 = got["forces"]
        feed(t0 + seconds)
        wall = time.monotonic() - t0
        cpu = _cpu(proc.pid) - cpu0
        main_cpu = _cpu(proc.pid, proc.pid) - main0
        rate = (got["forces"] - count0) / wall
        model = got["model"] or {}
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        _, status, usage = os.wait4(proc.pid, 0)
    return {
        "rpm": rpm,
        "life": life,
        "vibration": vibration,
        "stand_in": stand_in,
        "cpu_%": 100.0 * cpu / wall,
        "main_%": 100.0 * main_cpu / wall,
        # (a stand-in republishes captured diagnostics: no figure of its own)
        "rtf": float(model.get("real_time_factor", "nan")) if stand_in == "twin" else math.nan,
        "lag_s": float(model.get("lag_s_total", "nan")),
        "rate_hz": rate,
        "peak_MB": usage.ru_maxrss / 1024.0,
    }


def _cpu(pid: int, tid: int | None = None) -> float:
    """User + system CPU seconds of a running process, or of one of its threads (Linux)."""
    path = f"/proc/{pid}/stat" if tid is None else f"/proc/{pid}/task/{tid}/stat"
    with open(path) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks


def main(argv=None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rpm", type=float, nargs="+", default=[1000.0, 10000.0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--torque", type=float, default=500.0, help="N m (default 500)")
    ap.add_argument(
        "--life",
        choices=("on", "off", "both"),
        default="both",
        help="fatigue life monitoring (life_enabled): on, off, or both (the baseline)",
    )
    ap.add_argument(
        "--vibration",
        choices=("on", "off", "both"),
        default="off",
        help="the predicted accelerometer (vibration_enabled): on, off, or both; with "
        "both, each speed's runs alternate off / on --repeat times and the fall of the "
        "process's model seconds per CPU second is printed (median of the pairs)",
    )
    ap.add_argument("--repeat", type=int, default=1, help="runs of each setting")
    ap.add_argument(
        "--floor",
        action="store_true",
        help="also run the stand-ins of benchmarks/node_floor.py (io: the node without its "
        "pipeline; bare: a plain rclpy node with the same I/O; timer: an rclpy timer alone; "
        "sleep: a Python loop waking at 100 Hz), alternating with the twin, and print the "
        "medians of each",
    )
    args = ap.parse_args(argv)
    # the caller's ROS_DOMAIN_ID when set (engineers sharing a machine each have one),
    # else a random domain
    domain = int(os.environ.get("ROS_DOMAIN_ID") or random.SystemRandom().randint(1, 101))
    lifes = {"on": [True], "off": [False], "both": [False, True]}[args.life]
    vibs = {"on": [True], "off": [False], "both": [False, True]}[args.vibration]
    stand_ins = ("twin", "io", "bare", "timer", "sleep") if args.floor else ("twin",)
    rows = [
        measure(rpm, args.seconds, args.torque, domain, life, vib, who)
        for rpm in args.rpm
        for life in lifes
        for _ in range(max(args.repeat, 1))
        for vib in vibs
        for who in stand_ins
    ]
    print(
        f"{'rpm':>8} {'life':>5} {'vib':>4} {'process':>7} {'cpu_%':>7} {'main_%':>7} "
        f"{'rtf':>7} {'lag_s':>7} {'rate_hz':>8} {'peak_MB':>8}"
    )
    for r in rows:
        print(
            f"{r['rpm']:8.0f} {'on' if r['life'] else 'off':>5} "
            f"{'on' if r['vibration'] else 'off':>4} {r['stand_in']:>7} {r['cpu_%']:7.1f} "
            f"{r['main_%']:7.1f} {r['rtf']:7.2f} {r['lag_s']:7.3f} {r['rate_hz']:8.1f} "
            f"{r['peak_MB']:8.1f}"
        )
    if args.floor:
        for rpm in args.rpm:
            for life in lifes:
                line = []
                for who in stand_ins:
                    mine = [
                        r["cpu_%"]
                        for r in rows
                        if (r["rpm"], r["life"], r["stand_in"]) == (rpm, life, who)
                        and (r["rate_hz"] > 1.0 or who not in OUTPUTS)
                    ]
                    if mine:
                        line.append(f"{who} {statistics.median(mine):.1f} %")
                print(
                    f"{rpm:8.0f} rpm, life {'on' if life else 'off'}: CPU, median of "
                    f"{max(args.repeat, 1)}: {', '.join(line)}"
                )
    if len(vibs) == 2 and not args.floor:
        # the whole process's CPU per model second, with against without (each pair run
        # one after the other): the twin's real-time factor as the machine pays it
        for rpm in args.rpm:
            for life in lifes:
                mine = [r for r in rows if r["rpm"] == rpm and r["life"] == life]
                pairs = list(zip(mine[::2], mine[1::2]))
                # a run whose node published nothing (it did not come up) is no figure
                falls = [
                    100 * (1 - off["cpu_%"] / on["cpu_%"])
                    for off, on in pairs
                    if min(off["rate_hz"], on["rate_hz"]) > 1.0 and on["cpu_%"] > 0
                ]
                if len(falls) < len(pairs):
                    print(f"{rpm:8.0f} rpm: {len(pairs) - len(falls)} pair(s) left out: no output")
                if not falls:
                    continue
                print(
                    f"{rpm:8.0f} rpm, life {'on' if life else 'off'}: vibration costs "
                    f"{statistics.median(falls):.1f} % of the process's real-time factor "
                    f"(pairs: {', '.join(f'{x:.1f}' for x in falls)})"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""A fleet of twins on one machine: one process per twin against several twins per process.

For each fleet size N (default 1, 8, 16) the twins ``/gb0`` ... ``/gb<N-1>`` (wall
clock, outputs at 100 Hz, default parameters: life monitoring on) are run in two ways:

* ``each``: one node process per twin (``python -m planetary_twin.ros.node``);
* ``shared``: ``planetary-twin fleet --processes P`` (P: --processes, default the CPUs),
  the twins shared out over P processes, each running its share on one executor.

This script feeds every twin its speed and torque at 100 Hz (its own publishers; the
twins' outputs are taken in batches, no callback per message) and after a warm-up
measures over a few seconds:

* cpu_%         CPU time of the twins' processes / wall time (100 % = one core), in
                all and per twin;
* skipped_s     model time skipped after the warm-up (``lag_s_total`` of the model
                diagnostics grew by), per twin: the worst and the sum;
* forces_hz     mesh_forces received per second, per twin: the lowest;
* diag_hz       diagnostics reports per second per twin, told apart by the status name
                ``/gbI/planetary_twin: model`` (the lowest);
* rss_MB        resident memory of the twins' processes, in all and per twin;
* per run also: the model time skipped by each twin, each twin's real-time factor in
                its last window, and the CPU all the model time would have taken
                (CPU in all x twin-seconds / twin-seconds simulated): how short the
                machine is when twins skip.

``--param NAME:=VALUE`` (repeatable) sets a parameter of every twin
(``max_compute_fraction:=1.0``: the budget's share of the wall time).

``--memory``: resident memory of one shared process with 1, 4 and 8 twins, and the
memory per additional twin (the slope). ``--node``: the node alone at 100 rpm with life
monitoring on, three runs of each executor (EventsExecutor, the default, and the
SingleThreadedExecutor), the median. The load average of the machine is printed with
every table: the machine is shared, CPU figures mean little without it.

Usage (package importable, e.g. PYTHONPATH=.):
    python benchmarks/fleet_benchmark.py [--twins 1 8 16] [--rpm 1500] [--processes P]
        [--modes each shared] [--warmup 8] [--seconds 10] [--memory] [--node]
        [--node-only] [--param NAME:=VALUE ...]
Prints tables; asserts nothing (timings depend on the machine).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

RPM = 2 * math.pi / 60
PAGE = os.sysconf("SC_PAGE_SIZE")


def _cpu_s(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * PAGE / 1e6
    except OSError:
        return 0.0


def _children(pid: int) -> list:
    """``pid`` and its descendants (the fleet supervisor and its processes)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for t in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{t}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            pass
    return out


def _clean_stale_shm(domain: int) -> int:
    """Remove Fast DDS shared-memory ports of ``domain`` that no process maps; how many.

    A port file left by a killed process (``/dev/shm/fastrtps_port<N>``) was seen to
    leave the participant that later gets its port deaf: discovered by the others, it
    received nothing and its messages reached nobody. Ports of domain d are
    7400 + 250 d + 10 ... + 250 (the participants' unicast ports).
    """
    import glob

    low, high = 7400 + 250 * domain, 7400 + 250 * (domain + 1)
    mapped = set()
    for maps in glob.glob("/proc/[0-9]*/maps"):
        try:
            with open(maps) as f:
                mapped |= {line.split()[-1] for line in f if "/dev/shm/fastrtps_port" in line}
        except OSError:
            pass
    removed = 0
    for path in glob.glob("/dev/shm/fastrtps_port*"):
        digits = path.rsplit("port", 1)[1].split("_")[0]
        if not digits.isdigit() or not low <= int(digits) < high:
            continue
        base = f"/dev/shm/fastrtps_port{digits}"
        if base in mapped:
            continue
        for stale in (base, base + "_el", f"/dev/shm/sem.fastrtps_port{digits}_mutex"):
            try:
                os.unlink(stale)
                removed += stale == base
            except OSError:
                pass
    return removed


def _env() -> dict:
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
    )
    env.setdefault("ROS_DOMAIN_ID", "0")
    env.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="ptw_fleet_log_"))
    return env


def _die_with_parent() -> None:
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _start(mode: str, namespaces: list, processes: int, env: dict, extra: list) -> list:
    """Start the twins; return the Popen objects of the processes started."""
    quiet = {
        "stdout": subprocess.DEVNULL,
        "stderr": subprocess.DEVNULL,
        "env": env,
        "preexec_fn": _die_with_parent,  # a killed benchmark leaves no twin behind
    }
    params = ["-p", "output_rate_hz:=100.0", *extra]
    if mode == "each":
        return [
            subprocess.Popen(
                [sys.executable, "-m", "planetary_twin.ros.node", "--ros-args"]
                + ["-r", f"__ns:={ns}", *params],
                **quiet,
            )
            for ns in namespaces
        ]
    cmd = [sys.executable, "-m", "planetary_twin.cli", "fleet", "--namespaces"]
    cmd += [",".join(namespaces), "--processes", str(processes), "--ros-args", *params]
    return [subprocess.Popen(cmd, **quiet)]


class Feeder:
    """Publishes every twin's inputs and counts its outputs (batched takes, no callbacks)."""

    def __init__(self, namespaces: list) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from planetary_twin.ros.batched_inputs import BatchedInput

        self.Float64 = Float64
        self.DiagnosticArray = DiagnosticArray
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
        self.node = rclpy.create_node("ptw_fleet_benchmark", context=self.context)
        qos = QoSProfile(
            depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
        )
        self.namespaces = namespaces
        self.pubs = [
            (
                self.node.create_publisher(Float64, f"{ns}/input_speed", 10),
                self.node.create_publisher(Float64, f"{ns}/input_torque", 10),
            )
            for ns in namespaces
        ]
        self.forces = [
            BatchedInput(self.node, JointState, f"{ns}/mesh_forces", qos) for ns in namespaces
        ]
        self.diag = BatchedInput(self.node, DiagnosticArray, "/diagnostics", qos)
        self.names = {f"{ns}/planetary_twin: model": i for i, ns in enumerate(namespaces)}
        self.n_forces = [0] * len(namespaces)
        self.n_diag = [0] * len(namespaces)
        self.model: list = [{} for _ in namespaces]

    def ready(self) -> bool:
        return all(
            sp.get_subscription_count() > 0
            and tq.get_subscription_count() > 0
            and self.node.count_publishers(f"{ns}/mesh_forces") > 0
            for ns, (sp, tq) in zip(self.namespaces, self.pubs)
        )

    def _collect(self) -> None:
        from rclpy.serialization import deserialize_message

        for i, reader in enumerate(self.forces):
            self.n_forces[i] += len(reader.take_all())
        for data, _ in self.diag.take_all():
            msg = deserialize_message(data, self.DiagnosticArray)
            for s in msg.status:
                i = self.names.get(s.name)
                if i is not None:
                    self.n_diag[i] += 1
                    self.model[i] = {kv.key: kv.value for kv in s.values}

    def feed(self, seconds: float, speed: float, torque: float) -> None:
        t0 = time.monotonic()
        next_send = t0
        sp_msg, tq_msg = self.Float64(data=speed), self.Float64(data=torque)
        while time.monotonic() - t0 < seconds:
            for sp, tq in self.pubs:
                sp.publish(sp_msg)
                tq.publish(tq_msg)
            self._collect()
            next_send += 0.01
            time.sleep(max(0.0, next_send - time.monotonic()))

    def wait_ready(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self.ready():
            time.sleep(0.1)
        return self.ready()

    def lag(self) -> list:
        return [float(m.get("lag_s_total", "nan")) for m in self.model]

    def close(self) -> None:
        import rclpy

        for r in [*self.forces, self.diag]:
            r.destroy()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _stop(procs: list) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


class NoData(RuntimeError):
    """A twin published nothing during the warm-up: the run measures nothing."""


def measure_retry(*args, **kwargs) -> dict:
    """:func:`measure`, once more if a twin published nothing during the warm-up."""
    try:
        return measure(*args, **kwargs)
    except NoData as exc:
        print(f"({exc}; run again)", flush=True)
        return measure(*args, **kwargs)


def measure(
    mode: str,
    n: int,
    processes: int,
    rpm: float,
    torque: float,
    warmup: float,
    seconds: float,
    extra: list = (),
) -> dict:
    """Run ``n`` twins in ``mode``; return the figures of the fleet."""
    namespaces = [f"/gb{i}" for i in range(n)]
    env = _env()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR")})
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    _clean_stale_shm(int(env["ROS_DOMAIN_ID"]))
    feeder = Feeder(namespaces)  # joins the domain first (LOCALHOST discovery)
    procs = _start(mode, namespaces, processes, env, list(extra))
    try:
        if not feeder.wait_ready(300.0):
            raise RuntimeError(f"{mode} {n}: the twins did not come up")
        feeder.feed(warmup, rpm * RPM, torque)
        if min(feeder.n_forces) == 0:  # seen under load: a twin that hears nothing (DDS)
            raise NoData(f"{mode} {n}: no output from {feeder.n_forces.count(0)} twins")
        pids = [q for p in procs for q in _children(p.pid)]
        lag0, cpu0 = feeder.lag(), sum(_cpu_s(p) for p in pids)
        f0, d0 = list(feeder.n_forces), list(feeder.n_diag)
        self_cpu0 = time.process_time()
        load = os.getloadavg()[0]
        t0 = time.monotonic()
        feeder.feed(seconds, rpm * RPM, torque)
        wall = time.monotonic() - t0
        cpu = sum(_cpu_s(p) for p in pids) - cpu0
        self_cpu = time.process_time() - self_cpu0
        f1, d1 = list(feeder.n_forces), list(feeder.n_diag)
        rss = sum(_rss_mb(p) for p in pids)
        feeder.feed(1.2, rpm * RPM, torque)  # one more report carries the lag to the end
        skipped = [b - a for a, b in zip(lag0, feeder.lag())]
        rtf = [float(m.get("real_time_factor", "nan")) for m in feeder.model]
    finally:
        _stop(procs)
        feeder.close()
    return {
        "mode": mode,
        "twins": n,
        "processes": n if mode == "each" else min(processes, n),
        "cpu_all_%": 100.0 * cpu / wall,
        "cpu_twin_%": 100.0 * cpu / wall / n,
        "skipped_max_s": max(skipped),
        "skipped_sum_s": sum(skipped),
        "skipped_s": skipped,
        # the CPU all the model time would have taken, at the CPU per model second
        # simulated (the skipped time is measured between two 1 Hz reports: +-1 s)
        "cpu_needed_%": 100.0 * cpu / wall * n * wall / max(n * wall - sum(skipped), 1e-9),
        "rtf": rtf,
        "forces_min_hz": min((b - a) / wall for a, b in zip(f0, f1)),
        "diag_min_hz": min((b - a) / wall for a, b in zip(d0, d1)),
        "rss_all_MB": rss,
        "rss_twin_MB": rss / n,
        "load": load,
        "feeder_cpu_%": 100.0 * self_cpu / wall,
    }


def _fleet_table(rows: list) -> None:
    print(
        "| twins | mode | processes | CPU in all | CPU per twin | skipped, worst twin | "
        "skipped, sum | mesh_forces, lowest | diagnostics, lowest | RSS in all | "
        "RSS per twin | load avg | feeder CPU |"
    )
    print("|" + "---:|" * 13)
    for r in rows:
        print(
            f"| {r['twins']} | {r['mode']} | {r['processes']} | {r['cpu_all_%']:.0f} % | "
            f"{r['cpu_twin_%']:.1f} % | {r['skipped_max_s']:.3f} s | {r['skipped_sum_s']:.3f} s | "
            f"{r['forces_min_hz']:.1f} Hz | {r['diag_min_hz']:.2f} Hz | "
            f"{r['rss_all_MB']:.0f} MB | {r['rss_twin_MB']:.0f} MB | {r['load']:.1f} | "
            f"{r['feeder_cpu_%']:.0f} % |"
        )
    print(flush=True)


def memory(counts=(1, 4, 8), warmup: float = 5.0) -> None:
    """RSS of one shared process with 1, 4, 8 twins (fed at 100 rpm); the slope."""
    rows = []
    for n in counts:
        namespaces = [f"/gb{i}" for i in range(n)]
        env = _env()
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR")})
        feeder = Feeder(namespaces)
        procs = _start("shared", namespaces, 1, env, [])
        try:
            if not feeder.wait_ready(300.0):
                raise RuntimeError("the twins did not come up")
            feeder.feed(warmup, 100 * RPM, 500.0)
            rows.append((n, _rss_mb(procs[0].pid)))
        finally:
            _stop(procs)
            feeder.close()
    print("resident memory of one process hosting n twins (life on, fed at 100 rpm):")
    print("| twins | RSS | per twin |")
    print("|---:|---:|---:|")
    for n, rss in rows:
        print(f"| {n} | {rss:.0f} MB | {rss / n:.0f} MB |")
    (n0, r0), (n1, r1) = rows[0], rows[-1]
    print(
        f"memory per additional twin: {(r1 - r0) / (n1 - n0):.1f} MB "
        f"(({r1:.0f} - {r0:.0f}) MB / ({n1} - {n0}))\n",
        flush=True,
    )


def node_cpu(runs: int = 3, seconds: float = 10.0) -> None:
    """The node alone at 100 rpm, life on: CPU per executor, median of ``runs``."""
    print(
        "the node alone at 100 rpm, life on, inputs and outputs at 100 Hz "
        f"({seconds:g} s per run, median of {runs}):"
    )
    print("| executor | CPU, median | runs | mesh_forces | load avg |")
    print("|---|---:|---|---:|---:|")
    for kind in ("events", "single"):
        os.environ["PLANETARY_TWIN_EXECUTOR"] = kind
        rows = [
            measure_retry("each", 1, 1, 100.0, 500.0, 3.0, seconds, ["-p", "life_enabled:=true"])
            for _ in range(runs)
        ]
        cpus = [r["cpu_all_%"] for r in rows]
        print(
            f"| {kind} | {statistics.median(cpus):.1f} % | "
            f"{' / '.join(f'{c:.1f}' for c in cpus)} % | "
            f"{min(r['forces_min_hz'] for r in rows):.1f} Hz | "
            f"{' / '.join(format(r['load'], '.1f') for r in rows)} |",
            flush=True,
        )
    os.environ.pop("PLANETARY_TWIN_EXECUTOR", None)
    print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--twins", type=int, nargs="+", default=[1, 8, 16])
    ap.add_argument("--rpm", type=float, default=1500.0)
    ap.add_argument("--torque", type=float, default=500.0)
    ap.add_argument("--processes", type=int, default=len(os.sched_getaffinity(0)))
    ap.add_argument("--modes", nargs="+", choices=("each", "shared"), default=["each", "shared"])
    ap.add_argument("--warmup", type=float, default=8.0, help="s of inputs before measuring")
    ap.add_argument("--seconds", type=float, default=10.0, help="s measured")
    ap.add_argument("--memory", action="store_true", help="RSS per additional twin")
    ap.add_argument("--node", action="store_true", help="the node alone at 100 rpm")
    ap.add_argument("--node-only", action="store_true", help="only the node at 100 rpm")
    ap.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a parameter for every twin (repeatable), e.g. max_compute_fraction:=1.0",
    )
    args = ap.parse_args(argv)
    print(
        f"fleet benchmark {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: "
        f"{args.rpm:g} rpm, {args.torque:g} N m, inputs and outputs at 100 Hz, warm-up "
        f"{args.warmup:g} s, measured {args.seconds:g} s, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f}\n",
        flush=True,
    )
    if args.node or args.node_only:
        node_cpu()
    if args.node_only:
        return 0
    if args.memory:
        memory()
    rows = []
    for n in args.twins:
        for mode in args.modes:
            if mode == "shared" and n == 1 and "each" in args.modes:
                continue  # one twin in one process either way
            rows.append(
                measure_retry(
                    mode,
                    n,
                    args.processes,
                    args.rpm,
                    args.torque,
                    args.warmup,
                    args.seconds,
                    [x for p in args.param for x in ("-p", p)],
                )
            )
            _fleet_table(rows[-1:])
            print("skipped per twin [s]: " + " ".join(f"{x:.2f}" for x in rows[-1]["skipped_s"]))
            print(
                "real-time factor per twin, last window: "
                + " ".join(f"{x:.1f}" for x in rows[-1]["rtf"])
            )
            print(
                f"CPU the model time of all twins would take at this CPU per simulated "
                f"second: {rows[-1]['cpu_needed_%']:.0f} % ({os.cpu_count()} CPUs)"
            )
            print(flush=True)
    print("all runs:")
    _fleet_table(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())

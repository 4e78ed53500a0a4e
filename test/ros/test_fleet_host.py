"""A fleet of twins in one process (``planetary-twin fleet --processes 1``) over real DDS.

Three twins with their own parameters (hardware_id, recording) and one with a bad config
in one process, on the wall clock (the batched inputs and the EventsExecutor of a
production fleet). Each twin is fed its own torque; each must publish forces that
balance its own torque, and diagnostics under its own name and hardware_id. Then one
twin's inputs stop: it reports STALE while the others go on. The bad one never starts
and stops nobody. SIGINT ends the process with every recording finished.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from node_harness import (
    Driver,
    make_context,
    make_executor,
    own_domain,
    remove_new_shm,
    shm_segments,
    spin_until,
)

from planetary_twin.model import build_model, load_config

REPO = Path(__file__).resolve().parents[2]
SPEED = 20.0  # rad/s of the sun: about 190 rpm, the forces close to quasi-static
TORQUES = {"/gb0": 200.0, "/gb1": 400.0, "/gb2": 800.0}  # N m, one per twin
STALE = 3  # DiagnosticStatus.STALE
#: Longest wait from SIGINT to the end of the fleet process [s] (a hang guard).
STOP_WITHIN_S = 10.0


def _params(tmp_path: Path) -> Path:
    lines = [
        "/**:",
        "  ros__parameters:",
        "    output_rate_hz: 50.0",
        "    diagnostics_period_s: 0.25",
        "    staleness_timeout_s: 0.3",
        "    life_enabled: false",
    ]
    for i, ns in enumerate(TORQUES):
        lines += [
            f"{ns}/planetary_twin:",
            "  ros__parameters:",
            f'    hardware_id: "gearbox {i}"',
            f'    recording_path: "{tmp_path / f"gb{i}.mcap"}"',
        ]
    lines += ["/bad/planetary_twin:", "  ros__parameters:", '    config_file: "/no/such.yaml"']
    path = tmp_path / "fleet_params.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _sun_planet_total(msg) -> float:
    """Sum of the sun-planet mesh forces of one mesh_forces message [N]."""
    return sum(f for name, f in zip(msg.name, msg.effort) if name.startswith("sun_planet"))


def _finished_topics(path: Path) -> set:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, f"{path.name}: recording not finished (no summary)"
        counts = summary.statistics.channel_message_counts
        return {summary.channels[c].topic for c, n in counts.items() if n > 0}


def test_three_twins_in_one_process_keep_apart_and_survive_each_other(tmp_path):
    before = shm_segments()
    domain = own_domain(90)  # its own (node_harness.own_domain)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    proc = subprocess.Popen(
        [sys.executable, "-m", "planetary_twin.cli", "fleet", "--processes", "1"]
        + ["--namespaces", ",".join([*TORQUES, "/bad"]), "--params-file", str(_params(tmp_path))],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    context = make_context(domain)
    out = ""
    try:
        drivers = {ns: Driver(context, prefix=f"{ns}/") for ns in TORQUES}
        ex = make_executor(context, *(d.node for d in drivers.values()))
        probe = drivers["/gb0"].node
        assert spin_until(
            ex,
            lambda: all(
                probe.count_subscribers(f"{ns}/input_speed") > 0
                and probe.count_subscribers(f"{ns}/input_torque") > 0
                and probe.count_publishers(f"{ns}/mesh_forces") > 0
                for ns in TORQUES
            ),
            180.0,  # the first start compiles the kernels: slow on a loaded machine
        ), "the fleet's twins did not come up"
        assert probe.count_subscribers("/bad/input_speed") == 0

        def feed(namespaces, until, timeout_s=60.0):
            deadline = time.monotonic() + timeout_s
            next_send = time.monotonic()
            while time.monotonic() < deadline and not until():
                if time.monotonic() >= next_send:
                    for ns in namespaces:
                        drivers[ns].publish_inputs(SPEED, TORQUES[ns])
                    next_send += 0.01
                ex.spin_once(timeout_sec=0.005)
            return until()

        assert feed(
            TORQUES, lambda: all(len(d.received["mesh_forces"]) >= 75 for d in drivers.values())
        )

        # each twin balances its own torque: sum of the sun-planet forces along the
        # line of action times the sun's base radius, projected by cos(beta_b), is the
        # sun torque (steady state, the sun's inertia torque averages out)
        model = build_model(load_config("default"))
        r_bs, cos_beta_b = model.base_radius["sun"], model.cos_beta_b
        for ns, d in drivers.items():
            tail = d.received["mesh_forces"][-25:]  # after the start transient
            mean_total = sum(_sun_planet_total(m) for m in tail) / len(tail)
            expected = TORQUES[ns] / (r_bs * cos_beta_b)
            assert mean_total == pytest.approx(expected, rel=0.05), ns

        # each twin reports under its own name and hardware id; the bad one not at all
        diag = drivers["/gb0"].received["diagnostics"]
        ids = {s.name: s.hardware_id for a in diag for s in a.status}
        for i, ns in enumerate(TORQUES):
            assert ids.get(f"{ns}/planetary_twin: model") == f"gearbox {i}", ns
        assert not any(name.startswith("/bad/") for name in ids)

        # /gb1's inputs stop: it goes STALE, the others keep publishing and stay fresh
        counts = {ns: len(d.received["mesh_forces"]) for ns, d in drivers.items()}
        n_diag = len(diag)

        def stale(ns):
            for a in reversed(diag[n_diag:]):
                for s in a.status:
                    if s.name == f"{ns}/planetary_twin: inputs":
                        return s.level == bytes([STALE])
            return False

        others = ("/gb0", "/gb2")
        assert feed(
            others,
            lambda: (
                stale("/gb1")
                # fresh in their latest reports (a delivery hiccup over the 0.3 s timeout
                # makes one report STALE now and then on a busy machine: seen once)
                and not any(stale(ns) for ns in others)
                and all(
                    len(drivers[ns].received["mesh_forces"]) >= counts[ns] + 50 for ns in others
                )
            ),
        ), "the other twins stopped or went STALE with /gb1's inputs, or /gb1 stayed fresh"
        assert proc.poll() is None, "the fleet process ended"
        for d in drivers.values():
            d.destroy()
        ex.shutdown()
    finally:
        rclpy.try_shutdown(context=context)
        took = None
        if proc.poll() is None:
            t0 = time.monotonic()
            proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=60)  # a hang guard, not a timing
            took = None if "t0" not in locals() else time.monotonic() - t0
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        remove_new_shm(before)
    assert "/bad/planetary_twin: cannot start" in out and "/no/such.yaml" in out, out
    assert proc.returncode == 1, out  # one twin could not start
    # SIGINT ends the fleet (issue 18: within 2 s, recordings finished); the bound
    # here is generous for a loaded machine, as the node's (test_node_hangs)
    assert took is not None and took < STOP_WITHIN_S, f"SIGINT -> exit in {took} s:\n{out}"
    assert "Traceback" not in out and "Exception in" not in out, out  # a quiet end
    for i in range(len(TORQUES)):
        topics = _finished_topics(tmp_path / f"gb{i}.mcap")
        assert {f"/gb{i}/input_torque", f"/gb{i}/mesh_forces", "/diagnostics"} <= topics


def _spin(host, until, deadline):
    while not until() and time.monotonic() < deadline:
        host.executor.spin_once(timeout_sec=0.05)
        host._reap()
    return until()


def test_a_twin_that_fails_while_running_is_taken_out_alone():
    """In one process (FleetHost, no subprocess): both twins ticked by one shared timer
    (on /a, the first), the first of each wake-up turning; /a's tick raises; /a
    publishes a last ERROR diagnostic and is taken out, /b goes on ticking, on a shared
    timer of its own now, and follows a change of its output rate."""
    from rclpy.parameter import Parameter

    from planetary_twin.ros.fleet_host import FleetHost

    before = shm_segments()
    context = make_context()
    host = None
    try:
        host = FleetHost(["/a", "/b"], context)
        a, b = host.twins["/a"], host.twins["/b"]
        assert host.shared_tick.groups == [(0.01, [a, b])]  # one timer, 100 Hz, in order
        assert a._timer is None and b._timer is None  # their own timers handed over
        deadline = time.monotonic() + 30.0  # a hang guard
        assert _spin(
            host, lambda: min(a.published["diagnostics"], b.published["diagnostics"]) > 0, deadline
        ), "the shared timer did not tick both twins"
        # each wake-up ticks both, the first of them turning (a fixed order would give
        # the last twin what the first leaves of the pooled budget every time)
        order: list = []
        for twin in (a, b):
            twin.tick = lambda *args, _t=twin, _tick=twin.tick: (order.append(_t), _tick(*args))
        assert _spin(host, lambda: len(order) >= 8, deadline)
        wakeups = [order[i : i + 2] for i in range(0, 8, 2)]
        assert all(set(w) == {a, b} for w in wakeups), wakeups
        assert all(x[0] is not y[0] for x, y in zip(wakeups, wakeups[1:])), wakeups
        del a.tick, b.tick

        def boom(*_args, **_kwargs):
            raise RuntimeError("boom")

        a.pipeline.tick = boom
        diag_a = a.published["diagnostics"]
        assert _spin(host, lambda: "/a" in host.failed, deadline)
        assert "boom" in host.failed["/a"], host.failed
        assert list(host.twins) == ["/b"]
        assert host.shared_tick.groups == [(0.01, [b])]  # the timer moved off /a's node
        assert a.published["diagnostics"] == diag_a + 1  # the last report, ERROR
        diag_b = b.published["diagnostics"]
        assert _spin(host, lambda: b.published["diagnostics"] > diag_b, deadline), (
            "/b stopped with /a"
        )
        assert host.status() == 1

        # a new output rate: the twin is regrouped (between callbacks), not given a
        # timer of its own besides the shared one
        assert b.set_parameters([Parameter("output_rate_hz", value=50.0)])[0].successful
        host._reap()
        assert host.shared_tick.groups == [(0.02, [b])] and b._timer is None
        wakeups = host.shared_tick.wakeups
        assert _spin(host, lambda: host.shared_tick.wakeups > wakeups + 2, deadline)
    finally:
        if host is not None:
            host.close()
        rclpy.try_shutdown(context=context)
        remove_new_shm(before)


def test_twins_on_sim_time_keep_their_own_timers_in_a_shared_process(tmp_path, capfd):
    """/wall on the wall clock is ticked by the shared timer; /sim, on sim time (a
    parameter file keyed by its name), keeps its own timer on its /clock and its 1/n
    share of the thread. /wall's max_compute_fraction 1.0 is warned about (a fleet
    process at 1.0 falls behind), /sim's default is not."""
    from planetary_twin.ros.fleet_host import FleetHost

    params = tmp_path / "sim.yaml"
    params.write_text(
        "/sim/planetary_twin:\n  ros__parameters:\n    use_sim_time: true\n"
        "/wall/planetary_twin:\n  ros__parameters:\n    max_compute_fraction: 1.0\n"
    )
    before = shm_segments()
    context = rclpy.Context()
    rclpy.init(
        context=context,
        args=["fleet", "--ros-args", "--params-file", str(params)],
        domain_id=own_domain(91),
    )
    host = None
    try:
        host = FleetHost(["/wall", "/sim"], context)
        wall, sim = host.twins["/wall"], host.twins["/sim"]
        assert sim.uses_sim_time and not wall.uses_sim_time
        assert host.shared_tick.groups == [(0.01, [wall])]
        assert wall._timer is None and sim._timer is not None
        assert sim.compute_share == 0.5
        warned = [
            line
            for line in capfd.readouterr().err.splitlines()
            if "max_compute_fraction 1 leaves" in line
        ]
        assert len(warned) == 1 and "/wall/planetary_twin" in warned[0], warned
        assert _spin(host, lambda: wall.published["diagnostics"] > 0, time.monotonic() + 30)
        assert sim.published["diagnostics"] == 0  # no /clock: its timer never fires
    finally:
        if host is not None:
            host.close()
        rclpy.try_shutdown(context=context)
        remove_new_shm(before)

"""``planetary-twin play`` and ``watch`` against a running twin, over real DDS.

Three processes, as a user runs them: a twin node in the namespace /gbt on sim time,
``watch --namespace gbt --json`` printing its windows, and ``play`` feeding it the
bundled bag with ``/clock`` at twice the recorded pace. The windows ``watch`` prints are
the twin's: shares summing to 1, Kγ = N max share, planets 1 and 3 carrying most of the
load (the default gearbox's 200 µm error on planet 1: 0.477 and 0.451 over the bag,
README), a max dynamic load ratio above 1 on a named mesh, the twin's diagnostics.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from node_harness import own_domain
from repo_files import BAG

MESHES = {f"{k}_planet_{j}" for k in ("sun", "ring") for j in range(1, 5)}


def _env() -> dict:
    # a ROS domain of its own: every process here is a child (node_harness.own_domain)
    env = dict(os.environ, ROS_DOMAIN_ID=str(own_domain(80)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "planetary_twin.cli", *args]


def test_play_feeds_a_running_twin_and_watch_shows_its_windows(tmp_path):
    node_log = (tmp_path / "node.log").open("w")
    node = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "planetary_twin.ros.node",
            "--ros-args",
            "-r",
            "__ns:=/gbt",
            "-p",
            "use_sim_time:=true",
            "-p",
            "skip_ahead:=false",
        ],
        env=_env(),
        stdout=node_log,
        stderr=subprocess.STDOUT,
        text=True,
    )
    watch = subprocess.Popen(
        _cli("watch", "--namespace", "gbt", "--json", "--count", "3", "--timeout", "240"),
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # play only once watch has matched the twin's publisher: the outputs are volatile, a
    # window published before the match is lost (in a full-suite run the match took
    # over 2 s, and watch saw only the bag's last window)
    found = threading.Event()
    err_lines: list[str] = []

    def read_err() -> None:
        for line in watch.stderr:
            err_lines.append(line)
            if line.startswith("watch: a twin publishes /gbt/load_sharing"):
                found.set()

    reader = threading.Thread(target=read_err, daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 240
        while not found.wait(0.5):
            assert time.monotonic() < deadline and watch.poll() is None, "".join(err_lines)
        time.sleep(1.0)  # and the twin's side of the match
        play = subprocess.run(
            _cli(
                "play", str(BAG), "--namespace", "/gbt", "--clock", "--rate", "2", "--wait", "120"
            ),
            env=_env(),
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert play.returncode == 0, play.stdout + play.stderr
        assert play.stdout.startswith("played 501 frames"), play.stdout
        assert "into /gbt/input_speed and /gbt/input_torque with /clock" in play.stderr
        watch.wait(timeout=300)  # beyond watch's own --timeout 240
    finally:
        for proc in (watch, node):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        reader.join(timeout=5)
        node_log.close()
    out = watch.stdout.read() if watch.stdout else ""
    log = (tmp_path / "node.log").read_text()
    assert watch.returncode == 0, out + "".join(err_lines) + log
    rows = [json.loads(line) for line in out.splitlines()]
    assert len(rows) == 3
    for row in rows:
        shares = row["shares"]
        assert sum(shares) == pytest.approx(1.0, abs=1e-9)
        assert row["kgamma"] == pytest.approx(4 * max(shares), rel=1e-9)
        assert shares[0] + shares[2] > 0.8  # planets 1 and 3 carry the load
        assert row["max_dlr"] > 1.0 and row["max_dlr_mesh"] in MESHES
    # windows of 1 s on the bag's clock, in order
    ends = [row["t_s"] for row in rows]
    assert ends == sorted(ends) and all(
        b - a == pytest.approx(1.0, abs=0.02) for a, b in zip(ends, ends[1:])
    )
    # the twin's diagnostics (from the second window on: they follow load_sharing)
    assert {"load sharing", "dynamic load", "model", "inputs"} <= set(rows[-1]["diagnostics"])
    assert rows[-1]["diagnostics"]["load sharing"] == "ERROR"  # Kγ ≈ 2 > kgamma_error 1.3


def test_play_without_a_twin_says_so_in_one_line():
    play = subprocess.run(
        _cli("play", str(BAG), "--namespace", "nobody_here", "--wait", "1"),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert play.returncode == 1
    assert play.stderr.strip().splitlines()[-1] == (
        "error: play: no twin subscribes to /nobody_here/input_speed after 1 s: start one "
        "(planetary-twin node) or check --namespace"
    )

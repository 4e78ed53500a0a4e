"""``planetary-twin demo``: the live twin end to end (node process, bag over DDS, SIGINT).

The live run plays the bundled bag (5 s) at real-time pace into a node process and
summarizes the node's recording; the same summary code applied to the offline replay
of the same bag (planetary_twin.replay.bag_replay.replay_bag) must agree within:

* planet shares: 0.01 absolute (each window mean, and their duration-weighted mean);
* Kγ: 0.02 absolute;
* max dynamic load ratio: 5 % relative for the worst mesh, 0.15 absolute per mesh of
  the planets that carry load; the meshes of a planet in and out of contact (planets 2
  and 4, shares ~0.04) only bounded by the worst mesh: their peaks are impacts, and
  under load (the live node skipping a few ms of model time, an input stamped one clock
  step late) they were seen to differ by up to 0.6 (0.95 live against 0.74 offline in
  one window, 1.37 against 0.74 in another).

Why not the 1e-6 of test_node_replay.py: here the bag is played at real-time pace
over DDS, so /clock and the inputs are separate topics whose delivery order is not
guaranteed; an input may be stamped one clock step (10 ms) early or late, and the node
may skip ahead if the machine cannot keep up. In practice (2 cores) the node receives
every input at its recorded time and the two agree to the last bit, except for one
effect that is not the demo's: the model's results differ slightly between a process
that compiled the numba kernels and one that loaded them from the cache (seen: share
1.8e-5, window Kγ 4e-4, and the max DLR of the lightly loaded meshes, a sensitive
peak value, by up to 0.08), hence the absolute per-mesh DLR tolerance.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import node_harness  # isolated ROS environment: log dir, domain id
import pytest

from planetary_twin.cli import main
from planetary_twin.replay import demo_report
from planetary_twin.replay.bag_replay import replay_bag
from planetary_twin.ros import demo
from planetary_twin.twin.pipeline import PipelineSettings

REPO = Path(__file__).resolve().parents[2]
SHARE_TOL = 0.01
KGAMMA_TOL = 0.02
DLR_REL = 0.05
DLR_ABS = 0.15


def _gone(pid: int, within_s: float = 10.0) -> bool:
    """True once process ``pid`` no longer exists (or is a zombie of ours)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split(") ")[1][0] == "Z":
                    return True
        except OSError:
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """One live demo run through the CLI (--json), and its output folder."""
    out = tmp_path_factory.mktemp("demo") / "run"
    import io
    from contextlib import redirect_stderr, redirect_stdout

    stdout, stderr = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    with redirect_stdout(stdout), redirect_stderr(stderr):
        code = main(["demo", "--json", "--out", str(out)])
    wall = time.monotonic() - t0
    assert code == 0, stderr.getvalue()
    strict = {"parse_constant": lambda c: pytest.fail(f"non-strict JSON constant {c}")}
    return json.loads(stdout.getvalue(), **strict), stderr.getvalue(), out, wall


@pytest.fixture(scope="module")
def offline(tmp_path_factory):
    """The offline replay of the bundled bag, and the same summary of its output."""
    path = tmp_path_factory.mktemp("offline") / "offline.mcap"
    result = replay_bag(demo.bundled_bag(), path, PipelineSettings(statistics_window_s=1.0))
    series = demo_report.read_recording(path)
    return result, series, demo_report.summarize(series)


def test_live_demo_matches_offline_replay(live, offline):
    s, progress, out, wall = live
    replay, off_series, off = offline
    assert "node up after" in progress and "window ending at t =  6.00 s" in progress
    assert s["windows"] == len(replay["windows"]) == 5
    assert s["reached_end"] and s["node_exit"] == 0
    # every input sample the player sent was received and recorded by the node
    assert s["messages"]["/input_speed"] == s["inputs_sent"]["speed"] == 501
    assert s["messages"]["/input_torque"] == s["inputs_sent"]["torque"] == 501
    # the shared summary code reproduces replay_bag's own summary exactly
    assert off["planet_share"] == pytest.approx(replay["planet_share"], abs=1e-12)
    assert off["kgamma"] == pytest.approx(replay["kgamma"], abs=1e-12)
    assert off["max_dlr_overall"] == pytest.approx(replay["max_dlr"], rel=1e-12)
    # live against offline, within the documented tolerance
    assert s["planet_share"] == pytest.approx(replay["planet_share"], abs=SHARE_TOL)
    assert s["kgamma"] == pytest.approx(replay["kgamma"], abs=KGAMMA_TOL)
    assert s["kgamma_max"] == pytest.approx(replay["kgamma_max"], abs=KGAMMA_TOL)
    assert s["max_dlr_overall"] == pytest.approx(replay["max_dlr"], rel=DLR_REL)
    assert s["max_dlr"].keys() == off["max_dlr"].keys()
    # per mesh: the meshes of the planets that carry load agree within DLR_ABS; those of
    # a planet that is in and out of contact (share < half the equal share: planets 2
    # and 4 behind the 200 um error) are a vibro-impact, whose peaks depend on the
    # sample timing at the microsecond level, so they are only bounded by the worst mesh
    n = len(off["planet_share"])
    for mesh, value in off["max_dlr"].items():
        planet = int(mesh.rsplit("_", 1)[1]) - 1
        if off["planet_share"][planet] >= 0.5 / n:
            assert s["max_dlr"][mesh] == pytest.approx(value, abs=DLR_ABS), mesh
        else:
            assert 0.0 <= s["max_dlr"][mesh] <= replay["max_dlr"] * (1 + DLR_REL), mesh
    assert sum(share >= 0.5 / n for share in off["planet_share"]) == 2  # 1 and 3 compared
    live_series = demo_report.read_recording(s["recording"])
    assert live_series.t_s == pytest.approx([w["end_s"] for w in replay["windows"]], abs=1e-9)
    for got, win in zip(live_series.shares, replay["windows"]):
        assert got == pytest.approx(win["planet_share"], abs=SHARE_TOL)
    # the node's performance figures come from its diagnostics
    assert s["rtf"] > 0 and s["rtf_min"] > 0
    assert s["lag_s"] >= 0.0
    assert s["levels"]["/planetary_twin: load sharing"] == "ERROR"  # the 200 um error
    # files
    assert Path(s["recording"]) == out.resolve() / "twin.mcap"
    assert Path(s["figure"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert Path(s["figure"]).stat().st_size > 20_000
    text = demo.format_summary(s)
    for word in ("Kγ", "real-time factor", "recording:", "figure:", "sun mesh"):
        assert word in text


def test_recording_is_readable_by_rosbags_and_mcap_ros2(live):
    s = live[0]
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    count = 0
    with open(s["recording"], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for _, _channel, _, _msg in reader.iter_decoded_messages():
            count += 1
    assert count == sum(s["messages"].values())
    from rosbags.highlevel import AnyReader  # strict about CDR sizes

    topics = set()
    with AnyReader([Path(s["recording"])]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            topics.add(conn.topic)
    assert topics >= {
        "/input_speed",
        "/input_torque",
        "/mesh_forces",
        "/mesh_forces/max",
        "/load_sharing",
        "/diagnostics",
    }


def test_node_that_exits_at_start_gives_a_clear_error(tmp_path):
    lines = []
    with pytest.raises(demo.DemoError, match="exited with status 2 before coming up") as e:
        demo.run_demo(
            tmp_path / "bad",
            extra_ros_args=["-p", "kgamma_warn:=3.0", "-p", "kgamma_error:=2.0"],
            say=lines.append,
        )
    assert "kgamma_warn" in str(e.value)  # the node's own reason, from its log


SILENT_NODE = (
    "import signal, time; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "time.sleep(120)"
)


def test_node_that_never_comes_up_is_stopped(tmp_path):
    lines = []
    with pytest.raises(demo.DemoError, match="did not come up within 2 s"):
        demo.run_demo(
            tmp_path / "silent",
            node_timeout_s=2.0,
            say=lines.append,
            # SIGINT's default handler, whatever the disposition inherited (a run started
            # in the background ignores SIGINT: the stop then waited its 20 s for nothing)
            command=[sys.executable, "-c", SILENT_NODE],
        )
    pid = int(re.search(r"pid (\d+)", "\n".join(lines)).group(1))
    assert _gone(pid)


def _start_demo_process(out: Path):
    # a ROS domain of its own (twice a matched node here got nothing: "reached t = 0.000 s")
    domain = node_harness.own_domain(50)
    env = dict(
        os.environ,
        PYTHONUNBUFFERED="1",
        PYTHONPATH=os.pathsep.join([str(REPO)] + sys.path),
        ROS_DOMAIN_ID=str(domain),
    )
    return subprocess.Popen(
        [sys.executable, "-m", "planetary_twin.cli", "demo", "--out", str(out)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        stdin=subprocess.DEVNULL,
    )


def _read_until(proc, pattern: str, timeout_s: float = 40.0) -> str:
    seen = ""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen += line
        if re.search(pattern, line):
            return seen
    raise AssertionError(f"{pattern!r} not seen in:\n{seen}")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_demo_leaves_no_node_behind(tmp_path, sig):
    proc = _start_demo_process(tmp_path / "run")
    try:
        # the first window the demo prints (its end depends on when the node took the
        # first samples: 2.00 s on a quiet machine, 2.08 s seen when it started late)
        seen = _read_until(proc, r"window ending at t = +\d+\.\d\d s")
        pid = int(re.search(r"pid (\d+)", seen).group(1))
        proc.send_signal(sig)
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    # SIGINT: the demo stops the node itself; SIGKILL: the kernel tells the node
    # (PR_SET_PDEATHSIG -> SIGTERM), which finishes its recording and exits
    info = f"demo exit {proc.returncode}, output:\n{seen}{rest}"
    log = tmp_path / "run" / "node.log"
    info += f"\nnode log:\n{log.read_text() if log.exists() else '(none)'}"
    assert _gone(pid, 20.0), f"node {pid} still running; {info}"
    if sig == signal.SIGINT:
        assert proc.returncode == 130, info
        assert "interrupted" in rest, info
    series = demo_report.read_recording(tmp_path / "run" / "twin.mcap")  # finished file
    assert 1 <= len(series.t_s) < 5, info

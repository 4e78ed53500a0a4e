"""The node as a separate process (python -m planetary_twin.ros.node), and its recording."""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from node_harness import (
    DOMAIN_ID,
    Driver,
    make_context,
    make_executor,
    own_domain,
    remove_new_shm,
    shm_segments,
    sim_twins,
    spin_until,
)

REPO = Path(__file__).resolve().parents[2]
MS = 1_000_000
T0 = 500 * 1_000_000_000


def _env(domain: int = DOMAIN_ID):
    paths = [p or os.getcwd() for p in sys.path] + [str(REPO)]
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join(paths),
        ROS_DOMAIN_ID=str(domain),
        PYTHONUNBUFFERED="1",
    )
    return env


def _read(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None, "recording not finished (no summary)"
        return [(c.topic, m.log_time, msg) for _, c, m, msg in reader.iter_decoded_messages()]


def _drive_process(context, until, timeout_s=60.0):
    """Publish /clock and inputs (10 ms steps) until ``until(driver)`` holds."""
    driver = Driver(context)
    ex = make_executor(context, driver.node)
    try:
        assert spin_until(
            ex,
            lambda: (
                driver.node.count_subscribers("input_speed") > 0
                and driver.node.count_publishers("load_sharing") > 0
            ),
            timeout_s,
        )
        t = T0
        steps = 0
        deadline = time.monotonic() + timeout_s  # wall clock, whatever the machine's load
        while not until(driver) and time.monotonic() < deadline:
            driver.publish_clock(t)
            driver.publish_inputs(60.0, 400.0)
            ex.spin_once(timeout_sec=0.005)
            t += 10 * MS
            steps += 1
        return driver, until(driver)
    finally:
        ex.shutdown()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_separate_process_publishes_records_and_finishes_on_signal(tmp_path, sig):
    before = shm_segments()
    domain = own_domain(70 + int(sig))  # its own, per signal (node_harness.own_domain)
    rec = tmp_path / "twin.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "planetary_twin.ros.node",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
            "-p",
            "statistics_window_s:=0.1",
            "-p",
            f"recording_path:={rec}",
            "-p",
            "max_compute_fraction:=1.0",
        ],
        env=_env(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    context = make_context(domain)
    try:
        driver, ok = _drive_process(context, lambda d: len(d.received["load_sharing"]) >= 3)
        assert ok, "no load_sharing from the node process"
        n = len(driver.received["load_sharing"][-1].name) - 1
        assert sum(driver.received["load_sharing"][-1].effort[:n]) == pytest.approx(1.0)
        driver.destroy()
    finally:
        rclpy.try_shutdown(context=context)
        proc.send_signal(sig)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            remove_new_shm(before)
    assert proc.returncode == 0, out
    # the last log lines after the signal do not go to /rosout, whose context is gone
    assert "Failed to publish log message to rosout" not in out, out
    assert "recorded " in out  # the recording's closing line is still shown
    records = _read(rec)
    topics = {t for t, _, _ in records}
    assert {
        "/input_speed",
        "/input_torque",
        "/mesh_forces",
        "/mesh_forces/max",
        "/load_sharing",
        "/diagnostics",
    } <= topics
    speeds = [m.data for t, _, m in records if t == "/input_speed"]
    assert speeds and set(speeds) == {60.0}
    forces = [m for t, _, m in records if t == "/mesh_forces"]
    assert all(math.isfinite(x) for m in forces for x in m.effort)
    # log time = sim receive time: an input that arrives before the node's first /clock
    # (the driver's /clock and inputs travel on separate topics, in no set order) is
    # at 0, as rosbag2 records it; every output is at or after the clock's start
    early = {(t, log) for t, log, _ in records if log < T0}
    assert early <= {("/input_speed", 0), ("/input_torque", 0)}, early
    from rosbags.highlevel import AnyReader  # strict about CDR sizes

    with AnyReader([rec]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)


def test_process_with_bad_parameters_exits_with_an_error(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "planetary_twin.ros.node",
            "--ros-args",
            "-p",
            "kgamma_warn:=3.0",
            "-p",
            "kgamma_error:=2.0",
        ],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2  # an input error, as docs/cli.md says for every command
    assert "kgamma_warn" in res.stdout + res.stderr


@pytest.fixture
def twin_in_process():
    yield from sim_twins()


def test_unwritable_recording_path_logs_and_keeps_publishing(twin_in_process):
    run = twin_in_process(
        recording_path="/proc/planetary_twin_cannot_write_here.mcap", statistics_window_s=0.1
    )
    assert not run.twin.recording.active
    assert "cannot record" in run.twin.recording.failed
    run.run(T0, T0 + 250 * MS, 10 * MS, speed=50.0, torque=100.0)
    run.settle()
    assert len(run.driver.received["mesh_forces"]) > 10
    assert run.driver.received["load_sharing"]


def test_failing_disk_stops_recording_but_not_the_twin(twin_in_process, tmp_path):
    run = twin_in_process(recording_path=str(tmp_path / "r.mcap"), statistics_window_s=0.1)
    assert run.twin.recording.active
    rec = run.twin.recording._rec

    def full(*args, **kwargs):  # what the recorder reports on ENOSPC
        rec.error = "No space left on device"
        return False

    # the recorder's one writing routine, under write() (inputs) and write_many() (a
    # tick's outputs): patching write() alone left the outputs recorded, and the test
    # passed only when an input arrived before the run ended
    rec._write = full
    run.run(T0, T0 + 250 * MS, 10 * MS, speed=50.0, torque=100.0)
    run.settle()
    assert not run.twin.recording.active
    assert "No space left" in run.twin.recording.failed
    assert len(run.driver.received["mesh_forces"]) > 10


def test_in_process_recording_has_inputs_and_outputs(twin_in_process, tmp_path):
    path = tmp_path / "bag"  # a directory: a rosbag2 bag
    run = twin_in_process(recording_path=str(path), statistics_window_s=0.1)
    run.run(T0, T0 + 250 * MS, 10 * MS, speed=50.0, torque=100.0)
    run.settle()
    run.twin.close()
    files = sorted(path.glob("*.mcap"))
    assert files and (path / "metadata.yaml").exists()
    records = _read(files[0])
    counts = {}
    for topic, _, _ in records:
        counts[topic] = counts.get(topic, 0) + 1
    assert counts["/input_speed"] == 25 and counts["/input_torque"] == 25
    assert counts["/mesh_forces"] == run.twin.published["mesh_forces"]
    assert counts["/load_sharing"] == run.twin.published["load_sharing"]
    assert counts["/diagnostics"] == run.twin.published["diagnostics"]

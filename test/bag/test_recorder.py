"""MCAP recording: real files in tmp_path, read back with rosbags and mcap-ros2-support.

The DDS test uses real rclpy nodes over loopback, on a ROS_DOMAIN_ID taken from
PTW_TEST_DOMAIN_ID or drawn at random for the run.
"""

import os
import random
import signal
import struct
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from planetary_twin.bag import bag_metadata, cdr, recovery, schemas
from planetary_twin.bag.recorder import (
    McapRecorder,
    RecorderError,
    install_signal_handlers,
    resolve_topic,
)
from planetary_twin.twin.messages import RECORDED_TOPICS

os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="ptw_roslog_"))
ROOT = Path(__file__).resolve().parents[2]
STORE = get_typestore(Stores.ROS2_JAZZY)
NS = "/gearbox"
T0 = 1_700_000_000_000_000_000
MESHES = [
    "sun_planet_1",
    "sun_planet_2",
    "sun_planet_3",
    "ring_planet_1",
    "ring_planet_2",
    "ring_planet_3",
]

# rclpy builds the messages of the tests marked `with_rclpy` (as the node hands them
# over); the writer's own tests (refused records, signals, failures, concurrency, ...)
# write CDR bytes and run without it.
try:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message
    from rclpy_bag import serialize, write_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
except ImportError:
    rclpy = None
with_rclpy = pytest.mark.skipif(rclpy is None, reason="rclpy builds these messages")


def float64_cdr(value):
    return b"\x00\x01\x00\x00" + struct.pack("<d", value)


def joint_state(i, names=MESHES, position=True, velocity=True):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(T0 + i * 1_000_000, 10**9)
    msg.name = list(names)
    if position:
        msg.position = [1e-6 * (i + k) for k in range(len(names))]
    if velocity:
        msg.velocity = [-1e-3 * k for k in range(len(names))]
    msg.effort = [1000.0 + i + k for k in range(len(names))]
    return msg


def diagnostics(i):
    msg = DiagnosticArray()
    msg.header.stamp.sec = i
    msg.status = [
        DiagnosticStatus(
            level=bytes([i % 3]),
            name=f"planetary_twin: item {k}",
            message="ok",
            hardware_id="gearbox",
            values=[KeyValue(key="kgamma", value=f"{1 + i / 100:.3f}")],
        )
        for k in range(3)
    ]
    return msg


def record_twin_topics(rec, n):
    """Register the twin's topics under NS and write n rounds of every one of them."""
    topics = {resolve_topic(name, NS): t for name, t in RECORDED_TOPICS.items()}
    for topic, type_name in topics.items():
        qos = [bag_metadata.SENSOR_DATA] if "input" in topic else [bag_metadata.RELIABLE_10]
        rec.add_topic(topic, type_name, qos)
    for i in range(n):
        t = T0 + i * 1_000_000
        rec.write(f"{NS}/input_speed", float64_cdr(100.0 + i), t, t - 500)
        rec.write(f"{NS}/input_torque", serialize_message(Float64(data=50.0 + i)), t + 1)
        write_message(rec, f"{NS}/mesh_forces", joint_state(i), t + 2)
        write_message(rec, f"{NS}/mesh_forces/max", joint_state(i, velocity=False), t + 3)
        rec.write(
            f"{NS}/load_sharing",
            serialize(
                joint_state(i, ["planet_1", "planet_2", "planet_3", "kgamma"], False, False)
            ),
            t + 4,
        )
        write_message(rec, "/clock", Clock(clock=joint_state(i).header.stamp), t + 5)
        if i % 10 == 0:  # once per window
            write_message(rec, "/diagnostics", diagnostics(i), t + 6)
            write_message(rec, f"{NS}/life", joint_state(i), t + 7)
            write_message(rec, f"{NS}/calibration", joint_state(i), t + 8)
        if i == 0:  # an adoption of the calibrated errors
            write_message(rec, f"{NS}/calibration/adopted", joint_state(i), t + 9)
    return topics


def rosbags_read(path):
    """Every message of a bag directory or file, deserialized by rosbags."""
    out = []
    with AnyReader([Path(path)], default_typestore=STORE) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        for conn, stamp, raw in reader.messages():
            out.append((conn.topic, stamp, reader.deserialize(raw, conn.msgtype)))
    return counts, out


@with_rclpy
def test_bag_directory_reads_back_with_both_readers(tmp_path):
    bag = tmp_path / "run1"
    n = 60
    with McapRecorder(bag, chunk_size=8 * 1024) as rec:
        topics = record_twin_topics(rec, n)
    assert rec.status == "closed" and rec.error is None
    assert rec.stats.dropped == 0 and rec.stats.written == n * 6 + 3 * (n // 10) + 1
    # serialize_message's over-long JointStates (empty velocity) were cut
    assert rec.stats.trimmed >= n
    assert [p.name for p in rec.files] == ["run1_0.mcap"]
    assert (bag / "metadata.yaml").is_file()

    counts, msgs = rosbags_read(bag)
    per_window = ("/diagnostics", f"{NS}/life", f"{NS}/calibration")
    once = f"{NS}/calibration/adopted"
    # the vibration topics are registered, not written here (test/ros/test_node_vibration.py)
    unwritten = ("/vibration/", "/accelerometer")
    expected = {
        t: 0
        if any(u in t for u in unwritten)
        else n // 10
        if t in per_window
        else 1
        if t == once
        else n
        for t in topics
    }
    assert counts == {t: (ty, expected[t]) for t, ty in topics.items()}
    by_topic = {}
    for topic, stamp, msg in msgs:
        by_topic.setdefault(topic, []).append((stamp, msg))
    speeds = by_topic[f"{NS}/input_speed"]
    assert [m.data for _, m in speeds] == [100.0 + i for i in range(n)]
    assert [s for s, _ in speeds] == [T0 + i * 1_000_000 for i in range(n)]
    forces = by_topic[f"{NS}/mesh_forces/max"]
    assert list(forces[7][1].name) == MESHES
    assert list(forces[7][1].effort) == [1007.0 + k for k in range(6)]
    assert len(forces[7][1].velocity) == 0
    share = by_topic[f"{NS}/load_sharing"][3][1]
    assert list(share.name)[-1] == "kgamma" and len(share.position) == 0
    diag = by_topic["/diagnostics"][2][1]
    assert diag.status[1].values[0].value == "1.200"
    assert [s for _, s, _ in msgs] == sorted(s for _, s, _ in msgs)

    decoded = list(read_ros2_messages(str(bag / "run1_0.mcap")))
    assert len(decoded) == len(msgs)
    torque = [m.ros_msg.data for m in decoded if m.channel.topic == f"{NS}/input_torque"]
    assert torque == [50.0 + i for i in range(n)]
    assert all(m.schema.encoding == "ros2msg" for m in decoded)


@with_rclpy
def test_mcap_layout_is_rosbag2s(tmp_path):
    path = tmp_path / "single.mcap"
    with McapRecorder(path, chunk_size=4 * 1024) as rec:
        record_twin_topics(rec, 40)
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == "ros2" and "McapRecorder" in header.library
        summary = reader.get_summary()
        assert summary.statistics.message_count == rec.stats.written
        assert len(summary.chunk_indexes) == rec.stats.chunks > 3
        assert len(summary.schemas) == len(set(RECORDED_TOPICS.values()))
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == schemas.full_text(schema.name)
            assert schema.name.count("/msg/") == 1
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
            profiles = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert isinstance(profiles, list) and len(profiles) == 1
            p = profiles[0]
            assert p["reliability"] == ("best_effort" if "input" in channel.topic else "reliable")
            assert p["history"] == "keep_last" and p["durability"] == "volatile"
            assert set(p["deadline"]) == {"sec", "nsec"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        stored = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
        assert stored["version"] == 9 and stored["message_count"] == rec.stats.written
        seqs, last_time = {}, 0
        for _, channel, message in reader.iter_messages(log_time_order=True):
            assert message.log_time >= last_time
            last_time = message.log_time
            seqs.setdefault(channel.topic, []).append(message.sequence)
        assert all(s == list(range(1, len(s) + 1)) for s in seqs.values())
        _, channel, first = next(reader.iter_messages(topics=[f"{NS}/input_speed"]))
        assert first.publish_time == first.log_time - 500


@with_rclpy
@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_compression_variants(tmp_path, compression):
    path = tmp_path / f"{compression}.mcap"
    with McapRecorder(path, compression=compression, chunk_size=16 * 1024) as rec:
        record_twin_topics(rec, 100)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert {c.compression for c in chunks} == {"" if compression == "none" else compression}
    counts, msgs = rosbags_read(path)
    assert len(msgs) == rec.stats.written == sum(c for _, c in counts.values())
    assert len(list(read_ros2_messages(str(path)))) == len(msgs)


@with_rclpy
def test_split_by_size_and_duration(tmp_path):
    bag = tmp_path / "by_size"
    with McapRecorder(bag, chunk_size=8192, max_file_size=60_000) as rec:
        record_twin_topics(rec, 400)
    assert 4 <= len(rec.files) <= 10
    assert [p.name for p in rec.files] == [f"by_size_{i}.mcap" for i in range(len(rec.files))]
    total = 0
    for k, path in enumerate(rec.files):
        counts, msgs = rosbags_read(path)
        assert msgs
        if k in (0, len(rec.files) - 1):  # mcap-ros2-support compiles slowly per file
            assert len(list(read_ros2_messages(str(path)))) == len(msgs)
        total += len(msgs)
    assert total == rec.stats.written
    counts, msgs = rosbags_read(bag)
    assert len(msgs) == total
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [p.name for p in rec.files]
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"] == total

    bag = tmp_path / "by_time"
    with McapRecorder(bag, max_file_duration_s=0.05) as rec:  # 50 rounds of 1 ms
        record_twin_topics(rec, 120)
    assert len(rec.files) == 3
    assert len(rosbags_read(bag)[1]) == rec.stats.written


@with_rclpy
def test_serialize_message_trap_is_fixed():
    msg = joint_state(3, position=False, velocity=False)
    long = serialize_message(msg)
    exact = cdr.exact(long, "sensor_msgs/msg/JointState")
    assert len(long) - len(exact) == 8  # two empty float64[] after 4-aligned counts
    with pytest.raises(Exception, match="size mismatch"):
        STORE.deserialize_cdr(long, "sensor_msgs/msg/JointState")
    back = STORE.deserialize_cdr(exact, "sensor_msgs/msg/JointState")
    assert list(back.effort) == list(msg.effort)
    assert cdr.exact(exact, "sensor_msgs/msg/JointState") is exact  # already exact
    assert cdr.payload_length(long, "sensor_msgs/msg/JointState") == len(exact)
    with pytest.raises(cdr.CdrError):
        cdr.exact(exact[:-3], "sensor_msgs/msg/JointState")


@with_rclpy
def test_dds_raw_bytes_match_byte_for_byte(tmp_path, monkeypatch):
    """Payloads as a real raw=True subscription receives them over DDS."""
    from rclpy.node import Node

    domain = int(os.environ.get("PTW_TEST_DOMAIN_ID", random.randint(1, 101)))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    context.init(domain_id=domain)
    sent = [joint_state(1), joint_state(2, position=False, velocity=False), joint_state(3, [])]
    sent += [joint_state(4, ["planet_1", "kgamma"], False), JointState()]
    diag = [diagnostics(5), DiagnosticArray()]
    try:
        pub_node = Node("ptw_test_pub", context=context)
        sub_node = Node("ptw_test_sub", context=context)
        got = {"js": [], "diag": []}
        sub_node.create_subscription(JointState, "js", got["js"].append, 10, raw=True)
        sub_node.create_subscription(DiagnosticArray, "diag", got["diag"].append, 10, raw=True)
        pub_js = pub_node.create_publisher(JointState, "js", 10)
        pub_diag = pub_node.create_publisher(DiagnosticArray, "diag", 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(sub_node)
        deadline = time.monotonic() + 10
        while (
            pub_js.get_subscription_count() < 1 or pub_diag.get_subscription_count() < 1
        ) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        info = sub_node.get_publishers_info_by_topic("/js")
        for m in sent:
            pub_js.publish(m)
        for m in diag:
            pub_diag.publish(m)
        while (
            len(got["js"]) < len(sent) or len(got["diag"]) < len(diag)
        ) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
    finally:
        context.try_shutdown()
    assert len(got["js"]) == len(sent) and len(got["diag"]) == len(diag)
    assert str(info[0].topic_type_hash) == schemas.type_hash("sensor_msgs/msg/JointState")
    for msgs, raws, type_name in (
        (sent, got["js"], "sensor_msgs/msg/JointState"),
        (diag, got["diag"], "diagnostic_msgs/msg/DiagnosticArray"),
    ):
        for msg, raw in zip(msgs, raws):
            assert serialize(msg) == raw
            assert cdr.exact(serialize_message(msg), type_name) == raw
            assert cdr.exact(raw, type_name) is raw

    path = tmp_path / "raw.mcap"
    with McapRecorder(path) as rec:
        rec.add_topic("/js", "sensor_msgs/msg/JointState", [info[0].qos_profile])
        for i, m in enumerate(sent):
            write_message(rec, "/js", m, T0 + i)  # serialize_message path
        for i, raw in enumerate(got["js"]):
            rec.write("/js", raw, T0 + 100 + i)  # raw subscription path
    with open(path, "rb") as f:
        reader = make_reader(f)
        channel = next(iter(reader.get_summary().channels.values()))
        written = [m.data for _, _, m in reader.iter_messages()]
    assert written == got["js"] + got["js"]
    # what discovery reports (and rosbag2 records): no history, infinite durations
    offered = yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]
    assert offered["history"] == "unknown" and offered["reliability"] == "reliable"
    assert len(rosbags_read(path)[1]) == 2 * len(sent)


def test_refused_records_are_counted_not_raised(tmp_path):
    problems = []
    rec = McapRecorder(tmp_path / "r.mcap", on_error=problems.append)
    rec.add_topic("/a", "std_msgs/msg/Float64")
    assert rec.write("/a", float64_cdr(1.0), T0)
    assert not rec.write("/a", b"\x00\x01\x00\x00\x01", T0)  # truncated
    assert not rec.write("/a", b"\x00\x07\x00\x00" + bytes(8), T0)  # not plain CDR
    assert not rec.write("/b", float64_cdr(1.0), T0)  # unregistered
    assert not rec.write("/a", float64_cdr(1.0), -5)  # negative time
    assert rec.stats.dropped == 4 and rec.stats.invalid == 3 and rec.stats.written == 1
    assert any("/b" in p for p in problems) and any("invalid" in p for p in problems)
    with pytest.raises(ValueError):
        rec.add_topic("relative", "std_msgs/msg/Float64")
    with pytest.raises(ValueError):
        rec.add_topic("/a", "sensor_msgs/msg/JointState")
    with pytest.raises(schemas.SchemaError):
        rec.add_topic("/c", "no_such_msgs/msg/Thing")
    rec.close()
    rec.close()
    assert not rec.write("/a", float64_cdr(2.0), T0) and rec.stats.dropped == 5
    assert len(rosbags_read(tmp_path / "r.mcap")[1]) == 1


def test_write_many_and_exact_payloads_write_the_same_file(tmp_path):
    """A tick's outputs recorded together (write_many) and the twin's own exact payloads
    written unchecked (exact=True) give the file that one checked write per message
    gives, byte for byte; a bad record in a batch is dropped and counted alone."""
    from planetary_twin.twin import messages

    names = ["sun_planet_1", "ring_planet_1"]
    records = []
    for k in range(300):
        t = T0 + k * 10_000_000
        js = messages.encode_joint_state(t, names, [k, 1.0], [2.0, -0.0], [3.5, k * 0.1])
        records += [("/a", float64_cdr(k * 0.5), t, None), ("/j", js, t, t + 1)]
    files = []
    for mode in ("one by one", "batched", "batched exact"):
        (tmp_path / mode).mkdir()
        path = tmp_path / mode / "r.mcap"  # the same name: the metadata holds it
        rec = McapRecorder(path, chunk_interval_s=None, chunk_size=4096)
        rec.add_topic("/a", "std_msgs/msg/Float64")
        rec.add_topic("/j", "sensor_msgs/msg/JointState")
        if mode == "one by one":
            assert all(rec.write(*r) for r in records)
        else:
            for i in range(0, len(records), 3):  # batches of 3, as a tick's outputs
                assert rec.write_many(records[i : i + 3], exact=mode.endswith("exact")) == len(
                    records[i : i + 3]
                )
        rec.close()
        files.append(path.read_bytes())
    assert files[0] == files[1] == files[2] and rec.stats.chunks > 3
    rec = McapRecorder(tmp_path / "bad.mcap")
    rec.add_topic("/a", "std_msgs/msg/Float64")
    batch = [("/a", float64_cdr(1.0), T0, None), ("/a", b"\x00\x01\x00\x00\x01", T0, None)]
    assert rec.write_many(batch + [("/b", float64_cdr(2.0), T0, None)]) == 1
    assert rec.stats.dropped == 2 and rec.stats.invalid == 1 and rec.stats.written == 1
    rec.close()


def test_close_from_a_signal_handler_during_a_write_is_deferred(tmp_path, monkeypatch):
    rec = McapRecorder(tmp_path / "sig.mcap")
    rec.add_topic("/a", "std_msgs/msg/Float64")
    real = cdr.exact

    def interrupted(data, type_name):  # a signal handler runs in the middle of write()
        rec.close()
        assert rec.status == "recording"
        return real(data, type_name)

    monkeypatch.setattr(cdr, "exact", interrupted)
    assert rec.write("/a", float64_cdr(3.0), T0)
    assert rec.status == "closed"
    assert [m.data for _, _, m in rosbags_read(tmp_path / "sig.mcap")[1]] == [3.0]


def test_open_errors_name_the_path(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(RecorderError, match="a_file") as err:
        McapRecorder(blocker / "bag")
    assert err.value.path == blocker / "bag"
    with pytest.raises(RecorderError, match="already exists"):
        McapRecorder(tmp_path)
    import gc

    gc.collect()
    assert not (tmp_path / "metadata.yaml").exists()  # an existing directory is left alone
    (tmp_path / "old.mcap").write_bytes(b"")
    with pytest.raises(RecorderError, match="already exists"):
        McapRecorder(tmp_path / "old.mcap")
    if Path("/dev/full").exists():
        full = tmp_path / "full.mcap"
        full.symlink_to("/dev/full")
        with pytest.raises(RecorderError, match="full.mcap.*No space left"):
            McapRecorder(full, overwrite=True)
    with pytest.raises(ValueError):
        McapRecorder(tmp_path / "x.mcap", max_file_size=10**6)
    with pytest.raises(ValueError):
        McapRecorder(tmp_path / "y.mcap", compression="bz2")


CHILD = textwrap.dedent("""
    import resource, signal, struct, sys, time
    from planetary_twin.bag.recorder import McapRecorder, install_signal_handlers
    mode, path = sys.argv[1], sys.argv[2]
    if mode == 'fsize':
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, resource.RLIM_INFINITY))
    rec = McapRecorder(path, chunk_size=2048, chunk_interval_s=None,
                       on_error=lambda m: print('error', m, flush=True))
    rec.add_topic('/t/input_speed', 'std_msgs/msg/Float64')
    if mode == 'term':
        install_signal_handlers(rec)
    chunks = 0
    try:
        for i in range(1, 400000):
            ok = rec.write('/t/input_speed', b'\\0\\1\\0\\0' + struct.pack('<d', i),
                           1700000000000000000 + i * 1000)
            if rec.stats.chunks != chunks:
                chunks = rec.stats.chunks
                print('chunks', chunks, rec.stats.written, flush=True)
            if mode == 'fsize' and i == 3000:
                break
            if i % 100 == 0:
                time.sleep(0.002)
    finally:
        rec.close()
        s = rec.stats
        print('closed', s.written, s.dropped, rec.status, rec.error is not None, flush=True)
""")


def run_child(tmp_path, mode, path, stop_after_chunks=None, sig=None):
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, str(script), mode, str(path)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    try:
        if stop_after_chunks is not None:
            for line in proc.stdout:
                lines.append(line.split())
                if line.startswith("chunks") and int(line.split()[1]) >= stop_after_chunks:
                    proc.send_signal(sig)
                    break
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    lines += [line.split() for line in out.splitlines()]
    return proc.returncode, lines, err


def test_sigterm_finishes_the_file(tmp_path):
    path = tmp_path / "term.mcap"
    code, lines, err = run_child(tmp_path, "term", path, 4, signal.SIGTERM)
    assert code == 128 + signal.SIGTERM, err
    closed = [x for x in lines if x[0] == "closed"][0]
    assert closed[3] == "closed"
    counts, msgs = rosbags_read(path)  # rosbags needs a finished file
    assert len(msgs) == int(closed[1]) > 0
    assert [m.data for _, _, m in msgs] == [float(i) for i in range(1, len(msgs) + 1)]


def test_sigkill_leaves_every_complete_chunk_readable(tmp_path):
    bag = tmp_path / "killed"
    code, lines, err = run_child(tmp_path, "kill", bag, 6, signal.SIGKILL)
    assert code == -signal.SIGKILL
    last = [x for x in lines if x[0] == "chunks"][-1]
    chunks, written = int(last[1]), int(last[2])
    damaged = bag / "killed_0.mcap"
    with pytest.raises(Exception):  # noqa: B017 (rosbags' own error types)
        rosbags_read(damaged)  # no footer: rosbags refuses it
    found = recovery.scan(damaged)
    assert not found.finished and found.chunks >= chunks
    values = [struct.unpack("<d", m.data[4:])[0] for m in found.messages]
    assert len(values) >= written
    assert values == [float(i) for i in range(1, len(values) + 1)]  # a gapless prefix

    results = recovery.recover_bag(bag)
    assert len(results["killed_0.mcap"].messages) == len(values)
    counts, msgs = rosbags_read(bag)
    assert counts == {"/t/input_speed": ("std_msgs/msg/Float64", len(values))}
    assert len(list(read_ros2_messages(str(damaged)))) == len(values)


def test_write_failure_mid_recording_is_reported_not_raised(tmp_path):
    path = tmp_path / "limited.mcap"
    code, lines, err = run_child(tmp_path, "fsize", path)
    assert code == 0, err
    errors = [x for x in lines if x[0] == "error"]
    assert len(errors) == 1 and "limited.mcap" in " ".join(errors[0])
    closed = [x for x in lines if x[0] == "closed"][0]
    written, dropped = int(closed[1]), int(closed[2])
    assert closed[4] == "True" and dropped > 0 and written + dropped == 3000
    found = recovery.scan(path)
    assert len(found.messages) == written


def test_install_signal_handlers_restores(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    rec = McapRecorder(tmp_path / "h.mcap")
    restore = install_signal_handlers(rec)
    assert signal.getsignal(signal.SIGTERM) is not before
    restore()
    assert signal.getsignal(signal.SIGTERM) == before
    rec.close()


@with_rclpy
def test_qos_profiles_from_rclpy():
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    text = bag_metadata.offered_qos_yaml([qos_profile_sensor_data, QoSProfile(depth=7)])
    profiles = yaml.safe_load(text)
    assert profiles[0]["reliability"] == "best_effort" and profiles[0]["depth"] == 5
    assert profiles[1] == bag_metadata.qos_profile(depth=7)
    assert bag_metadata.offered_qos_yaml([]) == "[]"
    assert yaml.safe_load(bag_metadata.dump_yaml({"a": "", "b": "12", "c": None})) == {
        "a": "",
        "b": "12",
        "c": None,
    }


def test_resolve_topic():
    assert resolve_topic("input_speed", "/gearbox") == "/gearbox/input_speed"
    assert resolve_topic("mesh_forces/max", "/") == "/mesh_forces/max"
    assert resolve_topic("/diagnostics", "/gearbox") == "/diagnostics"
    with pytest.raises(ValueError):
        resolve_topic("~/x")


def test_concurrent_writers(tmp_path):
    import threading

    rec = McapRecorder(tmp_path / "threads.mcap", chunk_size=4096)
    for k in range(4):
        rec.add_topic(f"/t{k}", "std_msgs/msg/Float64")

    def worker(k):
        for i in range(500):
            rec.write(f"/t{k}", float64_cdr(i), T0 + i * 1000 + k)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    rec.close()
    counts, msgs = rosbags_read(tmp_path / "threads.mcap")
    assert {t: c for t, (_, c) in counts.items()} == {f"/t{k}": 500 for k in range(4)}
    for k in range(4):
        assert [m.data for t, _, m in msgs if t == f"/t{k}"] == [float(i) for i in range(500)]


def test_flush_and_chunk_interval_put_data_on_disk_before_close(tmp_path):
    path = tmp_path / "open.mcap"
    rec = McapRecorder(path, chunk_interval_s=0.05)  # chunk_size far from reached
    rec.add_topic("/a", "std_msgs/msg/Float64")
    rec.write("/a", float64_cdr(1.0), T0)
    assert recovery.scan(path).messages == []  # still in the chunk in progress
    time.sleep(0.06)
    rec.write("/a", float64_cdr(2.0), T0 + 1)  # the chunk is old: written
    assert len(recovery.scan(path).messages) == 2 and rec.stats.chunks == 1
    rec.write("/a", float64_cdr(3.0), T0 + 2)
    rec.flush()
    found = recovery.scan(path)
    assert not found.finished and len(found.messages) == 3 and found.chunks == 2
    rec.close()
    assert recovery.scan(path).finished

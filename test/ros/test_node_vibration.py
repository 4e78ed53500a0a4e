"""The node's vibration over real DDS: a measured sensor_msgs/Imu stream (generated from a
twin whose planet 1 sits 200 µm back, while the node's gearbox has equally spaced planets)
is recorded, order-tracked and flagged by the ``vibration`` diagnostic; the node's
recording replayed offline gives the same vibration messages byte for byte; the recording
passes ``pymcap-cli doctor`` and rosbags reads every vibration topic."""

from __future__ import annotations

import json

import numpy as np
import pytest
from node_harness import (
    SimTimeRun,
    spin_until,
    twin_on_dds,
)
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from repo_files import assert_clean, doctor
from sensor_msgs.msg import Imu
from vibration_streams import MS, RPM, config_yaml, machine_signal

from planetary_twin.cli.replay import main_single as replay_cli
from planetary_twin.replay.bag_replay import replay_bag
from planetary_twin.twin import messages
from planetary_twin.twin.pipeline import PipelineSettings
from planetary_twin.vibration.hook import VibrationSettings

pytestmark = pytest.mark.dds

VIBRATION_TOPICS = (
    "/vibration/signal",
    "/vibration/orders",
    "/vibration/indicators",
    "/vibration/measured/orders",
    "/vibration/measured/indicators",
    "/vibration/residual",
)
SECONDS, RPM_IN, TORQUE = 1.2, 1000.0, 500.0


def _records(path, topics):
    """Payload bytes per topic of an MCAP file, in log-time order (mcap's reader; the node
    logs an output at its timer's clock, the replay at the tick: only the bytes compare)."""
    from mcap.reader import make_reader

    out = {t: [] for t in topics}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if channel.topic in out:
                out[channel.topic].append(bytes(message.data))
    return out


def _vibration_statuses(path):
    """(log_time, level, message, values) of the vibration status in every report."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for conn, t, raw in reader.messages(connections=conns):
            for st in reader.deserialize(raw, conn.msgtype).status:
                if st.name.endswith(": vibration"):
                    values = [(kv.key, kv.value) for kv in st.values]
                    out.append((t, st.level, st.message, values))
    return out


def test_live_vibration_with_a_measured_imu_equals_the_replay_of_its_recording(tmp_path, capsys):
    config = config_yaml(tmp_path, 0.0)  # the node's belief: equally spaced planets
    stamps, accel = machine_signal(config, SECONDS, RPM_IN, TORQUE, tangential_um=-200.0)
    accel = accel + np.random.default_rng(3).normal(0.0, 0.5, accel.size)
    live = tmp_path / "live.mcap"
    with twin_on_dds(
        Parameter("use_sim_time", value=True),
        Parameter("skip_ahead", value=False),
        Parameter("config_file", value=str(config)),
        Parameter("statistics_window_s", value=0.5),
        Parameter("diagnostics_period_s", value=0.5),
        Parameter("recording_path", value=str(live)),
        Parameter("vibration_enabled", value=True),
        Parameter("vibration_revolutions", value=2),
        Parameter("vibration_measured_type", value="imu"),
        Parameter("vibration_measured_axis", value="z"),
    ) as (twin, driver, ex):
        imu_pub = driver.node.create_publisher(
            Imu, "accelerometer", QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
        )
        heard = {}  # every output of the twin, subscribed raw (SimTimeRun waits for them)
        for key, pub in twin._pubs.items():
            heard[key] = []
            driver.node.create_subscription(
                pub.msg_type, pub.topic_name, heard[key].append, 1000, raw=True
            )
        run = SimTimeRun(twin, driver, ex)
        assert spin_until(ex, lambda: imu_pub.get_subscription_count() > 0)
        acc = twin.vibration.accelerometer
        sent = 0
        for k in range(1, 1 + round(SECONDS * 100)):
            t = k * 10 * MS
            run.step(t, RPM_IN * RPM, TORQUE)
            # the samples of the last 10 ms arrive together (a driver's burst)
            burst = np.nonzero((stamps >= t - 10 * MS) & (stamps < t))[0]
            for i in burst:
                imu_pub.publish(messages.encode_imu(int(stamps[i]), (0.0, 0.0, accel[i])))
            sent += burst.size
            assert spin_until(
                ex, lambda n=sent: len(acc._pending) + acc.accepted + acc.total_refused() >= n
            )
        run.settle()
        assert spin_until(ex, lambda: all(len(heard[k]) >= n for k, n in twin.published.items()))
        assert acc.total_refused() == 0
        twin.close()  # the recording is finished
    topics = VIBRATION_TOPICS + ("/accelerometer", "/diagnostics")
    # 0 errors; on sim time the only warnings are that the send times (system clock) are
    # later than the receive times (sim clock), as in test_node_recording
    report = doctor(live)
    assert report["errors"] == 0 and report["complete"]
    assert {code for _, code, _ in report["findings"]} == {"MESSAGE_PUBLISH_TIME_AFTER_LOG_TIME"}
    got = _records(live, topics)
    assert len(got["/accelerometer"]) == sent > 5000
    # a block at 20 ms (the first tick with samples), at every 0.25 s (vibration_block_s)
    # and at the window ends that are not also block ends (0.51 s, 1.01 s: the twin
    # started at 10 ms), to 1.2 s
    assert len(got["/vibration/signal"]) == 1 + 4 + 2
    assert len(got["/vibration/residual"]) == 2 and len(got["/vibration/orders"]) == 2
    # flagged live: the machine's planet-pass sidebands exceed the prediction
    statuses = _vibration_statuses(live)
    graded = [s for s in statuses if "worst_excess_db" in dict(s[3])]
    assert graded and all(s[1] in (1, 2) for s in graded), statuses
    # the replay of the node's own recording: the same vibration messages, byte for byte
    out = tmp_path / "replay.mcap"
    library = replay_bag(
        live,
        out,
        settings=PipelineSettings(
            config_file=str(config), statistics_window_s=0.5, diagnostics_period_s=0.5
        ),
        vibration=VibrationSettings(revolutions=2, measured="imu", axis="z"),
    )
    assert_clean(out)
    again = _records(out, topics)
    for topic in VIBRATION_TOPICS:
        assert got[topic] and got[topic] == again[topic], topic
    # what went over DDS is what was recorded
    assert heard["vibration_residual"] == got["/vibration/residual"]
    assert heard["vibration_signal"] == got["/vibration/signal"]
    assert [s[1:] for s in _vibration_statuses(out)] == [s[1:] for s in statuses]
    # the same through `planetary-twin replay` and its vibration options (the node's
    # parameters of this run)
    cli_out = tmp_path / "cli.mcap"
    argv = [str(live), "-o", str(cli_out), "--config", str(config), "--window", "0.5"]
    argv += ["--vibration", "--vibration-revolutions", "2", "--vibration-measured-type", "imu"]
    argv += ["--vibration-measured-axis", "z", "--vibration-measured-topic", "/accelerometer"]
    assert replay_cli(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    accepted = library["vibration"]["measured"]["accepted"]
    assert summary["vibration"]["measured"]["accepted"] == accepted > 5000
    assert summary["vibration"]["level"] in ("WARN", "ERROR")
    cli = _records(cli_out, topics)
    for topic in VIBRATION_TOPICS:
        assert cli[topic] == got[topic], topic

"""The live vibration hook (ROS-free): message layouts decoded by rclpy and rosbags, the
signal blocks equal the sensor model fed directly, a measured Imu stream from a twin with
another planet error is flagged by the ``vibration`` diagnostic and the healthy one is not,
bad samples counted and skipped."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vibration_streams import MS, RPM, SAMPLE_RATE_HZ, S, config_yaml, machine_signal, write_bag

from planetary_twin.dynamics.options import StepControl
from planetary_twin.dynamics.stepper import Stepper
from planetary_twin.model.config import load_config
from planetary_twin.model.lumped import build_model
from planetary_twin.replay.bag_replay import replay_bag
from planetary_twin.twin import messages
from planetary_twin.twin.pipeline import (
    TWIN_EXCITED_STEPS_PER_MESH_PERIOD,
    PipelineSettings,
    TwinPipeline,
)
from planetary_twin.vibration import messages as vmsg
from planetary_twin.vibration.accelerometer import MeasuredAccelerometer
from planetary_twin.vibration.hook import BANDS, VibrationSettings, attach_vibration
from planetary_twin.vibration.sensor import SensorModel, settings_from_config


# -- message layouts ------------------------------------------------------------------
def test_sample_block_is_a_float64_multi_array_rclpy_and_rosbags_decode():
    from rclpy.serialization import deserialize_message, serialize_message
    from rosbags.typesys import Stores, get_typestore
    from std_msgs.msg import Float64MultiArray

    samples = np.array([[1.5, -2.25, 3.0], [0.0, 1e-3, -7.0]])
    t0 = 1_700_000_123 * S + 456_789
    data = vmsg.encode_block(t0, 25600.0, samples)
    msg = deserialize_message(data, Float64MultiArray)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
        ("sensor", 2, 6),
        ("sample", 3, 3),
    ]
    assert msg.layout.data_offset == 3
    assert list(msg.data) == [1_700_000_123.0, 456_789.0, 25600.0, 1.5, -2.25, 3.0, 0, 1e-3, -7]
    # rclpy's serialization of the same message is as long (its padding bytes are not
    # initialised); rosbags' (zero padding) is the same bytes
    assert len(serialize_message(msg)) == len(data)
    ts = get_typestore(Stores.ROS2_JAZZY)
    rb = ts.deserialize_cdr(data, "std_msgs/msg/Float64MultiArray")
    assert bytes(ts.serialize_cdr(rb, "std_msgs/msg/Float64MultiArray")) == data
    assert rb.layout.data_offset == 3 and list(rb.data[3:]) == samples.ravel().tolist()
    assert vmsg.decode_block(data) == (t0, 25600.0, pytest.approx(samples))
    # a one-dimensional block (what an acquisition system may send) reads as one row
    one = messages.encode_float64_multi_array([("sample", 3, 3)], 3, [1.0, 2.0, 5120.0, 4, 5, 6])
    t, rate, rows = vmsg.decode_block(one)
    assert (t, rate, rows.tolist()) == (S + 2, 5120.0, [[4.0, 5.0, 6.0]])


@pytest.mark.parametrize(
    "dims, offset, data, why",
    [
        ([("sample", 3, 3)], 0, [1.0, 2.0, 3.0], "data_offset must be 3"),
        ([("sample", 3, 3)], 3, [1.0, 2.0, 0.0, 4, 5, 6], "rate"),
        ([("sample", 4, 4)], 3, [1.0, 2.0, 100.0, 4, 5, 6], "do not match"),
        ([("sample", 3, 3)], 3, [1.5, 2.0, 100.0, 4, 5, 6], "time"),
    ],
)
def test_a_bad_sample_block_is_refused_with_its_reason(dims, offset, data, why):
    with pytest.raises(ValueError, match=why):
        vmsg.decode_block(messages.encode_float64_multi_array(dims, offset, data))


def test_imu_encoding_is_rclpys_and_the_decoder_reads_rclpys():
    from geometry_msgs.msg import Vector3
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu

    data = messages.encode_imu(12 * S + 34, (0.5, -9.81, 2.0), frame_id="ring")
    msg = deserialize_message(data, Imu)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (
        12,
        34,
        "ring",
    )
    assert (msg.linear_acceleration.x, msg.linear_acceleration.y) == (0.5, -9.81)
    assert msg.orientation_covariance[0] == -1.0 and msg.orientation.w == 1.0
    other = Imu()
    other.header.stamp.sec, other.header.stamp.nanosec = 3, 999_999_999
    other.linear_acceleration = Vector3(x=1.0, y=2.0, z=-3.0)
    assert messages.decode_imu(serialize_message(other)) == (4 * S - 1, (1.0, 2.0, -3.0))
    with pytest.raises(ValueError):
        messages.decode_imu(serialize_message(other)[:-8])


# -- the hook on a pipeline -------------------------------------------------------------
def test_signal_blocks_are_the_sensor_model_fed_with_every_step(tmp_path):
    """Blocks follow each other sample for sample (t0 advances by n / fs) and hold the
    samples a SensorModel fed the same steps directly gives (same rows, another path)."""
    config = config_yaml(tmp_path, -200.0)
    cfg = load_config(config)
    model = build_model(cfg)
    st = Stepper(
        model,
        stepping=StepControl(excited_steps_per_mesh_period=TWIN_EXCITED_STEPS_PER_MESH_PERIOD),
    )
    pipe = TwinPipeline(PipelineSettings(statistics_window_s=0.1), model=model, stepper=st)
    direct = SensorModel(model, settings_from_config(cfg))
    got = []
    pipe.step_listeners.append(lambda f: got.append(direct.feed(f.rows, f.sun_speed)))
    attach_vibration(pipe, VibrationSettings(block_s=0.03))
    pipe.on_input("speed", 10 * MS, messages.encode_float64(1200 * RPM))
    pipe.on_input("torque", 10 * MS, messages.encode_float64(400.0))
    pipe.on_input("speed", 63 * MS, messages.encode_float64(1500 * RPM))
    out = []
    for k in range(2, 22):
        out += pipe.tick(k * 10 * MS)
    blocks = [vmsg.decode_block(d) for k, d in out if k == "vibration_signal"]
    # blocks end at the first tick after each multiple of 30 ms (20, 30, 60, ..., 210 ms)
    # and at each window end (110 ms; 210 ms is both)
    assert len(blocks) == 9 and all(b[1] == SAMPLE_RATE_HZ for b in blocks)
    for (t0, rate, b), (t1, _, _) in zip(blocks, blocks[1:]):
        assert abs(t1 - (t0 + b.shape[1] * 1e9 / rate)) <= 1  # rounding to the ns
    # at the first sample: model time n / fs after the twin's start (10 ms on the clock)
    n0 = round((blocks[0][0] - 10 * MS) * SAMPLE_RATE_HZ / 1e9)
    assert blocks[0][0] == 10 * MS + round(n0 * 1e9 / SAMPLE_RATE_HZ)
    mine = np.concatenate([b[2] for b in blocks], axis=1)
    theirs = np.concatenate(got, axis=1)
    # the hook feeds the rows of one speed per block in one call, the direct model per
    # advance: the same samples to rounding
    assert mine.shape == theirs.shape
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12 * np.abs(theirs).max())
    # windows: spectrum over whole revolutions and the eight indicators, JointState
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    ind = [deserialize_message(d, JointState) for k, d in out if k == "vibration_indicators"]
    assert len(ind) == 2 and ind[0].name[0] == "sensor_1/rms_m_s2" and len(ind[0].name) == 8
    rms = np.sqrt(np.mean(theirs[0, : theirs.shape[1] // 2] ** 2))
    assert ind[0].effort[0] > 0 and 0.2 * rms < ind[0].effort[0] < 5 * rms


def _diagnostic_levels(path):
    """Level of the vibration status in every /diagnostics record of a replay's MCAP."""
    from mcap_ros2.reader import read_ros2_messages

    levels = []
    for m in read_ros2_messages(str(path), topics=["/diagnostics"]):
        for st in m.ros_msg.status:
            if st.name.endswith(": vibration"):
                levels.append((st.level, st.message, {kv.key: kv.value for kv in st.values}))
    return levels


def test_a_measured_imu_stream_from_a_twin_with_another_planet_error_is_flagged(tmp_path):
    """The twin believes in equally spaced planets; the machine's planet 1 sits 200 µm
    back (the bundled default's error). Its measured sidebands exceed the prediction:
    WARN or ERROR. The same machine without the error (measured = the prediction plus
    noise of 0.5 m/s² rms) stays OK. Replayed from bags (rosbags-written Imu)."""
    seconds, rpm, torque = 1.6, 1000.0, 500.0
    config = config_yaml(tmp_path, 0.0)
    rng = np.random.default_rng(7)
    verdicts = {}
    for name, error_um in (("healthy", 0.0), ("faulty", -200.0)):
        t, a = machine_signal(config, seconds, rpm, torque, tangential_um=error_um)
        a = a + rng.normal(0.0, 0.5, a.size)
        bag = write_bag(tmp_path / name, seconds, rpm, torque, t, a, axis="y")
        out = tmp_path / f"{name}.mcap"
        summary = replay_bag(
            bag,
            out,
            settings=PipelineSettings(
                config_file=str(config), statistics_window_s=0.5, diagnostics_period_s=0.5
            ),
            vibration=VibrationSettings(revolutions=2, measured="imu", axis="y"),
        )
        vib = summary["vibration"]
        # every sample but those logged after the last tick (2 ms latency) was used
        m = vib["measured"]
        assert t.size - 0.012 * SAMPLE_RATE_HZ < m["accepted"] <= t.size
        assert sum(m["refused"].values()) == 0
        assert vib["measured"]["rate_hz"] == pytest.approx(SAMPLE_RATE_HZ, rel=1e-6)
        levels = _diagnostic_levels(out)
        graded = [lv for lv in levels if "worst_excess_db" in lv[2]]
        assert len(graded) >= 2, levels  # 0.5 s reports, from the first whole average
        verdicts[name] = [(lv[0], float(lv[2]["worst_excess_db"])) for lv in graded]
    healthy, faulty = verdicts["healthy"], verdicts["faulty"]
    # healthy: noise only, below the 6 dB warning (seen +3.3 and +4.4 dB); faulty: the
    # planet-pass sidebands of the error (seen +16.5 and +19.6 dB, ERROR from 12 dB)
    assert all(level == 0 and db < 6.0 for level, db in healthy), healthy
    assert all(level in (1, 2) and db >= 6.0 for level, db in faulty), faulty
    assert min(db for _, db in faulty) - max(db for _, db in healthy) > 6.0


def test_bad_measured_samples_are_counted_and_skipped():
    acc = MeasuredAccelerometer("imu", "z")
    good = [messages.encode_imu(t * MS, (0.0, 0.0, float(t))) for t in (10, 11, 12)]
    acc.on_message(10 * MS, good[0])
    acc.on_message(11 * MS, messages.encode_imu(11 * MS, (0.0, 0.0, math.nan)))
    acc.on_message(11 * MS, good[1])
    acc.on_message(11 * MS, good[0])  # a stamp not after the last one
    acc.on_message(12 * MS, b"\x00\x01\x00\x00garbage")
    acc.on_message(12 * MS, good[2])
    acc.on_message(30 * MS, good[2])  # arrives after the tick: waits
    acc.release(20 * MS)
    assert acc.accepted == 3
    assert {k: v for k, v in acc.refused.items() if v} == {
        "non_finite": 1,
        "out_of_order": 1,
        "undecodable": 1,
    }
    t, v = acc.take(11 * MS, 11 * MS)  # 10 ms is before the twin's time line: late
    assert t.tolist() == [11 * MS] and v.tolist() == [11.0] and acc.refused["late"] == 1
    t, v = acc.take(11 * MS, 100 * MS)
    assert t.tolist() == [12 * MS]


def test_residual_bands_are_named_in_order():
    assert BANDS == (
        "low_orders",
        "mesh_1",
        "sidebands_1",
        "mesh_2",
        "sidebands_2",
        "mesh_3",
        "sidebands_3",
    )


def test_a_skip_of_the_clock_keeps_the_synchronous_average():
    """A twin that falls behind skips ahead: model time stands while the clock jumps
    (here a 5 s tick with a 1 ms compute budget). The model's signal goes on, so the
    4-revolution average (0.65 s at 1 000 rpm: 6.12 carrier revolutions a second) is still
    full at the next window, 0.5 s after the skip, where a restarted one would hold at
    most 3 whole revolutions. The signal blocks follow each other sample for sample but
    for the jumps of the clock, which add up to the time skipped."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    pipe = TwinPipeline(PipelineSettings(statistics_window_s=0.5))
    hook = attach_vibration(pipe, VibrationSettings(revolutions=4, block_s=0.1))
    out = []

    def tick(k: int, budget_s: float | None = None) -> None:
        for name, value in (("speed", 1000 * RPM), ("torque", 500.0)):
            pipe.on_input(name, k * 10 * MS - MS, messages.encode_float64(value))
        out.extend((k, key, d) for key, d in pipe.tick(k * 10 * MS, budget_s))

    for k in range(2, 152):  # to 1.51 s: three windows, the average full
        tick(k)
    completed = hook.predicted.tracker.completed
    assert completed >= 4 and hook.predicted.tracker.ready()
    tick(651, budget_s=1e-3)  # 5 s later, with time for a few ms of model time only
    skipped = pipe.runner.counters.lag_s
    assert pipe.runner.counters.skips == 1 and skipped > 4.9
    first_after = len(out)
    for k in range(652, 702):  # the next window closes at 7.01 s
        tick(k)
    after = [d for k, key, d in out[first_after:] if key == "vibration_orders"]
    tracker = hook.predicted.tracker
    assert len(after) == 1 and tracker.ready() and tracker.completed >= completed + 2
    orders = deserialize_message(after[0], JointState)
    assert orders.name[124] == "sensor_1/order_124" and orders.effort[124] > 0.1
    blocks = [vmsg.decode_block(d) for _, key, d in out if key == "vibration_signal"]
    gaps = [b[0] - (a[0] + a[2].shape[1] * 1e9 / a[1]) for a, b in zip(blocks, blocks[1:])]
    jumps = [g for g in gaps if abs(g) > 1]
    assert jumps and min(jumps) > 0 and sum(jumps) == pytest.approx(skipped * 1e9, abs=1e3)

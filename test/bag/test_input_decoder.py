"""The one input decoder of the node and the replay, on CDR written by rosbags.

Messages are serialized by rosbags' ROS 2 Jazzy type store (not by the project), then
decoded by :class:`planetary_twin.bag.input_decoder.InputDecoder`: field paths, joint
names, units to SI (1 rpm = 2π/60 rad/s, 1 Hz = 2π rad/s, 1 kN·m = 1000 N·m) and the
header stamp (sec·1e9 + nanosec), NaN where the message does not hold the number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from planetary_twin.bag.input_decoder import InputDecoder, InputFormat, InputFormatError

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
STAMP = T["builtin_interfaces/msg/Time"](sec=1234, nanosec=567_000_000)
HEADER = T["std_msgs/msg/Header"](stamp=STAMP, frame_id="drive")
STAMP_NS = 1234 * 1_000_000_000 + 567_000_000


def _cdr(msg, msgtype: str) -> bytes:
    return bytes(TS.serialize_cdr(msg, msgtype))


def _joint_state(names, velocity, effort, header=HEADER) -> bytes:
    msg = T["sensor_msgs/msg/JointState"](
        header=header,
        name=list(names),
        position=np.zeros(len(names)),
        velocity=np.array(velocity, dtype=float),
        effort=np.array(effort, dtype=float),
    )
    return _cdr(msg, "sensor_msgs/msg/JointState")


def test_joint_state_by_joint_name_in_rpm():
    fmt = InputFormat("sensor_msgs/msg/JointState", "velocity", "rotor", "rpm")
    dec = InputDecoder("speed", fmt)
    value, stamp = dec.decode(_joint_state(["wheel", "rotor"], [7.0, 1000.0], [0.0, 0.0]))
    assert value == pytest.approx(1000.0 * 2.0 * math.pi / 60.0, rel=1e-15)  # 104.72 rad/s
    assert stamp == STAMP_NS
    # the joint moved to another index: still found by name
    value, _ = dec.decode(_joint_state(["rotor", "wheel"], [600.0, 7.0], [0.0, 0.0]))
    assert value == pytest.approx(600.0 * 2.0 * math.pi / 60.0, rel=1e-15)
    # the joint absent from a message: NaN (counted as a non-finite sample downstream)
    value, _ = dec.decode(_joint_state(["wheel"], [7.0], [0.0]))
    assert math.isnan(value)


def test_wrench_stamped_field_in_kilonewton_metres():
    wrench = T["geometry_msgs/msg/Wrench"](
        force=T["geometry_msgs/msg/Vector3"](x=1.0, y=2.0, z=3.0),
        torque=T["geometry_msgs/msg/Vector3"](x=-4.0, y=-5.0, z=2.5),
    )
    msg = T["geometry_msgs/msg/WrenchStamped"](header=HEADER, wrench=wrench)
    fmt = InputFormat("geometry_msgs/msg/WrenchStamped", "wrench.torque.z", None, "kN.m")
    value, stamp = InputDecoder("torque", fmt).decode(_cdr(msg, "geometry_msgs/msg/WrenchStamped"))
    assert value == 2500.0 and stamp == STAMP_NS


def test_twist_stamped_in_hz_and_an_unset_stamp():
    zero = T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
    )
    twist = T["geometry_msgs/msg/Twist"](
        linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=12.5),
    )
    msg = T["geometry_msgs/msg/TwistStamped"](header=zero, twist=twist)
    fmt = InputFormat("geometry_msgs/msg/TwistStamped", "twist.angular.z", None, "hz")
    value, stamp = InputDecoder("speed", fmt).decode(_cdr(msg, "geometry_msgs/msg/TwistStamped"))
    assert value == pytest.approx(12.5 * 2.0 * math.pi, rel=1e-15)
    assert stamp is None  # a driver that leaves the stamp at 0: the receive time is used


def test_float64_is_the_default_and_has_no_stamp():
    msg = T["std_msgs/msg/Float64"](data=104.5)
    value, stamp = InputDecoder("speed", InputFormat()).decode(_cdr(msg, "std_msgs/msg/Float64"))
    assert value == 104.5 and stamp is None
    with pytest.raises(ValueError, match="not a CDR std_msgs/Float64 payload"):
        InputDecoder("speed", InputFormat()).decode(b"\x00\x01")


def test_formats_that_cannot_work_are_one_line_naming_the_parameter():
    cases = [
        (InputFormat("sensor_msgs/msg/JointState"), "input_speed_field: the input is"),
        (InputFormat("sensor_msgs/msg/JointState", "velocity"), "is an array; add an index"),
        (InputFormat("sensor_msgs/msg/JointState", "velocty[0]"), "has no field 'velocty'"),
        (InputFormat("sensor_msgs/msg/JointState", "name[0]"), "is string, not a number"),
        (InputFormat("geometry_msgs/msg/WrenchStamped", "wrench", "rotor"), "has no joint names"),
        (InputFormat("std_msgs/msg/Float64", None, None, "rpms"), "input_speed_unit: 'rpms'"),
        (InputFormat("no_msgs/msg/Nothing", "x"), "is not a ROS 2 Jazzy message type"),
    ]
    for fmt, text in cases:
        with pytest.raises(InputFormatError) as err:
            InputDecoder("speed", fmt, prefix="input_")
        assert text in str(err.value) and "\n" not in str(err.value), (fmt, str(err.value))

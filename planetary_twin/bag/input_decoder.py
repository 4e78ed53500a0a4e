"""One number and its stamp from one input message: the decoder of the live node and the replay.

An input (the speed or the torque of the twin) is a message type plus, for anything but
a ``std_msgs`` scalar, where the number is in it:

* ``std_msgs/Float64``, ``Float32``, the integer scalars: ``data``, no field needed;
* a field path of attribute names and indices: ``velocity[0]`` of a
  ``sensor_msgs/JointState``, ``twist.angular.z`` of a ``geometry_msgs/TwistStamped``,
  ``wrench.torque.z`` of a ``geometry_msgs/WrenchStamped``;
* for a ``JointState``, a joint name and an array field (``joint="rotor"``,
  ``field="velocity"``): the index is that of the name in each message's ``name``.

:class:`InputDecoder` turns one message into ``(value_si, stamp_ns)``: the value
converted to SI at this edge (speed: rad/s, rpm, Hz = rev/s -> rad/s; torque: N·m,
kN·m -> N·m), NaN when the message does not hold it (index out of range, joint absent,
not a number: the input checks count and refuse it like any bad sample), and the
header stamp [ns] when the type has a ``std_msgs/Header`` whose stamp is set (None
otherwise). :meth:`InputDecoder.decode` takes the CDR bytes of a ROS 2 message (what a
raw subscription receives), :meth:`InputDecoder.value_of` a message the bag reader
(rosbags) has already deserialized, so that the live node and the replay read a
message the same way (:mod:`planetary_twin.twin.pipeline` owns the decoders;
:mod:`planetary_twin.bag.reader` uses the same class). No rclpy: CDR is decoded by
rosbags' ROS 2 Jazzy type store.
"""

from __future__ import annotations

import functools
import math
import re
import struct
from dataclasses import dataclass
from typing import Any

__all__ = [
    "FLOAT64",
    "SPEED_UNITS",
    "TORQUE_UNITS",
    "LIVE_TYPES",
    "InputFormat",
    "InputDecoder",
    "InputFormatError",
    "parse_field",
    "unit_factor",
]

SPEED = "speed"
TORQUE = "torque"
FLOAT64 = "std_msgs/msg/Float64"

#: factor from the unit to SI (rad/s); ``hz`` is revolutions per second
SPEED_UNITS = {"rad/s": 1.0, "rpm": 2.0 * math.pi / 60.0, "hz": 2.0 * math.pi}
#: factor from the unit to SI (N·m); ``N.m`` is newton metres (N·m), not nanometres
TORQUE_UNITS = {"N.m": 1.0, "kN.m": 1.0e3}

SCALAR_TYPES = frozenset(
    f"std_msgs/msg/{t}"
    for t in (
        "Float64",
        "Float32",
        "Int8",
        "Int16",
        "Int32",
        "Int64",
        "UInt8",
        "UInt16",
        "UInt32",
        "UInt64",
    )
)
#: Types the live node subscribes to (any type the replay reads works offline).
LIVE_TYPES = (
    FLOAT64,
    "std_msgs/msg/Float32",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/TwistStamped",
    "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/Wrench",
)
_HEADER = "std_msgs/msg/Header"
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[-?\d+\])*)$")
_INDEX = re.compile(r"\[(-?\d+)\]")


class InputFormatError(ValueError):
    """An input format that cannot work: one line naming the option and the fix."""


@dataclass(frozen=True)
class InputFormat:
    """How one input is carried.

    Attributes
    ----------
    msgtype : str
        ROS type name, ``pkg/msg/Type`` (``std_msgs/msg/Float64`` by default).
    field : str or None
        Field path to the number (``velocity[0]``); None: ``data`` of a std_msgs scalar.
        With ``joint``: the array field (``velocity``, ``effort``).
    joint : str or None
        JointState only: the joint whose entry of ``field`` is the input.
    unit : str
        Unit of the values (a key of :data:`SPEED_UNITS` or :data:`TORQUE_UNITS`);
        "" = the SI unit.
    """

    msgtype: str = FLOAT64
    field: str | None = None
    joint: str | None = None
    unit: str = ""


def unit_factor(channel: str, unit: str, option: str = "") -> float:
    """Multiplier from ``unit`` to SI for ``channel`` ("speed" or "torque").

    Raises
    ------
    InputFormatError
        One line naming ``option`` (default ``--<channel>-unit``).
    """
    units = SPEED_UNITS if channel == SPEED else TORQUE_UNITS
    unit = unit or next(iter(units))
    if unit not in units:
        name = option or f"--{channel}-unit"
        raise InputFormatError(f"{name}: {unit!r} is not one of {', '.join(units)}")
    return units[unit]


def parse_field(path: str, option: str = "field") -> list[str | int]:
    """Split a field path (``a.b[2].c``) into attribute names and indices.

    Raises
    ------
    InputFormatError
        One line naming ``option`` when the path is malformed.
    """
    steps: list[str | int] = []
    if not path or not path.strip():
        raise InputFormatError(f"{option}: empty field path (e.g. velocity[0])")
    for part in path.strip().split("."):
        m = _SEGMENT.match(part)
        if not m:
            raise InputFormatError(
                f"{option}: {path!r} is not a field path (names and [index], e.g. velocity[0])"
            )
        steps.append(m.group(1))
        steps.extend(int(i) for i in _INDEX.findall(m.group(2)))
    return steps


@functools.cache
def jazzy_typestore() -> Any:
    """ROS 2 Jazzy message types of rosbags (built once)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _node(field: tuple) -> tuple[str, Any]:
    """A rosbags field definition as (kind name, detail)."""
    kind, detail = field
    return getattr(kind, "name", str(kind)), detail


def check_steps(fielddefs: dict, msgtype: str, steps: list[str | int], option: str) -> str:
    """Refuse a field path that names no numeric field of ``msgtype`` (one line).

    Returns the kind of what the path names: "BASE" (a number) or "ARRAY"/"SEQUENCE"
    (an array of numbers, allowed only with a joint name).
    """
    kind: str = "NAME"
    detail: Any = msgtype
    shown = ""
    for s in steps:
        if isinstance(s, int):
            if kind not in ("ARRAY", "SEQUENCE"):
                raise InputFormatError(
                    f"{option}: {shown or msgtype} in {msgtype} is not an array"
                )
            kind, detail = _node(detail[0])
            shown += f"[{s}]"
            continue
        if kind != "NAME" or detail not in fielddefs:
            raise InputFormatError(
                f"{option}: {shown} in {msgtype} is not a message, has no {s!r}"
            )
        names = dict(fielddefs[detail][1])
        if s not in names:
            raise InputFormatError(
                f"{option}: {detail} has no field {s!r} (fields: {', '.join(names) or 'none'})"
            )
        kind, detail = _node(names[s])
        shown += ("." if shown else "") + s
    if kind in ("ARRAY", "SEQUENCE"):
        element_kind, element = _node(detail[0])
        if element_kind == "BASE" and element[0] not in ("string", "wstring"):
            return kind
        raise InputFormatError(f"{option}: {shown} in {msgtype} is not an array of numbers")
    if kind != "BASE" or detail[0] in ("string", "wstring"):
        what = detail if kind == "NAME" else detail[0]
        raise InputFormatError(f"{option}: {shown} in {msgtype} is {what}, not a number")
    return kind


class InputDecoder:
    """Decode one input's messages into ``(value_si, header_stamp_ns or None)``.

    Parameters
    ----------
    channel : {"speed", "torque"}
        The twin input (its SI unit and option names).
    fmt : InputFormat
        Type, field path or joint, unit.
    typestore : object, optional
        rosbags type store holding ``fmt.msgtype`` (a bag's own); default ROS 2 Jazzy.
    prefix : str
        How options are named in errors: ``"--"`` (the replay's ``--speed-field``) or
        ``"input_"`` (the node's ``input_speed_field``).

    Raises
    ------
    InputFormatError
        One line naming the option: unknown unit, unknown type, a field path that names
        no number of the type, a missing field for a non-scalar type, a joint name on a
        type without ``name``.
    """

    def __init__(
        self, channel: str, fmt: InputFormat, typestore: Any = None, prefix: str = "--"
    ) -> None:
        if channel not in (SPEED, TORQUE):
            raise ValueError(f"unknown channel {channel!r}")
        self.channel = channel
        self.format = fmt
        sep = "-" if prefix == "--" else "_"
        opt = f"{prefix}{channel}{sep}"
        self.factor = unit_factor(channel, fmt.unit, f"{opt}unit")
        self._fast = fmt.msgtype == FLOAT64 and not fmt.field and not fmt.joint
        self._typestore = typestore
        self._steps: list[str | int] = ["data"]
        self.has_header = False
        if self._fast and typestore is None:
            return  # std_msgs/Float64: decoded by struct, no type store needed
        ts = self.typestore
        defs = ts.fielddefs
        if fmt.msgtype not in defs:
            raise InputFormatError(
                f"{opt}type: {fmt.msgtype!r} is not a ROS 2 Jazzy message type "
                f"(e.g. {', '.join(LIVE_TYPES[:3])})"
            )
        fields = dict(defs[fmt.msgtype][1])
        header = fields.get("header")
        self.has_header = header is not None and _node(header) == ("NAME", _HEADER)
        if fmt.joint:
            if "name" not in fields:
                raise InputFormatError(
                    f"{opt}joint: {fmt.msgtype} has no joint names (only JointState has)"
                )
            steps = parse_field(fmt.field or "", f"{opt}field")
            kind = check_steps(defs, fmt.msgtype, steps, f"{opt}field")
            if kind == "BASE" or len(steps) != 1:
                raise InputFormatError(
                    f"{opt}field: with a joint name give the array alone "
                    f"(velocity, effort, position), not {fmt.field!r}"
                )
            self._steps = steps
        elif fmt.field:
            steps = parse_field(fmt.field, f"{opt}field")
            if check_steps(defs, fmt.msgtype, steps, f"{opt}field") != "BASE":
                shown = fmt.field.strip()
                raise InputFormatError(
                    f"{opt}field: {shown} in {fmt.msgtype} is an array; add an index "
                    f"({shown}[0]) or name the joint ({opt}joint)"
                )
            self._steps = steps
        elif fmt.msgtype not in SCALAR_TYPES:
            raise InputFormatError(
                f"{opt}field: the input is {fmt.msgtype}, not a std_msgs number; choose a "
                f"field with {opt}field (e.g. velocity[0], twist.angular.z, wrench.torque.z)"
            )

    @property
    def typestore(self) -> Any:
        """The rosbags type store the messages are decoded with."""
        if self._typestore is None:
            self._typestore = jazzy_typestore()
        return self._typestore

    def value_of(self, msg: Any) -> tuple[float, int | None]:
        """``(value_si, stamp_ns)`` of a deserialized message (None: NaN, no stamp)."""
        if msg is None:
            return math.nan, None
        value = math.nan
        try:
            if self.format.joint:
                names = list(msg.name)
                array = getattr(msg, str(self._steps[0]))
                if self.format.joint in names:
                    value = array[names.index(self.format.joint)]
            else:
                value = msg
                for s in self._steps:
                    value = value[s] if isinstance(s, int) else getattr(value, s)
            value = math.nan if isinstance(value, bool) else float(value)
        except (IndexError, TypeError, ValueError, AttributeError):
            value = math.nan
        stamp = None
        if self.has_header:
            try:
                t = msg.header.stamp
                stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
            except (AttributeError, TypeError, ValueError):
                stamp = None
            if stamp is not None and stamp <= 0:
                stamp = None  # a driver that leaves the stamp unset
        return value * self.factor, stamp

    def decode(self, cdr: bytes) -> tuple[float, int | None]:
        """``(value_si, stamp_ns)`` of a ROS 2 CDR payload.

        Raises
        ------
        ValueError
            When the bytes are not a message of the type (the caller counts it).
        """
        data = bytes(cdr)
        if self._fast:
            if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
                raise ValueError(f"not a CDR std_msgs/Float64 payload ({len(data)} bytes)")
            value = struct.unpack("<d" if data[1] == 1 else ">d", data[4:12])[0]
            return value * self.factor, None
        try:
            msg = self.typestore.deserialize_cdr(data, self.format.msgtype)
        except Exception as exc:  # rosbags raises its own errors on bad bytes
            raise ValueError(
                f"not a CDR {self.format.msgtype} payload ({len(data)} bytes: {exc})"
            ) from None
        return self.value_of(msg)

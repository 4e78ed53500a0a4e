"""Twin state -> serialized ROS 2 messages (CDR), without rclpy.

The node and the offline replay encode their outputs with the same functions, so that
a live run and a replay produce byte-compatible messages; the node hands the bytes to
``Publisher.publish`` (which accepts serialized messages) and to the recorder, so each
message is serialized once. The encoding is plain little-endian CDR (XCDR1, the
format rmw_fastrtps uses), exactly as long as the payload: no trailing padding.

Topic layouts (see docs/node.md and msg_schemas/topics.md):

``mesh_forces`` (sensor_msgs/JointState)
    one entry per mesh (``sun_planet_1..N``, ``ring_planet_1..N``); position = normal
    mesh deflection [m], velocity = its rate [m/s], effort = dynamic normal mesh
    force [N]; instantaneous values at the stamp.
``mesh_forces/max`` (sensor_msgs/JointState)
    same names; position = window maximum dynamic load ratio [-], velocity = window
    minimum dynamic load ratio [-], effort = window maximum force [N]; stamped with
    the window end.
``load_sharing`` (sensor_msgs/JointState)
    names ``planet_1..N`` and ``kgamma``; effort = mean share of the transmitted load
    over the window (1/N each when perfect) and Kγ; position and velocity empty.
    A window that transmitted no load (zero torque) has undefined shares: all
    entries are then 0.0 (no NaN is ever published).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

# the one encoder of std_msgs/Float64, re-exported for the twin's callers
from planetary_twin.bag.cdr import encode_float64 as encode_float64
from planetary_twin.bag.input_decoder import FLOAT64 as FLOAT64

_HEADER_LE = b"\x00\x01\x00\x00"

JOINT_STATE = "sensor_msgs/msg/JointState"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK = "rosgraph_msgs/msg/Clock"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
IMU = "sensor_msgs/msg/Imu"


@dataclass(frozen=True)
class OutputTopic:
    """One output of the twin: its key, default topic and message type.

    Attributes
    ----------
    key : str
        The pipeline's key (``TwinPipeline.tick`` returns ``(key, bytes)``).
    topic : str
        The default topic, as the node names it: relative names resolve under the
        node namespace (the replay records them in the root namespace).
    type_name : str
        ROS type of the message.
    optional : bool
        Produced only when a listener adds it (``life``: with the life hook;
        ``calibration``, ``calibration_adopted``: with the live calibration).
    parameter : str
        The node parameter that names the topic; "" for a topic named after another
        (``calibration/adopted`` is ``<calibration_topic>/adopted``).
    """

    key: str
    topic: str
    type_name: str
    optional: bool = False
    parameter: str = ""


#: The twin's outputs, in the order the node creates their publishers: the one table
#: of output topics (the pipeline's keys and types, the node's publishers and topic
#: parameters, the replay's recording, :data:`RECORDED_TOPICS`).
OUTPUTS: tuple[OutputTopic, ...] = (
    OutputTopic("mesh_forces", "mesh_forces", JOINT_STATE, parameter="mesh_forces_topic"),
    OutputTopic(
        "mesh_forces_max", "mesh_forces/max", JOINT_STATE, parameter="mesh_forces_max_topic"
    ),
    OutputTopic("load_sharing", "load_sharing", JOINT_STATE, parameter="load_sharing_topic"),
    OutputTopic("diagnostics", "/diagnostics", DIAGNOSTIC_ARRAY, parameter="diagnostics_topic"),
    OutputTopic("life", "life", JOINT_STATE, optional=True, parameter="life_topic"),
    OutputTopic(
        "calibration", "calibration", JOINT_STATE, optional=True, parameter="calibration_topic"
    ),
    OutputTopic("calibration_adopted", "calibration/adopted", JOINT_STATE, optional=True),
    # with vibration_enabled (planetary_twin.vibration.hook; <vibration_topic_prefix>/...)
    OutputTopic("vibration_signal", "vibration/signal", FLOAT64_MULTI_ARRAY, optional=True),
    OutputTopic("vibration_orders", "vibration/orders", JOINT_STATE, optional=True),
    OutputTopic("vibration_indicators", "vibration/indicators", JOINT_STATE, optional=True),
    OutputTopic(
        "vibration_measured_orders", "vibration/measured/orders", JOINT_STATE, optional=True
    ),
    OutputTopic(
        "vibration_measured_indicators",
        "vibration/measured/indicators",
        JOINT_STATE,
        optional=True,
    ),
    OutputTopic("vibration_residual", "vibration/residual", JOINT_STATE, optional=True),
)
#: :data:`OUTPUTS` by key.
OUTPUT_TOPICS: dict[str, OutputTopic] = {o.key: o for o in OUTPUTS}

#: Topics the twin records, as the node names them (relative names resolve under the
#: node namespace), and their types: the inputs, every output of :data:`OUTPUTS`
#: (``life`` when the life monitor is on, ``calibration`` with the live calibration)
#: and ``/clock`` on sim time. See msg_schemas/topics.md.
RECORDED_TOPICS: dict[str, str] = {
    "input_speed": FLOAT64,
    "input_torque": FLOAT64,
    **{o.topic: o.type_name for o in OUTPUTS},
    "/clock": CLOCK,
    "accelerometer": IMU,  # measured (vibration); Float64MultiArray blocks if so set
}

#: Every message type the recorder is expected to register (msg_schemas/ holds each).
RECORDED_TYPES = frozenset(RECORDED_TOPICS.values())


#: string[] blocks already serialized (the joint names of every output message)
_STRING_BLOCKS: dict[tuple[str, ...], bytes] = {}


class _CdrWriter:
    """Minimal little-endian CDR writer (alignment relative to the payload start)."""

    def __init__(self) -> None:
        self.buf = bytearray(_HEADER_LE)

    def _align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b"\x00" * pad

    def uint8(self, v: int) -> None:
        self.buf += struct.pack("<B", v)

    def int32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def uint32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

    def float64(self, v: float) -> None:
        self._align(8)
        self.buf += struct.pack("<d", v)

    def string(self, s: str) -> None:
        data = s.encode("utf-8")
        self.uint32(len(data) + 1)
        self.buf += data + b"\x00"

    def strings(self, items: Sequence[str]) -> None:
        key = tuple(items)
        block = _STRING_BLOCKS.get(key)
        if block is None:  # the same bytes wherever the aligned block starts
            sub = _CdrWriter()
            sub.uint32(len(key))
            for s in key:
                sub.string(s)
            block = bytes(sub.buf[len(_HEADER_LE) :])
            if len(_STRING_BLOCKS) >= 256:
                _STRING_BLOCKS.clear()
            _STRING_BLOCKS[key] = block
        self._align(4)
        self.buf += block

    def float64_array(self, values) -> None:
        """A float64[] from a numpy array or a sequence, packed in one call."""
        arr = np.ascontiguousarray(values, dtype="<f8").ravel()
        self.uint32(arr.size)
        if arr.size:
            self._align(8)
            self.buf += arr.tobytes()

    def float64s(self, values: Sequence[float]) -> None:
        self.uint32(len(values))
        if len(values):
            self._align(8)
            self.buf += struct.pack(f"<{len(values)}d", *values)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        sec, nsec = split_ns(stamp_ns)
        self.int32(sec)
        self.uint32(nsec)
        self.string(frame_id)


#: The last time a ``builtin_interfaces/Time`` holds (int32 seconds): 2038-01-19T03:14:07Z.
STAMP_MAX_NS = (2**31 - 1) * 1_000_000_000 + 999_999_999


def split_ns(t_ns: int) -> tuple[int, int]:
    """Split a time in ns into (sec, nanosec) as builtin_interfaces/Time holds it.

    Raises
    ------
    ValueError
        A time before 1970 or after :data:`STAMP_MAX_NS` (int32 seconds).
    """
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    if not -(2**31) <= sec < 2**31:
        raise ValueError(
            f"time {int(t_ns)} ns is outside builtin_interfaces/Time (int32 seconds, "
            "up to 2038-01-19T03:14:07Z)"
        )
    return sec, nsec


def encode_joint_state(
    stamp_ns: int,
    names: Sequence[str],
    position: Iterable[float] = (),
    velocity: Iterable[float] = (),
    effort: Iterable[float] = (),
    frame_id: str = "",
) -> bytes:
    """Serialize a sensor_msgs/JointState.

    Parameters
    ----------
    stamp_ns : int
        header.stamp [ns].
    names : sequence of str
        Joint names.
    position, velocity, effort : iterable of float
        Arrays, each empty or as long as ``names``.
    frame_id : str
        header.frame_id.

    Returns
    -------
    bytes
        The CDR payload with its 4-byte encapsulation header.
    """
    w = _CdrWriter()
    w.header(stamp_ns, frame_id)
    w.strings(list(names))
    for arr in (position, velocity, effort):
        if isinstance(arr, np.ndarray):  # the same bytes, packed in one call
            w.float64_array(arr)
        else:
            w.float64s([float(x) for x in arr])
    return bytes(w.buf)


def encode_diagnostic_array(
    stamp_ns: int, statuses: Sequence, hardware_id: str, frame_id: str = ""
) -> bytes:
    """Serialize a diagnostic_msgs/DiagnosticArray.

    Parameters
    ----------
    stamp_ns : int
        header.stamp [ns].
    statuses : sequence of planetary_twin.twin.diagnostics.Status
        One DiagnosticStatus each (level, name, message, values).
    hardware_id : str
        hardware_id of every status.
    frame_id : str
        header.frame_id.
    """
    w = _CdrWriter()
    w.header(stamp_ns, frame_id)
    w.uint32(len(statuses))
    for st in statuses:
        w.uint8(int(st.level))
        w.string(st.name)
        w.string(st.message)
        w.string(hardware_id)
        w.uint32(len(st.values))
        for key, value in st.values:
            w.string(key)
            w.string(value)
    return bytes(w.buf)


def encode_float64_multi_array(
    dims: Sequence[tuple[str, int, int]], data_offset: int, data
) -> bytes:
    """Serialize a std_msgs/Float64MultiArray.

    Parameters
    ----------
    dims : sequence of (label, size, stride)
        ``layout.dim``, outermost first (std_msgs/MultiArrayLayout).
    data_offset : int
        ``layout.data_offset``: leading elements of ``data`` that are not array cells.
    data : array_like of float
        ``data``, flat.
    """
    w = _CdrWriter()
    w.uint32(len(dims))
    for label, size, stride in dims:
        w.string(label)
        w.uint32(int(size))
        w.uint32(int(stride))
    w.uint32(int(data_offset))
    w.float64_array(data)
    return bytes(w.buf)


class _CdrReader:
    """Minimal CDR reader of either byte order (alignment relative to the payload)."""

    def __init__(self, data: bytes, what: str) -> None:
        data = bytes(data)
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise ValueError(f"not a CDR {what} payload ({len(data)} bytes)")
        self.data, self.pos, self.what = data, 4, what
        self.end = "<" if data[1] == 1 else ">"

    def _take(self, fmt: str, size: int, align: int):
        self.pos += (-(self.pos - 4)) % align
        if self.pos + size > len(self.data):
            raise ValueError(f"truncated CDR {self.what} payload ({len(self.data)} bytes)")
        out = struct.unpack_from(self.end + fmt, self.data, self.pos)
        self.pos += size
        return out

    def uint32(self) -> int:
        return self._take("I", 4, 4)[0]

    def int32(self) -> int:
        return self._take("i", 4, 4)[0]

    def float64s(self, n: int) -> tuple:
        return self._take(f"{n}d", 8 * n, 8) if n else ()

    def string(self) -> str:
        n = self.uint32()
        if n == 0 or self.pos + n > len(self.data):
            raise ValueError(f"bad string in CDR {self.what} payload")
        text = self.data[self.pos : self.pos + n - 1].decode("utf-8", "replace")
        self.pos += n
        return text

    def float64_array(self) -> np.ndarray:
        n = self.uint32()
        if n == 0:
            return np.zeros(0)
        self.pos += (-(self.pos - 4)) % 8
        if self.pos + 8 * n > len(self.data):
            raise ValueError(f"truncated CDR {self.what} payload ({len(self.data)} bytes)")
        out = np.frombuffer(self.data, self.end + "f8", n, self.pos).astype(float)
        self.pos += 8 * n
        return out


def decode_float64_multi_array(
    data: bytes,
) -> tuple[list[tuple[str, int, int]], int, np.ndarray]:
    """Deserialize a std_msgs/Float64MultiArray into ``(dims, data_offset, data)``.

    ``dims`` is ``[(label, size, stride), ...]``, ``data`` a float numpy array.

    Raises
    ------
    ValueError
        When the payload is not a complete Float64MultiArray.
    """
    r = _CdrReader(data, "std_msgs/Float64MultiArray")
    dims = [(r.string(), r.uint32(), r.uint32()) for _ in range(r.uint32())]
    offset = r.uint32()
    return dims, offset, r.float64_array()


def decode_imu(data: bytes) -> tuple[int, tuple[float, float, float]]:
    """Deserialize a sensor_msgs/Imu into ``(header stamp [ns], linear_acceleration)``.

    Raises
    ------
    ValueError
        When the payload is not a complete Imu message.
    """
    data = bytes(data)
    if len(data) < 16 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f"not a CDR sensor_msgs/Imu payload ({len(data)} bytes)")
    e = "<" if data[1] == 1 else ">"
    sec, nsec, n = struct.unpack_from(e + "iII", data, 4)
    pos = 16 + n  # after header.frame_id (its length counts the terminating NUL)
    pos += (-(pos - 4)) % 8
    # orientation (4), its covariance (9), angular_velocity (3), its covariance (9), then
    # linear_acceleration (3) and its covariance (9): the message must be complete
    if n == 0 or len(data) < pos + 8 * 37:
        raise ValueError(f"truncated CDR sensor_msgs/Imu payload ({len(data)} bytes)")
    ax, ay, az = struct.unpack_from(e + "3d", data, pos + 8 * 25)
    return sec * 1_000_000_000 + nsec, (ax, ay, az)


def encode_imu(
    stamp_ns: int,
    linear_acceleration: Sequence[float],
    frame_id: str = "",
    orientation_covariance_0: float = -1.0,
) -> bytes:
    """Serialize a sensor_msgs/Imu carrying only a linear acceleration [m/s²].

    Orientation and angular velocity are unknown: their covariances' first element is
    -1 (the message's convention for "not provided"); the acceleration covariance is 0
    (unknown).
    """
    w = _CdrWriter()
    w.header(stamp_ns, frame_id)
    for v in (0.0, 0.0, 0.0, 1.0):  # orientation quaternion
        w.float64(v)
    for i in range(9):
        w.float64(orientation_covariance_0 if i == 0 else 0.0)
    for _ in range(3):
        w.float64(0.0)
    for i in range(9):
        w.float64(-1.0 if i == 0 else 0.0)
    for v in linear_acceleration:
        w.float64(float(v))
    for _ in range(9):
        w.float64(0.0)
    return bytes(w.buf)


def encode_clock(t_ns: int) -> bytes:
    """Serialize a rosgraph_msgs/Clock."""
    w = _CdrWriter()
    sec, nsec = split_ns(t_ns)
    w.int32(sec)
    w.uint32(nsec)
    return bytes(w.buf)


def decode_float64(data: bytes) -> float:
    """Deserialize a std_msgs/Float64 (either byte order).

    Raises
    ------
    ValueError
        When the payload is too short or of an unknown representation.
    """
    data = bytes(data)
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f"not a CDR std_msgs/Float64 payload ({len(data)} bytes)")
    return struct.unpack("<d" if data[1] == 1 else ">d", data[4:12])[0]


def decode_clock_ns(data: bytes) -> int:
    """Deserialize a rosgraph_msgs/Clock into a time in ns."""
    data = bytes(data)
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f"not a CDR rosgraph_msgs/Clock payload ({len(data)} bytes)")
    sec, nsec = struct.unpack("<iI" if data[1] == 1 else ">iI", data[4:12])
    return sec * 1_000_000_000 + nsec


class JointStateLayout:
    """A sensor_msgs/JointState of fixed names whose three arrays are each as long as the
    names: every byte but the stamp and the values is the same from one message to the
    next, so it is encoded once (the twin's ``mesh_forces`` at every output tick).

    :meth:`encode` gives the bytes :func:`encode_joint_state` gives, in one copy of a
    template and four buffer writes instead of a CDR writer per field.

    Parameters
    ----------
    names : sequence of str
        The joint names.
    frame_id : str
        header.frame_id.
    """

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        self.names = tuple(names)
        self.frame_id = frame_id
        n = len(self.names)
        w = _CdrWriter()
        w.header(0, frame_id)
        w.strings(list(self.names))
        self._offsets = []
        for _ in range(3):
            w.uint32(n)
            if n:
                w._align(8)
            self._offsets.append(len(w.buf))
            w.buf += bytes(8 * n)
        self._template = bytes(w.buf)

    def encode(self, stamp_ns: int, position, velocity, effort) -> bytes:
        """The CDR payload (:func:`encode_joint_state` for these names and arrays)."""
        n = len(self.names)
        arrays = (position, velocity, effort)
        for a in arrays:  # numpy float64 arrays of n values (every tick): their bytes
            if a.__class__ is not np.ndarray or a.dtype != _F8 or a.size != n:
                return self._encode_any(stamp_ns, arrays)
        buf = bytearray(self._template)
        struct.pack_into("<iI", buf, 4, *split_ns(stamp_ns))
        at_p, at_v, at_e = self._offsets
        buf[at_p : at_p + 8 * n] = position.tobytes()  # C order, as reshape(-1) has it
        buf[at_v : at_v + 8 * n] = velocity.tobytes()
        buf[at_e : at_e + 8 * n] = effort.tobytes()
        return bytes(buf)

    def _encode_any(self, stamp_ns: int, arrays: tuple) -> bytes:
        """:meth:`encode` of any array-likes (lists, other dtypes, other lengths)."""
        n = len(self.names)
        flat = [np.asarray(a, dtype="<f8").reshape(-1) for a in arrays]
        if any(a.size != n for a in flat):  # another layout: the general encoder
            p, v, e = flat
            return encode_joint_state(stamp_ns, self.names, p, v, e, frame_id=self.frame_id)
        buf = bytearray(self._template)
        buf[4:12] = struct.pack("<iI", *split_ns(stamp_ns))
        for at, a in zip(self._offsets, flat):
            buf[at : at + 8 * n] = a.tobytes()
        return bytes(buf)


_MESH_LAYOUTS: dict[tuple, JointStateLayout] = {}
_F8 = np.dtype("<f8")


# -- twin outputs ------------------------------------------------------------------------
def mesh_forces(stamp_ns: int, mesh_names: Sequence[str], snapshot) -> bytes:
    """``mesh_forces``: instantaneous deflection, rate and force of every mesh."""
    key = tuple(mesh_names)
    layout = _MESH_LAYOUTS.get(key)
    if layout is None:
        layout = _MESH_LAYOUTS.setdefault(key, JointStateLayout(key))
    return layout.encode(stamp_ns, snapshot.deflection, snapshot.deflection_rate, snapshot.force)


def mesh_forces_max(window, mesh_names: Sequence[str]) -> bytes:
    """``mesh_forces/max``: window max dynamic load ratio, min ratio and max force."""
    st = window.stats
    return encode_joint_state(
        window.end_ns, mesh_names, _clean(st.max_dlr), _clean(st.min_dlr), _clean(st.max_force)
    )


def load_sharing(window, n_planets: int) -> bytes:
    """``load_sharing``: per-planet share of the load over the window, then Kγ."""
    names = [f"planet_{j + 1}" for j in range(n_planets)] + ["kgamma"]
    effort = list(_clean(window.stats.planet_share)) + [_clean1(window.stats.kgamma)]
    return encode_joint_state(window.end_ns, names, (), (), effort)


def _clean1(x) -> float:
    x = float(x)
    return x if math.isfinite(x) else 0.0


def _clean(values) -> list:
    """Replace non-finite window values (e.g. an empty window's ±inf) by 0.0."""
    return [_clean1(x) for x in values]

"""Speed and torque samples from any common bag, streamed in log-time order (no rclpy).

One reader, built on rosbags' ``AnyReader``, for rosbag2 directories and bare storage
files (MCAP ``.mcap`` or sqlite3 ``.db3``) and ROS 1 ``.bag`` files. An input is a
topic plus, optionally, a field path into its message:

* ``std_msgs/Float64``, ``Float32`` (or any message with a numeric ``data``): no field
  needed;
* any other message: a path of attribute names and indices, e.g. ``velocity[0]`` of a
  ``sensor_msgs/JointState`` or ``twist.angular.z`` of a ``geometry_msgs/TwistStamped``;
  or, for a JointState, a joint name and the array (``velocity``).

Each message is read by :class:`planetary_twin.bag.input_decoder.InputDecoder`, the
decoder the live node's pipeline uses too. Values are converted to SI at this edge
(speed: rad/s, rpm, Hz = rev/s -> rad/s; torque: N·m, kN·m -> N·m) and handed on as
``(t_ns, channel, value_si, topic, cdr)`` (:meth:`BagInputs.stamped` adds the message's
header stamp, None when it has none),
where ``cdr`` is the SI value re-encoded as a ``std_msgs/Float64`` CDR payload (what the
twin's input topics carry) and ``topic`` is the twin's input topic (``/input_speed``,
``/input_torque``) the value stands for. A value that cannot be read from a message
(index out of range, not a number) is handed on as NaN, so that the input checks count
and refuse it like any bad sample. Messages are read lazily: memory does not grow with
the length of the bag.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planetary_twin.bag.cdr import encode_float64
from planetary_twin.bag.input_decoder import (
    SCALAR_TYPES,
    SPEED,
    SPEED_UNITS,
    TORQUE,
    TORQUE_UNITS,
    InputDecoder,
    InputFormat,
    InputFormatError,
    jazzy_typestore,
    unit_factor,
)
from planetary_twin.bag.input_decoder import parse_field as _parse_field

__all__ = [
    "SPEED_UNITS",
    "TORQUE_UNITS",
    "BagError",
    "InputSpec",
    "InputSelection",
    "BagInputs",
    "open_inputs",
    "encode_float64",
    "parse_field",
]

#: Channel of the messages of a raw topic (``BagInputs(raw_topics=...)``).
RAW = "raw"

#: the twin's own input topics, on which the (SI, Float64) copies of the inputs go
TWIN_TOPICS = {SPEED: "/input_speed", TORQUE: "/input_torque"}


class BagError(RuntimeError):
    """The bag cannot be read as asked (unreadable, missing topic, unusable type)."""


@dataclass(frozen=True)
class InputSpec:
    """Where one input comes from and in what unit.

    Attributes
    ----------
    channel : {"speed", "torque"}
        The twin input it drives.
    topic : str
        Topic in the bag (with or without the leading slash).
    field : str or None
        Field path into the message (``velocity[0]``); None: the ``data`` of a
        ``std_msgs`` scalar.
    unit : str
        Unit of the values in the bag (a key of :data:`SPEED_UNITS` or
        :data:`TORQUE_UNITS`).
    joint : str or None
        JointState only: the joint whose entry of ``field`` (an array) is the input.
    """

    channel: str
    topic: str
    field: str | None = None
    unit: str = ""
    joint: str | None = None

    @property
    def name(self) -> str:
        """Name of the input in summaries: the topic, plus the field path if any."""
        key = _topic_key(self.topic)
        name = f"{key}.{self.field.strip()}" if self.field else key
        return f"{name}[{self.joint}]" if self.joint else name

    @property
    def option(self) -> str:
        """The command-line option naming the topic (for error messages)."""
        return f"--{self.channel}-topic"

    @property
    def factor(self) -> float:
        """Multiplier from the bag's unit to SI."""
        try:
            return unit_factor(self.channel, self.unit)
        except InputFormatError as exc:
            raise BagError(str(exc)) from None


@dataclass(frozen=True)
class InputSelection:
    """Where a bag holds the twin's speed and torque, and in what units.

    The replay's input options (``--speed-topic``, ``--speed-field``, ``--speed-unit``,
    ``--speed-joint`` and their torque twins), as one value for :func:`open_inputs` and
    :func:`planetary_twin.replay.bag_replay.replay_bag`.

    Attributes
    ----------
    speed_topic, torque_topic : str
        Topics (with or without the leading slash).
    speed_field, torque_field : str or None
        Field paths into the messages (``velocity[0]``); None: std_msgs scalars.
    speed_unit : {"rad/s", "rpm", "hz"}
    torque_unit : {"N.m", "kN.m"}
    speed_joint, torque_joint : str or None
        JointState only: the joint whose entry of the field (an array) is the input.
    """

    speed_topic: str = "input_speed"
    torque_topic: str = "input_torque"
    speed_field: str | None = None
    torque_field: str | None = None
    speed_unit: str = "rad/s"
    torque_unit: str = "N.m"
    speed_joint: str | None = None
    torque_joint: str | None = None

    def specs(self) -> tuple[InputSpec, InputSpec]:
        """The speed's and the torque's :class:`InputSpec`."""
        return (
            InputSpec(
                SPEED, self.speed_topic, self.speed_field, self.speed_unit, self.speed_joint
            ),
            InputSpec(
                TORQUE, self.torque_topic, self.torque_field, self.torque_unit, self.torque_joint
            ),
        )


def parse_field(path: str, option: str = "field") -> list[str | int]:
    """Split a field path (``a.b[2].c``) into attribute names and indices.

    Raises
    ------
    BagError
        One line naming ``option`` when the path is malformed.
    """
    try:
        return _parse_field(path, option)
    except InputFormatError as exc:
        raise BagError(str(exc)) from None


def default_typestore() -> Any:
    """ROS 2 Jazzy message types, for bags that carry no definitions (built once)."""
    return jazzy_typestore()


def _topic_key(name: str) -> str:
    return name.strip().lstrip("/")


class BagInputs:
    """An open bag and the two input streams read from it.

    Use as a context manager; iterating yields ``(t_ns, channel, value_si, topic,
    cdr_payload)`` in log-time order.

    Parameters
    ----------
    path : str or Path
        rosbag2 directory, ``.mcap`` or ``.db3`` file, or ROS 1 ``.bag``.
    speed, torque : InputSpec
        The two inputs.

    Raises
    ------
    BagError
        On opening: the bag cannot be read, a topic is missing (the message lists the
        bag's topics and types), has no messages, or a field path does not fit its type.
    """

    def __init__(
        self,
        path: str | Path,
        speed: InputSpec,
        torque: InputSpec,
        raw_topics: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.specs = (speed, torque)
        #: Extra topics handed on as they are (``{topic: option naming it}``): yielded as
        #: ``(t_ns, RAW, nan, topic as in the bag, CDR payload)`` in the same time order.
        self.raw_topics = dict(raw_topics or {})
        self._reader: Any = None
        self.counts = {SPEED: 0, TORQUE: 0}
        self.topics: dict[str, str] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None

    # -- opening -----------------------------------------------------------------------
    def __enter__(self) -> BagInputs:
        if self._reader is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Open the bag and check the inputs against its topics and types."""
        from rosbags.highlevel import AnyReader

        for spec in self.specs:
            spec.factor  # noqa: B018 - validates the unit before reading anything
        if not self.path.exists():
            raise BagError(f"cannot read {self.path}: no such file or directory")
        try:
            reader = AnyReader([self.path], default_typestore=default_typestore())
            reader.open()
        except Exception as exc:  # rosbags raises its own errors on a damaged bag
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise BagError(f"cannot read {self.path} as a bag: {text}") from None
        self._reader = reader
        self.topics = {c.topic: c.msgtype for c in reader.connections}
        try:
            self._plan()
            self.start_ns, self.end_ns = reader.start_time, reader.end_time
        except BaseException:
            self.close()
            raise

    def _plan(self) -> None:
        reader = self._reader
        by_key: dict[str, list] = {}
        for c in reader.connections:
            by_key.setdefault(_topic_key(c.topic), []).append(c)
        self._routes: dict[int, list[tuple[InputSpec | None, InputDecoder | None]]] = {}
        self._connections = []
        for spec in self.specs:
            conns = by_key.get(_topic_key(spec.topic))
            if not conns:
                have = ", ".join(f"{t} ({m})" for t, m in sorted(self.topics.items()))
                raise BagError(
                    f"{spec.option}: {spec.topic!r} is not in {self.path}; "
                    f"its topics: {have or 'none'}"
                )
            for c in conns:
                decoder = self._decoder_for(c.msgtype, spec)
                if id(c) not in self._routes:
                    self._connections.append(c)
                self._routes.setdefault(id(c), []).append((spec, decoder))
            if sum(c.msgcount for c in conns) == 0:
                raise BagError(f"{spec.option}: {spec.topic!r} has no messages in {self.path}")
        for topic, option in self.raw_topics.items():
            conns = by_key.get(_topic_key(topic))
            if not conns:
                have = ", ".join(f"{t} ({m})" for t, m in sorted(self.topics.items()))
                raise BagError(
                    f"{option}: {topic!r} is not in {self.path}; its topics: {have or 'none'}"
                )
            for c in conns:
                if id(c) not in self._routes:
                    self._connections.append(c)
                self._routes.setdefault(id(c), []).append((None, None))

    def _decoder_for(self, msgtype: str, spec: InputSpec) -> InputDecoder:
        if msgtype not in self._reader.typestore.fielddefs:
            raise BagError(
                f"{spec.option}: {spec.topic!r} is {msgtype}, whose definition is neither "
                "in the bag nor a ROS 2 Jazzy type; record it with its definition"
            )
        if not spec.field and not spec.joint and msgtype not in SCALAR_TYPES:
            raise BagError(
                f"{spec.option}: {spec.topic!r} is {msgtype}, not a std_msgs number; "
                f"choose a field with --{spec.channel}-field (e.g. velocity[0])"
            )
        fmt = InputFormat(msgtype, spec.field, spec.joint, spec.unit)
        try:
            return InputDecoder(spec.channel, fmt, self._reader.typestore)
        except InputFormatError as exc:
            raise BagError(str(exc)) from None

    def close(self) -> None:
        """Close the bag (idempotent)."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    # -- reading -----------------------------------------------------------------------
    def __iter__(self) -> Iterator[tuple[int, str, float, str, bytes]]:
        for t_ns, channel, value, topic, cdr, _ in self.stamped():
            yield t_ns, channel, value, topic, cdr

    def stamped(self) -> Iterator[tuple[int, str, float, str, bytes, int | None]]:
        """As iterating, with the message's header stamp [ns] last (None: none)."""
        if self._reader is None:
            raise BagError("the bag is not open")
        reader = self._reader
        try:
            for conn, t_ns, raw in reader.messages(connections=self._connections):
                routes = self._routes[id(conn)]
                if routes[0][0] is None:  # a raw topic: the CDR payload as recorded
                    yield (t_ns, RAW, math.nan, conn.topic, self._cdr(conn, raw), None)
                    continue
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception:  # a damaged message: a bad sample, counted downstream
                    msg = None
                for spec, decoder in routes:
                    if spec is None or decoder is None:  # not reached: raw routes are all raw
                        continue
                    value, stamp = decoder.value_of(msg)
                    self.counts[spec.channel] += 1
                    yield (
                        t_ns,
                        spec.channel,
                        value,
                        TWIN_TOPICS[spec.channel],
                        encode_float64(value),
                        stamp,
                    )
        except BagError:
            raise
        except Exception as exc:
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise BagError(f"cannot read {self.path}: {text}") from None

    def _cdr(self, conn: Any, raw: bytes) -> bytes:
        """A raw topic's message as CDR (ROS 1 bags: converted; ROS 2: as recorded)."""
        reader = self._reader
        if getattr(reader, "is2", True):
            return bytes(raw)
        try:
            msg = reader.deserialize(raw, conn.msgtype)
            return bytes(reader.typestore.serialize_cdr(msg, conn.msgtype))
        except Exception:  # undecodable: handed on empty, refused downstream
            return b""


def open_inputs(
    path: str | Path,
    inputs: InputSelection | None = None,
    raw_topics: dict[str, str] | None = None,
) -> BagInputs:
    """Open a bag's speed and torque for streaming, checked before anything is read.

    Parameters
    ----------
    path : str or Path
        rosbag2 directory, ``.mcap`` or ``.db3`` file, or ROS 1 ``.bag``.
    inputs : InputSelection, optional
        Where the inputs are; None: ``std_msgs/Float64`` on ``input_speed`` [rad/s]
        and ``input_torque`` [N·m].

    Returns
    -------
    BagInputs
        Open; iterate it for ``(t_ns, channel, value_si, topic, cdr_payload)`` in
        log-time order (``channel`` "speed" or "torque", ``topic`` the twin's input
        topic, ``cdr_payload`` the SI value as a std_msgs/Float64 CDR payload; its
        :meth:`BagInputs.stamped` adds the header stamp), then ``close()`` it (or use
        it as a context manager).

    Raises
    ------
    BagError
        At once: see :class:`BagInputs`.
    """
    bag = BagInputs(path, *(inputs or InputSelection()).specs(), raw_topics=raw_topics)
    bag.open()
    return bag

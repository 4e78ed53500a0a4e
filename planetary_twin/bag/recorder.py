"""MCAP recording of the twin's topics, written the way rosbag2 (Jazzy) writes them.

:class:`McapRecorder` takes already serialized CDR payloads (the node's encoded
outputs or raw subscription bytes) and
writes them as ``ros2`` profile MCAP: one ``ros2msg`` schema per type with the complete
definition (:mod:`planetary_twin.bag.schemas`), one ``cdr`` channel per topic with the
``offered_qos_profiles`` and ``topic_type_hash`` metadata, messages with
``log_time`` = receive time and ``publish_time`` = send time in integer nanoseconds and
a per-topic sequence number, chunked and indexed, optionally compressed, split by size
and / or duration. Written into a directory, the result is a rosbag2 bag
(``<dir>/<dir name>_<i>.mcap`` plus ``metadata.yaml``); written to a ``.mcap`` path, a
single file. See docs/recording.md.

Failure model: opening an unwritable path raises :class:`RecorderError` naming the path;
after that no method raises on I/O problems. A failed write puts the recorder into the
``failed`` state (reported once through ``on_error`` and the ``logging`` module, kept
in :attr:`McapRecorder.error`) and every later record is counted in
:attr:`RecorderStats.dropped`. Completed chunks reach the operating system as they are
written, so a killed process leaves every chunk but the one in progress readable
(:mod:`planetary_twin.bag.recovery` rewrites such a file into a finished one).

No rclpy import: payloads arrive serialized (the tests' rclpy helpers live in test/).
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, cast

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

from planetary_twin.bag import bag_metadata, cdr, schemas

_LOG = logging.getLogger(__name__)

#: Indexes written: every file has chunks and the rosbag2 metadata record, never attachments.
INDEX_TYPES = IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA

#: The MCAP header's library string.
LIBRARY = f"planetary_twin McapRecorder; {LIBRARY_IDENTIFIER}"

_COMPRESSION = {
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
    "lz4": CompressionType.LZ4,
    "zstd": CompressionType.ZSTD,
}


class RecorderError(RuntimeError):
    """The recording could not be started; :attr:`path` names the file or directory.

    Attributes
    ----------
    path : pathlib.Path
        The path that could not be created or written.
    """

    def __init__(self, path: str | os.PathLike, message: str) -> None:
        super().__init__(f"{path}: {message}")
        self.path = Path(path)


@dataclass
class RecorderStats:
    """Counters of the work done.

    Attributes
    ----------
    received : int
        Calls of write.
    written : int
        Records handed to the MCAP writer and not lost since (in a completed chunk
        on disk, or in the chunk in progress).
    dropped : int
        Records not recorded: invalid payload, unknown topic, written after close or
        after a failure, or in a chunk whose write failed.
    invalid : int
        The part of ``dropped`` refused because the payload was not a complete
        message of the topic's type (or had a bad time stamp).
    trimmed : int
        Payloads cut to their true CDR length or whose padding was zeroed (the
        ``serialize_message`` trap, see :mod:`planetary_twin.bag.cdr`).
    bytes_written : int
        Bytes of all files written so far.
    chunks : int
        Chunks written.
    files : int
        Files opened.
    """

    received: int = 0
    written: int = 0
    dropped: int = 0
    invalid: int = 0
    trimmed: int = 0
    bytes_written: int = 0
    chunks: int = 0
    files: int = 0


@dataclass
class _Topic:
    name: str
    type_name: str
    schema: schemas.MessageSchema
    qos: list
    qos_yaml: str
    checked: bool
    count: int = 0
    sequence: int = 0


@dataclass
class _FileInfo:
    path: Path
    start_ns: int | None = None
    end_ns: int = 0
    count: int = 0
    size: int = 0

    def as_metadata(self) -> dict:
        return {
            "path": self.path.name,
            "starting_time_ns": self.start_ns or 0,
            "duration_ns": (self.end_ns - (self.start_ns or 0)) if self.count else 0,
            "message_count": self.count,
        }


class _Sink:
    """The file the MCAP writer writes to: every write goes straight to the OS.

    The MCAP writer writes a whole record group per call (header, a chunk, the chunk's
    message indexes, the summary), so passing each call on at once means a completed
    chunk is never held in a user-space buffer. A call that starts with the chunk
    opcode (0x06) is a complete chunk record: :attr:`chunks` counts those that reached
    the operating system.
    """

    def __init__(self, path: Path, exclusive: bool, fsync: bool) -> None:
        self._file = open(path, "xb" if exclusive else "wb")
        self._fsync = fsync
        self.size = 0
        self.chunks = 0

    def write(self, data: bytes) -> int:
        self._file.write(data)
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self.size += len(data)
        if data[:1] == b"\x06":
            self.chunks += 1
        return len(data)

    def tell(self) -> int:
        return self.size

    def rewind(self) -> None:
        """Start the file again (empty): see ``McapRecorder._restart_unchunked``."""
        self._file.seek(0)
        self._file.truncate()
        self.size = 0
        self.chunks = 0

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def resolve_topic(name: str, namespace: str = "/") -> str:
    """Resolve a relative topic name under a node namespace (``~`` is not handled).

    Parameters
    ----------
    name : str
        ``input_speed`` (relative) or ``/diagnostics`` (absolute).
    namespace : str
        The node namespace, e.g. ``/gearbox`` (``/`` for none).

    Returns
    -------
    str
        The fully qualified name, e.g. ``/gearbox/input_speed``.
    """
    if name.startswith("~"):
        raise ValueError(f"private topic names need the node name: {name!r}")
    if name.startswith("/"):
        return name
    namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{namespace}/{name}"


class McapRecorder:
    """Write serialized ROS 2 messages into MCAP files as rosbag2 does.

    Parameters
    ----------
    path : str or os.PathLike
        A path ending in ``.mcap``: one file (no splitting). Any other path: a bag
        directory, created and not allowed to exist already (like ``ros2 bag
        record -o``), holding ``<name>_0.mcap``, ``<name>_1.mcap``, ... and
        ``metadata.yaml``.
    chunk_size : int
        Uncompressed chunk size [bytes] at which a chunk is closed and written
        (default 768 KiB, rosbag2's MCAP default).
    chunk_interval_s : float or None
        Also close the chunk in progress when it is older than this [s, wall clock],
        checked on every write: it bounds what a crash can lose at low data rates.
        None or 0 to close chunks by size only. Default 1 s.
    compression : str
        ``"none"`` (default, like rosbag2), ``"zstd"`` or ``"lz4"``: chunk compression.
    max_file_size : int
        Split when the current file has reached this many bytes on disk (0: no
        split by size). Checked before each message, so a file ends up larger by up
        to one chunk and the summary.
    max_file_duration_s : float
        Split when a message's log time is more than this after the first one of the
        current file [s] (0: no split by duration).
    overwrite : bool
        For a ``.mcap`` path only: replace an existing file instead of refusing.
    fsync : bool
        fsync every chunk (survives power loss as well as a killed process; slower).
    check_payloads : bool
        Cut every payload to its true CDR length and zero its padding (see
        :mod:`planetary_twin.bag.cdr`); a payload that is not a complete message of
        its topic's type is dropped and counted. Default True.
    on_error : callable, optional
        Called with a message (str) for each problem: the first failure, a refused
        payload of a topic (first time), a metadata.yaml that could not be written.
        Must not raise (what it raises is ignored).
    custom_data : mapping of str to str, optional
        ``custom_data`` of the rosbag2 metadata.
    ros_distro : str
        ``ros_distro`` of the rosbag2 metadata.

    Raises
    ------
    RecorderError
        When the directory or the first file cannot be created or written (the
        message names the path and the reason, e.g. "No space left on device").
    ValueError
        For an invalid option (unknown compression, splitting a single file, ...).
    """

    def __init__(  # noqa: PLR0913 - keyword-only recorder options, as ros2 bag record's
        self,
        path: str | os.PathLike,
        *,
        chunk_size: int = 768 * 1024,
        chunk_interval_s: float | None = 1.0,
        compression: str = "none",
        max_file_size: int = 0,
        max_file_duration_s: float = 0.0,
        overwrite: bool = False,
        fsync: bool = False,
        check_payloads: bool = True,
        on_error: Callable[[str], Any] | None = None,
        custom_data: dict | None = None,
        ros_distro: str = "jazzy",
    ) -> None:
        path = Path(path)
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of none, zstd, lz4, not {compression!r}")
        if int(chunk_size) <= 0:
            raise ValueError(f"chunk_size must be > 0 bytes, not {chunk_size!r}")
        if max_file_size < 0 or max_file_duration_s < 0:
            raise ValueError("max_file_size and max_file_duration_s must be >= 0")
        self.single_file = path.suffix == ".mcap"
        if self.single_file and (max_file_size or max_file_duration_s):
            raise ValueError(
                "splitting needs a bag directory: give a path without the .mcap suffix"
            )
        self.path = path
        self.chunk_size = int(chunk_size)
        self.chunk_interval_s = float(chunk_interval_s or 0.0)
        self.compression = compression or "none"
        self.max_file_size = int(max_file_size)
        self.max_file_duration_ns = int(round(max_file_duration_s * 1e9))
        self.check_payloads = check_payloads
        self.stats = RecorderStats()
        #: The first fatal error (the recorder then drops everything), or None.
        self.error: str | None = None
        self._overwrite = overwrite
        self._fsync = fsync
        self._on_error = on_error
        self._custom_data = dict(custom_data or {})
        self._ros_distro = ros_distro
        self._topics: dict[str, _Topic] = {}
        self._files: list[_FileInfo] = []
        self._writer: Writer | None = None
        self._sink: _Sink | None = None
        self._pending = 0  # messages in the chunk in progress
        self._chunk_started = time.monotonic()
        self._closed = False
        self._close_pending = False
        self._after_close: Callable[[], None] | None = None
        self._owner: int | None = None
        self._lock = threading.RLock()
        self._reported: set = set()
        if not self.single_file:
            if path.exists():
                raise RecorderError(path, "bag directory already exists, will not overwrite")
            try:
                path.mkdir(parents=True)
            except OSError as err:
                raise RecorderError(path, f"cannot create bag directory: {err.strerror}") from err
        self._open_file()

    # -- public API ------------------------------------------------------------------
    @property
    def status(self) -> str:
        """``"recording"``, ``"failed"`` (see :attr:`error`) or ``"closed"``."""
        if self._closed:
            return "closed"
        return "failed" if self.error else "recording"

    @property
    def files(self) -> list[Path]:
        """Paths of the MCAP files written so far (the last one possibly open)."""
        return [f.path for f in self._files]

    @property
    def topics(self) -> dict[str, str]:
        """Registered topics: fully qualified name -> type."""
        return {name: t.type_name for name, t in self._topics.items()}

    def add_topic(
        self, topic: str, type_name: str, offered_qos: Iterable[Any] = (bag_metadata.RELIABLE_10,)
    ) -> None:
        """Register a topic (its schema and channel) before its first message.

        Parameters
        ----------
        topic : str
            Fully qualified name, e.g. ``/gearbox/mesh_forces``
            (``Publisher.topic_name`` / ``Subscription.topic_name``, or
            :func:`resolve_topic`).
        type_name : str
            ``pkg/msg/Type``.
        offered_qos : iterable of rclpy.qos.QoSProfile or mapping
            QoS profiles offered by the topic's publishers, stored in the channel's
            ``offered_qos_profiles`` (``ros2 bag play`` offers them again). Default:
            reliable, volatile, keep last 10. For a subscribed topic, pass the
            ``qos_profile`` of each ``node.get_publishers_info_by_topic(topic)``
            entry (what rosbag2 records), or ``()`` when unknown.

        Raises
        ------
        ValueError
            When the name is not fully qualified or the topic exists with another type.
        planetary_twin.bag.schemas.SchemaError
            When the type's definition is not installed.
        """
        if not topic.startswith("/"):
            raise ValueError(
                f"topic names must be fully qualified, got {topic!r} (see resolve_topic)"
            )
        type_name = schemas.full_type_name(type_name)
        schema = schemas.load_schema(type_name)
        checked = self.check_payloads
        if checked:
            try:
                cdr.layout(type_name)
            except schemas.SchemaError as err:
                checked = False
                self._report(f"payloads of {topic} are written unchecked: {err}")
        qos = [bag_metadata.to_profile(p) for p in offered_qos]
        with self._locked():
            known = self._topics.get(topic)
            if known is not None:
                if known.type_name != type_name:
                    raise ValueError(
                        f"topic {topic} is registered as {known.type_name}, not {type_name}"
                    )
                return
            info = _Topic(
                topic, type_name, schema, qos, bag_metadata.offered_qos_yaml(qos), checked
            )
            self._topics[topic] = info
            if self._writer is not None and self.error is None:
                try:
                    self._register(info)
                except Exception as err:  # noqa: B902 - reported, never raised
                    self._lose_pending(f"cannot register {topic} in {self._files[-1].path}", err)
                self._sync_chunks()

    def write(
        self,
        topic: str,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        *,
        exact: bool = False,
    ) -> bool:
        """Record one serialized message.

        Parameters
        ----------
        topic : str
            A registered, fully qualified topic name.
        data : bytes-like
            The CDR payload (with its encapsulation header).
        log_time_ns : int
            Receive time [ns] (the recording node's clock, as rosbag2 uses).
        publish_time_ns : int, optional
            Send time [ns] (``source_timestamp`` of the message info for a received
            message); defaults to ``log_time_ns``.
        exact : bool
            The caller vouches that ``data`` is ``bytes`` holding exactly one message of
            the topic's type with zeroed padding (what the twin's own encoders write):
            it is not checked against the type (``check_payloads``), which would return
            it unchanged. Default False: checked.

        Returns
        -------
        bool
            True when the record was accepted, False when it was dropped (counted in
            :attr:`stats`). Never raises for I/O problems.
        """
        with self._locked():
            return self._write(topic, data, log_time_ns, publish_time_ns, exact)

    def write_many(self, records: Iterable[tuple], *, exact: bool = False) -> int:
        """Record several serialized messages in order, under one taking of the lock.

        Parameters
        ----------
        records : iterable of (topic, data, log_time_ns, publish_time_ns or None)
            As :meth:`write` takes them, one tuple per message.
        exact : bool
            As in :meth:`write`, for every record.

        Returns
        -------
        int
            The number of records accepted (the others are counted in :attr:`stats`).
        """
        with self._locked():
            write = self._write
            return sum(write(t, d, log, pub, exact) for t, d, log, pub in records)

    def _write(
        self,
        topic: str,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None,
        exact: bool,
    ) -> bool:
        """:meth:`write` with the lock held."""
        self.stats.received += 1
        info = self._topics.get(topic)
        if self._closed or self.error is not None or info is None:
            self.stats.dropped += 1
            if info is None and not self._closed and self.error is None:
                self._report_once(
                    ("unknown", topic), f"message on unregistered topic {topic} dropped"
                )
            return False
        try:
            log_time = int(log_time_ns)
            publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
            if log_time < 0 or publish_time < 0 or log_time >= 2**64:
                raise cdr.CdrError(
                    f"time stamps must be >= 0 ns, got {log_time_ns}, {publish_time_ns}"
                )
            payload = bytes(data) if not isinstance(data, bytes) else data
            if info.checked and not exact:
                trimmed = cdr.exact(payload, info.type_name)
                if trimmed is not payload:
                    self.stats.trimmed += 1
                payload = trimmed
        except (cdr.CdrError, TypeError, ValueError, OverflowError) as err:
            self.stats.dropped += 1
            self.stats.invalid += 1
            self._report_once(("invalid", topic), f"invalid record on {topic} dropped: {err}")
            return False
        return self._append(info, payload, log_time, publish_time)

    def flush(self) -> None:
        """Write the chunk in progress now (e.g. from a 1 Hz timer when data is sparse)."""
        with self._locked():
            if self._writer is None or self.error is not None or self._closed:
                return
            self._flush_chunk()

    def close(self) -> None:
        """Finish every file (summary, indexes, metadata) and write metadata.yaml.

        Idempotent and never raises; may be called from a signal handler, also one
        that interrupted a write in the same thread (the close then happens when that
        write returns).
        """
        if self._busy_here():
            self._close_pending = True  # re-entered from a signal handler
            return
        with self._locked():
            self._close_now()

    def _busy_here(self) -> bool:
        """True while this thread is inside a method holding the lock."""
        return self._owner == threading.get_ident()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            if not self._closed:
                self.close()
        except Exception:  # noqa: B902 - interpreter shutdown
            pass

    # -- internals ----------------------------------------------------------------------
    def _locked(self) -> _Guard:
        return _Guard(self)

    def _open_file(self) -> None:
        index = len(self._files)
        if self.single_file:
            file_path = self.path
        else:
            file_path = self.path / f"{self.path.name}_{index}.mcap"
        try:
            sink = _Sink(
                file_path, exclusive=not (self.single_file and self._overwrite), fsync=self._fsync
            )
        except FileExistsError as err:
            raise RecorderError(
                file_path, "file already exists (pass overwrite=True to replace it)"
            ) from err
        except OSError as err:
            raise RecorderError(file_path, f"cannot create MCAP file: {_describe(err)}") from err
        try:
            writer = Writer(
                cast(IO[bytes], sink),  # _Sink has the file methods the writer calls
                chunk_size=self.chunk_size,
                compression=_COMPRESSION[self.compression],
                # no ATTACHMENT index: the writer would emit an empty AttachmentIndex
                # group behind a SummaryOffset (pymcap-cli doctor:
                # SUMMARY_OFFSET_WITHOUT_GROUP); the rosbag2 C++ writer skips it too
                index_types=INDEX_TYPES,
                repeat_channels=True,
                repeat_schemas=True,
                use_chunking=True,
                use_statistics=True,
                use_summary_offsets=True,
                enable_crcs=True,
            )
            writer.start(profile="ros2", library=LIBRARY)
        except Exception as err:  # noqa: B902 - turned into one clear error
            try:
                sink.close()
            except OSError:
                pass
            raise RecorderError(file_path, f"cannot write MCAP file: {_describe(err)}") from err
        self._sink, self._writer = sink, writer
        self._files.append(_FileInfo(file_path))
        self.stats.files += 1
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._pending = 0
        self._sink_chunks = 0
        self._chunk_started = time.monotonic()
        for info in self._topics.values():
            self._register(info)

    def _register(self, info: _Topic) -> None:
        assert self._writer is not None
        schema_id = self._schema_ids.get(info.type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=info.schema.name,
                encoding=info.schema.encoding,
                data=info.schema.text.encode("utf-8"),
            )
            self._schema_ids[info.type_name] = schema_id
        self._channel_ids[info.name] = self._writer.register_channel(
            topic=info.name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={
                "offered_qos_profiles": info.qos_yaml,
                "topic_type_hash": info.schema.type_hash,
            },
        )

    def _append(self, info: _Topic, payload: bytes, log_time: int, publish_time: int) -> bool:
        assert self._writer is not None and self._sink is not None
        current = self._files[-1]
        if current.count and self._should_split(current, log_time):
            if not self._split():
                self.stats.dropped += 1
                return False
            current = self._files[-1]
        info.sequence = (info.sequence + 1) & 0xFFFFFFFF
        info.count += 1
        current.count += 1
        if current.start_ns is None or log_time < current.start_ns:
            current.start_ns = log_time
        current.end_ns = max(current.end_ns, log_time)
        self.stats.written += 1
        self._pending += 1
        try:
            self._writer.add_message(
                channel_id=self._channel_ids[info.name],
                log_time=log_time,
                data=payload,
                publish_time=publish_time,
                sequence=info.sequence,
            )
        except Exception as err:  # noqa: B902 - reported, never raised
            self._sync_chunks()
            self._lose_pending(f"write to {current.path} failed", err)
            return False
        self._sync_chunks()
        if (
            self.chunk_interval_s
            and self._pending
            and time.monotonic() - self._chunk_started >= self.chunk_interval_s
        ):
            self._flush_chunk()
        return self.error is None

    def _sync_chunks(self) -> None:
        """Take note of chunks the writer wrote: their messages are no longer pending."""
        sink = self._sink
        if sink is None:
            return
        if sink.chunks != self._sink_chunks:
            self.stats.chunks += sink.chunks - self._sink_chunks
            self._sink_chunks = sink.chunks
            self._pending = 0
            self._chunk_started = time.monotonic()
        self.stats.bytes_written = self._closed_bytes() + sink.size

    def _lose_pending(self, what: str, err: BaseException) -> None:
        """A write failed: the messages of the chunk in progress are lost; fail."""
        lost, self._pending = self._pending, 0
        self.stats.written -= lost
        self.stats.dropped += lost
        self._fail(f"{what}, {lost} records lost: {_describe(err)}")

    def _flush_chunk(self) -> None:
        assert self._writer is not None and self._sink is not None
        if not self._pending:
            self._chunk_started = time.monotonic()
            return
        try:
            self._writer.flush()
        except Exception as err:  # noqa: B902 - reported, never raised
            self._sync_chunks()
            self._lose_pending(f"write to {self._files[-1].path} failed", err)
            return
        self._sync_chunks()

    def _should_split(self, current: _FileInfo, log_time: int) -> bool:
        sink = self._sink
        if self.max_file_size and sink is not None and sink.size >= self.max_file_size:
            return True
        return bool(
            self.max_file_duration_ns
            and current.start_ns is not None
            and log_time - current.start_ns > self.max_file_duration_ns
        )

    def _split(self) -> bool:
        if not self._finish_file():
            return False
        try:
            self._open_file()
        except RecorderError as err:
            self._writer = self._sink = None
            self._fail(f"cannot open the next file: {err}")
            return False
        self._write_metadata_yaml()
        return True

    def _finish_file(self) -> bool:
        """Finish the current file; False (and failed) when that did not work."""
        writer, sink = self._writer, self._sink
        if writer is None or sink is None:
            return False
        self._writer = None
        ok = True
        if self.error is None:
            try:
                if self._files[-1].count == 0:
                    writer = self._restart_unchunked(sink)
                # rosbag2 writes its metadata record after the last chunk: close the
                # chunk in progress first (add_metadata alone would put it before)
                writer.flush()
                self._sync_chunks()
                writer.add_metadata(
                    "rosbag2", {"serialized_metadata": bag_metadata.dump_yaml(self._metadata())}
                )
                writer.finish()
            except Exception as err:  # noqa: B902 - reported, never raised
                ok = False
                self._sync_chunks()
                self._lose_pending(f"cannot finish {self._files[-1].path}", err)
        self._sync_chunks()
        self._pending = 0
        try:
            sink.close()
        except OSError as err:
            if ok:
                ok = False
                self._fail(f"cannot close {self._files[-1].path}: {_describe(err)}")
        self._files[-1].size = sink.size
        self._sink = None
        self.stats.bytes_written = self._closed_bytes()
        return ok

    def _restart_unchunked(self, sink: _Sink) -> Writer:
        """A writer for a file that got no message: its schemas and channels are still in
        the chunk in progress, which the mcap writer never writes when it holds no message
        (the summary would then list records the data section lacks). Start the file
        again without chunks, so that they are in the data section."""
        sink.rewind()
        topics = bool(self._topics)
        writer = Writer(
            cast(IO[bytes], sink),  # _Sink has the file methods the writer calls
            index_types=IndexType.METADATA,
            repeat_channels=topics,
            repeat_schemas=topics,
            use_chunking=False,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        writer.start(profile="ros2", library=LIBRARY)
        self._writer, self._schema_ids, self._channel_ids = writer, {}, {}
        for info in self._topics.values():
            self._register(info)
        self._writer = None
        return writer

    def _closed_bytes(self) -> int:
        return sum(f.size for f in self._files)

    def _close_now(self) -> None:
        if self._closed:
            return
        self._finish_file()
        self._closed = True
        self._write_metadata_yaml()

    def _metadata(self) -> dict:
        topics = [
            bag_metadata.topic_metadata(t.name, t.type_name, t.qos, t.schema.type_hash, t.count)
            for t in self._topics.values()
        ]
        return bag_metadata.bag_metadata(
            [f.as_metadata() for f in self._files],
            topics,
            ros_distro=self._ros_distro,
            custom_data=self._custom_data,
        )

    def _write_metadata_yaml(self) -> None:
        if self.single_file or not self._files or not self.path.is_dir():
            return  # (no files: the directory is not ours, e.g. it existed)
        target = self.path / "metadata.yaml"
        tmp = self.path / "metadata.yaml.tmp"
        try:
            tmp.write_text(bag_metadata.metadata_yaml(self._metadata()), encoding="utf-8")
            os.replace(tmp, target)
        except OSError as err:
            self._report(f"cannot write {target}: {_describe(err)}")

    def _fail(self, message: str) -> None:
        if self.error is None:
            self.error = message
            self._report(message)

    def _report(self, message: str) -> None:
        _LOG.error("%s", message)
        if self._on_error is not None:
            try:
                self._on_error(message)
            except Exception:  # noqa: B902 - a callback must not break recording
                pass

    def _report_once(self, key: Any, message: str) -> None:
        if key not in self._reported:
            self._reported.add(key)
            self._report(message)


class _Guard:
    """The recorder's lock, remembering the owning thread (for signal re-entry)."""

    def __init__(self, recorder: McapRecorder) -> None:
        self._rec = recorder

    def __enter__(self) -> None:
        self._rec._lock.acquire()
        self._rec._owner = threading.get_ident()

    def __exit__(self, *exc: Any) -> None:
        rec = self._rec
        action = None
        try:
            while rec._close_pending:
                rec._close_pending = False
                rec._close_now()
        finally:
            action, rec._after_close = rec._after_close, None
            rec._owner = None
            rec._lock.release()
        if action is not None:
            action()  # what a signal handler postponed (may raise)


def _describe(err: BaseException) -> str:
    if isinstance(err, OSError) and err.strerror:
        return err.strerror
    return f"{type(err).__name__}: {err}"


def install_signal_handlers(
    recorder: McapRecorder, signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)
) -> Callable[[], None]:
    """Finish the recording on SIGINT / SIGTERM, then let the signal act as before.

    The handler closes the recorder and then calls the previous Python handler (SIGINT:
    ``KeyboardInterrupt``); a signal whose previous action was the default one ends the
    program with ``SystemExit(128 + signal number)``, so ``finally`` blocks still run.
    A signal that interrupts the recorder's own write is acted on when that write
    returns, after the close, so that no record is left half written.
    Must be called from the main thread. With rclpy, call it *before* ``rclpy.init()``:
    rclpy's own handlers then chain to it.

    Returns
    -------
    callable
        Restores the previous handlers.
    """
    previous = {sig: signal.getsignal(sig) for sig in signals}

    def handler(signum: int, frame: Any) -> None:
        def act() -> None:
            before = previous.get(signum)
            if callable(before):
                before(signum, frame)
            elif before != signal.SIG_IGN:
                raise SystemExit(128 + signum)

        if recorder._busy_here():
            # The signal interrupted the recorder itself: raising here would leave the
            # MCAP writer half way through a record. Close and act when it returns.
            recorder._after_close = act
            recorder.close()
            return
        recorder.close()
        act()

    for sig in signals:
        signal.signal(sig, handler)

    def restore() -> None:
        for sig, before in previous.items():
            signal.signal(sig, before if before is not None else signal.SIG_DFL)

    return restore

"""The node's and the replay's use of the MCAP recorder, made failure-tolerant (no rclpy).

:class:`Recording` wraps :mod:`planetary_twin.bag.recorder`: it opens the recorder
only when a path is given, writes already serialized messages, and turns any failure
(unwritable path, full disk) into one clear error log after which the caller keeps
running without recording.
"""

from __future__ import annotations

import logging
from typing import Any


class Recording:
    """Optional, failure-tolerant MCAP recording.

    Parameters
    ----------
    path : str
        Output file or directory; empty = do not record.
    split_size_mb, split_duration_s : float
        Start a new file beyond this size [MB] / duration [s]; 0 = never.
    compression : str
        ``"none"`` (rosbag2's default), ``"zstd"`` or ``"lz4"``.
    overwrite : bool
        Replace an existing ``.mcap`` file.
    logger : object
        Anything with ``error`` and ``info`` methods (an rclpy logger or a
        ``logging.Logger``).
    """

    def __init__(
        self,
        path: str,
        split_size_mb: float = 0.0,
        split_duration_s: float = 0.0,
        compression: str = "none",
        logger: Any | None = None,
        overwrite: bool = False,
    ) -> None:
        self.path = path
        self.logger = logger or logging.getLogger(__name__)
        self.failed = ""
        self.messages = 0
        self._rec = None
        self._topics: set = set()
        if not path:
            return
        try:
            from planetary_twin.bag.recorder import McapRecorder

            self._rec = McapRecorder(
                path,
                compression=compression,
                max_file_size=int(split_size_mb * 1e6),
                max_file_duration_s=float(split_duration_s),
                overwrite=overwrite,
                on_error=self._on_error,
            )
        except Exception as exc:
            self._fail(f"cannot record to {path!r}, not recording: {exc}")

    def add_topic(self, topic: str, type_name: str, offered_qos: list | None = None) -> None:
        """Register a fully qualified topic before its first message.

        Parameters
        ----------
        topic : str
            Fully qualified topic name.
        type_name : str
            ``pkg/msg/Type``.
        offered_qos : list, optional
            QoS profiles of its publishers (None: reliable, keep last 10; [] unknown).
        """
        if self._rec is None or topic in self._topics:
            return
        try:
            if offered_qos is None:
                self._rec.add_topic(topic, type_name)
            else:
                self._rec.add_topic(topic, type_name, offered_qos)
            self._topics.add(topic)
        except Exception as exc:
            self._fail(f"cannot record {topic} ({type_name}): {exc}")

    @property
    def active(self) -> bool:
        """True while messages are being recorded."""
        return self._rec is not None

    def write(
        self,
        topic: str,
        type_name: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        exact: bool = False,
    ) -> None:
        """Record one serialized message (does nothing when not recording).

        Parameters
        ----------
        topic : str
            Topic name.
        type_name : str
            ROS type, ``pkg/msg/Type``.
        data : bytes
            CDR payload as published.
        log_time_ns, publish_time_ns : int
            Receive (log) time and send time [ns]; publish time defaults to log time.
        exact : bool
            ``data`` is exactly a message of the type (the twin's own encoders): not
            checked again (:meth:`planetary_twin.bag.recorder.McapRecorder.write`).
        """
        if self._rec is None:
            return
        if topic not in self._topics:
            self.add_topic(topic, type_name)
        if self._rec.write(topic, data, log_time_ns, publish_time_ns, exact=exact):
            self.messages += 1
        elif self._rec.error is not None:
            self._stopped()

    def write_many(self, records: list[tuple], exact: bool = False) -> None:
        """Record several serialized messages in order (the outputs of one tick), under
        one taking of the recorder's lock (does nothing when not recording).

        Parameters
        ----------
        records : list of (topic, type_name, data, log_time_ns, publish_time_ns or None)
            As :meth:`write` takes them.
        exact : bool
            As in :meth:`write`, for every record.
        """
        rec = self._rec
        if rec is None or not records:
            return
        for topic, type_name, _, _, _ in records:
            if topic not in self._topics:
                self.add_topic(topic, type_name)
        self.messages += rec.write_many(
            [(topic, data, log, pub) for topic, _, data, log, pub in records], exact=exact
        )
        if rec.error is not None:
            self._stopped()

    def _stopped(self) -> None:
        rec = self._rec
        error = rec.error if rec is not None else None
        self._fail(f"recording to {self.path!r} stopped, the twin keeps running: {error}")
        self._close_quietly()

    def close(self) -> None:
        """Finish the MCAP file(s) so that they have a summary; safe to call twice."""
        if self._rec is None:
            return
        rec, self._rec = self._rec, None
        rec.close()
        if rec.error is not None:
            self._fail(f"recording to {self.path!r} failed: {rec.error}")
        else:
            self.logger.info(f"recorded {self.messages} messages to {self.path}")

    def _close_quietly(self) -> None:
        rec, self._rec = self._rec, None
        if rec is None:
            return
        try:
            rec.close()
        except Exception:
            pass

    def _on_error(self, message: str) -> None:
        if self._rec is None or self._rec.error is None:
            self.logger.warning(f"recording: {message}")

    def _fail(self, message: str) -> None:
        if not self.failed:
            self.logger.error(message)
        self.failed = message

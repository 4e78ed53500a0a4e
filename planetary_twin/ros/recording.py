"""The node's and the replay's use of the MCAP recorder, made failure-tolerant (no rclpy).

:class:`Recording` wraps :mod:`planetary_twin.ros.recorder`: it opens the recorder
only when a path is given, writes already serialized messages, and turns any failure
(unwritable path, full disk) into one clear error log after which the caller keeps
running without recording.
"""

from __future__ import annotations

import logging
from typing import Any, Optional


class Recording:
    """Optional, failure-tolerant MCAP recording.

    Parameters
    ----------
    path : str
        Output file or directory; empty = do not record.
    split_size_mb, split_duration_s : float
        Start a new file beyond this size [MB] / duration [s]; 0 = never.
    compression : str
        ``"zstd"``, ``"lz4"`` or ``"none"``.
    logger : object
        Anything with ``error`` and ``info`` methods (an rclpy logger or a
        ``logging.Logger``).
    """

    def __init__(self, path: str, split_size_mb: float = 0.0, split_duration_s: float = 0.0,
                 compression: str = 'zstd', logger: Optional[Any] = None) -> None:
        self.path = path
        self.logger = logger or logging.getLogger(__name__)
        self.failed = ''
        self.messages = 0
        self._rec = None
        if not path:
            return
        try:
            from planetary_twin.ros.recorder import Recorder
            self._rec = Recorder(path, split_size_bytes=int(split_size_mb * 1e6),
                                 split_duration_ns=int(split_duration_s * 1e9),
                                 compression=compression)
        except Exception as exc:
            self._fail(f'cannot record to {path!r}: {exc}')

    @property
    def active(self) -> bool:
        """True while messages are being recorded."""
        return self._rec is not None

    def write(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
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
        """
        if self._rec is None:
            return
        try:
            self._rec.write(topic, type_name, data, log_time_ns,
                            log_time_ns if publish_time_ns is None else publish_time_ns)
            self.messages += 1
        except Exception as exc:
            self._fail(f'recording to {self.path!r} failed, recording stopped: {exc}')
            self._close_quietly()

    def close(self) -> None:
        """Finish the MCAP file(s) so that they have a summary; safe to call twice."""
        if self._rec is None:
            return
        try:
            self._rec.close()
            self.logger.info(f'recorded {self.messages} messages to {self.path}')
        except Exception as exc:
            self._fail(f'finishing the recording {self.path!r} failed: {exc}')
        self._rec = None

    def _close_quietly(self) -> None:
        rec, self._rec = self._rec, None
        try:
            rec.close()
        except Exception:
            pass

    def _fail(self, message: str) -> None:
        self.failed = message
        self.logger.error(message)

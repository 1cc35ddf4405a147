"""Writing rosbag2 bags of rclpy messages (MCAP by default, or sqlite3) with rosbags.

Messages go into a bag as the exact CDR bytes that rclpy serializes (or receives, on a raw
subscription), each topic with its full definition and type hash (`TypeRegistry`).

Crash safety: a `BagWriter` always closes its bag (MCAP summary and footer, metadata.yaml), also
when it is left by an exception such as KeyboardInterrupt; `suture_planner.ros.ros_env.StopSignals`
turns SIGINT and SIGTERM into a stop request, so that a loop finishes the message at hand and then
closes the bag. Against a hard kill (SIGKILL, power loss of the process) the writer hands its data
to the OS every `flush_interval_s` (:mod:`suture_planner.apps.trials.storage_flush`). Such a bag
lacks metadata.yaml and, for MCAP, the summary and footer: `BagReader` recovers it on opening
(:mod:`suture_planner.apps.trials.recovery`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Writer, WriterError

from suture_planner.apps.trials.bag_types import BagError
from suture_planner.apps.trials.storage_flush import check_flushable, flush_storage
from suture_planner.apps.trials.types_qos import (
    Storage,
    TypeRegistry,
    bag_qos,
    message_type_name,
)


class BagWriter:
    """Writes rclpy messages, or their serialized CDR bytes, to a new rosbag2 bag.

    Use it as a context manager; the bag is closed completely on any exit. Not thread-safe.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        storage: Storage = Storage.MCAP,
        registry: TypeRegistry | None = None,
        flush_interval_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.path = Path(path)
        self.storage = Storage(storage)
        self.registry = registry or TypeRegistry()
        self.flush_interval_s = flush_interval_s
        self._clock = clock
        try:
            self._writer = Writer(self.path, version=Writer.VERSION_LATEST,
                                  storage_plugin=self.storage.plugin)
        except WriterError as error:
            raise BagError(str(error)) from error
        self._connections: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._is_open = False
        self._unflushed = 0
        self._last_flush = clock()

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        # Close, not abort, whatever ended the block: what was written is kept.
        self.close()

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return dict(self._counts)

    @property
    def is_open(self) -> bool:
        return self._is_open

    def open(self) -> None:
        """Create the bag directory and its storage file (the path must not exist)."""
        try:
            self._writer.open()
        except WriterError as error:
            raise BagError(str(error)) from error
        try:
            check_flushable(self._writer)  # fail now, not at the first flush
        except BagError:
            self._writer.abort()
            raise
        self._is_open = True

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[QoSProfile] = ()) -> None:
        """Register a topic with its type and the QoS profiles its publishers offer."""
        self._check_open()
        if topic in self._connections:
            if self._connections[topic].msgtype != msgtype:
                raise BagError(f"topic {topic!r} is already recorded as "
                               f"{self._connections[topic].msgtype}, not {msgtype}")
            return
        msgdef, rihs01 = self.registry.definition(msgtype)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01,
            offered_qos_profiles=[bag_qos(profile) for profile in qos],
        )
        self._counts[topic] = 0

    def write(self, topic: str, message: Any, timestamp_ns: int) -> None:
        """Write an rclpy message; an unknown topic is added with the message's type."""
        self.add_topic(topic, message_type_name(message))
        self.write_raw(topic, serialize_message(message), timestamp_ns)

    def write_raw(self, topic: str, data: bytes, timestamp_ns: int) -> None:
        """Write a serialized (CDR) message of an added topic."""
        self._check_open()
        connection = self._connections.get(topic)
        if connection is None:
            raise BagError(f"topic {topic!r} was not added to {self.path}")
        self._writer.write(connection, timestamp_ns, data)
        self._counts[topic] += 1
        self._unflushed += 1
        if self._clock() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def write_batch(self, topic: str, messages: Sequence[tuple[bytes, int]]) -> None:
        """Write serialized messages of one added topic, each with its timestamp (ns)."""
        for data, timestamp_ns in messages:
            self.write_raw(topic, data, timestamp_ns)

    def flush(self) -> None:
        """Hand everything written so far to the OS, so that a killed process loses none of it."""
        self._last_flush = self._clock()
        if not self._is_open or not self._unflushed:
            return
        flush_storage(self._writer)
        self._unflushed = 0

    def close(self) -> None:
        """Finish the bag: storage summary and metadata.yaml. Closing twice is harmless."""
        if not self._is_open:
            return
        self._is_open = False
        try:
            self._writer.close()
        except BaseException:
            self._writer.abort()
            raise

    def _check_open(self) -> None:
        if not self._is_open:
            raise BagError(f"bag {self.path} is not open")

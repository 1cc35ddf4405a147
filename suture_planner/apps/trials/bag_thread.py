"""A bag writer that several threads share, every storage call made on one thread of its own.

rosbags' sqlite3 storage holds a ``sqlite3`` connection, which Python lets only the thread that
opened it use; the trial runner writes from its main thread (markers, plans, results) and from
its recorder's thread (joint states). `ThreadBoundBagWriter` hands each call to a single worker
thread, in the order of the calls: writes return at once, the other calls wait for their turn and
raise what the storage raised. A write that failed is reported by the next call that waits.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, TypeVar

from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

from suture_planner.apps.trials.bag import BagWriter, message_type_name

T = TypeVar("T")
MAX_PENDING = 64  # queued writes (32 ms of the driver's 2 kHz of joint states)


class ThreadBoundBagWriter:
    """The interface of `BagWriter`, safe to call from any thread (writes are queued)."""

    def __init__(self, make_writer: Callable[[], BagWriter]) -> None:
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bag_writer")
        self._writer: BagWriter = self._run(make_writer)
        self.path, self.storage = self._writer.path, self._writer.storage
        self.flush_interval_s = self._writer.flush_interval_s
        self._failed: list[BaseException] = []
        self._closed = False
        self._pending = threading.BoundedSemaphore(MAX_PENDING)

    def _run(self, call: Callable[..., T], *args: Any) -> T:
        """Run a call on the worker thread and wait for it (after every queued write)."""
        return self._worker.submit(call, *args).result()

    def _queue(self, call: Callable[..., Any], *args: Any) -> None:
        self._pending.acquire()
        self._worker.submit(call, *args).add_done_callback(self._done)

    def _done(self, future: Future) -> None:
        self._pending.release()
        if future.exception() is not None:
            self._failed.append(future.exception())

    def _raise_failure(self) -> None:
        if self._failed:
            raise self._failed.pop(0)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far per topic (after the queued writes)."""
        return self._run(lambda: self._writer.counts)

    def open(self) -> None:
        self._run(self._writer.open)

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[QoSProfile] = ()) -> None:
        self._run(self._writer.add_topic, topic, msgtype, qos)
        self._raise_failure()

    def write(self, topic: str, message: Any, timestamp_ns: int) -> None:
        """Serialize now (the caller may change the message next), write in turn."""
        self.add_topic(topic, message_type_name(message))
        self.write_raw(topic, serialize_message(message), timestamp_ns)

    def write_raw(self, topic: str, data: bytes, timestamp_ns: int) -> None:
        self._queue(self._writer.write_raw, topic, data, timestamp_ns)

    def flush(self) -> None:
        self._run(self._writer.flush)
        self._raise_failure()

    def close(self) -> None:
        """Write what is queued, close the bag and end the worker thread (once)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._run(self._writer.close)
        finally:
            self._worker.shutdown(wait=True)
        self._raise_failure()

"""The plain types of bag reading: the error, a stored message, and one topic's messages as arrays.

Kept apart from the writer and reader (rosbags, rclpy) so that the MCAP index reader
(:mod:`suture_planner.apps.trials.mcap_index`) and the decoders build on them without either.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np


class BagError(RuntimeError):
    """A bag cannot be written or read as asked; the message says which bag, topic or type."""


@dataclass(frozen=True)
class RawBagMessage:
    """A message as stored: serialized CDR bytes and the bag timestamp (receive time)."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


def byte_rows(buffer: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    """Bytes ``[start, start + length)`` of ``buffer`` for each start: a (K, length) uint8 copy."""
    if len(starts) == 0:
        return np.zeros((0, length), np.uint8)
    return np.lib.stride_tricks.sliding_window_view(buffer, length)[starts]


@dataclass(frozen=True)
class MessageBatch:
    """All stored messages of one topic as arrays, in the order of `BagReader.raw_messages`.

    Message ``i`` has the bag timestamp ``timestamps_ns[i]`` and the CDR payload
    ``buffer[offsets[i]:offsets[i] + sizes[i]]``: messages of one layout can be decoded together
    with numpy (`leading_bytes`), any other one by one (`payload`).
    """

    topic: str
    msgtype: str
    timestamps_ns: np.ndarray  # (N,) int64
    offsets: np.ndarray  # (N,) int64, into buffer
    sizes: np.ndarray  # (N,) int64
    buffer: np.ndarray  # (B,) uint8, shared by the batches read together
    definition: str = ""  # the message definition stored with the topic, "" if none

    def __len__(self) -> int:
        return len(self.timestamps_ns)

    def payload(self, index: int) -> bytes:
        """The CDR bytes of one message."""
        start = int(self.offsets[index])
        return self.buffer[start:start + int(self.sizes[index])].tobytes()

    def leading_bytes(self, indices: np.ndarray, length: int) -> np.ndarray:
        """The first ``length`` bytes (K, length) of the messages ``indices``, each that long."""
        if np.any(self.sizes[indices] < length):
            raise ValueError(f"{self.topic}: a message is shorter than {length} bytes")
        return byte_rows(self.buffer, self.offsets[indices], length)

    def raw_messages(self) -> Iterator[RawBagMessage]:
        """The messages one by one."""
        for index in range(len(self)):
            yield RawBagMessage(self.topic, self.msgtype, int(self.timestamps_ns[index]),
                                self.payload(index))

    @classmethod
    def from_messages(cls, topic: str, msgtype: str, timestamps_ns: Sequence[int],
                      payloads: Sequence[bytes], definition: str = "") -> MessageBatch:
        """A batch of messages that were read one by one."""
        sizes = np.fromiter(map(len, payloads), np.int64, len(payloads))
        offsets = np.cumsum(sizes) - sizes
        return cls(topic, msgtype, np.array(timestamps_ns, dtype=np.int64), offsets, sizes,
                   np.frombuffer(b"".join(payloads), np.uint8), definition)

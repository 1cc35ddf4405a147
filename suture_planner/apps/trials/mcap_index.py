"""Reading one topic's messages from an MCAP file through its chunk and message indexes.

An MCAP file written with a summary (as rosbags and rosbag2 write them) lists its chunks, and
each chunk is followed by a message index per channel: where each message record sits in the
decompressed chunk, and its log time. `IndexedMcap` seeks to each chunk once, decompresses it
with rosbags' own ``decompress`` (zstd, lz4) and hands the payloads of the asked topics over as
`MessageBatch` arrays, with no Python per message. Every index entry is checked against its
record (opcode, channel, log time, bounds) and the counts against the statistics record; the
order is rosbags' (timestamp, then place in the file). See https://mcap.dev/spec.
"""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import BinaryIO

import numpy as np
from rosbags.rosbag2 import ReaderError
from rosbags.rosbag2.storage_mcap import decompress

from suture_planner.apps.trials.bag_types import BagError, MessageBatch, byte_rows


class McapOp(IntEnum):
    """Opcodes of the MCAP records that `IndexedMcap` reads."""

    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    STATISTICS = 0x0B


MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS2MSG = "ros2msg"  # the schema encoding of ROS 2 .msg definitions
_RECORD_HEAD = 1 + 8  # opcode, content length
_FOOTER = 20  # footer content: summary start, summary offset start, summary CRC
_MESSAGE_FIELDS = 2 + 4 + 8 + 8  # message record: channel, sequence, log time, publish time
_UINT16, _UINT32, _UINT64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


class _Fields:
    """The little-endian fields of one MCAP record's content, read in order."""

    def __init__(self, content: bytes | memoryview, where: str) -> None:
        self.content, self.where, self.position = content, where, 0

    def _take(self, size: int) -> int:
        start = self.position
        self.position += size
        if self.position > len(self.content):
            raise BagError(f"{self.where}: record ends inside a field")
        return start

    def _unpack(self, layout: struct.Struct) -> int:
        return layout.unpack_from(self.content, self._take(layout.size))[0]

    def uint16(self) -> int:
        return self._unpack(_UINT16)

    def uint32(self) -> int:
        return self._unpack(_UINT32)

    def uint64(self) -> int:
        return self._unpack(_UINT64)

    def data(self, length: int) -> memoryview:
        start = self._take(length)
        return memoryview(self.content)[start:self.position]

    def string(self) -> str:
        return bytes(self.data(self.uint32())).decode()

    def uint16_to_uint64(self) -> dict[int, int]:
        """A map<uint16, uint64> (channel id to an offset or a count)."""
        pairs = self.data(self.uint32())
        return {key: value for key, value in struct.iter_unpack("<HQ", pairs)}


def _records(data: bytes | memoryview, where: str) -> Iterator[tuple[int, memoryview]]:
    """Opcode and content of each of the MCAP records that fill ``data``."""
    view, position = memoryview(data), 0
    while position < len(view):
        fields = _Fields(view[position:position + _RECORD_HEAD], f"{where}, byte {position}")
        opcode, length = fields.data(1)[0], fields.uint64()
        start = position + _RECORD_HEAD
        position = start + length
        if position > len(view):
            raise BagError(f"{where}: record at byte {start - _RECORD_HEAD} is cut short")
        yield opcode, view[start:position]


@dataclass(frozen=True)
class McapChannel:
    """A channel of an MCAP file: its topic, message type (the schema's name) and the message
    definition its schema holds ("" without a schema)."""

    topic: str
    msgtype: str
    definition: str


@dataclass(frozen=True)
class McapChunk:
    """Where one chunk and its message indexes are in the file (its chunk index record)."""

    start: int  # file offset of the chunk record
    length: int  # of the chunk record, opcode and length field included
    message_indexes: dict[int, int]  # channel id -> file offset of its message index record
    message_index_length: int  # bytes of message index records right after the chunk


@dataclass(frozen=True)
class McapSummary:
    """What `IndexedMcap` needs from a summary: channels, chunks, and the message counts."""

    channels: dict[int, McapChannel]
    chunks: tuple[McapChunk, ...]  # in file order
    message_counts: dict[int, int] | None  # per channel id, from the statistics record


def read_mcap_summary(stream: BinaryIO, where: str) -> McapSummary | None:
    """The summary of an MCAP file; None if it has none or keeps messages outside indexed chunks.

    A file without footer (its writer was killed) has no summary; one without chunk indexes is
    read message by message. Both are left to rosbags.
    """
    size = stream.seek(0, 2)
    footer_start = size - _RECORD_HEAD - _FOOTER - len(MCAP_MAGIC)
    if footer_start < len(MCAP_MAGIC):
        return None
    stream.seek(0)
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        return None
    stream.seek(footer_start)
    footer = stream.read()
    expected_head = bytes([McapOp.FOOTER]) + _UINT64.pack(_FOOTER)
    if footer[:_RECORD_HEAD] != expected_head or footer[-len(MCAP_MAGIC):] != MCAP_MAGIC:
        return None
    fields = _Fields(footer[_RECORD_HEAD:], f"{where}: footer")
    summary_start, summary_offset_start = fields.uint64(), fields.uint64()
    summary_end = summary_offset_start or footer_start
    if not summary_start:
        return None
    if not len(MCAP_MAGIC) <= summary_start <= summary_end <= footer_start:
        raise BagError(f"{where}: the footer points outside the file")
    stream.seek(summary_start)
    schemas: dict[int, str] = {}
    channels: dict[int, McapChannel] = {}
    chunks: list[McapChunk] = []
    message_counts: dict[int, int] | None = None
    for opcode, content in _records(stream.read(summary_end - summary_start), where):
        fields = _Fields(content, f"{where}: summary record {opcode:#04x}")
        if opcode == McapOp.SCHEMA:
            schema, name, encoding = fields.uint16(), fields.string(), fields.string()
            definition = bytes(fields.data(fields.uint32())).decode()
            schemas[schema] = (name, definition if encoding == ROS2MSG else "")
        elif opcode == McapOp.CHANNEL:
            channel, schema = fields.uint16(), fields.uint16()
            channels[channel] = McapChannel(fields.string(), *schemas.get(schema, ("", "")))
        elif opcode == McapOp.CHUNK_INDEX:
            _start_time, _end_time = fields.uint64(), fields.uint64()
            start, length = fields.uint64(), fields.uint64()
            chunks.append(McapChunk(start, length, fields.uint16_to_uint64(), fields.uint64()))
        elif opcode == McapOp.STATISTICS:
            fields.data(8 + 2 + 4 * 4 + 8 * 2)  # the counts of messages ... chunks, time span
            message_counts = fields.uint16_to_uint64()
    if not chunks:  # unchunked messages (or none): rosbags reads those
        return None
    return McapSummary(channels, tuple(sorted(chunks, key=lambda chunk: chunk.start)),
                       message_counts)


@contextlib.contextmanager
def _malformed_as_bag_error(path: Path) -> Iterator[None]:
    """What a malformed record makes the parsing raise, as a BagError naming the file."""
    try:
        yield
    except (struct.error, ValueError, StopIteration) as error:  # UnicodeDecodeError included
        raise BagError(f"{path}: malformed MCAP file ({type(error).__name__}: {error})") from error


class IndexedMcap:
    """Reads whole topics of an MCAP file through its chunk and message indexes.

    The message indexes give every message's log time and place in its chunk, so a topic is
    read with one seek per chunk that holds it and a few numpy operations, not record by record.
    Messages come in the order rosbags gives them: by log time, then by place in the file.
    """

    def __init__(self, path: Path, stream: BinaryIO, summary: McapSummary) -> None:
        self.path, self.summary = path, summary
        self._stream = stream

    @classmethod
    def open(cls, path: Path) -> IndexedMcap | None:
        """The file read through its summary, or None if it has none (see `read_mcap_summary`)."""
        stream = path.open("rb")
        try:
            with _malformed_as_bag_error(path):
                summary = read_mcap_summary(stream, str(path))
        except BaseException:
            stream.close()
            raise
        if summary is None:
            stream.close()
            return None
        return cls(path, stream, summary)

    def close(self) -> None:
        self._stream.close()

    def batches(self, topics: Iterable[str]) -> dict[str, MessageBatch]:
        """All messages of each of ``topics`` that the file has, one batch per topic."""
        with _malformed_as_bag_error(self.path):
            return self._batches(set(topics))

    def _batches(self, wanted: set[str]) -> dict[str, MessageBatch]:
        channels = {cid: c for cid, c in self.summary.channels.items() if c.topic in wanted}
        pieces: list[np.ndarray] = []  # the records of the chunks read, back to back
        entries: dict[int, list[np.ndarray]] = {cid: [] for cid in channels}
        base = 0
        for chunk in self.summary.chunks:
            present = [cid for cid in channels if cid in chunk.message_indexes]
            if present:
                records = self._read_chunk(chunk, present, base, entries)
                pieces.append(np.frombuffer(records, np.uint8))
                base += len(records)
        buffer = np.concatenate(pieces) if pieces else np.zeros(0, np.uint8)
        batches: dict[str, MessageBatch] = {}
        for topic in sorted({channel.topic for channel in channels.values()}):
            ids = [cid for cid, channel in channels.items() if channel.topic == topic]
            types = {(channels[cid].msgtype, channels[cid].definition) for cid in ids}
            if len(types) != 1:
                raise BagError(f"{self.path}: topic {topic!r} has several types or definitions "
                               f"{sorted(msgtype for msgtype, _ in types)}")
            found = [entry for cid in ids for entry in entries[cid]]
            batch = self._batch(topic, *types.pop(),
                                np.concatenate(found) if found else np.zeros((0, 4), np.int64),
                                buffer)
            counts = self.summary.message_counts
            if counts is not None and len(batch) != sum(counts.get(cid, 0) for cid in ids):
                raise BagError(f"{self.path}: the message indexes of {topic!r} list {len(batch)} "
                               f"messages, the statistics {sum(counts.get(c, 0) for c in ids)}")
            batches[topic] = batch
        return batches

    def _read_chunk(self, chunk: McapChunk, present: list[int], base: int,
                    entries: dict[int, list[np.ndarray]]) -> bytes | memoryview:
        """The chunk's records, decompressed; adds the message index entries of ``present``.

        An entry is (channel id, log time, offset of the message record in the chunks read,
        end of its chunk there); ``base`` is where this chunk's records start.
        """
        where = f"{self.path}: chunk at byte {chunk.start}"
        self._stream.seek(chunk.start)
        data = memoryview(self._stream.read(chunk.length + chunk.message_index_length))
        if len(data) != chunk.length + chunk.message_index_length:
            raise BagError(f"{where}: the file ends inside the chunk or its message indexes")
        opcode, content = next(_records(data[:chunk.length], where))
        if opcode != McapOp.CHUNK:
            raise BagError(f"{where}: not a chunk record (opcode {opcode:#04x})")
        fields = _Fields(content, where)
        _start_time, _end_time = fields.uint64(), fields.uint64()
        uncompressed_size, crc, compression = fields.uint64(), fields.uint32(), fields.string()
        try:
            records = decompress(fields.data(fields.uint64()), compression, uncompressed_size, crc)
        except ReaderError as error:
            raise BagError(f"{where}: {error}") from error
        for cid in present:
            offset = chunk.message_indexes[cid] - chunk.start
            if not chunk.length <= offset < len(data):
                raise BagError(f"{where}: the message index of channel {cid} is not after it")
            opcode, content = next(_records(data[offset:], where))
            index = _Fields(content, f"{where}: message index")
            if opcode != McapOp.MESSAGE_INDEX or index.uint16() != cid:
                raise BagError(f"{where}: no message index of channel {cid} where it should be")
            times, offsets = np.frombuffer(index.data(index.uint32()), "<u8").reshape(-1, 2).T
            entries[cid].append(np.column_stack([
                np.full(len(times), cid), times.astype(np.int64), offsets.astype(np.int64) + base,
                np.full(len(times), base + len(records))]))
        return records

    def _batch(self, topic: str, msgtype: str, definition: str, entries: np.ndarray,
               buffer: np.ndarray) -> MessageBatch:
        """A topic's messages from its index entries, each checked against its record."""
        channels, times, records, chunk_ends = entries.T

        def field(offset: int, dtype: str) -> np.ndarray:
            """One field of every message record."""
            return byte_rows(buffer, records + offset, np.dtype(dtype).itemsize).view(dtype)[:, 0]

        if np.any(records + _RECORD_HEAD + _MESSAGE_FIELDS > chunk_ends):
            raise BagError(f"{self.path}: a message index of {topic!r} points past its chunk")
        lengths = field(1, "<u8").astype(np.int64)
        if not np.all((buffer[records] == McapOp.MESSAGE) & (field(9, "<u2") == channels)
                      & (field(15, "<u8").astype(np.int64) == times)
                      & (lengths >= _MESSAGE_FIELDS)
                      & (records + _RECORD_HEAD + lengths <= chunk_ends)):
            raise BagError(f"{self.path}: a message index of {topic!r} does not match its record")
        order = np.lexsort((records, times))
        return MessageBatch(topic, msgtype, times[order],
                            (records + _RECORD_HEAD + _MESSAGE_FIELDS)[order],
                            (lengths - _MESSAGE_FIELDS)[order], buffer, definition)

"""Reading whole topics of an MCAP file through its chunk and message indexes, with `mcap`.

An MCAP file written with a summary (as rosbags and rosbag2 write them) lists its chunks, and
each chunk is followed by a message index per channel: where each message record sits in the
decompressed chunk, and its log time (https://mcap.dev/spec). The `mcap` package's seeking reader
gives the summary (schemas, channels, chunk indexes, statistics), reads and decompresses each
chunk (CRC checked) and positions the message indexes; `IndexedMcap` reads each index's entries
as one numpy array (mcap's ``MessageIndex.read`` would build a Python tuple per message: ~0.5 s
for eight trials), checks every entry against its record (opcode, channel, log time, bounds) and
the counts against the statistics, and hands the payloads over as `MessageBatch` arrays, in
rosbags' order (timestamp, then place in the file).
"""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader, make_reader
from mcap.records import Channel, Chunk, ChunkIndex
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary

from suture_planner.apps.trials.bag_types import BagError, MessageBatch, byte_rows

ROS2MSG = "ros2msg"  # the schema encoding of ROS 2 .msg definitions
RECORD_HEAD = 1 + 8  # a record's opcode and content length
MESSAGE_FIELDS = 2 + 4 + 8 + 8  # message record: channel, sequence, log time, publish time
LOG_TIME_AT = RECORD_HEAD + 2 + 4  # where a message record's log time is
INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])  # a message index entry


@contextlib.contextmanager
def _malformed_as_bag_error(path: Path) -> Iterator[None]:
    """What a malformed file makes `mcap` or the parsing raise, as a BagError naming the file."""
    try:
        yield
    except (McapError, struct.error, ValueError, KeyError, EOFError) as error:
        raise BagError(f"{path}: malformed MCAP file ({type(error).__name__}: {error})") from error


def indexed_summary(reader: SeekingReader) -> Summary | None:
    """The file's summary if every message is in a chunk with message indexes, else None."""
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        return None
    if any(not index.message_index_offsets for index in summary.chunk_indexes):
        return None  # unindexed chunks: rosbags reads those record by record
    return summary


class IndexedMcap:
    """Reads whole topics of an MCAP file through its chunk and message indexes.

    A topic is read with one seek per chunk that holds it and a few numpy operations, not record
    by record. Messages come in the order rosbags gives them: by log time, then by place in the
    file.
    """

    def __init__(self, path: Path, stream: BinaryIO, summary: Summary) -> None:
        self.path, self.summary = path, summary
        self._stream = stream

    @classmethod
    def open(cls, path: Path) -> IndexedMcap | None:
        """The file read through its summary, or None if it has none (see `indexed_summary`)."""
        stream = path.open("rb")
        try:
            with _malformed_as_bag_error(path):
                summary = indexed_summary(make_reader(stream))
        except BagError as error:
            stream.close()
            if isinstance(error.__cause__, InvalidMagic):
                return None  # not MCAP at all: rosbags' reader says what it is not
            raise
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
        for chunk in sorted(self.summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            present = [cid for cid in channels if cid in chunk.message_index_offsets]
            if present:
                records = self._read_chunk(chunk, present, base, entries)
                pieces.append(records)
                base += len(records)
        buffer = np.concatenate(pieces) if pieces else np.zeros(0, np.uint8)
        batches: dict[str, MessageBatch] = {}
        for topic in sorted({channel.topic for channel in channels.values()}):
            ids = [cid for cid, channel in channels.items() if channel.topic == topic]
            types = {self._type(channels[cid]) for cid in ids}
            if len(types) != 1:
                raise BagError(f"{self.path}: topic {topic!r} has several types or definitions "
                               f"{sorted(msgtype for msgtype, _ in types)}")
            found = [entry for cid in ids for entry in entries[cid]]
            batch = self._batch(topic, *types.pop(),
                                np.concatenate(found) if found else np.zeros((0, 4), np.int64),
                                buffer)
            self._check_count(topic, ids, len(batch))
            batches[topic] = batch
        return batches

    def _type(self, channel: Channel) -> tuple[str, str]:
        """A channel's message type (its schema's name) and definition ("" without a schema)."""
        schema = self.summary.schemas.get(channel.schema_id)
        if schema is None:
            return "", ""
        return schema.name, schema.data.decode() if schema.encoding == ROS2MSG else ""

    def _check_count(self, topic: str, ids: list[int], found: int) -> None:
        statistics = self.summary.statistics
        if statistics is None:
            return
        expected = sum(statistics.channel_message_counts.get(cid, 0) for cid in ids)
        if found != expected:
            raise BagError(f"{self.path}: the message indexes of {topic!r} list {found} "
                           f"messages, the statistics {expected}")

    def _read_chunk(self, chunk: ChunkIndex, present: list[int], base: int,
                    entries: dict[int, list[np.ndarray]]) -> np.ndarray:
        """The chunk's records, decompressed; adds the message index entries of ``present``.

        An entry is (channel id, log time, offset of the message record in the chunks read,
        end of its chunk there); ``base`` is where this chunk's records start.
        """
        where = f"{self.path}: chunk at byte {chunk.chunk_start_offset}"
        self._stream.seek(chunk.chunk_start_offset)
        stream = ReadDataStream(self._stream)
        if stream.read1() != Opcode.CHUNK:
            raise BagError(f"{where}: not a chunk record")
        stream.read8()  # the record's length
        try:
            data, size = get_chunk_data_stream(Chunk.read(stream), validate_crc=True)
        except McapError:
            raise
        except Exception as error:  # zstandard and lz4 raise their own errors on bad data
            reason = f"{type(error).__name__}: {error}"
            raise BagError(f"{where}: cannot decompress ({reason})") from error
        records = np.frombuffer(data.read(size), np.uint8)
        for cid in present:
            self._stream.seek(chunk.message_index_offsets[cid])
            stream = ReadDataStream(self._stream)
            opcode, _length, channel = stream.read1(), stream.read8(), stream.read2()
            if opcode != Opcode.MESSAGE_INDEX or channel != cid:
                raise BagError(f"{where}: no message index of channel {cid} where it should be")
            index = np.frombuffer(stream.read(stream.read4()), INDEX_ENTRY)
            entries[cid].append(np.column_stack([
                np.full(len(index), cid), index["log_time"].astype(np.int64),
                index["offset"].astype(np.int64) + base, np.full(len(index), base + size)]))
        return records

    def _batch(self, topic: str, msgtype: str, definition: str, entries: np.ndarray,
               buffer: np.ndarray) -> MessageBatch:
        """A topic's messages from its index entries, each checked against its record."""
        channels, times, records, chunk_ends = entries.T

        def field(offset: int, dtype: str) -> np.ndarray:
            """One field of every message record."""
            return byte_rows(buffer, records + offset, np.dtype(dtype).itemsize).view(dtype)[:, 0]

        if np.any(records + RECORD_HEAD + MESSAGE_FIELDS > chunk_ends):
            raise BagError(f"{self.path}: a message index of {topic!r} points past its chunk")
        lengths = field(1, "<u8").astype(np.int64)
        if not np.all((buffer[records] == Opcode.MESSAGE) & (field(RECORD_HEAD, "<u2") == channels)
                      & (field(LOG_TIME_AT, "<u8").astype(np.int64) == times)
                      & (lengths >= MESSAGE_FIELDS)
                      & (records + RECORD_HEAD + lengths <= chunk_ends)):
            raise BagError(f"{self.path}: a message index of {topic!r} does not match its record")
        order = np.lexsort((records, times))
        return MessageBatch(topic, msgtype, times[order],
                            (records + RECORD_HEAD + MESSAGE_FIELDS)[order],
                            (lengths - MESSAGE_FIELDS)[order], buffer, definition)

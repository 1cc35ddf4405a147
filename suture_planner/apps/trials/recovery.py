"""Recovery of a bag whose writer was killed (SIGKILL, power loss): what was flushed is kept.

Such a bag directory has its storage file but no metadata.yaml, and an MCAP file has no summary
and no footer. `recover_bag` makes it a complete rosbag2 bag again, in place, as ``ros2 bag
reindex`` would:

* MCAP: a linear scan from the start reads every complete chunk and the message indexes after
  it (schemas and channels are written inside the chunks); the file is cut after the last
  complete one (what follows is what the kill interrupted) and gets what its writer would have
  written on closing: a data-end record, the summary (schemas, channels, chunk indexes,
  statistics) and the footer (https://mcap.dev/spec), so that indexed readers read it.
* sqlite3: the rows committed before the kill are the messages; the topics table has the rest.

Then metadata.yaml is written from what was found: topics, types, offered QoS, message counts
and the time span. `BagReader` recovers a bag that needs it before reading it.
"""

from __future__ import annotations

import contextlib
import sqlite3
import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.rosbag2 import ReaderError
from rosbags.rosbag2.storage_mcap import decompress

from suture_planner.apps.trials.bag_types import BagError
from suture_planner.apps.trials.mcap_index import MCAP_MAGIC, McapOp

_HEAD = struct.Struct("<BQ")  # record opcode and content length
DATA_END = 0x0F
METADATA_VERSION = 9


@dataclass(frozen=True)
class RecoveredTopic:
    """A topic found in a killed bag: its type, serialization, offered QoS (YAML) and count."""

    name: str
    msgtype: str
    serialization_format: str
    offered_qos_yaml: str
    type_hash: str
    count: int


@dataclass(frozen=True)
class Recovery:
    """What `recover_bag` found: the topics, the time span (ns) and the bytes dropped."""

    path: Path
    storage: str
    topics: tuple[RecoveredTopic, ...]
    start_ns: int
    end_ns: int
    dropped_bytes: int = 0

    @property
    def message_count(self) -> int:
        return sum(topic.count for topic in self.topics)


def storage_file(path: Path) -> Path | None:
    """The one storage file (.mcap or .db3) of a bag directory, or None."""
    files = [f for f in path.iterdir() if f.suffix in (".mcap", ".db3")]
    return files[0] if len(files) == 1 else None


def needs_recovery(path: Path) -> bool:
    """A bag directory with its storage file and without metadata.yaml."""
    path = Path(path)
    return (path.is_dir() and not (path / "metadata.yaml").exists()
            and storage_file(path) is not None)


def recover_bag(path: Path | str) -> Recovery:
    """Make a killed bag complete again, in place (see the module's docstring)."""
    path = Path(path)
    file = storage_file(path)
    if file is None:
        raise BagError(f"{path}: no single .mcap or .db3 file to recover")
    recovery = _recover_mcap(file) if file.suffix == ".mcap" else _recover_sqlite3(file)
    _write_metadata(path, file, recovery)
    return recovery


# --- MCAP ---------------------------------------------------------------------------------------

def _records(data: bytes | memoryview, start: int = 0):
    """(opcode, content, start, end) of each complete record from ``start``; stops at a cut one."""
    view, position = memoryview(data), start
    while position + _HEAD.size <= len(view):
        opcode, length = _HEAD.unpack_from(view, position)
        end = position + _HEAD.size + length
        if end > len(view):
            return
        yield opcode, view[position + _HEAD.size:end], position, end
        position = end


def _string(view: memoryview, at: int) -> tuple[str, int]:
    (length,) = struct.unpack_from("<I", view, at)
    return bytes(view[at + 4:at + 4 + length]).decode(), at + 4 + length


def _map_u16_u64(pairs: dict[int, int]) -> bytes:
    body = b"".join(struct.pack("<HQ", key, value) for key, value in sorted(pairs.items()))
    return struct.pack("<I", len(body)) + body


@dataclass
class _Chunk:
    """A chunk record of the file, what it holds, and the message index records after it."""

    start: int
    end: int
    head: bytes  # start/end time, uncompressed size ... (for its chunk index)
    counts: Counter[int]
    indexes: dict[int, int] = field(default_factory=dict)  # channel -> record offset
    indexes_end: int = 0

    @property
    def complete(self) -> bool:
        """Every channel with messages in it has its message index (the kill spared them)."""
        return set(self.counts) <= set(self.indexes)


class _McapScan:
    """Schema and channel records (raw, for the summary) and the chunks read so far."""

    def __init__(self) -> None:
        self.schemas: dict[int, bytes] = {}
        self.schema_names: dict[int, str] = {}
        self.channels: dict[int, bytes] = {}
        self.channel_info: dict[int, tuple[str, str, str, str]] = {}  # topic, type, format, qos
        self.chunks: list[_Chunk] = []

    def read_chunk(self, content: memoryview, start: int, end: int) -> _Chunk:
        uncompressed_size, crc = struct.unpack_from("<QI", content, 16)
        compression, at = _string(content, 28)
        (length,) = struct.unpack_from("<Q", content, at)
        records = decompress(content[at + 8:at + 8 + length], compression, uncompressed_size, crc)
        counts: Counter[int] = Counter()
        for opcode, inner, _, _ in _records(records):
            if opcode == McapOp.SCHEMA:
                (schema,) = struct.unpack_from("<H", inner, 0)
                self.schemas[schema] = bytes(inner)
                self.schema_names[schema], _ = _string(inner, 2)
            elif opcode == McapOp.CHANNEL:
                self._channel(inner)
            elif opcode == McapOp.MESSAGE:
                counts[struct.unpack_from("<H", inner, 0)[0]] += 1
        # chunk index fields: times, then (after start and length) the sizes and compression
        head = bytes(content[:16]), compression, length, uncompressed_size
        return _Chunk(start, end, head, counts)

    def _channel(self, content: memoryview) -> None:
        channel, schema = struct.unpack_from("<HH", content, 0)
        topic, at = _string(content, 4)
        encoding, at = _string(content, at)
        (size,) = struct.unpack_from("<I", content, at)
        at, end, metadata = at + 4, at + 4 + size, {}
        while at < end:  # rosbag2 keeps the offered QoS in the channel's metadata
            key, at = _string(content, at)
            metadata[key], at = _string(content, at)
        self.channels[channel] = bytes(content)
        self.channel_info[channel] = (topic, self.schema_names.get(schema, ""), encoding,
                                      metadata.get("offered_qos_profiles", ""))

    def summary(self) -> bytes:
        """Schema, channel, chunk index and statistics records of the chunks kept."""
        out = [_record(McapOp.SCHEMA, c) for c in self.schemas.values()]
        out += [_record(McapOp.CHANNEL, c) for c in self.channels.values()]
        totals: Counter[int] = Counter()
        times = []
        for chunk in self.chunks:
            (times_bytes, compression, compressed, uncompressed) = chunk.head
            times.append(struct.unpack("<QQ", times_bytes))
            totals.update(chunk.counts)
            out.append(_record(McapOp.CHUNK_INDEX, times_bytes
                               + struct.pack("<QQ", chunk.start, chunk.end - chunk.start)
                               + _map_u16_u64(chunk.indexes)
                               + struct.pack("<Q", chunk.indexes_end - chunk.end)
                               + struct.pack("<I", len(compression)) + compression.encode()
                               + struct.pack("<QQ", compressed, uncompressed)))
        start = min((t[0] for t in times), default=0)
        end = max((t[1] for t in times), default=0)
        out.append(_record(McapOp.STATISTICS, struct.pack(
            "<QHIIIIQQ", sum(totals.values()), len(self.schemas), len(self.channels), 0, 0,
            len(self.chunks), start, end) + _map_u16_u64(dict(totals))))
        return b"".join(out)


def _record(opcode: int, content: bytes) -> bytes:
    return _HEAD.pack(opcode, len(content)) + content


def _scan_mcap(data: bytes, file: Path) -> tuple[_McapScan, int]:
    """The complete chunks (with their message indexes) from the start, and where they end."""
    scan, pending, good_end = _McapScan(), None, len(MCAP_MAGIC)
    for opcode, content, start, end in _records(data, len(MCAP_MAGIC)):
        if opcode == McapOp.MESSAGE_INDEX and pending is not None:
            pending.indexes[struct.unpack_from("<H", content, 0)[0]] = start
            pending.indexes_end = end
            continue
        if pending is not None and pending.complete:
            scan.chunks.append(pending)
            good_end = pending.indexes_end or pending.end
        pending = None
        if opcode != McapOp.CHUNK:
            if opcode == 0x01:  # the header
                good_end = end
                continue
            break  # data end, summary or footer: nothing the kill could have cut
        try:
            pending = scan.read_chunk(content, start, end)
        except (struct.error, UnicodeDecodeError, ReaderError):
            break  # damaged: the data ends before it
        pending.indexes_end = end
    if pending is not None and pending.complete:
        scan.chunks.append(pending)
        good_end = pending.indexes_end
    return scan, good_end


def _recover_mcap(file: Path) -> Recovery:
    data = file.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f"{file}: not an MCAP file")
    scan, good_end = _scan_mcap(data, file)
    with file.open("r+b") as stream:
        stream.truncate(good_end)
        stream.seek(good_end)
        stream.write(_record(DATA_END, struct.pack("<I", 0)))
        summary_start = stream.tell()
        stream.write(scan.summary())
        stream.write(_record(McapOp.FOOTER, struct.pack("<QQI", summary_start, 0, 0))
                     + MCAP_MAGIC)
    totals: Counter[int] = Counter()
    for chunk in scan.chunks:
        totals.update(chunk.counts)
    topics = tuple(RecoveredTopic(topic, msgtype, encoding, qos, "", totals[channel])
                   for channel, (topic, msgtype, encoding, qos)
                   in sorted(scan.channel_info.items()))
    times = [struct.unpack("<QQ", chunk.head[0]) for chunk in scan.chunks]
    return Recovery(file.parent, "mcap", topics, min((t[0] for t in times), default=0),
                    max((t[1] for t in times), default=0), len(data) - good_end)


# --- sqlite3 ------------------------------------------------------------------------------------

def _recover_sqlite3(file: Path) -> Recovery:
    try:
        with contextlib.closing(sqlite3.connect(file)) as db:
            rows = db.execute(
                "SELECT t.name, t.type, t.serialization_format, t.offered_qos_profiles, "
                "t.type_description_hash, COUNT(m.id) FROM topics t "
                "LEFT JOIN messages m ON m.topic_id = t.id GROUP BY t.id ORDER BY t.id").fetchall()
            start, end = db.execute(
                "SELECT MIN(timestamp), MAX(timestamp) FROM messages").fetchone()
    except sqlite3.Error as error:
        raise BagError(f"{file}: not a readable sqlite3 bag: {error}") from error
    topics = tuple(RecoveredTopic(*row) for row in rows)
    return Recovery(file.parent, "sqlite3", topics, start or 0, end or 0)


# --- metadata.yaml ------------------------------------------------------------------------------

def _write_metadata(path: Path, file: Path, recovery: Recovery) -> None:
    count = recovery.message_count
    start = recovery.start_ns if count else 0
    duration = recovery.end_ns - recovery.start_ns if count else 0
    topics = [{
        "topic_metadata": {
            "name": topic.name, "type": topic.msgtype,
            "serialization_format": topic.serialization_format or "cdr",
            "offered_qos_profiles": yaml.safe_load(topic.offered_qos_yaml or "[]") or [],
            "type_description_hash": topic.type_hash,
        },
        "message_count": topic.count,
    } for topic in recovery.topics]
    info = {
        "version": METADATA_VERSION,
        "storage_identifier": recovery.storage,
        "relative_file_paths": [file.name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": file.name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": {"recovered": "the writer was killed; metadata rebuilt by a scan"},
        "ros_distro": "jazzy",
    }
    (path / "metadata.yaml").write_text(
        yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))

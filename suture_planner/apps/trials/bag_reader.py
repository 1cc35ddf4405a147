"""Reading rosbag2 bags (a directory, or a bare .mcap/.db3 file) in timestamp order.

`BagReader` gives a bag's summary, its messages (as stored, or deserialized by rclpy) through
rosbags' public reader, and whole topics at once as arrays (`batches`: the bag timestamps, the CDR
payloads in one buffer), so that a decoder can read a field of 40 000 messages in one numpy
operation. A bag stored as one uncompressed MCAP file with a summary (as rosbags and rosbag2 write
them) gives its batches through the `mcap` package's indexed reader (`IndexedMcap`), without
opening rosbags' reader, which parses metadata.yaml and every channel's QoS with a pure-Python
YAML parser (~0.1 s a bag); any other bag (sqlite3; MCAP split into several files, compressed as
files, or without summary) collects rosbags' messages into the same arrays. A bag whose writer
was killed is recovered on opening (:mod:`suture_planner.apps.trials.recovery`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePath
from types import TracebackType
from typing import Any

import yaml
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rosbags.interfaces import ConnectionExtRosbag2, MessageDefinitionFormat
from rosbags.rosbag2 import Reader, ReaderError

from suture_planner.apps.trials.bag_types import BagError, MessageBatch, RawBagMessage
from suture_planner.apps.trials.mcap_index import IndexedMcap
from suture_planner.apps.trials.recovery import Recovery, needs_recovery, recover_bag
from suture_planner.apps.trials.types_qos import Storage, message_class, rclpy_qos


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: its type, message count and the QoS its publishers offered."""

    topic: str
    msgtype: str
    count: int
    qos: tuple[QoSProfile, ...] = ()


@dataclass(frozen=True)
class BagSummary:
    """What a bag holds: topics with counts, and the span of its timestamps."""

    path: Path
    storage: Storage
    start_ns: int
    end_ns: int
    topics: tuple[TopicSummary, ...]

    @property
    def message_count(self) -> int:
        return sum(topic.count for topic in self.topics)

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    @property
    def counts(self) -> dict[str, int]:
        return {topic.topic: topic.count for topic in self.topics}


@dataclass(frozen=True)
class BagMessage:
    """A message deserialized into its rclpy class."""

    topic: str
    msgtype: str
    timestamp_ns: int
    message: Any


def indexed_mcap_file(path: Path) -> Path | None:
    """The MCAP file of a bag stored as one uncompressed MCAP file, else None.

    A bag directory names its files in metadata.yaml (read with libyaml where PyYAML has it).
    """
    if path.is_file():
        return path if path.suffix == ".mcap" else None
    metadata = path / "metadata.yaml"
    if not metadata.is_file():
        return None
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        info = yaml.load(metadata.read_text(), Loader=loader)["rosbag2_bagfile_information"]
        files, storage = info["relative_file_paths"], info["storage_identifier"]
        compression = str(info.get("compression_mode") or "").lower()
    except (yaml.YAMLError, KeyError, TypeError):
        return None  # rosbags says what is wrong
    if storage != Storage.MCAP.value or compression not in ("", "none") or len(files) != 1:
        return None
    file = path / PurePath(files[0]).name
    return file if file.suffix == ".mcap" and file.is_file() else None


class BagReader:
    """Reads a rosbag2 bag (directory, or a bare .mcap/.db3 file) in timestamp order.

    An MCAP bag with a summary is opened through its indexes (`IndexedMcap`), rosbags' reader
    only when something else than `batches` is asked for.
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.recovery: Recovery | None = None
        """Set when the bag's writer had been killed and the bag was recovered on opening."""
        if needs_recovery(self.path):
            self.recovery = recover_bag(self.path)
        with self._as_bag_error():
            self._reader = Reader(self.path)
        self._classes: dict[str, type] = {}
        self._indexed: IndexedMcap | None = None
        self._is_open = False

    def __enter__(self) -> BagReader:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def open(self) -> None:
        file = indexed_mcap_file(self.path)
        self._indexed = None if file is None else IndexedMcap.open(file)
        if self._indexed is None:
            with self._as_bag_error():
                self._reader.open()
        self._is_open = True

    @contextlib.contextmanager
    def _as_bag_error(self) -> Iterator[None]:
        """rosbags' errors about a malformed bag, as a BagError naming the bag."""
        try:
            yield
        except (ReaderError, FileNotFoundError) as error:  # no metadata.yaml: FileNotFoundError
            raise BagError(f"{self.path}: not a readable rosbag2 bag: {error}") from error

    def close(self) -> None:
        self._is_open = False
        indexed, self._indexed = self._indexed, None
        if indexed is not None:
            indexed.close()
        if self._reader.is_open:
            self._reader.close()

    def _check_open(self) -> None:
        if not self._is_open:
            raise BagError(f"bag {self.path} is not open")

    @property
    def _rosbags(self) -> Reader:
        """rosbags' reader of the bag, opened on first use."""
        self._check_open()
        if not self._reader.is_open:
            with self._as_bag_error():
                self._reader.open()
        return self._reader

    @property
    def storage(self) -> Storage:
        files = [self.path] if self.path.is_file() else list(self.path.iterdir())
        return Storage.SQLITE3 if any(f.suffix == ".db3" for f in files) else Storage.MCAP

    def summary(self) -> BagSummary:
        """Topics with their types, counts and QoS, and the span of the timestamps."""
        topics = []
        reader = self._rosbags
        for name, info in sorted(reader.topics.items()):
            qos = tuple(
                rclpy_qos(profile)
                for connection in info.connections
                if isinstance(connection.ext, ConnectionExtRosbag2)
                for profile in connection.ext.offered_qos_profiles
            )
            topics.append(TopicSummary(name, info.msgtype or "", info.msgcount, qos))
        count = reader.message_count
        return BagSummary(
            path=self.path,
            storage=self.storage,
            start_ns=reader.start_time if count else 0,
            end_ns=reader.end_time - 1 if count else 0,
            topics=tuple(topics),
        )

    def raw_messages(self, topics: Iterable[str] | None = None) -> Iterator[RawBagMessage]:
        """The stored messages, optionally of some topics only, in timestamp order."""
        wanted = None if topics is None else set(topics)
        reader = self._rosbags
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        for connection, timestamp, data in reader.messages(connections=connections):
            yield RawBagMessage(connection.topic, connection.msgtype, timestamp, data)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """The messages deserialized into rclpy objects, in timestamp order."""
        for raw in self.raw_messages(topics):
            if raw.msgtype not in self._classes:
                self._classes[raw.msgtype] = message_class(raw.msgtype)
            cls = self._classes[raw.msgtype]
            yield BagMessage(raw.topic, raw.msgtype, raw.timestamp_ns,
                             deserialize_message(raw.data, cls))

    def batches(self, topics: Iterable[str]) -> dict[str, MessageBatch]:
        """All messages of each of ``topics`` that the bag has, one batch per topic."""
        self._check_open()
        if self._indexed is not None:
            return self._indexed.batches(topics)
        collected: dict[str, tuple[str, list[int], list[bytes]]] = {}
        for raw in self.raw_messages(topics):
            msgtype, timestamps, payloads = collected.setdefault(raw.topic, (raw.msgtype, [], []))
            if raw.msgtype != msgtype:
                raise BagError(f"{self.path}: topic {raw.topic!r} has several types "
                               f"{sorted({msgtype, raw.msgtype})}")
            timestamps.append(raw.timestamp_ns)
            payloads.append(raw.data)
        definitions = {c.topic: c.msgdef.data for c in self._rosbags.connections
                       if c.msgdef.format == MessageDefinitionFormat.MSG}
        return {topic: MessageBatch.from_messages(topic, *lists, definitions.get(topic, ""))
                for topic, lists in sorted(collected.items())}

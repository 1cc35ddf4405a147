"""Typed rosbag2 bags of rclpy messages: MCAP (default) or sqlite3, written and read with rosbags.

Messages go into a bag as the exact CDR bytes that rclpy serializes (or receives, on a raw
subscription) and come out through rclpy's deserializer, so nothing is converted on the way.
Every topic's connection carries the full message definition, dependencies included, and the
RIHS01 type hash, both from a rosbags typestore for Jazzy that `TypeRegistry` extends with the
interface files installed by our packages (suture_msgs, and any other package met on the way):
tools without our packages installed (mcap, Foxglove, rosbags) can decode the bag.

Crash safety: a `BagWriter` always closes its bag (MCAP summary and footer, metadata.yaml), also
when it is left by an exception such as KeyboardInterrupt. `StopSignals` turns SIGINT and SIGTERM
into a stop request instead of an exception, so a loop finishes the message at hand and then
closes the bag. Against a hard kill (SIGKILL, power loss of the process) the writer hands its data
to the OS every `flush_interval_s` (MCAP: closes the pending chunk; sqlite3: commits). Such a bag
lacks metadata.yaml and, for MCAP, the summary and footer: `BagReader` recovers it on opening
(:mod:`suture_planner.apps.trials.recovery`: a linear scan, in place), and a streaming reader
(mcap's StreamReader) reads the .mcap file as the kill left it.

Bulk reading: `BagReader.batches` hands over all messages of some topics as arrays (the bag
timestamps, the CDR payloads in one buffer), so that a decoder can read a field of 40 000
messages in one numpy operation. From a bag stored as one MCAP file with a summary (as rosbags
and rosbag2 write them) it reads them through the chunk and message indexes (`IndexedMcap`: a
seek per chunk, no Python per message, see :mod:`suture_planner.apps.trials.mcap_index`), without
opening rosbags' reader, which parses metadata.yaml and every channel's QoS with a pure-Python
YAML parser (~0.1 s a bag); from any other bag (sqlite3;
MCAP split into several files, compressed as files or per message, or without summary) it
collects rosbags' messages into the same arrays.
"""

from __future__ import annotations

import contextlib
import importlib
import re
import signal
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path, PurePath
from types import FrameType, TracebackType
from typing import Any

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinitionFormat,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from suture_planner.apps.trials.bag_types import BagError, MessageBatch, RawBagMessage
from suture_planner.apps.trials.mcap_index import IndexedMcap
from suture_planner.apps.trials.recovery import Recovery, needs_recovery, recover_bag

# Message types of each interface kind: a .srv or .action file is split at its "---" lines.
INTERFACE_PARTS: dict[str, tuple[str, ...]] = {
    "msg": ("",),
    "srv": ("_Request", "_Response"),
    "action": ("_Goal", "_Result", "_Feedback"),
}
_SEPARATOR = re.compile(r"^---[ \t]*$", re.MULTILINE)
NS_PER_S = 1_000_000_000


class Storage(str, Enum):
    """rosbag2 storage plugins."""

    MCAP = "mcap"
    SQLITE3 = "sqlite3"

    @property
    def plugin(self) -> StoragePlugin:
        return StoragePlugin[self.name]


# ---------------------------------------------------------------------------------------------
# Types


def package_types(package: str) -> dict[str, Any]:
    """Parse a package's installed .msg/.srv/.action files into rosbags type definitions.

    Service and action parts become message types named as rosidl names them
    (``suture_msgs/srv/PlanSuture_Response``, ``suture_msgs/action/ExecuteTrajectory_Goal``).
    """
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError as error:
        raise BagError(f"package {package!r} is not installed (no ament index entry)") from error
    types: dict[str, Any] = {}
    for kind, suffixes in INTERFACE_PARTS.items():
        for path in sorted((share / kind).glob(f"*.{kind}")):
            sections = _SEPARATOR.split(path.read_text())
            if len(sections) != len(suffixes):
                raise BagError(f"{path}: expected {len(suffixes)} sections separated by '---'")
            for suffix, section in zip(suffixes, sections, strict=True):
                # rosbags accepts only msg/ and action/ names: parse the part as a message of the
                # package (so relative field types resolve to it), then file it under its name.
                ((_, definition),) = get_types_from_msg(
                    section, f"{package}/msg/{path.stem}{suffix}"
                ).items()
                types[f"{package}/{kind}/{path.stem}{suffix}"] = definition
    return types


def _field_type_names(nodetype: Nodetype, detail: Any) -> Iterator[str]:
    """Names of the message types a field refers to (through arrays and sequences)."""
    if nodetype == Nodetype.NAME:
        yield detail
    elif nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        yield from _field_type_names(*detail[0])


class TypeRegistry:
    """A rosbags typestore (ROS 2 Jazzy) that learns the types of installed packages on demand."""

    def __init__(self, packages: Iterable[str] = ("suture_msgs",)) -> None:
        self.typestore: Typestore = get_typestore(Stores.ROS2_JAZZY)
        self._loaded: set[str] = set()
        for package in packages:
            self.load_package(package)

    def load_package(self, package: str) -> None:
        """Register a package's types, and first those of the packages they depend on."""
        if package in self._loaded:
            return
        self._loaded.add(package)
        types = package_types(package)
        for _, fields in types.values():
            for _, field_type in fields:
                for name in _field_type_names(*field_type):
                    if name not in types and name not in self.typestore.fielddefs:
                        self.load_package(name.split("/")[0])
        try:
            self.typestore.register(types)
        except TypesysError as error:
            raise BagError(f"types of package {package!r}: {error}") from error

    def matches(self, msgtype: str, definition: str) -> bool:
        """Whether a recorded message definition gives the installed type's fields (and those
        of its dependencies): comments and layout of the text do not matter."""
        try:
            recorded = get_types_from_msg(definition, msgtype)
            installed = get_types_from_msg(self.definition(msgtype)[0], msgtype)
        except (TypesysError, BagError):  # unparsable, or a type not installed here
            return False
        return all(recorded.get(name) == fields for name, fields in installed.items())

    def definition(self, msgtype: str) -> tuple[str, str]:
        """The full message definition (dependencies appended) and RIHS01 hash of a type."""
        if msgtype not in self.typestore.fielddefs:
            self.load_package(msgtype.split("/")[0])
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f"type {msgtype!r} is not defined by its installed package")
        msgdef, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
        return msgdef, self.typestore.hash_rihs01(msgtype)


def message_class(msgtype: str) -> type:
    """The rclpy message class of a type name such as ``suture_msgs/srv/PlanSuture_Response``."""
    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] not in INTERFACE_PARTS:
        raise BagError(f"type name {msgtype!r} is not of the form package/msg|srv|action/Name")
    package, kind, name = parts
    try:
        module = importlib.import_module(f"{package}.{kind}")
    except ImportError as error:
        raise BagError(f"type {msgtype!r}: Python module {package}.{kind} not found") from error
    if hasattr(module, name):
        return getattr(module, name)
    # Action parts live on their action class: ExecuteTrajectory_Goal -> ExecuteTrajectory.Goal.
    base, _, part = name.rpartition("_")
    cls = getattr(getattr(module, base, None), part, None)
    if not isinstance(cls, type):
        raise BagError(f"type {msgtype!r} not found in {package}.{kind}")
    return cls


def message_type_name(message: Any) -> str:
    """The type name (``package/kind/Name``) of an rclpy message or message class."""
    cls = message if isinstance(message, type) else type(message)
    package, kind = cls.__module__.split(".")[:2]
    return f"{package}/{kind}/{cls.__name__}"


def bag_qos(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile as rosbag2 records it."""

    def qos_time(duration: Duration) -> QosTime:
        return QosTime(*divmod(duration.nanoseconds, NS_PER_S))

    return Qos(
        history=QosHistory(int(profile.history)),
        depth=profile.depth,
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=qos_time(profile.deadline),
        lifespan=qos_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def rclpy_qos(qos: Qos) -> QoSProfile:
    """A recorded QoS as an rclpy profile (history, depth, reliability, durability)."""
    history = HistoryPolicy(qos.history.value)
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history,
        depth=max(qos.depth, 1),
        reliability=ReliabilityPolicy(qos.reliability.value),
        durability=DurabilityPolicy(qos.durability.value),
        liveliness=LivelinessPolicy.AUTOMATIC,
    )


# ---------------------------------------------------------------------------------------------
# Writing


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

    def flush(self) -> None:
        """Hand everything written so far to the OS, so that a killed process loses none of it."""
        self._last_flush = self._clock()
        if not self._is_open or not self._unflushed:
            return
        storage = self._writer.storage
        if isinstance(storage, McapWriter):
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
        elif isinstance(storage, Sqlite3Writer):
            storage.conn.commit()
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


class StopSignals:
    """Turns SIGINT and SIGTERM into a stop request while active (a context manager).

    A loop that writes a bag checks `requested` and then closes the bag, so no exception can hit
    it half-way through a write. Only the main thread can install signal handlers.
    """

    def __init__(self, signals: Sequence[signal.Signals] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.signals = tuple(signals)
        self.received: signal.Signals | None = None
        self._previous: dict[signal.Signals, Any] = {}

    @property
    def requested(self) -> bool:
        return self.received is not None

    def __enter__(self) -> StopSignals:
        for signum in self.signals:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        self.received = signal.Signals(signum)


# ---------------------------------------------------------------------------------------------
# Reading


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
        except ReaderError as error:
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

"""Message types and QoS of our bags: type definitions from the installed packages, rclpy classes.

A bag's every topic carries the full message definition (dependencies included) and the RIHS01
type hash, both from a rosbags typestore for Jazzy that `TypeRegistry` extends with the interface
files installed by our packages (suture_msgs, and any other package met on the way), so that tools
without our packages installed (mcap, Foxglove, rosbags) can decode the bag. `bag_qos` and
`rclpy_qos` translate QoS profiles between rclpy and what rosbag2 records.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Iterable, Iterator
from enum import Enum
from pathlib import Path
from typing import Any

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from suture_planner.apps.trials.bag_types import BagError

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

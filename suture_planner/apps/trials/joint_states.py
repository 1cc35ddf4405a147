"""One arm's recorded sensor_msgs/JointState messages as arrays: stamps and arm-ordered positions.

A driver publishes each arm's joint states with one layout (frame, joint names, counts), so after
one full deserialization the stamps and positions of every message of that layout are read in
place from the CDR bytes with numpy, bit for bit what deserialization gives; a message of any
other layout is deserialized. The analysis of eight trials reads ~320 000 of them this way.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from raven_bridge.robot import joints
from suture_planner.apps.trials.bag_types import MessageBatch
from suture_planner.core.errors import SuturePlannerError


class JointStateError(SuturePlannerError):
    """A joint state lacks some of an arm's joints; the message says where."""


def joint_order(names: Sequence[str], arm: str, where: str) -> np.ndarray:
    """Indices into ``names`` of the arm's joints, in arm joint order (``where``: the source)."""
    wanted = joints.joint_names(arm)
    missing = [name for name in wanted if name not in names]
    if missing:
        raise JointStateError(f"{where}: joints {missing} missing (has {list(names)})")
    return np.array([list(names).index(name) for name in wanted])



@dataclass(frozen=True)
class JointRecord:
    """Joint states of one arm: stamps (M,) in s and positions (M, 7) in arm joint order.

    The stamps are the driver's (when the joints were measured), not the bag's receive times, so
    a recorder that fell behind still files every sample in the right trial. ``deserialized``
    counts the messages that were not of the arm's common layout (see `JointStateDecoder`)."""

    times: np.ndarray
    positions: np.ndarray
    deserialized: int = 0

    def between(self, start: float, end: float) -> tuple[np.ndarray, np.ndarray]:
        keep = (self.times >= start) & (self.times <= end)
        return self.times[keep], self.positions[keep]



CDR_ORIGIN = 4  # the encapsulation header; CDR aligns fields from its end
CDR_LITTLE_ENDIAN = b"\x00\x01"  # encapsulation kind of little-endian plain CDR
STAMP_BYTES = slice(CDR_ORIGIN, CDR_ORIGIN + 8)  # a JointState's header.stamp: sec, nanosec


def joint_state_layout_bytes(data: bytes) -> tuple[int, np.ndarray]:
    """Where JointState.position's first float64 is in plain little-endian CDR (as ROS 2 has it),
    and which bytes before it tell the layout: (offset, indices of those bytes).

    Fields in order: the 4-byte encapsulation header, header.stamp (int32 sec, uint32 nanosec),
    header.frame_id and name (strings: uint32 length with the NUL, then the characters), then
    position (uint32 count, float64s aligned to 8); alignment counts from after the
    encapsulation header. The layout is told by the encapsulation kind, the lengths and the
    characters: not by the stamp, nor by the alignment padding, which the serializer leaves
    uninitialised.
    """
    told = [range(len(CDR_LITTLE_ENDIAN))]

    def aligned(offset: int, size: int) -> int:
        return CDR_ORIGIN + -(-(offset - CDR_ORIGIN) // size) * size

    def uint32(offset: int) -> tuple[int, int]:
        offset = aligned(offset, 4)
        told.append(range(offset, offset + 4))
        return struct.unpack_from("<I", data, offset)[0], offset + 4

    def string(offset: int) -> int:
        length, offset = uint32(offset)
        told.append(range(offset, offset + length))
        return offset + length

    offset = string(STAMP_BYTES.stop)  # frame_id
    name_count, offset = uint32(offset)
    for _ in range(name_count):
        offset = string(offset)
    _, offset = uint32(offset)  # position's count
    return aligned(offset, 8), np.concatenate([np.arange(r.start, r.stop) for r in told])


def _column(rows: np.ndarray, start: int, dtype: str, count: int = 1) -> np.ndarray:
    """``count`` values of ``dtype`` at byte ``start`` of each row (K, n) of uint8: (K, count)."""
    stop = start + count * np.dtype(dtype).itemsize
    return np.ascontiguousarray(rows[:, start:stop]).view(dtype)


@dataclass(frozen=True)
class JointStateLayout:
    """What the JointStates of one driver arm share: their CDR bytes that tell the layout up to
    the positions (frame, joint names, position count), and the joint order of the names."""

    positions_offset: int
    told_at: np.ndarray  # indices of the bytes before the positions that tell the layout
    told: np.ndarray  # those bytes, uint8
    position_count: int
    order: np.ndarray  # arm joint k is the message's position order[k]

    @property
    def length(self) -> int:
        """Bytes a message of this layout has at least: up to the end of its positions."""
        return self.positions_offset + 8 * self.position_count


class JointStateDecoder:
    """Stamps (s) and positions in arm joint order from the JointStates of one arm's topic.

    A driver's JointStates of one arm share their layout (same frame, names and lengths), so
    after one full deserialization the stamps and positions of all messages of that layout are
    read in place with numpy, bit for bit what deserialization gives: the analysis of eight
    trials reads ~320 000 of them. Any message of another layout is deserialized fully.
    """

    def __init__(self, arm: str, where: str) -> None:
        self.arm, self.where = arm, where

    def decode(self, batch: MessageBatch | None) -> JointRecord:
        """The joint record of every message of the batch (an empty record for None)."""
        count = 0 if batch is None else len(batch)
        times, positions = np.empty(count), np.empty((count, len(joints.JOINTS)))
        in_place = np.zeros(count, dtype=bool)
        if batch is not None and count:
            layout = self.layout(batch.payload(0))
            if layout is not None:
                chosen, times[chosen], positions[chosen] = self._read_in_place(batch, layout)
                in_place[chosen] = True
            for index in np.flatnonzero(~in_place):
                times[index], positions[index] = self._deserialize(batch.payload(index))
        return JointRecord(times, positions, deserialized=int(np.count_nonzero(~in_place)))

    def layout(self, data: bytes) -> JointStateLayout | None:
        """The layout of a message if its positions can be read in place, else None."""
        message = deserialize_message(data, JointState)
        order = joint_order(list(message.name), self.arm, self.where)
        if data[:2] != CDR_LITTLE_ENDIAN or len(message.position) != len(message.name):
            return None
        try:
            offset, told_at = joint_state_layout_bytes(data)
        except struct.error:  # cut short: not a layout to read others by
            return None
        expected = np.asarray(message.position, dtype="<f8").tobytes()
        if data[offset:offset + len(expected)] != expected:
            return None
        told = np.frombuffer(data, np.uint8, offset)[told_at]
        return JointStateLayout(offset, told_at, told, len(message.position), order)

    def _deserialize(self, data: bytes) -> tuple[float, np.ndarray]:
        message = deserialize_message(data, JointState)
        order = joint_order(list(message.name), self.arm, self.where)
        if len(message.position) != len(message.name):
            raise JointStateError(f"{self.where}: position has {len(message.position)} values "
                                  f"for {len(message.name)} joint names")
        stamp = message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec
        return stamp, np.asarray(message.position, dtype=float)[order]

    @staticmethod
    def _read_in_place(batch: MessageBatch, layout: JointStateLayout
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Indices, stamps and positions (arm order) of the batch's messages of the layout."""
        candidates = np.flatnonzero(batch.sizes >= layout.length)
        rows = batch.leading_bytes(candidates, layout.length)
        same = np.all(rows[:, layout.told_at] == layout.told, axis=1)
        rows = rows[same]
        sec = _column(rows, STAMP_BYTES.start, "<i4")[:, 0].astype(float)
        nanosec = _column(rows, STAMP_BYTES.start + 4, "<u4")[:, 0].astype(float)
        positions = _column(rows, layout.positions_offset, "<f8", layout.position_count)
        return candidates[same], sec + 1e-9 * nanosec, positions[:, layout.order]

"""What the mock driver's two processes share: the arms' state, and accepted paths (no ROS).

The 1 kHz loop runs in a process of its own (:mod:`raven_bridge.nodes.driver_realtime`), so that
rclpy's conversion of a big goal, which holds the other process's GIL for seconds, cannot stall
it. The two processes share:

* :class:`SharedArmStates`: one block of shared memory that the loop rewrites every period
  (setpoint, measured joints, busy) and that goal handling reads, guarded by a sequence counter
  so that a reader never sees half an update; plus the driver-wide flags (ready, fault,
  e-stop);
* :func:`share_path` / :func:`open_path`: an accepted :class:`~raven_bridge.robot.simulation.
  JointPath` handed over as numpy arrays in a shared-memory segment of its own, which the loop
  uses in place (no copy, no Python objects per point). The segment is unlinked as soon as the
  loop has opened it, so its memory goes back to the system when the path is dropped.
"""

from __future__ import annotations

import mmap
import os
from dataclasses import dataclass
from multiprocessing.shared_memory import SharedMemory

import numpy as np

from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.simulation import PATH_ARRAYS, ArmSimulation, JointPath

JOINTS = 7
_FLAGS = ("ready", "fault", "estopped", "estopped_at")
_ARM_FIELDS = (("sequence", 1), ("setpoint", JOINTS), ("setpoint_velocity", JOINTS),
               ("measured", JOINTS), ("measured_velocity", JOINTS), ("trajectory_time", 1),
               ("busy", 1))
_ARM_SIZE = sum(size for _, size in _ARM_FIELDS)
STATE_BYTES = 8 * (len(_FLAGS) + len(ARMS) * _ARM_SIZE)
"""Size of the state block, room for every arm the driver may have."""


@dataclass(frozen=True)
class ArmSnapshot:
    """One consistent reading of an arm's state (rad; insertion m; s)."""

    setpoint: np.ndarray
    setpoint_velocity: np.ndarray
    measured: np.ndarray
    measured_velocity: np.ndarray
    trajectory_time: float
    busy: bool


class SharedArmStates:
    """The state block on a buffer (a shared-memory segment): one writer, any readers."""

    def __init__(self, buffer) -> None:
        values = np.ndarray(len(_FLAGS) + len(ARMS) * _ARM_SIZE, dtype=np.float64, buffer=buffer)
        self._flags = values[:len(_FLAGS)]
        self._arms = values[len(_FLAGS):].reshape(len(ARMS), _ARM_SIZE)
        self._slices: dict[str, slice] = {}
        start = 0
        for name, size in _ARM_FIELDS:
            self._slices[name] = slice(start, start + size)
            start += size

    def flag(self, name: str) -> float:
        """A driver-wide flag: ready, fault, estopped (1.0 = yes) or estopped_at (s)."""
        return float(self._flags[_FLAGS.index(name)])

    def set_flag(self, name: str, value: float) -> None:
        self._flags[_FLAGS.index(name)] = value

    def write(self, arm: str, sim: ArmSimulation) -> None:
        """Publish ``sim``'s state (the loop, every period)."""
        block, s = self._arms[ARMS.index(arm)], self._slices
        block[0] += 1.0  # odd: being written
        block[s["setpoint"]] = sim.setpoint
        block[s["setpoint_velocity"]] = sim.setpoint_velocity
        block[s["measured"]] = sim.measured
        block[s["measured_velocity"]] = sim.measured_velocity
        block[s["trajectory_time"]] = sim.trajectory_time if sim.busy else 0.0
        block[s["busy"]] = 1.0 if sim.busy else 0.0
        block[0] += 1.0  # even: complete

    def read(self, arm: str) -> ArmSnapshot:
        """A consistent copy of the arm's state (retried while the loop writes it)."""
        block, s = self._arms[ARMS.index(arm)], self._slices
        while True:
            before = block[0]
            copy = block.copy()
            if before == block[0] and before % 2.0 == 0.0:
                break
        return ArmSnapshot(
            setpoint=copy[s["setpoint"]], setpoint_velocity=copy[s["setpoint_velocity"]],
            measured=copy[s["measured"]], measured_velocity=copy[s["measured_velocity"]],
            trajectory_time=float(copy[s["trajectory_time"]][0]), busy=bool(copy[s["busy"]][0]),
        )


@dataclass(frozen=True)
class SharedPath:
    """Where a path's arrays lie: the segment's name and (array, shape, byte offset)."""

    name: str
    layout: tuple[tuple[str, tuple[int, ...], int], ...]


def share_path(path: JointPath) -> tuple[SharedPath, SharedMemory]:
    """Copy ``path``'s arrays into a new shared-memory segment; the caller unlinks it."""
    arrays = path.arrays()
    layout, offset = [], 0
    for name in PATH_ARRAYS:
        layout.append((name, arrays[name].shape, offset))
        offset += arrays[name].nbytes
    memory = SharedMemory(create=True, size=max(offset, 1))
    for name, shape, start in layout:
        np.ndarray(shape, dtype=np.float64, buffer=memory.buf, offset=start)[...] = arrays[name]
    shared = SharedPath(memory.name, tuple(layout))
    memory.close()  # this process no longer maps it; the segment lives until unlinked
    return shared, memory


def map_segment(name: str) -> mmap.mmap:
    """Map the shared-memory segment ``name`` (made by SharedMemory in the other process).

    The mapping is a plain mmap: numpy arrays on it keep it alive, and it is unmapped when the
    last of them goes (SharedMemory would insist on being closed first).
    """
    fd = os.open(f"/dev/shm/{name.lstrip('/')}", os.O_RDWR)
    try:
        return mmap.mmap(fd, os.fstat(fd).st_size)
    finally:
        os.close(fd)


def open_path(shared: SharedPath) -> JointPath:
    """The path in a segment made by :func:`share_path`, used in place: no copy; the mapping
    lives as long as the path."""
    segment = map_segment(shared.name)
    return JointPath.from_arrays(
        {name: np.ndarray(shape, dtype=np.float64, buffer=segment, offset=start)
         for name, shape, start in shared.layout})

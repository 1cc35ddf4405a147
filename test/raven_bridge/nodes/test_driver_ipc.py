"""What the driver's two processes share: the state block and paths in shared memory."""

from __future__ import annotations

import os
from multiprocessing.shared_memory import SharedMemory

import numpy as np

from raven_bridge.nodes.driver_ipc import (
    STATE_BYTES,
    SharedArmStates,
    map_segment,
    open_path,
    share_path,
)
from raven_bridge.robot import joints
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.simulation import ArmSimulation, JointPath, SimConfig
from raven_bridge.robot.trajectory_checks import CheckedTrajectory, JointLimits


def _limits() -> JointLimits:
    arm = RavenArm("left")
    return JointLimits(arm.joint_names, arm.lower, arm.upper, arm.velocity_limit)


def _path(points: int = 50) -> JointPath:
    times = np.linspace(0.0, 1.0, points)
    rng = np.random.default_rng(3)
    positions = np.asarray(joints.HOME) + 0.01 * rng.standard_normal((points, 7))
    velocities = 0.1 * rng.standard_normal((points, 7))
    return JointPath(CheckedTrajectory(times, positions, velocities))


def test_a_shared_path_samples_exactly_as_the_original_and_its_segment_is_unlinked():
    original = _path()
    shared, memory = share_path(original)
    copy = open_path(shared)
    memory.unlink()
    assert not os.path.exists(f"/dev/shm/{shared.name}")  # mapped here, gone from the system
    expected, got = (np.zeros(7), np.zeros(7)), (np.zeros(7), np.zeros(7))
    for t in np.linspace(-0.1, 1.1, 97):
        original.sample(t, *expected)
        copy.sample(t, *got)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
    assert copy.duration == original.duration


def test_the_state_block_carries_an_arms_state_and_the_flags_between_mappings():
    memory = SharedMemory(create=True, size=STATE_BYTES)
    try:
        writer = SharedArmStates(map_segment(memory.name))  # as the real-time process maps it
        reader = SharedArmStates(memory.buf)
        limits = _limits()
        sim = ArmSimulation(limits, np.asarray(joints.HOME), SimConfig(), np.random.default_rng(0))
        sim.servo(np.asarray(joints.HOME) + 0.01)
        for _ in range(5):
            sim.step()
        writer.write("right", sim)
        writer.set_flag("estopped_at", 12.5)
        state = reader.read("right")
        np.testing.assert_array_equal(state.setpoint, sim.setpoint)
        np.testing.assert_array_equal(state.measured, sim.measured)
        np.testing.assert_array_equal(state.setpoint_velocity, sim.setpoint_velocity)
        assert not state.busy and reader.flag("estopped_at") == 12.5
        assert not np.any(reader.read("left").setpoint)  # the other arm's block is untouched
        del reader
    finally:
        memory.close()
        memory.unlink()

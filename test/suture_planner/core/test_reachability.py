"""In-process reachability of one instrument's grasp poses, with joint margins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raven_bridge.robot import joints
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.reachability import (
    ReachOptions,
    RobotCell,
    changing_samples,
    check_arm,
    rolled,
)
from suture_planner.core.trajectory import generate_needle_trajectory, in_parent_frame
from suture_planner.core.workcell import default_wound_pose


@pytest.fixture(scope="module")
def cell() -> RobotCell:
    return RobotCell()


@pytest.fixture(scope="module")
def paper_stitch():
    pose = default_wound_pose()
    pose[:3, 3] *= 1000
    trajectory = generate_needle_trajectory(plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS))
    return in_parent_frame(trajectory, pose)


def test_margins_tighten_the_arm_limits(cell):
    arm = cell.arms["left"]
    assert arm.lower[0] == pytest.approx(joints.LOWER[0] + math.radians(5))
    assert arm.upper[2] == pytest.approx(joints.UPPER[2] - 0.005)
    assert cell.options.solve_opening == pytest.approx(math.radians(50))


def test_roll_turns_the_grasp_about_the_needle_tangent_and_keeps_the_point(paper_stitch):
    poses = paper_stitch.driver_grasp_poses
    turned = rolled(poses, 0.7)
    np.testing.assert_allclose(turned[:, :3, 3], poses[:, :3, 3])
    np.testing.assert_allclose(turned[:, :3, 2], poses[:, :3, 2], atol=1e-12)
    assert not np.allclose(turned[:, :3, 0], poses[:, :3, 0])


def test_only_changing_samples_are_solved(paper_stitch):
    held = changing_samples(paper_stitch.receiver_grasp_poses)
    assert held[0] == 0
    # The receiver holds its hand-off pose until it closes on the needle.
    assert len(held) < len(paper_stitch) * 0.7


def test_a_full_check_returns_joints_for_every_sample_and_the_screen_agrees(cell, paper_stitch):
    stitch = paper_stitch
    screen = check_arm(cell, "left", stitch.receiver_grasp_poses, stitch.receiver_grasping,
                       stride=8)
    full = check_arm(cell, "left", stitch.receiver_grasp_poses, stitch.receiver_grasping)
    assert screen.ok and full.ok
    assert full.q.shape == (len(stitch), 7)
    opening = joints.grasp_opening(full.q[:, 5], full.q[:, 6])
    np.testing.assert_allclose(opening[stitch.receiver_grasping], math.radians(10))


@pytest.mark.parametrize("role", ["receiver", "driver"])
def test_a_full_check_meets_every_pose_as_the_pose_by_pose_solver_does(cell, paper_stitch,
                                                                        role):
    """The receiver (left arm, nominal grasp) and the driver (right arm, jaws swapped): every
    sample within the IK tolerances and the margined limits, on the iterative solver's branch."""
    stitch = paper_stitch
    if role == "receiver":
        arm, poses, grasping = "left", stitch.receiver_grasp_poses, stitch.receiver_grasping
    else:
        arm, grasping = "right", stitch.driver_grasping
        poses = stitch.driver_grasp_poses @ np.diag([1.0, -1.0, -1.0, 1.0])
    full = check_arm(cell, arm, poses, grasping)
    assert full.ok
    robot = cell.arms[arm]
    in_metres = poses.copy()
    in_metres[:, :3, 3] *= 1e-3
    in_arm = robot.to_arm_frame(in_metres)
    reached = robot.fk(full.q, frame="needle_grasp")
    np.testing.assert_allclose(reached[:, :3, 3], in_arm[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(reached[:, :3, :3], in_arm[:, :3, :3], atol=1e-5)
    iterative = robot.ik_trajectory(in_arm, opening=cell.options.solve_opening,
                                    frame="needle_grasp")
    np.testing.assert_allclose(full.q[:, :5], iterative.unwrap()[:, :5], atol=1e-4)
    assert np.all(full.q[:, :5] >= robot.lower[:5]) and np.all(full.q[:, :5] <= robot.upper[:5])


def test_a_failure_names_the_arm_the_sample_and_why(cell, paper_stitch):
    far = paper_stitch.driver_grasp_poses.copy()
    far[:, 2, 3] -= 400.0
    check = check_arm(cell, "right", far, paper_stitch.driver_grasping)
    assert not check.ok and check.arm == "right" and check.sample == 0
    assert "right_ins" in check.reason


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="step_tolerance"):
        ReachOptions(step_tolerance=(0.1,))

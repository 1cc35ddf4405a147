"""Robot-aware wound planning: reachable at the work cell, refused far away, checked by FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raven_bridge.robot import joints
from raven_bridge.robot.kinematics import RavenArm
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.reachability import ReachOptions, RobotCell
from suture_planner.core.trajectory import in_parent_frame
from suture_planner.core.workcell import default_wound_pose
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import plan_wound


def _work_cell_wound(offset_mm=(0.0, 0.0, 0.0), count: int = 4) -> Wound:
    """A straight 20 mm wound through the work cell's wound pose, along its y axis."""
    pose = default_wound_pose()
    centre = pose[:3, 3] * 1000 + np.asarray(offset_mm)
    along, normal = pose[:3, 1], pose[:3, 2]
    return Wound(points_mm=[centre - 10 * along, centre + 10 * along], normal=normal,
                 tissue_angle=PAPER_TISSUE.tissue_angle, entry_exit_distance_mm=16.0,
                 wound_width_mm=5.5, count=count)


@pytest.fixture(scope="module")
def cell() -> RobotCell:
    return RobotCell()


@pytest.fixture(scope="module")
def work_cell_plan(cell):
    return plan_wound(_work_cell_wound(), constraints=PAPER_CONSTRAINTS, cell=cell)


def test_a_wound_at_the_work_cell_pose_is_reachable(work_cell_plan):
    assert work_cell_plan.success, work_cell_plan.message
    assert work_cell_plan.needle is not None
    assert len(work_cell_plan.stitches) == 4
    for stitch in work_cell_plan.stitches:
        assert stitch.feasible and stitch.reachable and stitch.reason == ""
        assert set(stitch.joints) == set(joints.ARMS)
        assert stitch.driver_arm in joints.ARMS
    assert work_cell_plan.cost == pytest.approx(sum(s.model.cost for s in
                                                    work_cell_plan.stitches))


def test_grasp_points_of_every_stitch_agree_with_an_independent_fk_pass(work_cell_plan):
    """Fresh arms (full limits, their own model) put each jaw's grasp point where the planned
    needle poses say the needle is, within 0.1 mm; every joint keeps the 5 deg / 5 mm margin."""
    arms = {name: RavenArm(name) for name in joints.ARMS}
    margin = np.array([math.radians(5)] * 2 + [0.005] + [math.radians(5)] * 4)
    for stitch in work_cell_plan.stitches:
        in_robot = in_parent_frame(stitch.trajectory, stitch.frame)
        receiver = next(a for a in joints.ARMS if a != stitch.driver_arm)
        for arm, arc, grasping in (
                (stitch.driver_arm, in_robot.driver_grasp_arc_mm, in_robot.driver_grasping),
                (receiver, in_robot.receiver_grasp_arc_mm, in_robot.receiver_grasping)):
            q = stitch.joints[arm]
            assert q.shape == (len(in_robot), 7)
            assert np.all(q >= joints.LOWER + margin - 1e-9)
            assert np.all(q <= joints.UPPER - margin + 1e-9)
            grasp_points_m = arms[arm].fk_base(q, "needle_grasp")[:, :3, 3]
            needle_points_mm = in_robot.needle_point_positions(arc)
            error_mm = np.linalg.norm(grasp_points_m * 1000 - needle_points_mm, axis=1)
            assert grasping.any()
            assert error_mm[grasping].max() < 0.1, (stitch.index, arm)


def test_a_wound_far_outside_the_workspace_is_unreachable_with_the_arm_and_joint_named(cell):
    far = plan_wound(_work_cell_wound(offset_mm=(0.0, 0.0, -400.0), count=2),
                     constraints=PAPER_CONSTRAINTS, cell=cell)
    assert not far.success
    assert far.needle is not None  # the best partial plan still names its needle
    assert len(far.stitches) == 2
    for stitch in far.stitches:
        assert stitch.feasible and not stitch.reachable
        assert "right arm" in stitch.reason and "left arm" in stitch.reason
        assert "sample" in stitch.reason
        assert "_ins" in stitch.reason or "position error" in stitch.reason
    assert "stitch 0" in far.message


def test_a_model_infeasible_stitch_is_named_with_the_model_reason(cell):
    wound = _work_cell_wound(count=2)
    narrow = Wound(points_mm=wound.points_mm, normal=wound.normal[0], count=2,
                   tissue_angle=PAPER_TISSUE.tissue_angle, entry_exit_distance_mm=[16.0, 70.0],
                   wound_width_mm=[5.5, 60.0])
    result = plan_wound(narrow, constraints=PAPER_CONSTRAINTS, cell=cell)
    assert not result.success
    last = next(s for s in result.stitches if s.index == 1)
    assert not last.feasible and last.reason.startswith("model:")


def test_the_robot_can_overrule_the_models_best_needle(cell, work_cell_plan):
    """With wider margins the model's best needle (Ethicon CTX here) no longer fits the robot,
    so another needle is chosen: the choice is robot-aware, not the model's alone."""
    assert work_cell_plan.needle.name == "Ethicon CTX"
    strict = RobotCell(ReachOptions(insertion_margin_mm=90.0, revolute_margin=math.radians(15)))
    result = plan_wound(_work_cell_wound(count=1), constraints=PAPER_CONSTRAINTS, cell=strict)
    assert result.success, result.message
    assert result.needle.name != "Ethicon CTX"
    assert result.cost > work_cell_plan.stitches[0].model.cost


def test_margins_that_leave_no_room_refuse_the_wound_naming_the_limit():
    no_room = RobotCell(ReachOptions(insertion_margin_mm=160.0))
    result = plan_wound(_work_cell_wound(count=1), constraints=PAPER_CONSTRAINTS, cell=no_room)
    assert not result.success
    reason = result.stitches[0].reason
    assert "_ins" in reason or "with the margin" in reason

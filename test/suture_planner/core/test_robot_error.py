"""Robot joint errors as a needle pose error: the linear map against the real kinematics."""

import numpy as np
import pytest

from raven_bridge.robot.joint_errors import JOINT_OFFSET_STD
from suture_planner import plan
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.robot_error import GRASP_FRAME, _arm, robot_sensitivity
from suture_planner.core.trajectory import Phase, generate_needle_trajectory
from suture_planner.core.workcell import default_wound_pose


def test_the_map_predicts_how_a_joint_offset_moves_the_needle_centre() -> None:
    result = plan(PAPER_TISSUE)
    sensitivity = robot_sensitivity(result, "right")
    assert "linearised" in sensitivity.note
    trajectory = generate_needle_trajectory(result)
    drive = np.flatnonzero(trajectory.phase == Phase.DRIVE)
    grasp = trajectory.driver_grasp_poses[drive[len(drive) // 2]].copy()
    grasp[:3, 3] *= 1e-3
    wound = default_wound_pose()
    arm = _arm("right")
    q = arm.ik(arm.to_arm_frame(wound @ grasp), frame=GRASP_FRAME).unwrap()
    offset = 2.0 * np.array(JOINT_OFFSET_STD) * np.array([1, -1, 1, 1, -1, 0, 0])
    # The needle is rigid on the grasp frame: move the grasp, see where the centre goes.
    moved = arm.fk_base(q + offset, GRASP_FRAME) @ np.linalg.inv(arm.fk_base(q, GRASP_FRAME))
    center = wound @ np.array([result.center_mm[0] * 1e-3, 0.0, result.center_mm[1] * 1e-3, 1])
    shift = np.linalg.inv(wound[:3, :3]) @ (moved @ center - center)[:3] * 1e3
    predicted = sensitivity.matrix @ offset
    assert predicted[:2] == pytest.approx(shift[[0, 2]], abs=0.02 * np.abs(shift).max())
    assert np.abs(shift).max() > 0.1  # the robot's errors matter at this scale (mm)

"""The closed loop: a measured stitch moves the next one so the spacing holds."""

from __future__ import annotations

import numpy as np
import pytest

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.reachability import RobotCell
from suture_planner.core.replan import (
    measure_stitch,
    planned_bite_mm,
    replace_remaining,
    replan_remaining,
)
from suture_planner.core.robot_error import GRASP_FRAME
from suture_planner.core.trajectory import in_parent_frame
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import plan_wound
from suture_planner.core.wound_prediction import stitch_robot_map

STRAIGHT = dict(points_mm=np.array([[39.124, 0.0, -124.929], [60.876, 0.0, -135.071]]),
                normal=[0.422618, 0.0, 0.906308], tissue_angle=PAPER_TISSUE.tissue_angle,
                entry_exit_distance_mm=16.0, wound_width_mm=5.5, spacing_mm=6.0,
                end_margin_mm=3.0)  # config/wound_straight.yaml in mm


@pytest.fixture(scope="module")
def cell() -> RobotCell:
    return RobotCell()


@pytest.fixture(scope="module")
def wound_plan(cell):
    wound = Wound(**STRAIGHT)
    result = plan_wound(wound, constraints=PAPER_CONSTRAINTS, cell=cell)
    assert result.success, result.message
    return wound, result


def executed_tip_path(stitch, cell: RobotCell, joint_offset: np.ndarray) -> np.ndarray:
    """The tip path (N, 3, mm, raven_base) the driver's forward kinematics gives when its
    joints carry ``joint_offset`` (noise off): the needle moves rigidly with the jaw."""
    arm = cell.arms[stitch.driver_arm]
    q = stitch.joints[stitch.driver_arm]
    moved = arm.fk_base(q + joint_offset, GRASP_FRAME) @ np.linalg.inv(
        arm.fk_base(q, GRASP_FRAME))
    tips = in_parent_frame(stitch.trajectory, stitch.frame).tip_positions() * 1e-3
    return (np.einsum("nij,nj->ni", moved[:, :3, :3], tips) + moved[:, :3, 3]) * 1e3


def offset_moving_along_the_line(stitch, millimetres: float) -> np.ndarray:
    """The smallest joint offset that moves this stitch's bite ``millimetres`` along the line."""
    along = stitch_robot_map(stitch).along_line
    along[5:] = 0.0  # keep the jaws still
    return millimetres * along / float(along @ along)


def along_line(wound: Wound, point: np.ndarray) -> float:
    direction = wound.points_mm[1] - wound.points_mm[0]
    return float((point - wound.points_mm[0]) @ direction / np.linalg.norm(direction))


def test_an_unperturbed_stitch_measures_where_it_was_planned(wound_plan, cell):
    _, result = wound_plan
    stitch = result.stitches[0]
    measured = measure_stitch(stitch, executed_tip_path(stitch, cell, np.zeros(7)))
    assert measured.bite_mm == pytest.approx(planned_bite_mm(stitch), abs=0.02)


def test_a_stitch_landing_1mm_off_moves_the_next_so_the_spacing_holds(wound_plan, cell):
    wound, result = wound_plan
    first = result.stitches[0]
    offset = offset_moving_along_the_line(first, 1.0)
    measured = measure_stitch(first, executed_tip_path(first, cell, offset))
    landed = along_line(wound, measured.bite_mm)
    off = landed - along_line(wound, planned_bite_mm(first))
    assert off == pytest.approx(1.0, abs=0.15)  # the linear map's aim, through the full FK
    replan = replan_remaining(wound, result, [measured], constraints=PAPER_CONSTRAINTS,
                              cell=cell)
    assert replan.ok, replan.reason
    assert "after stitch 0" in replan.reason and "bias" in replan.reason
    assert replan.bias_mm[1] == pytest.approx(off, abs=0.02)
    second = replan.plan.stitches[0]
    assert second.index == result.stitches[1].index
    # The same offset on the second stitch: it lands one spacing from where the first landed.
    achieved = measure_stitch(second, executed_tip_path(second, cell, offset))
    spacing = along_line(wound, achieved.bite_mm) - landed
    assert spacing == pytest.approx(STRAIGHT["spacing_mm"], abs=0.1)
    # Open loop: the second stitch as first planned, with the same offset, lands 1 mm off too.
    planned = result.stitches[1]
    open_loop = measure_stitch(planned, executed_tip_path(planned, cell, offset))
    assert along_line(wound, open_loop.bite_mm) - along_line(
        wound, planned_bite_mm(planned)) == pytest.approx(off, abs=0.1)
    # Aimed one spacing from the first's landing, less the bias: the offset would repeat.
    aimed = along_line(wound, planned_bite_mm(second)) - landed
    assert aimed == pytest.approx(STRAIGHT["spacing_mm"] - off, abs=0.02)
    updated = replace_remaining(result, replan)
    assert updated.stitches[0] is first and updated.stitches[1] is second
    assert len(updated.stitches) == len(result.stitches)


def test_replanning_after_every_stitch_keeps_the_spacing_under_a_constant_offset(wound_plan,
                                                                                    cell):
    wound, result = wound_plan
    offset = offset_moving_along_the_line(result.stitches[0], 1.0)
    plan, measured, landed = result, [], []
    for number in range(len(result.stitches)):
        stitch = plan.stitches[number]
        measured.append(measure_stitch(stitch, executed_tip_path(stitch, cell, offset)))
        landed.append(along_line(wound, measured[-1].bite_mm))
        if number + 1 < len(result.stitches):
            replan = replan_remaining(wound, plan, measured, constraints=PAPER_CONSTRAINTS,
                                      cell=cell)
            assert replan.ok, replan.reason
            plan = replace_remaining(plan, replan)
    assert np.diff(landed) == pytest.approx([STRAIGHT["spacing_mm"]] * 3, abs=0.1)


def test_replanning_refuses_measurements_that_are_not_the_plans_first_stitches(wound_plan,
                                                                                cell):
    wound, result = wound_plan
    stitch = result.stitches[1]
    measured = measure_stitch(stitch, executed_tip_path(stitch, cell, np.zeros(7)))
    with pytest.raises(InvalidInputError, match="measured"):
        replan_remaining(wound, result, [measured], cell=cell)
    with pytest.raises(InvalidInputError, match="measured"):
        replan_remaining(wound, result, [], cell=cell)
    with pytest.raises(InvalidInputError, match="tip_path"):
        measure_stitch(stitch, np.zeros((5, 2)))

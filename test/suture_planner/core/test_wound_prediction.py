"""Whole-wound prediction: per-stitch robot maps at each driver's joints, joint draws, spacing."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from raven_bridge.robot.joints import ARMS
from suture_planner.core.error_model import ErrorModel, TissueUncertainty
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.prediction import predict_stitch
from suture_planner.core.reachability import RobotCell
from suture_planner.core.replan import line_arc, measure_stitch
from suture_planner.core.robot_error import GRASP_FRAME, _arm
from suture_planner.core.workcell import default_wound_pose
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import plan_wound
from suture_planner.core.wound_prediction import (
    mid_drive_sample,
    model_stitch,
    predict_wound,
    stitch_robot_map,
)

STRAIGHT = dict(points_mm=np.array([[39.124, 0.0, -124.929], [60.876, 0.0, -135.071]]),
                normal=[0.422618, 0.0, 0.906308], tissue_angle=PAPER_TISSUE.tissue_angle,
                entry_exit_distance_mm=16.0, wound_width_mm=5.5, spacing_mm=6.0,
                end_margin_mm=3.0)  # config/wound_straight.yaml in mm


def _one_stitch_wound() -> Wound:
    pose = default_wound_pose()
    origin, along = pose[:3, 3] * 1e3, pose[:3, 1]
    return Wound(points_mm=np.array([origin - 2 * along, origin + 2 * along]),
                 normal=pose[:3, 2], tissue_angle=PAPER_TISSUE.tissue_angle,
                 entry_exit_distance_mm=16.0, wound_width_mm=5.5, count=1)


@pytest.fixture(scope="module")
def cell() -> RobotCell:
    return RobotCell()


@pytest.fixture(scope="module")
def by_arm(cell):
    """The work cell's stitch driven by the right arm, and by the left."""
    wound = _one_stitch_wound()
    plans = {arm: plan_wound(wound, constraints=PAPER_CONSTRAINTS, cell=cell, driver_arms=(arm,))
             for arm in ("right", "left")}
    for arm, result in plans.items():
        assert result.success and result.stitches[0].driver_arm == arm, result.message
    return plans


@pytest.fixture(scope="module")
def straight(cell):
    result = plan_wound(Wound(**STRAIGHT), constraints=PAPER_CONSTRAINTS, cell=cell)
    assert result.success, result.message
    return result


def _fk_monte_carlo(stitch, draws: int = 3000) -> np.ndarray:
    """Std of the centre's x, z, the needle's in-plane turn and the bite's along-line shift,
    from joint errors carried through the full forward kinematics (not the linear map)."""
    model = ErrorModel()
    arm = _arm(stitch.driver_arm)
    q = stitch.joints[stitch.driver_arm][mid_drive_sample(stitch.trajectory)]
    std = np.hypot(model.joint_offset_std, model.joint_noise_std)
    errors = np.random.default_rng(3).standard_normal((draws, 7)) * std
    moved = arm.fk_base(q + errors, GRASP_FRAME) @ np.linalg.inv(arm.fk_base(q, GRASP_FRAME))
    wound = stitch.frame.copy()
    wound[:3, 3] *= 1e-3
    bite = 0.5 * (stitch.model.entry_point_mm + stitch.model.exit_point_mm)

    def plane_point(x_mm: float, z_mm: float) -> np.ndarray:
        return wound @ np.array([x_mm * 1e-3, 0.0, z_mm * 1e-3, 1.0])

    center, bite_point = plane_point(*stitch.model.center_mm), plane_point(*bite)
    to_wound = wound[:3, :3].T
    center_shift = ((moved @ center)[:, :3] - center[:3]) @ to_wound.T * 1e3
    bite_shift = ((moved @ bite_point)[:, :3] - bite_point[:3]) @ to_wound.T * 1e3
    spin = np.einsum("ij,njk,kl->nil", to_wound, moved[:, :3, :3], to_wound.T)
    turn = -np.arctan2(spin[:, 0, 2], spin[:, 2, 2])  # a turn about +y_W is clockwise in-plane
    return np.array([np.std(center_shift[:, 0]), np.std(center_shift[:, 2]), np.std(turn),
                     np.std(bite_shift[:, 1])])


def test_left_and_right_drivers_give_different_robot_terms_both_true_to_the_fk(by_arm):
    model = ErrorModel()
    std = np.hypot(model.joint_offset_std, model.joint_noise_std)
    maps = {}
    for arm, result in by_arm.items():
        stitch = result.stitches[0]
        sensitivity = stitch_robot_map(stitch)
        assert sensitivity.arm == arm and arm in sensitivity.note
        linear = np.sqrt(np.vstack([sensitivity.matrix, sensitivity.along_line]) ** 2 @ std ** 2)
        assert linear == pytest.approx(_fk_monte_carlo(stitch), rel=0.06)
        maps[arm] = np.vstack([sensitivity.matrix, sensitivity.along_line])
    difference = np.abs(maps["right"] - maps["left"]).max()
    assert difference > 0.1 * np.abs(maps["right"]).max()


def test_a_stitch_predicts_as_a_single_stitch_does_with_its_own_map(straight):
    prediction = predict_wound(straight, samples=20_000)
    stitch = straight.stitches[1]
    single = predict_stitch(model_stitch(stitch, stitch_robot_map(stitch).matrix), ErrorModel(),
                            samples=20_000, seed=4)
    mine = prediction.stitches[1]
    assert np.array(list(mine.std.as_dict().values())) == pytest.approx(
        np.array(list(single.std.as_dict().values())), rel=0.04)
    se = np.sqrt(single.success_probability * (1 - single.success_probability) / 20_000)
    assert abs(mine.success_probability - single.success_probability) < 4 * np.sqrt(2) * se


def test_shared_errors_make_the_wound_more_probable_than_the_product(straight):
    shared = predict_wound(straight, samples=20_000)
    p, product = shared.success_probability, shared.independent_success_probability
    assert p > product + 0.05  # the stitches fail together: grasp_switching on shared tissue
    # Without shared sources (tissue and offsets zero) the stitches are independent.
    alone = replace(ErrorModel(), tissue_angle_std=0.0, entry_exit_distance_std=0.0,
                    wound_width_std=0.0, wound_position_std=0.0, wound_rotation_std=0.0,
                    joint_offset_std=(0.0,) * 7)
    independent = predict_wound(straight, alone, samples=20_000)
    se = np.sqrt(independent.independent_success_probability
                 * (1 - independent.independent_success_probability) / 20_000)
    assert independent.success_probability == pytest.approx(
        independent.independent_success_probability, abs=3 * se + 0.005)


def test_a_shared_offset_cancels_in_the_spacing_and_noise_does_not(straight):
    offsets_only = replace(ErrorModel.zero(), joint_offset_std=ErrorModel().joint_offset_std)
    noise_only = replace(ErrorModel.zero(), joint_noise_std=ErrorModel().joint_noise_std)
    shared = predict_wound(straight, offsets_only)
    assert all(s.driver_arm == straight.stitches[0].driver_arm for s in straight.stitches)
    along = min(s.along_line_std for s in shared.stitches)
    assert along > 0.1  # mm: an offset moves every stitch along the line ...
    assert max(shared.spacing_std) < 0.2 * along  # ... and its neighbour with it
    noisy = predict_wound(straight, noise_only)
    for k, spacing in enumerate(noisy.spacing_std):
        pair = np.hypot(noisy.stitches[k].along_line_std, noisy.stitches[k + 1].along_line_std)
        assert spacing == pytest.approx(pair, rel=0.05)


def _measured_spacing_std(plan, model: ErrorModel, trials: int) -> np.ndarray:
    """Spacing error std per pair of bites measured (measure_stitch) from tip paths through
    the forward kinematics of the planned joints plus each trial's offsets and white noise per
    sample, as the mock driver's measured joints carry them."""
    rng = np.random.default_rng(11)
    arcs = np.empty((trials, len(plan.stitches)))
    for trial in range(trials):
        offsets = {arm: rng.standard_normal(7) * model.joint_offset_std for arm in ARMS}
        for k, stitch in enumerate(plan.stitches):
            arm, path = stitch.driver_arm, stitch.trajectory
            q = stitch.joints[arm] + offsets[arm]
            q = q + rng.standard_normal(q.shape) * model.joint_noise_std
            grasp = _arm(arm).fk_base(q, GRASP_FRAME)
            grasp[:, :3, 3] *= 1e3
            needle = grasp @ np.linalg.inv(path.driver_grasp_poses) @ path.needle_poses
            tips = needle[:, :3, 3] + path.needle_radius_mm * needle[:, :3, 0]
            arcs[trial, k] = line_arc(Wound(**STRAIGHT), measure_stitch(stitch, tips).bite_mm)
    return np.std(np.diff(arcs, axis=1), axis=0, ddof=1)


def test_the_spacing_std_is_that_of_bites_measured_under_white_sensor_noise(straight):
    """The measured bite averages the noise of its two crossings: a third of the variance of a
    noise held over the stitch. 80 replayed trials: the std's standard error is about 8 %."""
    model = replace(ErrorModel.zero(), joint_offset_std=ErrorModel().joint_offset_std,
                    joint_noise_std=ErrorModel().joint_noise_std)
    predicted = np.array(predict_wound(straight, model).spacing_std)
    measured = _measured_spacing_std(straight, model, trials=80)
    assert measured / predicted == pytest.approx(np.ones(len(predicted)), abs=0.25)


def test_a_wound_estimates_uncertainty_replaces_the_tissue_terms(straight):
    base = predict_wound(straight)
    unsure = predict_wound(straight, tissue=TissueUncertainty(
        tissue_angle_std=np.radians(6.0), wound_width_std=0.2, line_rms_mm=0.3))
    assert unsure.error_model.tissue_angle_std == pytest.approx(np.radians(6.0))
    assert unsure.stitches[0].std.beta_in > 1.3 * base.stitches[0].std.beta_in
    with pytest.raises(InvalidInputError, match="line_rms_mm"):
        TissueUncertainty(tissue_angle_std=0.01, wound_width_std=0.1, line_rms_mm=-1.0)


def test_a_stitch_that_cannot_be_made_has_probability_zero(cell):
    near = _one_stitch_wound()
    far = replace(near, points_mm=near.points_mm - [0.0, 0.0, 400.0])
    result = plan_wound(far, constraints=PAPER_CONSTRAINTS, cell=cell, max_needles=1)
    assert not result.success
    prediction = predict_wound(result)
    assert prediction.success_probability == 0.0
    assert any(s.success_probability == 0.0 and s.std is None and s.note
               for s in prediction.stitches)

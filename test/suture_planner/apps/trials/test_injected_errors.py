"""Injected trial errors: seeded draws, the truth message, the frames they move."""

import math

import numpy as np
import pytest

from suture_planner.apps.trials.injected_errors import (
    draw_trial_errors,
    plane_motion_m,
    truth_msg,
)
from suture_planner.apps.trials.replay_calibration import replay_trial
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.workcell import default_wound_pose
from suture_planner.ros import conversions


def test_draws_are_seeded_per_trial_and_scale_with_the_model():
    wound = default_wound_pose()
    first = draw_trial_errors(ErrorModel(), PAPER_TISSUE, wound, seed=4, trial=2)
    again = draw_trial_errors(ErrorModel(), PAPER_TISSUE, wound, seed=4, trial=2)
    other = draw_trial_errors(ErrorModel(), PAPER_TISSUE, wound, seed=4, trial=3)
    assert np.array_equal(first.as_model_errors(), again.as_model_errors())
    np.testing.assert_array_equal(first.measured_wound_pose, again.measured_wound_pose)
    assert not np.array_equal(first.as_model_errors(), other.as_model_errors())
    none = draw_trial_errors(ErrorModel.zero(), PAPER_TISSUE, wound, seed=4, trial=2)
    assert none.measured_tissue == PAPER_TISSUE
    np.testing.assert_allclose(none.measured_wound_pose, wound, atol=1e-15)
    assert not np.any(none.as_model_errors())


def test_the_true_wound_frame_is_the_measured_one_moved_in_the_plane():
    motion = plane_motion_m(1.0, 2.0, 0.1)
    assert np.linalg.det(motion[:3, :3]) == pytest.approx(1.0)
    # x_W turns counter-clockwise in the suture plane (x_W, z_W); y_W stays.
    np.testing.assert_allclose(motion[:3, 0], [math.cos(0.1), 0.0, math.sin(0.1)])
    np.testing.assert_allclose(motion[:3, 1], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(motion[:3, 3], [0.001, 0.0, 0.002])
    errors = draw_trial_errors(ErrorModel(), PAPER_TISSUE, default_wound_pose(), 1, 0)
    truth = truth_msg(errors, 0, "raven_base")
    tissue, pose = conversions.tissue_from_msg(truth.tissue)
    assert tissue == PAPER_TISSUE
    np.testing.assert_allclose(pose, default_wound_pose(), atol=1e-12)
    assert truth.grasp_slide == pytest.approx(errors.grasp_slide_mm / 1000.0)


def test_a_replayed_trial_is_measured_with_the_plan_prediction():
    trial = replay_trial(0, seed=1, robust=False, model=ErrorModel())
    assert trial.measured is not None
    assert 0.3 <= trial.predicted.success_probability <= 0.7
    assert all(math.isfinite(trial.margins[name]) for name in
               ("entry_on_tissue", "exit_on_tissue", "grasp_switching", "bite_clearance"))

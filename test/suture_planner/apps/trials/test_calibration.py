"""The prediction's error mapping against what the trial analysis measures, draw by draw.

A trial with injected tissue and grasp errors is replayed without ROS: the plan on the measured
tissue, its trajectory in the measured wound frame, the needle seated off its grasp, carried by
the driver exactly along the plan, measured in the true wound frame on the true tissue. The
model's outcome for the same errors must give the same suture parameters and hand-off length.
"""

import math

import numpy as np
import pytest

from suture_planner import plan
from suture_planner.apps.trials.calibration import (
    compared_parameters,
    measured_margins,
    needle_path,
)
from suture_planner.apps.trials.injected_errors import draw_trial_errors, needle_seat
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.measurement import measure
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.prediction import Stitch, outcome
from suture_planner.core.trajectory import TrajectoryOptions, generate_needle_trajectory
from suture_planner.core.workcell import default_wound_pose
from suture_planner.ros.conversions import to_m_transform, to_mm_transform


def _replayed_trial(errors):
    result = plan(errors.measured_tissue, constraints=PAPER_CONSTRAINTS)
    trajectory = generate_needle_trajectory(result, TrajectoryOptions(angle_step=0.002))
    measured_pose = errors.measured_wound_pose
    needle = measured_pose @ to_m_transform(trajectory.needle_poses)
    driver = measured_pose @ to_m_transform(trajectory.driver_grasp_poses)
    held = int(np.flatnonzero(trajectory.driver_grasping)[0])
    grasp_to_needle = np.linalg.inv(driver[held]) @ needle[held]
    seat = needle_seat(grasp_to_needle, result.needle.radius_mm, errors.grasp_slide_mm,
                       errors.grasp_angle)
    carried = driver @ grasp_to_needle @ seat
    by_driver = trajectory.driver_grasping
    in_wound = to_mm_transform(np.linalg.inv(errors.true_wound_pose) @ carried[by_driver])
    path = needle_path(in_wound, result.needle.radius_mm, result.needle.arc_angle,
                       trajectory.phase[by_driver])
    measurement = measure(errors.true_tissue, path.tip, path.center)
    return result, measurement, measured_margins(errors.true_tissue, PAPER_CONSTRAINTS, path,
                                                 measurement)


@pytest.mark.parametrize("trial", range(4))
def test_the_model_predicts_what_the_analysis_measures(trial):
    errors = draw_trial_errors(ErrorModel().scaled(1.5), PAPER_TISSUE, default_wound_pose(),
                               seed=3, trial=trial)
    result, measurement, margins = _replayed_trial(errors)
    stitch = Stitch(errors.measured_tissue, PAPER_CONSTRAINTS, result.center_mm[0],
                    result.center_mm[1], result.needle.diameter_mm, result.needle.shape,
                    np.zeros((3, 7)))
    predicted = outcome(stitch, errors.as_model_errors())
    measured = compared_parameters(measurement)  # s_n signed, as the prediction's
    for i, name in enumerate(("beta_in", "e_in", "d_h", "s_n", "beta_out", "e_out")):
        # rad, mm; a tip that leads the plan goes in during the approach, and the few straight
        # samples in the tissue then pull the measured circle (angles to ~0.03 rad; it goes
        # in along the measured z_W, not the true one: lengths to ~0.1 mm).
        tolerance = 0.03 if name.startswith("beta") else 0.1
        assert getattr(measured, name) == pytest.approx(predicted.parameters[i],
                                                        abs=tolerance), name
    assert margins["grasp_switching"] == pytest.approx(
        float(predicted.margins["grasp_switching"]), abs=0.05)
    # (bite_clearance is approximate in the model, which keeps the tail on the tip's circle
    # and ignores the approach; it has margins of several mm here.)
    assert margins["bite_clearance"] > 0.0 and predicted.margins["bite_clearance"] > 0.0
    assert math.isfinite(margins["entry_on_tissue"])

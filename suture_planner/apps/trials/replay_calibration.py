"""Calibration trials without ROS: the trials' errors replayed through the Raven II kinematics.

Each trial draws what ``suture_trials --inject-errors`` draws (tissue measurement and grasp,
:mod:`.injected_errors`) and what the mock driver injects (the same constant offset per joint
as the mock driver of that trial, and sensor noise per sample of the same std,
:mod:`raven_bridge.robot.joint_errors`), plans on the measured tissue,
solves the driving arm's IK along the plan, and measures the needle carried by the forward
kinematics of the erroneous joints, in the true wound frame, as ``suture_analyze`` does. It
leaves out the driver's tracking dynamics and latency; it is fast where the mock trials are
slow (a second per trial instead of half a minute) and runs on a loaded machine.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from raven_bridge.robot.joint_errors import trial_joint_offsets
from raven_bridge.robot.kinematics import RavenArm
from suture_planner.apps.trials.calibration import (
    PredictedTrial,
    compared_parameters,
    measured_margins,
    needle_path,
    planned_parameters,
)
from suture_planner.apps.trials.injected_errors import draw_trial_errors, needle_seat
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.measurement import MeasurementError, measure
from suture_planner.core.model import SutureParameters
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.trajectory import generate_needle_trajectory
from suture_planner.core.workcell import default_wound_pose
from suture_planner.ros.conversions import to_m_transform, to_mm_transform

GRASP_FRAME = "needle_grasp"


@dataclass(frozen=True)
class ReplayedTrial:
    """One replayed trial: the plan's prediction and cost, what was measured (``s_n`` signed on
    both sides, :func:`~.calibration.compared_parameters`)."""

    predicted: PredictedTrial
    cost: float
    measured: SutureParameters | None
    margins: dict[str, float]


@cache
def _arm(arm: str) -> RavenArm:
    return RavenArm(arm)


def replay_trial(trial: int, seed: int, robust: bool, model: ErrorModel,
                 arm: str = "right") -> ReplayedTrial:
    """Plan, move and measure one trial (see the module docstring)."""
    wound = default_wound_pose()
    errors = draw_trial_errors(model, PAPER_TISSUE, wound, seed, trial)
    result = plan(errors.measured_tissue, constraints=PAPER_CONSTRAINTS, robust=robust,
                  error_model=model)
    trajectory = generate_needle_trajectory(result)
    held = trajectory.driver_grasping
    grasp = errors.measured_wound_pose @ to_m_transform(trajectory.driver_grasp_poses[held])
    needle_planned = errors.measured_wound_pose @ to_m_transform(trajectory.needle_poses[held])
    robot = _arm(arm)
    q = robot.ik_trajectory(robot.to_arm_frame(grasp), frame=GRASP_FRAME).q
    offset = trial_joint_offsets(seed, trial, model.joint_offset_std)[arm]  # the mock's own
    rng = np.random.default_rng([seed, trial, 16])
    noise = rng.standard_normal(q.shape) * np.asarray(model.joint_noise_std)
    measured_grasp = robot.fk_base(q + offset + noise, GRASP_FRAME)
    grasp_to_needle = np.linalg.inv(grasp[0]) @ needle_planned[0]
    seat = needle_seat(grasp_to_needle, result.needle.radius_mm, errors.grasp_slide_mm,
                       errors.grasp_angle)
    needle = measured_grasp @ grasp_to_needle @ seat
    in_wound = to_mm_transform(np.linalg.inv(errors.true_wound_pose) @ needle)
    path = needle_path(in_wound, result.needle.radius_mm, result.needle.arc_angle,
                       trajectory.phase[held])
    try:
        measurement, failure = measure(errors.true_tissue, path.tip, path.center), ""
    except MeasurementError as error:
        measurement, failure = None, str(error)
    p = result.prediction
    predicted = PredictedTrial(planned_parameters(result.parameters, result.center_mm[0]),
                               p.std, p.success_probability, dict(p.constraint_probability))
    return ReplayedTrial(predicted, float(result.cost),
                         None if measurement is None else compared_parameters(measurement),
                         measured_margins(errors.true_tissue, PAPER_CONSTRAINTS, path,
                                          measurement, failure))

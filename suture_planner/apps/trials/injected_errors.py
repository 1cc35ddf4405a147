"""The trials' share of the error model: a perturbed tissue measurement and a needle off its seat.

``suture_trials --inject-errors`` draws, per trial and seeded, what the planner's error model
(:mod:`suture_planner.core.error_model`) assumes besides the joints (which the mock driver
injects as before): the plan is computed on a measurement of the true tissue with drawn errors
of the tissue angle, entry-exit distance, wound width and wound pose, and the needle sits in the
driver's jaw with a drawn slide along it and a turn about the grasp point. The truth goes into
the bag as ``/trial/truth`` (suture_msgs/TrialTruth), which the analysis carries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from suture_msgs.msg import TrialTruth

from suture_planner.core.error_model import ErrorModel
from suture_planner.core.model import TissueGeometry
from suture_planner.ros import contract, conversions

TRUTH_TOPIC = contract.TRIAL_TRUTH_TOPIC


@dataclass(frozen=True)
class TrialErrors:
    """One trial's draws: the tissue as measured and as it is (mm, rad; poses 4x4 in m), and
    the needle's seat in the jaw (slide in mm, angle in rad)."""

    measured_tissue: TissueGeometry
    measured_wound_pose: np.ndarray
    true_tissue: TissueGeometry
    true_wound_pose: np.ndarray
    grasp_slide_mm: float
    grasp_angle: float
    wound_shift_mm: tuple[float, float] = (0.0, 0.0)  # true wound origin, measured frame
    wound_turn: float = 0.0  # true wound frame's turn in the suture plane, rad

    def as_model_errors(self) -> np.ndarray:
        """The draws as the prediction's error vector (:data:`prediction.SOURCES`, joints 0)."""
        true, measured = self.true_tissue, self.measured_tissue
        return np.array([true.tissue_angle - measured.tissue_angle,
                         true.entry_exit_distance - measured.entry_exit_distance,
                         true.wound_width - measured.wound_width, *self.wound_shift_mm,
                         self.wound_turn, self.grasp_slide_mm, self.grasp_angle] + [0.0] * 7)


def plane_motion_m(dx_mm: float, dy_mm: float, angle: float) -> np.ndarray:
    """A motion in the suture plane as a wound-frame transform (m): a shift by (dx, dy) of the
    plane (x_W, z_W) and a counter-clockwise turn in it (a turn by -angle about y_W)."""
    c, s = math.cos(angle), math.sin(angle)
    motion = np.eye(4)
    motion[:3, :3] = [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
    motion[:3, 3] = conversions.metres(np.array([dx_mm, 0.0, dy_mm]))
    return motion


def draw_trial_errors(model: ErrorModel, tissue: TissueGeometry, wound_pose_m: np.ndarray,
                      seed: int, trial: int) -> TrialErrors:
    """The seeded draws of one trial; the true tissue is ``tissue`` at ``wound_pose_m``."""
    rng = np.random.default_rng([seed, trial, 15])
    d = rng.standard_normal(8)
    measured = TissueGeometry(
        tissue_angle=min(tissue.tissue_angle - model.tissue_angle_std * d[0], math.pi),
        entry_exit_distance=tissue.entry_exit_distance - model.entry_exit_distance_std * d[1],
        wound_width=tissue.wound_width - model.wound_width_std * d[2],
        desired_depth=tissue.desired_depth)
    # The true wound frame seen from the measured one: shifted by (d3, d4), turned by d5.
    shift = (float(model.wound_position_std * d[3]), float(model.wound_position_std * d[4]))
    turn = float(model.wound_rotation_std * d[5])
    measured_pose = wound_pose_m @ np.linalg.inv(plane_motion_m(*shift, turn))
    return TrialErrors(measured, measured_pose, tissue, np.asarray(wound_pose_m, float),
                       float(model.grasp_position_std * d[6]), float(model.grasp_angle_std * d[7]),
                       shift, turn)


def truth_msg(errors: TrialErrors, trial: int, frame_id: str) -> TrialTruth:
    """The ``/trial/truth`` message of one trial."""
    return TrialTruth(
        trial_index=trial,
        tissue=conversions.tissue_to_msg(errors.true_tissue, errors.true_wound_pose, frame_id),
        grasp_slide=float(conversions.metres(errors.grasp_slide_mm)),
        grasp_angle=float(errors.grasp_angle))


def needle_seat(grasp_to_needle_m: np.ndarray, radius_mm: float, slide_mm: float,
                angle: float) -> np.ndarray:
    """Needle frame (4x4, m) of a needle that slid ``slide_mm`` further out of the jaw and then
    turned by ``angle`` about the grasp point, relative to the planned needle frame."""
    turn = slide_mm / radius_mm  # sliding along the needle turns it about its centre
    slide = np.eye(4)
    slide[:2, :2] = [[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]]
    grasp_in_needle = np.linalg.inv(grasp_to_needle_m)[:3, 3]
    pivot = np.eye(4)
    pivot[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    to_grasp, back = np.eye(4), np.eye(4)
    to_grasp[:3, 3], back[:3, 3] = -grasp_in_needle, grasp_in_needle
    return back @ pivot @ to_grasp @ slide

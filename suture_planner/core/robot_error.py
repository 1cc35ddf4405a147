"""Robot joint errors as an equivalent error of the needle's pose in the suture plane (no ROS).

The driving instrument carries the needle while it is in the tissue, so its joint errors move
the whole needle motion rigidly. This module linearises the Raven II forward kinematics at the
plan's driver grasp pose half-way through the drive (inverse kinematics at the default work
cell's wound pose) and returns, per joint, how far a unit joint error moves the needle's centre
in the suture plane and turns the needle in it. The prediction then treats the robot as an
equivalent centre and angle error with that linear map (docs/uncertainty.md says why one
linearisation point suffices: the constant offsets are small, the drive turns the wrist little).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from raven_bridge.robot.kinematics import RavenArm
from suture_planner.core.trajectory import Phase, generate_needle_trajectory
from suture_planner.core.workcell import default_wound_pose

_M_PER_MM = 1e-3  # the robot's kinematics work in metres, the planner in mm
_STEP = 1e-6  # finite-difference step of a joint (rad, m)
GRASP_FRAME = "needle_grasp"


@dataclass(frozen=True)
class RobotSensitivity:
    """``matrix`` (3, 7): change of the needle centre's suture-plane x and y (mm) and of the
    needle's in-plane angle (rad, counter-clockwise) per unit error of each joint (rad, m).

    ``along_line`` (7,): shift of the stitch's bite (the mid-point of entry and exit) along the
    wound line, y_W (mm per unit joint error); what moves a stitch's spacing to its neighbours.
    Zero when the map was made without a bite point (:func:`robot_sensitivity`).
    ``note`` says where it was linearised, or why the robot part is left out (all zeros).
    """

    matrix: np.ndarray
    arm: str
    note: str
    along_line: np.ndarray = field(default_factory=lambda: np.zeros(7))


@lru_cache(maxsize=4)
def _arm(arm: str) -> RavenArm:
    return RavenArm(arm)


def robot_sensitivity(plan, arm: str = "right",
                      wound_pose_m: np.ndarray | None = None) -> RobotSensitivity:
    """Linear map from joint errors of ``arm`` (driving) to the needle's in-plane pose error.

    ``plan`` is a feasible plan (e.g. :class:`~suture_planner.core.optimizer.PlanResult`).
    When the drive's mid pose is out of the arm's reach the map is zero and the note says so.
    """
    wound = default_wound_pose() if wound_pose_m is None else np.asarray(wound_pose_m, float)
    key = (round(float(plan.center_mm[0]), 3), round(float(plan.center_mm[1]), 3),
           round(float(plan.needle.radius_mm), 3), round(float(plan.needle.arc_angle), 4),
           round(float(plan.constraints.min_grasp_length), 3), arm, wound.tobytes())
    if key not in _CACHE:
        if len(_CACHE) >= 64:
            _CACHE.clear()
        _CACHE[key] = _linearise(plan, arm, wound)
    return _CACHE[key]


_CACHE: dict[tuple, RobotSensitivity] = {}  # per plan geometry: IK and FK take ~ms


def _linearise(plan, arm: str, wound: np.ndarray) -> RobotSensitivity:
    trajectory = generate_needle_trajectory(plan)
    drive = np.flatnonzero(trajectory.phase == Phase.DRIVE)
    k = int(drive[len(drive) // 2]) if drive.size else len(trajectory) // 2
    grasp_w = trajectory.driver_grasp_poses[k].copy()
    grasp_w[:3, 3] *= _M_PER_MM
    robot = _arm(arm)
    solved = robot.ik(robot.to_arm_frame(wound @ grasp_w), frame=GRASP_FRAME)
    if not solved.success:
        return RobotSensitivity(np.zeros((3, 7)), arm,
                                f"robot errors left out: no IK for the mid-drive pose "
                                f"({solved.reason})")
    matrix, _ = _joint_map(robot, solved.q, wound, plan.center_mm, None)
    return RobotSensitivity(matrix, arm, f"linearised at the {arm} arm's mid-drive grasp pose")


def _joint_map(robot: RavenArm, q: np.ndarray, wound_m: np.ndarray, center_mm,
               bite_mm) -> tuple[np.ndarray, np.ndarray]:
    """The (3, 7) in-plane map at joints ``q`` and the (7,) along-line shift of ``bite_mm``
    (suture-plane x, y; None: zeros). A joint error moves the jaw, hence the needle, rigidly."""
    pose = robot.fk_base(q, GRASP_FRAME)
    center_base = wound_m @ np.array([center_mm[0] * _M_PER_MM, 0.0, center_mm[1] * _M_PER_MM,
                                      1.0])
    bite_base = None if bite_mm is None else wound_m @ np.array(
        [bite_mm[0] * _M_PER_MM, 0.0, bite_mm[1] * _M_PER_MM, 1.0])
    rotation_w = wound_m[:3, :3]
    matrix, along = np.zeros((3, 7)), np.zeros(7)
    for j in range(7):
        moved = robot.fk_base(q + _STEP * np.eye(7)[j], GRASP_FRAME) @ np.linalg.inv(pose)
        shift_base = (moved @ center_base - center_base)[:3] / _STEP
        spin = moved[:3, :3]
        omega_base = 0.5 * np.array([spin[2, 1] - spin[1, 2], spin[0, 2] - spin[2, 0],
                                     spin[1, 0] - spin[0, 1]]) / _STEP
        shift_w = rotation_w.T @ shift_base / _M_PER_MM
        # A turn about +y_W is clockwise in the suture plane (x_W, z_W).
        matrix[:, j] = (shift_w[0], shift_w[2], -(rotation_w.T @ omega_base)[1])
        if bite_base is not None:
            along[j] = (rotation_w.T @ (moved @ bite_base - bite_base)[:3])[1] / _STEP / _M_PER_MM
    return matrix, along


def stitch_sensitivity(arm: str, q_drive: np.ndarray, frame_mm: np.ndarray, center_mm,
                       bite_mm, robot: RavenArm | None = None) -> RobotSensitivity:
    """The robot map of one wound stitch, linearised at its own driver's joints.

    ``q_drive`` (7,): the driving ``arm``'s joints half-way through the drive (from the wound
    planner's IK); ``frame_mm`` (4, 4): the stitch's wound frame as executed in raven_base
    (translation mm); ``center_mm``, ``bite_mm``: the needle centre and the bite (mid-point of
    entry and exit) in the suture plane (mm). ``robot``: the arm's model (default: the URDF's).
    """
    wound_m = np.array(frame_mm, dtype=float)
    wound_m[:3, 3] *= _M_PER_MM
    matrix, along = _joint_map(robot or _arm(arm), np.asarray(q_drive, float), wound_m,
                               center_mm, bite_mm)
    return RobotSensitivity(matrix, arm, f"linearised at this stitch's {arm} arm mid-drive "
                                         f"joints", along)

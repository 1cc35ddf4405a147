"""Joint trajectories of both Raven II arms for a two-instrument needle motion (no ROS).

Each instrument tracks its grasp-frame targets (the driver's and the receiver's, from the
needle trajectory) with warm-started IK; the jaws close on the needle while that instrument
grasps and open otherwise. Both arms share one time line: each segment lasts the longer of its
nominal duration and the time the joint velocity/acceleration limits of either arm require.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from raven_bridge.robot import joints
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.timing import PLANNING_FRACTION, time_parameterize


@dataclass(frozen=True)
class InstrumentTargets:
    """Grasp-frame poses (N, 4, 4) of one instrument in raven_base (m) and its grasp flags."""

    poses: np.ndarray
    grasping: np.ndarray


@dataclass(frozen=True)
class BimanualOptions:
    """Jaw openings (rad) and the needle-in-jaw grasp offset.

    ``grasp_offset`` is the pose of the trajectory's grasp frame in the jaw's needle_grasp
    frame (URDF ``<arm>_needle_grasp``); identity when the needle sits on that point with the
    trajectory's axes.
    """

    grasp_opening: float = np.radians(10.0)
    release_opening: float = np.radians(40.0)
    grasp_offset: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass(frozen=True)
class BimanualResult:
    """Joint paths (N, 7) per arm on a common time line, or the first unsolved pose."""

    success: bool
    times: np.ndarray
    q: dict[str, np.ndarray]
    failed_index: int = -1
    failed_arm: str = ""
    reason: str = ""

    @property
    def ok(self) -> bool:
        """The project's result convention (docs/architecture.md): both arms were solved."""
        return self.success


def _jaw_opening(grasping: np.ndarray, options: BimanualOptions) -> np.ndarray:
    return np.where(grasping, options.grasp_opening, options.release_opening)


def _with_openings(q: np.ndarray, openings: np.ndarray) -> np.ndarray:
    """Replace the jaws of ``q`` (N, 7) so each sample keeps its yaw at its own opening."""
    yaw = joints.grasp_yaw(q[:, 5], q[:, 6])
    jaw1, jaw2 = joints.jaws(yaw, openings)
    return np.column_stack((q[:, :5], jaw1, jaw2))


def common_times(nominal: np.ndarray, paths: list[np.ndarray], vel_limits: np.ndarray,
                 acc_limits: np.ndarray) -> np.ndarray:
    """Per segment the longer of the nominal duration and the limits' minimum duration."""
    stacked = np.hstack(paths)
    fastest = time_parameterize(stacked, PLANNING_FRACTION * np.tile(vel_limits, len(paths)),
                                PLANNING_FRACTION * np.tile(acc_limits, len(paths)))
    durations = np.maximum(np.diff(nominal), np.diff(fastest))
    return np.concatenate(([0.0], np.cumsum(durations)))


def solve_bimanual(
    arms: Mapping[str, RavenArm],
    targets: Mapping[str, InstrumentTargets],
    nominal_times: np.ndarray,
    options: BimanualOptions | None = None,
) -> BimanualResult:
    """IK of every instrument's targets; the first unreachable pose ends the solve."""
    options = options or BimanualOptions()
    needle_grasp_targets = np.linalg.inv(options.grasp_offset)
    solve_opening = max(options.grasp_opening, options.release_opening)
    paths: dict[str, np.ndarray] = {}
    for arm_name, target in targets.items():
        arm = arms[arm_name]
        in_arm_frame = arm.to_arm_frame(np.asarray(target.poses) @ needle_grasp_targets)
        result = arm.ik_trajectory(in_arm_frame, opening=solve_opening, frame="needle_grasp")
        if not result.ok:
            index = result.first_failure
            return BimanualResult(
                success=False, times=np.asarray(nominal_times), q={},
                failed_index=index, failed_arm=arm_name,
                reason=f"{result.failure_reason.value} (position error "
                       f"{result.position_error[index] * 1e3:.3g} mm, orientation error "
                       f"{result.orientation_error[index]:.3g} rad)",
            )
        paths[arm_name] = _with_openings(result.q, _jaw_opening(target.grasping, options))
    first = next(iter(arms.values()))
    times = common_times(np.asarray(nominal_times, dtype=float), list(paths.values()),
                         first.velocity_limit, first.acceleration_limit)
    return BimanualResult(success=True, times=times, q=paths)


@dataclass(frozen=True)
class StepViolation:
    """The first solved step between consecutive samples larger than the step limit."""

    index: int
    """The sample reached by the step (the step is from ``index - 1``)."""
    joint: int
    """Arm joint index; for the jaws the step is that of the grasp yaw."""
    step: float


def first_step_over(q: np.ndarray, limit: np.ndarray) -> StepViolation | None:
    """The first step of a joint path (N, 7) over ``limit`` (7,), or None.

    The jaws are judged by the grasp yaw, which the IK solves: their opening steps at a grasp
    or a release, on purpose.
    """
    q = np.asarray(q, dtype=float)
    yaw = joints.grasp_yaw(q[:, 5], q[:, 6])
    judged = np.column_stack((q[:, :5], yaw, yaw))
    steps = np.abs(np.diff(judged, axis=0))
    over = steps > np.asarray(limit, dtype=float)
    if not np.any(over):
        return None
    segment, joint = np.argwhere(over)[0]
    return StepViolation(index=int(segment) + 1, joint=int(joint),
                         step=float(steps[segment, joint]))


"""Can a Raven II arm follow an instrument's grasp poses? In-process IK with margins (no ROS).

The robot model (``raven_bridge.robot``) works in metres; the grasp poses come in the planner's
millimetres and are converted once, here (:data:`M_PER_MM`). Each arm's joint limits are
tightened by a margin (default 5 degrees on the revolute joints, 5 mm on the insertion), and
the jaws are solved at an opening that keeps the same margin, so a pose found here is solved
with room to spare by ``raven_ik_node``, which uses the full limits.

Only the samples where the grasp pose changes are solved (an instrument holding still at its
hand-off pose costs one IK solve). A *screen* solves every ``stride``-th of those first: a
failing stitch is usually refused before the full solve. The first pose is solved iteratively,
the rest along its closed-form branch in one vectorised step, each pose verified by the forward
kinematics; where that does not hold (the branch leaves the limits, a joint jumps) the poses are
solved one by one, warm-started. See docs/wound.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from raven_bridge.robot import joints
from raven_bridge.robot.ik import IKOptions, IKStatus, TrajectoryIKResult
from raven_bridge.robot.kinematics import RavenArm

M_PER_MM = 1e-3
#: The mock driver's default path tolerance per joint (config/mock_raven.yaml): a step between
#: two samples larger than this is refused by the driver as a jump.
DRIVER_PATH_TOLERANCE = (0.1, 0.1, 0.01, 0.2, 0.2, 0.2, 0.2)
#: Instrument rolls about the needle tangent at the grasp tried, in order (rad).
#: The planner's IK tolerances: 1 micrometre and 10 microradians, far inside the 0.1 mm the
#: plan is checked to; raven_ik_node solves the plan again to its own (tighter) tolerances.
#: A warm-started pose converges in a few iterations and a miss is retried from the closed
#: form, so 30 iterations (not 100) only make an unreachable pose cheaper to refuse.
PLANNING_IK = IKOptions(position_tolerance=1e-6, orientation_tolerance=1e-5, max_iterations=30)
#: Poses solved per warm-started IK call before checking for a failure.
CHUNK = 24
DEFAULT_ROLLS = tuple(math.radians(a) for a in (0, 30, -30, 60, -60))


@dataclass(frozen=True)
class ReachOptions:
    """Joint margins (rad, mm), the driver's step tolerance, jaw openings (rad) and the search.

    ``rolls`` are the instrument rolls about the needle at the grasp to try; ``screen_stride``
    the subsampling of the screening solve (1 = no screen).
    """

    revolute_margin: float = math.radians(5.0)
    insertion_margin_mm: float = 5.0
    step_tolerance: tuple[float, ...] = DRIVER_PATH_TOLERANCE
    grasp_opening: float = math.radians(10.0)
    release_opening: float = math.radians(40.0)
    rolls: tuple[float, ...] = DEFAULT_ROLLS
    screen_stride: int = 8

    def __post_init__(self) -> None:
        if not (0 <= self.revolute_margin < math.radians(20)):
            raise ValueError(f"revolute_margin must be in [0, 20 deg), got {self.revolute_margin}")
        if not (0 <= self.insertion_margin_mm < 165):  # half the insertion's 330 mm range
            raise ValueError(f"insertion_margin_mm must be in [0, 165), got "
                             f"{self.insertion_margin_mm}")
        if len(self.step_tolerance) != 7 or min(self.step_tolerance) <= 0:
            raise ValueError("step_tolerance needs 7 values > 0")
        if not self.rolls or self.screen_stride < 1:
            raise ValueError("rolls must not be empty and screen_stride must be >= 1")

    @property
    def margins(self) -> np.ndarray:
        """Margin per chain joint (shoulder, elbow, insertion [m], roll, wrist)."""
        rev = self.revolute_margin
        return np.array([rev, rev, self.insertion_margin_mm * M_PER_MM, rev, rev])

    @property
    def solve_opening(self) -> float:
        """Jaw opening the IK solves at: its yaw limit keeps both jaws a margin inside ±105°."""
        return max(self.grasp_opening, self.release_opening) + 2 * self.revolute_margin


@dataclass
class RobotCell:
    """The two Raven II arms, limits tightened by the margins, and the needle-in-jaw offset.

    ``grasp_offset`` is the trajectory's grasp frame in the jaw's needle_grasp frame (m), as
    raven_ik_node's parameter. One RobotCell per thread (the arms hold solver scratch space).
    """

    options: ReachOptions = field(default_factory=ReachOptions)
    base_transforms: Mapping[str, np.ndarray] | None = None
    grasp_offset: np.ndarray = field(default_factory=lambda: np.eye(4))
    arms: dict[str, RavenArm] = field(init=False)

    def __post_init__(self) -> None:
        self.arms = {}
        for name in joints.ARMS:
            base = None if self.base_transforms is None else self.base_transforms.get(name)
            arm = RavenArm(name, base_transform=base, options=PLANNING_IK)
            lower, upper = np.array(arm.lower), np.array(arm.upper)
            lower[:5] += self.options.margins
            upper[:5] -= self.options.margins
            arm.lower, arm.upper = lower, upper
            self.arms[name] = arm
        self._jaw_from_grasp = np.linalg.inv(self.grasp_offset)


@dataclass(frozen=True)
class ArmCheck:
    """One arm following one instrument's poses: joints (N, 7) on success, else where and why.

    ``sample`` is the first sample (index into the trajectory) that failed, -1 on success.
    """

    ok: bool
    arm: str
    roll: float
    q: np.ndarray | None = None
    sample: int = -1
    reason: str = ""


def rolled(poses_mm: np.ndarray, roll: float) -> np.ndarray:
    """Grasp poses turned by ``roll`` about their z axis (the needle tangent at the grasp)."""
    if roll == 0.0:
        return poses_mm
    turn = np.eye(4)
    turn[:2, :2] = [[math.cos(roll), -math.sin(roll)], [math.sin(roll), math.cos(roll)]]
    return poses_mm @ turn


def changing_samples(poses: np.ndarray) -> np.ndarray:
    """Indices of the samples whose pose differs from the one before (the first included)."""
    moved = np.any(np.abs(np.diff(poses, axis=0)) > 1e-12, axis=(1, 2))
    return np.concatenate(([0], np.flatnonzero(moved) + 1))


def check_arm(cell: RobotCell, arm_name: str, poses_mm: np.ndarray, grasping: np.ndarray,
              roll: float = 0.0, stride: int = 1,
              first_solves: dict[tuple[str, bytes], TrajectoryIKResult] | None = None
              ) -> ArmCheck:
    """IK of ``arm_name`` along the grasp poses (N, 4, 4, mm, in raven_base) turned by ``roll``.

    With ``stride`` > 1 only every stride-th changing sample is solved (a screen: no joints
    returned). Joint steps are checked against the driver's tolerance on a full solve.
    ``first_solves``: the first poses' iterative solves, kept by the caller over the checks of
    one search (a screen and the full check of the same poses share their first pose).
    """
    arm = cell.arms[arm_name]
    targets = rolled(np.asarray(poses_mm, dtype=float), roll)
    solved = changing_samples(targets)
    if stride > 1:
        solved = np.unique(np.append(solved[::stride], solved[-1]))
    in_metres = targets[solved].copy()
    in_metres[:, :3, 3] *= M_PER_MM
    targets_in_arm = arm.to_arm_frame(in_metres @ cell._jaw_from_grasp)
    tolerance = np.asarray(cell.options.step_tolerance)[:6]  # the IK's joints: the chain
    opening = cell.options.solve_opening
    key = (arm_name, np.append(targets_in_arm[0].ravel(), opening).tobytes())
    solves = {} if first_solves is None else first_solves
    if key not in solves:
        solves[key] = arm.ik_trajectory(targets_in_arm[:1], opening=opening,
                                        frame="needle_grasp")
    q, failure = _solve_until_failure(arm, targets_in_arm, solves[key], opening,
                                      tolerance if stride == 1 else None)
    if failure is not None:
        index, reason = failure
        return ArmCheck(False, arm_name, roll, sample=int(solved[index]), reason=reason)
    if stride > 1:
        return ArmCheck(True, arm_name, roll)
    q = q[np.searchsorted(solved, np.arange(len(targets)), side="right") - 1]
    chain = _chain(q)
    jump = _first_jump(chain, tolerance)
    if jump is not None:
        sample, joint = jump
        name = arm.joint_names[joint] if joint < 5 else f"{arm.arm}_grasp_yaw"
        size = abs(chain[sample + 1, joint] - chain[sample, joint])
        return ArmCheck(False, arm_name, roll, sample=int(sample) + 1,
                        reason=f"{name} jumps {size:.3g} from sample {sample}, more than the "
                               f"driver's tolerance {tolerance[joint]:g}")
    opening = np.where(grasping, cell.options.grasp_opening, cell.options.release_opening)
    q[:, 5], q[:, 6] = joints.jaws(chain[:, 5], opening)
    return ArmCheck(True, arm_name, roll, q=q)


def _chain(q: np.ndarray) -> np.ndarray:
    """The IK's joints (N, 6) of software joints (N, 7): the first five and the grasp yaw
    (the jaws' opening changes are commanded, not solved)."""
    return np.column_stack((q[:, :5], joints.grasp_yaw(q[:, 5], q[:, 6])))


def _first_jump(chain: np.ndarray, tolerance: np.ndarray) -> tuple[int, int] | None:
    """(sample, joint) of the first step of ``chain`` larger than ``tolerance``, or None."""
    steps = np.abs(np.diff(chain, axis=0)) > tolerance
    if not steps.any():
        return None
    sample, joint = np.argwhere(steps)[0]
    return int(sample), int(joint)


def _solve_until_failure(arm: RavenArm, targets: np.ndarray, first: TrajectoryIKResult,
                         opening: float, tolerance: np.ndarray | None
                         ) -> tuple[np.ndarray, tuple[int, str] | None]:
    """IK of every target: ``first`` is the iterative solve of the first pose, then all of them
    go along its closed-form branch at once
    (:meth:`~raven_bridge.robot.kinematics.RavenArm.ik_branch`), taken if every pose is met
    within the solver's tolerances and the limits and (given a ``tolerance``) no joint step
    exceeds it. Otherwise warm-started IK from the last pose the branch met (from the first
    if a step exceeds the tolerance) in chunks of 2, 4, ... up to :data:`CHUNK` poses,
    stopping after the chunk of the first failure: an unreachable pose costs one chunk."""
    if not first.ok:
        return np.empty((0, 7)), (0, _failure_reason(arm, first, 0))
    branch = arm.ik_branch(targets, first.q[0], opening, frame="needle_grasp")
    if len(branch) == len(targets):
        if tolerance is None or _first_jump(_chain(branch), tolerance) is None:
            return branch, None
        branch = branch[:1]
    solutions = [branch if len(branch) else first.q]
    start, size = len(solutions[0]), 2
    seed = solutions[0][-1]
    while start < len(targets):
        result = arm.ik_trajectory(targets[start:start + size], q_seed=seed, opening=opening,
                                   frame="needle_grasp")
        if not result.ok:
            index = result.first_failure
            return np.empty((0, 7)), (start + index, _failure_reason(arm, result, index))
        solutions.append(result.q)
        seed = result.q[-1]
        start, size = start + size, min(2 * size, CHUNK)
    return np.vstack(solutions), None


def _failure_reason(arm: RavenArm, result, index: int) -> str:
    """The joint at its (margined) limit, or the position error, at the failed pose."""
    status = result.reason[index]
    q = result.q[index]
    if status == IKStatus.JOINT_LIMIT:
        at_limit = [j for j in range(5) if min(q[j] - arm.lower[j], arm.upper[j] - q[j]) < 1e-6]
        if at_limit:
            joint = at_limit[0]
            bound = arm.lower[joint] if q[joint] - arm.lower[joint] < 1e-6 else arm.upper[joint]
            unit, scale = ("mm", 1e3) if joint == 2 else ("deg", 180 / math.pi)
            return (f"{arm.joint_names[joint]} at its limit with the margin "
                    f"({bound * scale:.4g} {unit})")
        return "joint_limit: no solution within the limits with the margin"
    if status == IKStatus.UNREACHABLE:
        return (f"out of reach: no solution with {arm.joint_names[2]} in range (position error "
                f"{result.position_error[index] * 1e3:.3g} mm)")
    return (f"{status.value} (position error {result.position_error[index] * 1e3:.3g} mm, "
            f"orientation error {result.orientation_error[index]:.3g} rad)")

"""``RavenArm``: forward and inverse kinematics of one Raven II arm on Pinocchio.

Joint vectors are the 7 Raven software joints (docs/raven2.md §1): shoulder, elbow, insertion
[m], roll, wrist, jaw1, jaw2. Poses are 4x4 homogeneous transforms in metres of the tool frame
(DH frame 6: jaw axis point, x = jaw bisector, §7) or the needle-grasp frame, in the ARM BASE
frame (DH frame 0 at the RCM) unless a method says ``base`` (the common ``raven_base`` frame of
the URDF).

IK solves the 6-DOF chain (shoulder … wrist + grasp yaw, §8) for a given jaw opening G and maps
the yaw back to jaw1 = −yaw + G/2, jaw2 = yaw + G/2. Cold solves are seeded with the closed form
of §10 (nearest branch to ``q_seed``); trajectories are warm-started from the previous solution,
or (:meth:`RavenArm.ik_branch`) follow one closed-form branch through all poses at once, each
pose checked by the forward kinematics against the solver's tolerances.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pinocchio as pin

from raven_bridge.robot import joints
from raven_bridge.robot.analytic import (
    ANGLES,
    analytic_candidates,
    branch_solutions,
    nearest_within_limits,
    wrap,
)
from raven_bridge.robot.ik import IKOptions, IKResult, IKStatus, TrajectoryIKResult, solve
from raven_bridge.robot.model import as_transform, load_arm_model

FRAMES = ("tool", "needle_grasp")
_SAME_SOLUTION = 1e-3  # rad or m: a closed-form solution this near a given one is that one


class RavenArm:
    """One Raven II arm ("left" = gold, "right" = green) loaded from urdf/raven_ii.urdf.

    Attributes: ``joint_names`` (CRTK names, §1), ``lower``/``upper``/``home`` (§6, §7),
    ``velocity_limit``/``acceleration_limit`` (raven_bridge.robot.joints), all (7,) in software
    order;
    ``model``/``data``: the Pinocchio 6-DOF chain (shoulder, elbow, ins, roll, wrist, grasp yaw)
    in the arm base. ``data`` is shared scratch space: use one RavenArm per thread.
    """

    def __init__(
        self,
        arm: str,
        base_transform: np.ndarray | None = None,
        options: IKOptions | None = None,
    ) -> None:
        """``base_transform``: pose of this arm's base (RCM) in raven_base, overriding the URDF
        default (S5 spacing, §9). ``options``: IK tolerances and iteration budget."""
        self._chain = load_arm_model(arm, base_transform)
        self.arm = arm
        self.model = self._chain.model
        self.data = self.model.createData()
        self.options = options or IKOptions()
        self.joint_names: tuple[str, ...] = joints.joint_names(arm)
        self.lower = joints.LOWER
        self.upper = joints.UPPER
        self.home = joints.HOME
        self.velocity_limit = joints.VELOCITY_LIMIT
        self.acceleration_limit = joints.ACCELERATION_LIMIT
        self._tool_frame = self._chain.tool_frame
        self._tool_to_grasp = self._chain.tool_to_grasp
        self._grasp_to_tool = np.linalg.inv(self._tool_to_grasp)
        self._chain_steps = [(self.model.jointPlacements[i].homogeneous,
                              self.model.joints[i].shortname())
                             for i in range(1, self.model.njoints)]
        if {kind for _, kind in self._chain_steps} - {"JointModelRZ", "JointModelPZ"}:
            raise RuntimeError("the arm chain must hold revolute/prismatic joints about z")
        tool = self.model.frames[self._tool_frame]
        if tool.parentJoint != self.model.njoints - 1:
            raise RuntimeError("the tool frame must hang on the last joint of the chain")
        self._tool_in_last_joint = tool.placement.homogeneous

    @property
    def base_transform(self) -> np.ndarray:
        """Pose of the arm base (DH frame 0 at the RCM) in raven_base, 4x4."""
        return self._chain.base_transform.copy()

    @property
    def tool_to_grasp(self) -> np.ndarray:
        """Pose of the needle-grasp frame in the tool frame, 4x4 (fixed, from the URDF)."""
        return self._tool_to_grasp.copy()

    # ------------------------------------------------------------------ forward kinematics
    def fk(self, q: np.ndarray, frame: str = "tool") -> np.ndarray:
        """Pose (4, 4) of ``frame`` in the arm base for joints q (7,); (N, 4, 4) for q (N, 7)."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 2:
            tool = self._tool_poses(q)
            return tool @ self._tool_to_grasp if _frame(frame) == "needle_grasp" else tool
        tool = self._tool_pose(self._chain_q(q))
        return tool @ self._tool_to_grasp if _frame(frame) == "needle_grasp" else tool

    def fk_base(self, q: np.ndarray, frame: str = "tool") -> np.ndarray:
        """Like :meth:`fk`, expressed in the common raven_base frame."""
        return self._chain.base_transform @ self.fk(q, frame)

    def to_arm_frame(self, pose_in_base: np.ndarray) -> np.ndarray:
        """Re-express a raven_base pose (4, 4) or poses (N, 4, 4) in this arm's base frame."""
        return np.linalg.inv(self._chain.base_transform) @ np.asarray(pose_in_base, dtype=float)

    # ------------------------------------------------------------------ inverse kinematics
    def ik(
        self,
        target: np.ndarray,
        q_seed: np.ndarray | None = None,
        opening: float | None = None,
        frame: str = "tool",
        analytic_seed: bool = True,
    ) -> IKResult:
        """Joints (7,) placing ``frame`` at ``target`` (4x4, arm base), within the limits.

        ``q_seed`` (default: home) picks the branch and the roll turn; ``opening`` G (rad,
        default: the seed's jaw1 + jaw2) sets the jaws. With ``analytic_seed`` the solve starts
        from the closed-form branch nearest the seed, else from the seed itself. Failures are
        returned (``success`` False, ``reason``); malformed input raises ValueError.
        """
        seed = self._seed(q_seed)
        opening = self._opening(seed, opening)
        tool = self._tool_target(target, frame)
        lower, upper = self._chain_limits(opening)
        start = self._chain_q(seed)
        verdict = None
        if analytic_seed:
            start, verdict = self._analytic_start(tool, start, lower, upper)
        result = self._solve(tool, start, lower, upper)
        if not result.success and verdict is not None:
            result = _with(result, reason=verdict)
        return _with(result, q=self._software_q(result.q, opening))

    def ik_trajectory(
        self,
        targets: Sequence[np.ndarray] | np.ndarray,
        q_seed: np.ndarray | None = None,
        opening: float | None = None,
        frame: str = "tool",
    ) -> TrajectoryIKResult:
        """IK of a pose sequence (N, 4, 4), each warm-started from the previous solution plus the
        last step (the first from ``q_seed``, default home), so branch and roll turn stay put.
        A pose the warm start misses is retried from the closed-form branch nearest the previous
        solution; an unsolved pose is reported and the next one starts from the last solution."""
        targets = as_transform(targets)
        if targets.ndim != 3:
            raise ValueError(f"targets must have shape (N, 4, 4), got {targets.shape}")
        if _frame(frame) == "needle_grasp":
            targets = targets @ self._grasp_to_tool
        seed = self._seed(q_seed)
        opening = self._opening(seed, opening)
        lower, upper = self._chain_limits(opening)
        previous = self._chain_q(seed)
        velocity = np.zeros(6)  # last step, for a linear prediction of the next solution
        count = len(targets)
        q = np.empty((count, 6))
        success = np.zeros(count, dtype=bool)
        reasons: list[IKStatus] = []
        iterations = np.zeros(count, dtype=int)
        position_error = np.empty(count)
        orientation_error = np.empty(count)
        for index, tool in enumerate(targets):
            result = self._solve(tool, previous + velocity, lower, upper)
            steps = result.iterations
            if not result.success:
                start, verdict = self._analytic_start(tool, previous, lower, upper)
                retry = self._solve(tool, start, lower, upper)
                steps += retry.iterations
                result = retry if retry.success or verdict is None else _with(retry, reason=verdict)
            q[index] = result.q
            success[index] = result.success
            reasons.append(result.reason)
            iterations[index] = steps
            position_error[index] = result.position_error
            orientation_error[index] = result.orientation_error
            if result.success:
                velocity = result.q - previous if index else velocity
                previous = result.q
        return TrajectoryIKResult(
            q=np.column_stack((q[:, :5], *joints.jaws(q[:, 5], opening))),
            success=success,
            reason=tuple(reasons),
            iterations=iterations,
            position_error=position_error,
            orientation_error=orientation_error,
        )

    def ik_branch(
        self,
        targets: np.ndarray,
        q_first: np.ndarray,
        opening: float,
        frame: str = "tool",
    ) -> np.ndarray:
        """Joints (M, 7) of the leading poses of ``targets`` (N, 4, 4, arm base) on the
        closed-form branch through ``q_first`` (a solution of the first pose), the angles
        continued from pose to pose (no wrapping): one vectorised solve for the whole sequence.
        M = N when the branch holds; it stops before the first pose where the branch ceases to
        exist (near the RCM the branches swap), leaves the limits, or misses the pose (forward
        kinematics) by more than the solver's tolerances (M = 0: ``q_first`` is on no branch).
        The caller solves the rest pose by pose (:meth:`ik_trajectory`)."""
        tools = as_transform(targets)
        if _frame(frame) == "needle_grasp":
            tools = tools @ self._grasp_to_tool
        candidates, exists = branch_solutions(self.arm, tools[:1])
        first = self._chain_q(np.asarray(q_first, dtype=float))
        offset = candidates[0] - first
        offset[:, ANGLES] = wrap(offset[:, ANGLES])
        gap = np.where(exists[0], np.abs(offset).max(axis=1), np.inf)
        branch = int(np.argmin(gap))
        if gap[branch] > _SAME_SOLUTION:
            return np.empty((0, 7))
        solutions, valid = branch_solutions(self.arm, tools, (branch,))
        path = solutions[:, 0]
        steps = wrap(np.diff(path[:, ANGLES], axis=0))
        path[:, ANGLES] = first[ANGLES] + offset[branch, ANGLES] + np.vstack(
            (np.zeros(len(ANGLES)), np.cumsum(steps, axis=0)))
        lower, upper = self._chain_limits(opening)
        met = valid[:, 0] & np.all((path >= lower) & (path <= upper), axis=1)
        q = np.column_stack((path[:, :5], *joints.jaws(path[:, 5], opening)))
        reached = self._tool_poses(q)
        position = np.linalg.norm(reached[:, :3, 3] - tools[:, :3, 3], axis=1)
        turn = np.swapaxes(reached[:, :3, :3], 1, 2) @ tools[:, :3, :3]
        met &= ((position <= self.options.position_tolerance)
                & (_rotation_angle(turn) <= self.options.orientation_tolerance))
        return q[:len(met) if met.all() else int(np.argmin(met))]

    # ------------------------------------------------------------------ helpers
    def _solve(
        self, tool: np.ndarray, start: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> IKResult:
        model, data = self.model, self.data
        return solve(model, data, self._tool_frame, tool, start, lower, upper, self.options)

    def _tool_pose(self, chain_q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self.model, self.data, chain_q)
        return pin.updateFramePlacement(self.model, self.data, self._tool_frame).homogeneous

    def _tool_poses(self, q: np.ndarray) -> np.ndarray:
        """Tool poses (N, 4, 4) for joints (N, 7), vectorised over N: the same product of the
        model's joint placements and joint motions that Pinocchio forms, one joint at a time."""
        if q.ndim != 2 or q.shape[1] != 7:
            raise ValueError(f"joint array must have shape (N, 7), got {q.shape}")
        chain_q = np.column_stack((q[:, :5], joints.grasp_yaw(q[:, 5], q[:, 6])))
        poses = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
        for index, (placement, kind) in enumerate(self._chain_steps):
            motion = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
            value = chain_q[:, index]
            if kind == "JointModelRZ":
                cos, sin = np.cos(value), np.sin(value)
                motion[:, 0, 0], motion[:, 0, 1] = cos, -sin
                motion[:, 1, 0], motion[:, 1, 1] = sin, cos
            else:  # JointModelPZ
                motion[:, 2, 3] = value
            poses = poses @ placement @ motion
        return poses @ self._tool_in_last_joint

    def _chain_q(self, q: np.ndarray) -> np.ndarray:
        if q.shape != (7,):
            raise ValueError(f"joint vector must have shape (7,), got {q.shape}")
        return np.array([q[0], q[1], q[2], q[3], q[4], joints.grasp_yaw(q[5], q[6])])

    def _software_q(self, chain_q: np.ndarray, opening: float) -> np.ndarray:
        return np.concatenate((chain_q[:5], joints.jaws(chain_q[5], opening)))

    def _seed(self, q_seed: np.ndarray | None) -> np.ndarray:
        seed = self.home if q_seed is None else np.asarray(q_seed, dtype=float)
        if seed.shape != (7,) or not np.all(np.isfinite(seed)):
            raise ValueError(f"q_seed must be 7 finite joint values, got {seed!r}")
        return seed

    def _opening(self, seed: np.ndarray, opening: float | None) -> float:
        opening = joints.grasp_opening(seed[5], seed[6]) if opening is None else float(opening)
        if joints.yaw_limit(opening) < 0.0:
            raise ValueError(f"opening {opening:.3f} rad exceeds what the jaw limits allow")
        return opening

    def _chain_limits(self, opening: float) -> tuple[np.ndarray, np.ndarray]:
        yaw = joints.yaw_limit(opening)
        return np.append(self.lower[:5], -yaw), np.append(self.upper[:5], yaw)

    def _tool_target(self, target: np.ndarray, frame: str) -> np.ndarray:
        target = as_transform(target)
        return target @ self._grasp_to_tool if _frame(frame) == "needle_grasp" else target

    def _analytic_start(
        self, tool: np.ndarray, reference: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> tuple[np.ndarray, IKStatus | None]:
        """Closed-form branch nearest ``reference``, or ``reference`` and the reason there is
        none: UNREACHABLE (no exact solution with the insertion in range, i.e. the pose is out
        of the workspace) or JOINT_LIMIT (solutions exist, none within all limits)."""
        candidates = analytic_candidates(self.arm, tool)
        insertion_ok = (candidates[:, 2] >= lower[2]) & (candidates[:, 2] <= upper[2])
        if not insertion_ok.any():
            return reference, IKStatus.UNREACHABLE
        best = nearest_within_limits(candidates, reference, lower, upper)
        if best is None:
            return reference, IKStatus.JOINT_LIMIT
        return best, None


def _rotation_angle(rotations: np.ndarray) -> np.ndarray:
    """Angle (rad) of rotations (N, 3, 3), accurate near 0 and near π."""
    skew = rotations - np.swapaxes(rotations, 1, 2)
    sine = 0.5 * np.linalg.norm(skew[:, [2, 0, 1], [1, 2, 0]], axis=1)
    cosine = 0.5 * (np.trace(rotations, axis1=1, axis2=2) - 1.0)
    return np.arctan2(sine, cosine)


def _frame(frame: str) -> str:
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
    return frame


def _with(result: IKResult, **changes: object) -> IKResult:
    return replace(result, **changes)

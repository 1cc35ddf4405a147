"""raven_ik_node: turns a needle trajectory into joint trajectories of both Raven II arms.

Serves /solve_trajectory_ik (suture_msgs/srv/SolveTrajectoryIK), and per arm the CRTK
services ``/<arm>/forward_kinematics`` and ``/<arm>/inverse_kinematics``
(crtk_msgs/srv/QueryForwardKinematics, QueryInverseKinematics: the tool pose in the arm's base
frame ``<arm>_base``, m; joints in the arm's order, rad and m). The driving instrument tracks
the trajectory's driver grasp frames, the other arm the receiver's; both come back as
trajectory_msgs/JointTrajectory with arm-prefixed joint names on one time line. Parameters: the
driving arm, the robot base frame, the arm base poses, the needle-in-jaw grasp offset and the
jaw openings (see config/raven_ik.yaml).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
from crtk_msgs.srv import QueryForwardKinematics, QueryInverseKinematics
from geometry_msgs.msg import Pose
from rclpy.node import Node
from suture_msgs.srv import SolveTrajectoryIK

from raven_bridge.robot.bimanual import (
    BimanualOptions,
    InstrumentTargets,
    first_step_over,
    solve_bimanual,
)
from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.kinematics import RavenArm
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.trajectory import Phase
from suture_planner.ros import contract
from suture_planner.ros.conversions import (
    NeedleTrajectoryArrays,
    joint_trajectory_msg,
    pose_to_matrix,
    poses_from_matrices,
    trajectory_from_msg,
)
from suture_planner.ros.ros_env import answer_safely, declare_validated_parameters, run_node

SERVICE = "solve_trajectory_ik"
IDENTITY_POSE = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]

QUATERNION_TOLERANCE = 1e-6
"""A pose's quaternion must have a norm within this of 1 (no silent normalisation)."""
POSE_ARRAYS = ("needle_poses", "driver_grasp_poses", "receiver_grasp_poses")
PARAMETER_DEFAULTS = contract.defaults(contract.IK_PARAMETERS)


def pose_parameter(name: str, values: list[float]) -> np.ndarray:
    """A [x, y, z, qx, qy, qz, qw] parameter as a 4x4 transform."""
    if len(values) != 7:
        raise InvalidInputError(name, f"needs 7 numbers [x, y, z, qx, qy, qz, qw], got "
                                      f"{len(values)}")
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = values[:3]
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = values[3:]
    return pose_to_matrix(pose, name)


class IKConfig:
    """The node's parameters, validated: arms with their bases, options, frames."""

    def __init__(self, values: dict) -> None:
        if values["driver_arm"] not in ARMS:
            raise InvalidInputError("driver_arm", f"must be one of {ARMS}, got "
                                                  f"{values['driver_arm']!r}")
        self.driver_arm: str = values["driver_arm"]
        if not values["robot_frame"]:
            raise InvalidInputError("robot_frame", "must name a frame, got ''")
        self.robot_frame: str = values["robot_frame"]
        self.arms = {}
        for arm in ARMS:
            base = list(values[f"{arm}.base_pose"])
            transform = None if base == [0.0] else pose_parameter(f"{arm}.base_pose", base)
            self.arms[arm] = RavenArm(arm, base_transform=transform)
        for name in ("grasp_opening", "release_opening"):
            if not 0.0 <= values[name] <= np.radians(120.0):
                raise InvalidInputError(name, f"must be in [0, 120 deg] rad, got {values[name]}")
        step = np.asarray(values["max_joint_step"], dtype=float)
        if step.shape != (7,) or not np.all(step > 0.0):
            raise InvalidInputError("max_joint_step", f"needs 7 values > 0 (rad, insertion m), "
                                                      f"got {step.tolist()}")
        self.max_joint_step = step
        # Frames a trajectory may come in: those of the URDF fixed in raven_base (no tf here).
        self.frames = {contract.ROBOT_FRAME: np.eye(4), self.robot_frame: np.eye(4),
                       **{contract.ARM_BASE_FRAMES[arm]: self.arms[arm].base_transform
                          for arm in ARMS}}
        self.options = BimanualOptions(
            grasp_opening=values["grasp_opening"], release_opening=values["release_opening"],
            grasp_offset=pose_parameter("grasp_offset", list(values["grasp_offset"])),
        )


def in_robot_frame(trajectory: NeedleTrajectoryArrays, transform: np.ndarray
                   ) -> NeedleTrajectoryArrays:
    """A trajectory given in a frame whose pose in the robot frame is ``transform`` (4x4, m),
    re-expressed in the robot frame."""
    if np.array_equal(transform, np.eye(4)):
        return trajectory
    return dataclasses.replace(
        trajectory, wound_pose=transform @ trajectory.wound_pose,
        **{name: transform @ getattr(trajectory, name)
           for name in ("needle_poses", "driver_grasp_poses", "receiver_grasp_poses")})


def input_problems(msg) -> list[str]:
    """What IK refuses beyond trajectory_from_msg: quaternions that are not unit, negative
    times, non-finite rotation angles; each names the array and the first bad sample."""
    problems = []
    for name in POSE_ARRAYS:
        values = np.asarray(getattr(msg, name), dtype=float)
        if values.size % 7:
            continue  # trajectory_from_msg names the length
        norms = np.linalg.norm(values.reshape(-1, 7)[:, 3:], axis=1)
        bad = np.flatnonzero(~(np.abs(norms - 1.0) <= QUATERNION_TOLERANCE))
        if bad.size:
            k = int(bad[0])
            problems.append(f"trajectory.{name}[{k}]: quaternion norm {norms[k]:.9g} differs "
                            f"from 1 by more than {QUATERNION_TOLERANCE:g}; send unit "
                            "quaternions")
    times = np.asarray(msg.time_from_start, dtype=float)
    if np.any(times < 0.0):
        k = int(np.argmax(times < 0.0))
        problems.append(f"trajectory.time_from_start[{k}]: must be >= 0 s, got {times[k]:g} s")
    angles = np.asarray(msg.rotation_angle, dtype=float)
    if not np.all(np.isfinite(angles)):
        k = int(np.argmax(~np.isfinite(angles)))
        problems.append(f"trajectory.rotation_angle[{k}]: must be finite (rad), got "
                        f"{angles[k]}")
    return problems


def _read_request(request: SolveTrajectoryIK.Request, config: IKConfig, driver: str):
    """The request's trajectory in the robot frame, or None with every problem found."""
    problems = []
    if driver not in ARMS:
        problems.append(f"driver_arm: must be one of {ARMS} or empty, got {driver!r}")
    frame_id = request.trajectory.header.frame_id or config.robot_frame
    if frame_id not in config.frames:
        problems.append(f"trajectory.header.frame_id: must be one of {sorted(config.frames)}, the "
                        f"frames fixed in {contract.ROBOT_FRAME} (empty = {config.robot_frame}; "
                        f"no tf lookup here), got {frame_id!r}")
    trajectory = None
    try:
        trajectory = trajectory_from_msg(request.trajectory)
    except InvalidInputError as error:
        problems.append(str(error))
    problems += input_problems(request.trajectory)
    if problems:
        return None, problems
    return in_robot_frame(trajectory, config.frames[frame_id]), problems


def _step_problem(result, config: IKConfig, trajectory) -> tuple[str, int, str]:
    """(arm, sample, reason) of the first solved step over max_joint_step, or ("", -1, "")."""
    for arm_name, q in result.q.items():
        violation = first_step_over(q, config.max_joint_step)
        if violation is None:
            continue
        arm, j, k = config.arms[arm_name], violation.joint, violation.index
        joint = arm.joint_names[j] if j < 5 else f"{arm_name} grasp yaw"
        unit = "m" if j == 2 else "rad"
        return arm_name, k, (
            f"{arm_name} arm: {joint} steps {violation.step:.4g} {unit} from sample {k - 1} to "
            f"{k} (phase {Phase(int(trajectory.phase[k])).name}), over max_joint_step "
            f"{config.max_joint_step[j]:g} {unit}: check the poses near sample {k}")
    return "", -1, ""


def solve_request(request: SolveTrajectoryIK.Request, config: IKConfig
                  ) -> SolveTrajectoryIK.Response:
    """Answer one request; bad requests, unreachable poses and jumps become success=False."""
    response = SolveTrajectoryIK.Response(failed_index=-1)
    driver = request.driver_arm or config.driver_arm
    trajectory, problems = _read_request(request, config, driver)
    if problems:
        response.message = "; ".join(problems)
        return response
    receiver = next(a for a in ARMS if a != driver)
    targets = {
        driver: InstrumentTargets(trajectory.driver_grasp_poses, trajectory.driver_grasping),
        receiver: InstrumentTargets(trajectory.receiver_grasp_poses, trajectory.receiver_grasping),
    }
    nominal = trajectory.times
    result = solve_bimanual(config.arms, targets, nominal, config.options)
    if not result.success:
        index = result.failed_index
        role = "driver" if result.failed_arm == driver else "receiver"
        response.failed_index = index
        response.failed_arm = result.failed_arm
        response.message = (
            f"{result.failed_arm} arm ({role}) cannot reach sample {index} (phase "
            f"{Phase(int(trajectory.phase[index])).name}, t = {nominal[index]:.2f} s): "
            f"{result.reason}")
        return response
    response.failed_arm, response.failed_index, response.message = _step_problem(
        result, config, trajectory)
    if response.message:
        return response
    header = request.trajectory.header
    header.frame_id = config.robot_frame
    for arm_name in ARMS:
        setattr(response, arm_name, joint_trajectory_msg(
            header, config.arms[arm_name].joint_names, result.times, result.q[arm_name]))
    response.success = True
    response.message = (f"{len(trajectory)} samples for both arms over {result.times[-1]:.2f} s "
                        f"(nominal {nominal[-1]:.2f} s); driver: {driver}")
    return response


def _joints(values, arm: RavenArm, field: str) -> np.ndarray:
    """7 finite joint values of ``arm``, or InvalidInputError naming ``field``."""
    q = np.asarray(values, dtype=float)
    if q.shape != (len(arm.joint_names),):
        raise InvalidInputError(field, f"needs {len(arm.joint_names)} values "
                                       f"{list(arm.joint_names)}, got {q.size}")
    if not np.all(np.isfinite(q)):
        raise InvalidInputError(field, f"must be finite, got {q.tolist()}")
    return q


def forward_kinematics(request: QueryForwardKinematics.Request, arm: RavenArm
                       ) -> QueryForwardKinematics.Response:
    """CRTK forward kinematics: the tool pose in the arm's base for ``request.jp``."""
    try:
        q = _joints(request.jp, arm, "jp")
    except InvalidInputError as error:
        return QueryForwardKinematics.Response(result=False, message=str(error))
    return QueryForwardKinematics.Response(cp=poses_from_matrices(arm.fk(q))[0], result=True)


def inverse_kinematics(request: QueryInverseKinematics.Request, arm: RavenArm
                       ) -> QueryInverseKinematics.Response:
    """CRTK inverse kinematics of the tool pose ``request.cp`` (arm base), seeded with
    ``request.jp`` (empty: home)."""
    try:
        seed = _joints(request.jp, arm, "jp") if len(request.jp) else arm.home
        target = pose_to_matrix(request.cp, "cp")
        norm = np.linalg.norm([request.cp.orientation.x, request.cp.orientation.y,
                               request.cp.orientation.z, request.cp.orientation.w])
        if abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise InvalidInputError("cp.orientation", f"quaternion norm {norm:.9g}, not 1")
    except InvalidInputError as error:
        return QueryInverseKinematics.Response(result=False, message=str(error))
    solved = arm.ik(target, q_seed=seed)
    if not solved.ok:
        return QueryInverseKinematics.Response(
            result=False, message=f"no solution: {solved.reason.value} "
                                  f"({solved.position_error * 1e3:.3g} mm from the pose)")
    return QueryInverseKinematics.Response(jp=solved.q.tolist(), result=True)


class RavenIKNode(Node):
    """The /solve_trajectory_ik service; every parameter change is applied or refused."""

    def __init__(self) -> None:
        super().__init__("raven_ik_node")
        self.config = declare_validated_parameters(self, contract.IK_PARAMETERS, IKConfig,
                                                   self._use_config)
        self.create_service(SolveTrajectoryIK, SERVICE, self._serve)
        for arm in ARMS:
            self.create_service(QueryForwardKinematics, f"{arm}/forward_kinematics",
                                lambda request, _response, a=arm: self._serve_crtk(
                                    forward_kinematics, request, a, QueryForwardKinematics))
            self.create_service(QueryInverseKinematics, f"{arm}/inverse_kinematics",
                                lambda request, _response, a=arm: self._serve_crtk(
                                    inverse_kinematics, request, a, QueryInverseKinematics))
        self.get_logger().info(f"serving /{SERVICE} and each arm's forward_kinematics and "
                               f"inverse_kinematics; driver arm {self.config.driver_arm}")

    def _serve_crtk(self, answer, request, arm: str, kind):
        return answer_safely(
            self.get_logger(), lambda: answer(request, self.config.arms[arm]),
            lambda reason: kind.Response(result=False, message=reason))

    def _use_config(self, config: IKConfig) -> None:
        self.config = config

    def _serve(self, request, _response) -> SolveTrajectoryIK.Response:
        response = answer_safely(
            self.get_logger(), lambda: solve_request(request, self.config),
            lambda reason: SolveTrajectoryIK.Response(failed_index=-1, message=reason))
        if response.success:
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(f"IK request refused: {response.message}")
        return response


def main(argv: list[str] | None = None) -> int:
    return run_node(
        "raven_ik_node",
        "Serve suture_msgs/srv/SolveTrajectoryIK on /solve_trajectory_ik: Pinocchio IK of both\n"
        "Raven II arms for a needle trajectory. Parameters: config/raven_ik.yaml.",
        RavenIKNode,
        argv,
    )


if __name__ == "__main__":
    sys.exit(main())

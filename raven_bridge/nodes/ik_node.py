"""raven_ik_node: turns a needle trajectory into joint trajectories of both Raven II arms.

Serves /solve_trajectory_ik (suture_msgs/srv/SolveTrajectoryIK). The driving instrument tracks
the trajectory's driver grasp frames, the other arm the receiver's; both come back as
trajectory_msgs/JointTrajectory with arm-prefixed joint names on one time line. Parameters: the
driving arm, the robot base frame, the arm base poses, the needle-in-jaw grasp offset and the
jaw openings (see config/raven_ik.yaml).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
from geometry_msgs.msg import Pose
from rclpy.node import Node
from suture_msgs.srv import SolveTrajectoryIK

from raven_bridge.robot.bimanual import BimanualOptions, InstrumentTargets, solve_bimanual
from raven_bridge.robot.joints import ARMS
from raven_bridge.robot.kinematics import RavenArm
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.trajectory import Phase
from suture_planner.ros import contract
from suture_planner.ros.conversions import (
    NeedleTrajectoryArrays,
    joint_trajectory_msg,
    pose_to_matrix,
    trajectory_from_msg,
)
from suture_planner.ros.ros_env import answer_safely, declare_validated_parameters, run_node

SERVICE = "solve_trajectory_ik"
IDENTITY_POSE = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]

PARAMETER_DEFAULTS = {
    "driver_arm": "right",
    "robot_frame": "raven_base",
    "left.base_pose": [0.0],   # [x, y, z, qx, qy, qz, qw] in robot_frame; [0.0] = URDF default
    "right.base_pose": [0.0],
    "grasp_offset": IDENTITY_POSE,
    "grasp_opening": float(np.radians(10.0)),
    "release_opening": float(np.radians(40.0)),
}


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


def solve_request(request: SolveTrajectoryIK.Request, config: IKConfig
                  ) -> SolveTrajectoryIK.Response:
    """Answer one request; bad requests and unreachable poses become success=False."""
    response = SolveTrajectoryIK.Response(failed_index=-1)
    driver = request.driver_arm or config.driver_arm
    problems = []
    if driver not in ARMS:
        problems.append(f"driver_arm: must be one of {ARMS} or empty, got {driver!r}")
    frame_id = request.trajectory.header.frame_id or config.robot_frame
    if frame_id not in config.frames:
        problems.append(f"trajectory.header.frame_id: must be one of {sorted(config.frames)}, the "
                        f"frames fixed in {contract.ROBOT_FRAME} (empty = {config.robot_frame}; "
                        f"no tf lookup here), got {frame_id!r}")
    try:
        trajectory = trajectory_from_msg(request.trajectory)
    except InvalidInputError as error:
        problems.append(str(error))
    if problems:
        response.message = "; ".join(problems)
        return response
    trajectory = in_robot_frame(trajectory, config.frames[frame_id])
    n = len(trajectory)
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
    header = request.trajectory.header
    header.frame_id = config.robot_frame
    response.left = joint_trajectory_msg(header, config.arms["left"].joint_names, result.times,
                                     result.q["left"])
    response.right = joint_trajectory_msg(header, config.arms["right"].joint_names, result.times,
                                      result.q["right"])
    response.success = True
    response.message = (f"{n} samples for both arms over {result.times[-1]:.2f} s "
                        f"(nominal {nominal[-1]:.2f} s); driver: {driver}")
    return response


class RavenIKNode(Node):
    """The /solve_trajectory_ik service."""

    def __init__(self) -> None:
        super().__init__("raven_ik_node")
        self.config = declare_validated_parameters(self, PARAMETER_DEFAULTS, IKConfig,
                                                   self._use_config)
        self.create_service(SolveTrajectoryIK, SERVICE, self._serve)
        self.get_logger().info(f"serving /{SERVICE}; driver arm {self.config.driver_arm}")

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

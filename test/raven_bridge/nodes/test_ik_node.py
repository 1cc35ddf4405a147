"""raven_ik_node as its own OS process: IK of a planned needle trajectory over DDS."""

from __future__ import annotations

import numpy as np
import pytest
from suture_msgs.srv import PlanSuture, SolveTrajectoryIK

from raven_bridge.robot.kinematics import RavenArm
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.workcell import ROBOT_FRAME, default_wound_pose
from suture_planner.ros.conversions import tissue_to_msg, unpack_poses


def plan_request(wound_pose: np.ndarray) -> PlanSuture.Request:
    request = PlanSuture.Request()
    request.tissue = tissue_to_msg(PAPER_TISSUE, wound_pose, ROBOT_FRAME)
    return request


@pytest.fixture(scope="module")
def ros(module_ros):
    """One client node for the module, beside its one planner_node and raven_ik_node."""
    return module_ros


@pytest.fixture(scope="module")
def nodes(start_module_process, ros):
    """planner_node and raven_ik_node, started once: the tests only ask them."""
    planner = start_module_process("planner_node")
    ik = start_module_process("raven_ik_node")
    plan_client = ros.node.create_client(PlanSuture, "/plan_suture")
    ik_client = ros.node.create_client(SolveTrajectoryIK, "/solve_trajectory_ik")
    assert plan_client.wait_for_service(timeout_sec=30.0), planner.output()
    assert ik_client.wait_for_service(timeout_sec=30.0), ik.output()
    return plan_client, ik_client, ik


def planned_trajectory(ros, plan_client, wound_pose):
    response = ros.call(plan_client, plan_request(wound_pose))
    assert response.success, response.message
    return response.trajectory


def test_planned_trajectory_is_solved_for_both_arms(nodes, ros):
    plan_client, ik_client, _ = nodes
    trajectory = planned_trajectory(ros, plan_client, default_wound_pose())
    response = ros.call(ik_client, SolveTrajectoryIK.Request(trajectory=trajectory))
    assert response.success, response.message
    assert response.failed_index == -1
    n = len(trajectory.time_from_start)
    targets = {"right": unpack_poses(trajectory.driver_grasp_poses),
               "left": unpack_poses(trajectory.receiver_grasp_poses)}
    for arm_name, joint_trajectory in (("left", response.left), ("right", response.right)):
        arm = RavenArm(arm_name)
        assert joint_trajectory.joint_names == list(arm.joint_names)
        assert len(joint_trajectory.points) == n
        q = np.array([point.positions for point in joint_trajectory.points])
        assert np.all(q >= arm.lower - 1e-9) and np.all(q <= arm.upper + 1e-9)
        reached = arm.fk_base(q, "needle_grasp")
        assert np.abs(reached[:, :3, 3] - targets[arm_name][:, :3, 3]).max() < 1e-6
        rotation_error = np.einsum("nij,nij->n", reached[:, :3, :3], targets[arm_name][:, :3, :3])
        assert np.arccos(np.clip((rotation_error - 1) / 2, -1, 1)).max() < 1e-4
        times = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                 for p in joint_trajectory.points]
        speeds = np.abs(np.diff(q, axis=0)) / np.diff(times)[:, None]
        assert np.all(speeds <= arm.velocity_limit + 1e-9)
    assert response.left.points[-1].time_from_start == response.right.points[-1].time_from_start


def test_unreachable_pose_is_named_and_the_node_keeps_serving(nodes, ros):
    plan_client, ik_client, ik = nodes
    far_away = default_wound_pose()
    far_away[:3, 3] = (0.0, 0.0, 0.6)  # above the robot, out of any instrument's reach
    response = ros.call(ik_client, SolveTrajectoryIK.Request(
        trajectory=planned_trajectory(ros, plan_client, far_away)))
    assert not response.success
    assert response.failed_index == 0
    assert response.failed_arm in ("left", "right")
    assert "sample 0" in response.message and "APPROACH" in response.message
    assert "unreachable" in response.message or "joint_limit" in response.message

    wrong_frame = planned_trajectory(ros, plan_client, default_wound_pose())
    wrong_frame.header.frame_id = "camera"
    response = ros.call(ik_client, SolveTrajectoryIK.Request(trajectory=wrong_frame))
    assert not response.success and "frame_id" in response.message

    response = ros.call(ik_client, SolveTrajectoryIK.Request(
        trajectory=wrong_frame, driver_arm="middle"))
    assert not response.success and "driver_arm" in response.message

    truncated = planned_trajectory(ros, plan_client, default_wound_pose())
    truncated.phase = truncated.phase[:-1]
    response = ros.call(ik_client, SolveTrajectoryIK.Request(trajectory=truncated))
    assert not response.success and "trajectory.phase" in response.message

    assert ik.process.poll() is None, ik.output()
    response = ros.call(ik_client, SolveTrajectoryIK.Request(
        trajectory=planned_trajectory(ros, plan_client, default_wound_pose())))
    assert response.success, response.message
    # With the left arm driving, its roll runs past its +182 deg limit in the drive and the IK
    # continues on the other side (a 6.26 rad turn between two samples): flagged, not slowed.
    response = ros.call(ik_client, SolveTrajectoryIK.Request(
        trajectory=planned_trajectory(ros, plan_client, default_wound_pose()), driver_arm="left"))
    assert not response.success and response.failed_arm == "left"
    assert "left_roll steps" in response.message and "max_joint_step" in response.message


def _with(trajectory, name: str, values) -> object:
    setattr(trajectory, name, [float(v) for v in values])
    return trajectory


def test_corrupted_inputs_are_refused_naming_the_array_and_sample(nodes, ros):
    plan_client, ik_client, ik = nodes
    planned = planned_trajectory(ros, plan_client, default_wound_pose())
    k = len(planned.time_from_start) // 2

    def refused(name: str, change) -> str:
        trajectory = planned_trajectory(ros, plan_client, default_wound_pose())
        values = np.array(getattr(trajectory, name), dtype=float)
        change(values)
        response = ros.call(ik_client, SolveTrajectoryIK.Request(
            trajectory=_with(trajectory, name, values)))
        assert not response.success
        return response.message

    for norm in (5.0, 2.0, 1e-6, 1.0 + 1e-5):
        def scale(values, norm=norm):
            values[7 * k + 3:7 * k + 7] *= norm
        message = refused("driver_grasp_poses", scale)
        assert f"driver_grasp_poses[{k}]: quaternion norm" in message, message
    message = refused("time_from_start", lambda t: t.__isub__(100.0))
    assert "time_from_start[0]: must be >= 0 s" in message, message
    message = refused("rotation_angle", lambda a: a.__setitem__(k, float("nan")))
    assert f"rotation_angle[{k}]: must be finite" in message, message
    assert ik.process.poll() is None, ik.output()


def test_a_solved_jump_is_flagged_instead_of_slowed(nodes, ros):
    from scipy.spatial.transform import Rotation

    plan_client, ik_client, _ = nodes
    trajectory = planned_trajectory(ros, plan_client, default_wound_pose())
    k = len(trajectory.time_from_start) // 2
    poses = np.array(trajectory.driver_grasp_poses, dtype=float).reshape(-1, 7)
    turned = Rotation.from_quat(poses[k, 3:]) * Rotation.from_euler("z", 1.0)
    poses[k, 3:] = turned.as_quat()  # still a unit quaternion: a valid but jumping pose
    trajectory.driver_grasp_poses = poses.ravel().tolist()
    response = ros.call(ik_client, SolveTrajectoryIK.Request(trajectory=trajectory))
    assert not response.success
    assert response.failed_arm == "right" and response.failed_index in (k, k + 1)
    assert "max_joint_step" in response.message and f"sample {k}" in response.message


def test_a_trajectory_in_an_arm_base_frame_is_solved_and_an_unknown_frame_is_refused(nodes, ros):
    plan_client, ik_client, _ = nodes
    in_base = ros.call(ik_client, SolveTrajectoryIK.Request(
        trajectory=planned_trajectory(ros, plan_client, default_wound_pose())), timeout=90.0)
    assert in_base.success, in_base.message
    left_base = RavenArm("left").base_transform
    request = plan_request(np.linalg.inv(left_base) @ default_wound_pose())
    request.tissue.wound_frame.header.frame_id = "left_base"
    planned = ros.call(plan_client, request)
    assert planned.success and planned.trajectory.header.frame_id == "left_base"
    in_left_base = ros.call(ik_client, SolveTrajectoryIK.Request(trajectory=planned.trajectory),
                            timeout=90.0)  # two IK solves of both arms: slow under load
    assert in_left_base.success, in_left_base.message
    assert in_left_base.left.header.frame_id == ROBOT_FRAME
    q_base = np.array([p.positions for p in in_base.left.points])
    q_left = np.array([p.positions for p in in_left_base.left.points])
    assert q_left.shape == q_base.shape and np.abs(q_left - q_base).max() < 1e-6

    planned.trajectory.header.frame_id = "base"
    refused = ros.call(ik_client, SolveTrajectoryIK.Request(trajectory=planned.trajectory))
    assert not refused.success
    assert "trajectory.header.frame_id" in refused.message and "'base'" in refused.message
    for accepted in ("raven_base", "left_base", "right_base"):
        assert accepted in refused.message

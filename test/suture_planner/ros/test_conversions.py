"""conversions: packed pose arrays and NeedleTrajectory messages, both ways, with named errors."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import Quaternion
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from std_msgs.msg import Header
from suture_msgs.msg import NeedleTrajectory as NeedleTrajectoryMsg

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.trajectory import generate_needle_trajectory
from suture_planner.ros import conversions

WOUND_POSE_M = np.eye(4)
WOUND_POSE_M[:3, :3] = Rotation.from_euler("zyx", [0.4, -0.2, 1.1]).as_matrix()
WOUND_POSE_M[:3, 3] = [0.05, 0.0, -0.13]


@st.composite
def transforms(draw: st.DrawFn) -> np.ndarray:
    """(N, 4, 4) rigid transforms, translations within a metre."""
    n = draw(st.integers(1, 20))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    matrices = np.tile(np.eye(4), (n, 1, 1))
    matrices[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    matrices[:, :3, 3] = rng.uniform(-1.0, 1.0, (n, 3))
    return matrices


@given(transforms())
def test_packed_poses_round_trip(matrices):
    packed = conversions.pack_poses(matrices)
    assert len(packed) == NeedleTrajectoryMsg.POSE_SIZE * len(matrices)
    np.testing.assert_allclose(conversions.unpack_poses(packed), matrices, atol=1e-12)


def test_packed_pose_layout_is_position_then_xyzw_quaternion():
    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_euler("z", math.pi / 2).as_matrix()
    turn[:3, 3] = [0.1, 0.2, 0.3]
    half = math.sqrt(0.5)
    np.testing.assert_allclose(conversions.pack_poses(turn), [0.1, 0.2, 0.3, 0, 0, half, half])


def test_unpack_normalises_quaternions():
    (matrix,) = conversions.unpack_poses([0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 2.0])
    np.testing.assert_allclose(matrix[:3, :3], Rotation.from_euler("z", math.pi / 2).as_matrix(),
                               atol=1e-12)


@pytest.mark.parametrize(("packed", "field", "reason"), [
    ([0.0] * 6, "needle_poses", "7 values per pose"),
    ([0.0, 0, 0, 0, 0, 0, 1] + [0.0] * 7, "needle_poses[1]", "non-zero"),
    ([0.0, 0, 0, 0, 0, 0, 1, math.nan, 0, 0, 0, 0, 0, 1], "needle_poses[1]", "finite"),
    ([0.0, 0, 0, 0, 0, math.inf, 1], "needle_poses[0]", "finite"),
])
def test_bad_packed_poses_name_the_sample(packed, field, reason):
    with pytest.raises(InvalidInputError, match=reason) as raised:
        conversions.unpack_poses(packed, "needle_poses")
    assert raised.value.field == field


@pytest.fixture(scope="module")
def paper_trajectory():
    return generate_needle_trajectory(plan(PAPER_TISSUE))


def paper_msg(trajectory) -> NeedleTrajectoryMsg:
    return conversions.trajectory_to_msg(trajectory, WOUND_POSE_M, Header(frame_id="raven_base"))


def test_a_trajectory_message_reads_back_in_metres_in_the_parent_frame(paper_trajectory):
    arrays = conversions.trajectory_from_msg(paper_msg(paper_trajectory))
    assert arrays.frame_id == "raven_base" and len(arrays) == len(paper_trajectory)
    np.testing.assert_allclose(arrays.wound_pose, WOUND_POSE_M, atol=1e-12)
    np.testing.assert_array_equal(arrays.times, paper_trajectory.times)
    np.testing.assert_array_equal(arrays.phase, paper_trajectory.phase)
    np.testing.assert_array_equal(arrays.driver_grasping, paper_trajectory.driver_grasping)
    for name in ("needle_poses", "driver_grasp_poses", "receiver_grasp_poses"):
        expected = WOUND_POSE_M @ conversions.to_m_transform(getattr(paper_trajectory, name))
        np.testing.assert_allclose(getattr(arrays, name), expected, atol=1e-12)


@pytest.mark.parametrize(("spoil", "field"), [
    (lambda m: setattr(m, "phase", m.phase[:-1]), "trajectory.phase"),
    (lambda m: setattr(m, "receiver_grasping", m.receiver_grasping[1:]),
     "trajectory.receiver_grasping"),
    (lambda m: setattr(m, "driver_grasp_poses", m.driver_grasp_poses[:-7]),
     "trajectory.driver_grasp_poses"),
    (lambda m: setattr(m, "needle_poses", m.needle_poses[:-1]), "trajectory.needle_poses"),
    (lambda m: setattr(m, "needle_poses", m.needle_poses[:7]), "trajectory.needle_poses"),
    (lambda m: m.time_from_start.__setitem__(5, m.time_from_start[4]),
     "trajectory.time_from_start"),
    (lambda m: m.phase.__setitem__(3, 9), "trajectory.phase[3]"),
    (lambda m: setattr(m.wound_pose, "orientation", Quaternion(w=0.0)),
     "trajectory.wound_pose.orientation"),
])
def test_a_bad_trajectory_message_names_the_field(paper_trajectory, spoil, field):
    msg = paper_msg(paper_trajectory)
    conversions.trajectory_from_msg(msg)  # still valid before spoiling
    spoil(msg)
    with pytest.raises(InvalidInputError) as raised:
        conversions.trajectory_from_msg(msg)
    assert raised.value.field == field


def test_a_wound_crosses_its_message_and_comes_back_in_mm():
    from suture_planner.core.wound import Wound, stitch_layout

    wound = Wound(points_mm=[[40.0, 0.0, -125.0], [60.0, 5.0, -135.0]], normal=[0.4, 0.0, 0.9],
                  tissue_angle=[2.4, 2.6], entry_exit_distance_mm=16.0, wound_width_mm=5.5,
                  count=3, end_margin_mm=2.0)
    msg = conversions.wound_to_msg(wound)
    assert msg.points[1].y == pytest.approx(0.005)
    back = conversions.wound_from_msg(msg)
    np.testing.assert_allclose(back.points_mm, wound.points_mm)
    np.testing.assert_allclose(back.tissue_angle, wound.tissue_angle)
    assert back.count == 3 and back.end_margin_mm == pytest.approx(2.0)
    np.testing.assert_allclose(stitch_layout(back)[2].frame, stitch_layout(wound)[2].frame)


def test_wound_mappings_and_messages_name_the_bad_field():
    from suture_msgs.msg import Wound as WoundMsg

    with pytest.raises(InvalidInputError, match=r"^wound\.spacing"):
        conversions.wound_from_msg(WoundMsg(spacing=0.01, count=2))
    with pytest.raises(InvalidInputError, match=r"^wound\.normal"):
        conversions.wound_from_mapping({"points": [[0, 0, 0], [0, 0.01, 0]], "normal": "up",
                                        "tissue_angle": 3.0, "entry_exit_distance": 0.016,
                                        "wound_width": 0.005, "count": 1})


def test_error_model_parameters_are_si_and_round_trip():
    from suture_planner.core.error_model import ErrorModel
    from suture_planner.core.errors import InvalidInputError
    from suture_planner.ros.conversions import (
        error_model_from_parameters,
        error_model_to_parameters,
    )

    values = error_model_to_parameters(ErrorModel())
    assert values["error_model.grasp_position_std"] == pytest.approx(0.0005)  # m
    assert values["error_model.grasp_angle_std"] == pytest.approx(ErrorModel().grasp_angle_std)
    assert error_model_from_parameters(values) == ErrorModel()
    values["error_model.wound_width_std"] = -0.001
    with pytest.raises(InvalidInputError) as error:
        error_model_from_parameters(values)
    assert error.value.field == "error_model.wound_width_std"

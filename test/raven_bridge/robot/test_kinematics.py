"""FK of the URDF model (RavenArm.fk) against an independent modified-DH FK of docs/raven2.md.

The DH code below is typed in from docs/raven2.md §3 and shares nothing with raven_bridge (no
URDF, no Pinocchio). Row i = (α_{i−1}, a_{i−1}, d_i, θ_i), T_{i−1,i} = RotX(α)·TransX(a)·RotZ(θ)·
TransZ(d) (§2).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raven_bridge.robot import joints
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.model import load_robot_model

DEG = np.pi / 180.0
D4, LW = -0.470, 0.013


def dh_table(arm: str, q: np.ndarray) -> list[tuple[float, float, float, float]]:
    """docs/raven2.md §3 table for software joints q (7,): yaw = (jaw2 − jaw1)/2 (§8)."""
    q1, q2, q3, q4, q5, jaw1, jaw2 = q
    yaw = 0.5 * (jaw2 - jaw1)
    if arm == "left":
        return [
            (0.0, 0.0, 0.0, q1 + 205 * DEG),
            (75 * DEG, 0.0, 0.0, q2 + 180 * DEG),
            (128 * DEG, 0.0, q3, 90 * DEG),
            (0.0, 0.0, D4, q4),
            (90 * DEG, 0.0, 0.0, q5 - 90 * DEG),
            (90 * DEG, LW, 0.0, yaw),
        ]
    return [
        (180 * DEG, 0.0, 0.0, q1 + 25 * DEG),
        (75 * DEG, 0.0, 0.0, q2),
        (52 * DEG, 0.0, q3, -90 * DEG),
        (0.0, 0.0, D4, q4),
        (90 * DEG, 0.0, 0.0, q5 - 90 * DEG),
        (90 * DEG, LW, 0.0, yaw),
    ]


def link_transform(alpha: float, a: float, d: float, theta: float) -> np.ndarray:
    """Modified (Craig) DH link transform."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_frames(arm: str, q: np.ndarray) -> list[np.ndarray]:
    """Poses of DH frames 1…6 in frame 0."""
    pose, frames = np.eye(4), []
    for row in dh_table(arm, q):
        pose = pose @ link_transform(*row)
        frames.append(pose)
    return frames


def dh_fk(arm: str, q: np.ndarray) -> np.ndarray:
    """Pose of DH frame 6 (tool) in frame 0."""
    return dh_frames(arm, q)[-1]


ARMS = {name: RavenArm(name) for name in joints.ARMS}
MIRROR = np.diag([1.0, -1.0, 1.0])


def joint_vectors() -> st.SearchStrategy[np.ndarray]:
    """Software joints within the §6 limits."""
    return st.tuples(
        *[st.floats(lo, hi) for lo, hi in zip(joints.LOWER, joints.UPPER, strict=True)]
    ).map(np.array)


def frame_origin(arm: RavenArm, frame: str, q: np.ndarray) -> np.ndarray:
    """Origin of a URDF link of the arm model, in the arm base."""
    model, data = arm.model, arm.data
    chain_q = np.append(q[:5], joints.grasp_yaw(q[5], q[6]))
    pin.framesForwardKinematics(model, data, chain_q)
    return data.oMf[model.getFrameId(frame)].translation.copy()


@pytest.mark.parametrize("name", joints.ARMS)
@settings(max_examples=300, deadline=None)
@given(q=joint_vectors())
def test_fk_matches_dh_tables(name: str, q: np.ndarray) -> None:
    np.testing.assert_allclose(ARMS[name].fk(q), dh_fk(name, q), atol=1e-12)


@pytest.mark.parametrize("name", joints.ARMS)
def test_fk_matches_dh_tables_seeded_batch(name: str) -> None:
    rng = np.random.default_rng(7)
    q = rng.uniform(joints.LOWER, joints.UPPER, size=(500, 7))
    expected = np.stack([dh_fk(name, row) for row in q])
    np.testing.assert_allclose(ARMS[name].fk(q), expected, atol=1e-12)


@pytest.mark.parametrize("name", joints.ARMS)
def test_wrist_point_is_dh_frame_4(name: str) -> None:
    q = np.random.default_rng(3).uniform(joints.LOWER, joints.UPPER)
    np.testing.assert_allclose(
        frame_origin(ARMS[name], f"{name}_link4", q), dh_frames(name, q)[3][:3, 3], atol=1e-12
    )


@pytest.mark.parametrize(
    ("name", "tip", "wrist"),
    [
        ("left", [-0.111606, -0.060104, 0.039662], [-0.100180, -0.056037, 0.034982]),
        ("right", [-0.112076, 0.060181, 0.038194], [-0.100180, 0.056037, 0.034982]),
    ],
)
def test_sheet_worked_example(name: str, tip: list[float], wrist: list[float]) -> None:
    """§3: q = (40°, 100°, 0.35 m, 20°, 10°), jaw1 = 20°, jaw2 = 40° (grasp yaw 10°)."""
    q = np.array([40 * DEG, 100 * DEG, 0.35, 20 * DEG, 10 * DEG, 20 * DEG, 40 * DEG])
    arm = ARMS[name]
    np.testing.assert_allclose(arm.fk(q)[:3, 3], tip, atol=1e-6)
    np.testing.assert_allclose(frame_origin(arm, f"{name}_link4", q), wrist, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(q=joint_vectors())
def test_mirror_property(q: np.ndarray) -> None:
    """§9: right at (q1, q2, q3, −q4, q5, jaw2, jaw1) mirrors left at q through y = 0."""
    mirrored = np.array([q[0], q[1], q[2], -q[3], q[4], q[6], q[5]])
    left, right = ARMS["left"].fk(q), ARMS["right"].fk(mirrored)
    np.testing.assert_allclose(right[:3, 3], MIRROR @ left[:3, 3], atol=1e-12)
    np.testing.assert_allclose(right[:3, :3], MIRROR @ left[:3, :3] @ MIRROR, atol=1e-12)


@pytest.mark.parametrize("name", joints.ARMS)
def test_rcm_is_on_the_shaft_line(name: str) -> None:
    """§7: the shaft axis z3 through the wrist point passes through the arm base origin."""
    q = np.random.default_rng(11).uniform(joints.LOWER, joints.UPPER)
    wrist = frame_origin(ARMS[name], f"{name}_link4", q)
    shaft = dh_frames(name, q)[2][:3, 2]
    np.testing.assert_allclose(np.cross(wrist, shaft), 0.0, atol=1e-12)
    assert np.isclose(abs(wrist @ shaft), abs(q[2] - 0.470), atol=1e-12)


@pytest.mark.parametrize("name", joints.ARMS)
def test_urdf_tool_frame_bisects_the_jaws(name: str) -> None:
    """§8 in the full two-arm URDF: with the mimic halves set as robot_state_publisher would
    (−jaw1/2, +jaw2/2), <arm>_tool equals fk(q), and jaw1/jaw2 lie at ∓G/2 about z6."""
    q = np.array([0.5, 1.2, 0.35, 0.3, 0.2, 0.1, 0.7])
    robot = load_robot_model()
    data = robot.createData()
    values = dict(zip(ARMS[name].joint_names, q, strict=True))
    values[f"{name}_grasp_yaw_a"] = -0.5 * q[5]
    values[f"{name}_grasp_yaw_b"] = 0.5 * q[6]
    q_robot = pin.neutral(robot)
    for joint, value in values.items():
        q_robot[robot.joints[robot.getJointId(joint)].idx_q] = value
    pin.framesForwardKinematics(robot, data, q_robot)
    base = data.oMf[robot.getFrameId(f"{name}_base")]

    def pose(link: str) -> np.ndarray:
        return base.actInv(data.oMf[robot.getFrameId(f"{name}_{link}")]).homogeneous

    tool = pose("tool")
    np.testing.assert_allclose(tool, dh_fk(name, q), atol=1e-12)
    x6, y6 = tool[:3, 0], tool[:3, 1]
    half_opening = 0.5 * (q[5] + q[6])
    for link, sign in (("jaw1_link", -1.0), ("jaw2_link", 1.0)):
        jaw_x = pose(link)[:3, 0]
        assert np.isclose(np.arctan2(jaw_x @ y6, jaw_x @ x6), sign * half_opening, atol=1e-12)


@pytest.mark.parametrize("name", joints.ARMS)
def test_needle_grasp_frame_is_ahead_on_the_bisector(name: str) -> None:
    arm = ARMS[name]
    q = np.random.default_rng(5).uniform(joints.LOWER, joints.UPPER)
    tool, grasp = arm.fk(q), arm.fk(q, frame="needle_grasp")
    np.testing.assert_allclose(grasp[:3, :3], tool[:3, :3], atol=1e-15)
    np.testing.assert_allclose(grasp[:3, 3] - tool[:3, 3], 0.010 * tool[:3, 0], atol=1e-15)


def test_default_base_placement() -> None:
    """§9 default: RCMs 0.1486 m apart, right frame 0 = left frame 0 turned 180° about x0."""
    left, right = ARMS["left"].base_transform, ARMS["right"].base_transform
    assert np.isclose(np.linalg.norm(left[:3, 3] - right[:3, 3]), 0.1486, atol=1e-12)
    relative = np.linalg.inv(left) @ right
    np.testing.assert_allclose(relative[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    np.testing.assert_allclose(left[:3, 0], [0.0, 0.0, 1.0], atol=1e-12)  # x0 up


def test_base_transform_override_and_fk_base() -> None:
    base = np.eye(4)
    base[:3, :3] = pin.utils.rotate("z", 0.4) @ pin.utils.rotate("x", -0.2)
    base[:3, 3] = [0.1, -0.3, 0.05]
    arm = RavenArm("left", base_transform=base)
    q = np.random.default_rng(2).uniform(joints.LOWER, joints.UPPER)
    np.testing.assert_allclose(arm.fk(q), ARMS["left"].fk(q), atol=1e-15)
    np.testing.assert_allclose(arm.fk_base(q), base @ dh_fk("left", q), atol=1e-12)
    np.testing.assert_allclose(arm.to_arm_frame(arm.fk_base(q)), arm.fk(q), atol=1e-12)
    np.testing.assert_allclose(arm.base_transform, base)


def test_invalid_inputs_raise() -> None:
    with pytest.raises(ValueError):
        RavenArm("middle")
    with pytest.raises(ValueError):
        ARMS["left"].fk(np.zeros(6))
    with pytest.raises(ValueError):
        ARMS["left"].fk(joints.HOME, frame="tip")
    with pytest.raises(ValueError):
        RavenArm("left", base_transform=np.ones((4, 4)))


def test_arm_api_attributes() -> None:
    arm = ARMS["right"]
    assert arm.joint_names == (
        "right_shoulder", "right_elbow", "right_ins", "right_roll",
        "right_wrist", "right_jaw1", "right_jaw2",
    )  # fmt: skip
    for values in (arm.lower, arm.upper, arm.home, arm.velocity_limit, arm.acceleration_limit):
        assert values.shape == (7,)
    assert np.all((arm.home >= arm.lower) & (arm.home <= arm.upper))


@pytest.mark.parametrize("arm_name", ["left", "right"])
def test_batch_fk_equals_pinocchio_pose_by_pose(arm_name):
    arm = RavenArm(arm_name)
    q = np.random.default_rng(7).uniform(arm.lower, arm.upper, size=(200, 7))
    for frame in ("tool", "needle_grasp"):
        batch = arm.fk(q, frame)
        one_by_one = np.array([arm.fk(row, frame) for row in q])
        assert np.abs(batch - one_by_one).max() < 1e-12

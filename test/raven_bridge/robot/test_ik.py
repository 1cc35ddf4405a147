"""IK of RavenArm: accuracy, convergence rate, limits, failure reasons, trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from raven_bridge.robot import joints
from raven_bridge.robot.analytic import analytic_candidates, branch_solutions
from raven_bridge.robot.ik import IKError, IKOptions, IKStatus, clamp, diagnose, dls_step
from raven_bridge.robot.kinematics import RavenArm

ARMS = {name: RavenArm(name) for name in joints.ARMS}
POSITION_TOL, ORIENTATION_TOL = 1e-6, 1e-5  # issue: < 1 µm, < 1e-5 rad


def pose_errors(actual: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    """Position (m) and rotation angle (rad) between two poses, computed without Pinocchio."""
    position = float(np.linalg.norm(actual[:3, 3] - target[:3, 3]))
    relative = actual[:3, :3].T @ target[:3, :3]
    skew = relative - relative.T
    sine = np.linalg.norm([skew[2, 1], skew[0, 2], skew[1, 0]]) / 2.0
    return position, float(np.arctan2(sine, (np.trace(relative) - 1.0) / 2.0))


def within_limits(arm: RavenArm, q: np.ndarray) -> bool:
    return bool(np.all((q >= arm.lower - 1e-12) & (q <= arm.upper + 1e-12)))


@pytest.mark.parametrize("name", joints.ARMS)
def test_cold_ik_converges_on_random_reachable_poses(name: str) -> None:
    """1,000 poses T = fk(q), q uniform within the limits (seeded); cold solve from home with the
    opening of q. Requirement: FK(IK(T)) within 1 µm / 1e-5 rad for >= 99.9 %."""
    arm = ARMS[name]
    q_true = np.random.default_rng(2024).uniform(arm.lower, arm.upper, size=(1000, 7))
    converged = 0
    for q, target in zip(q_true, arm.fk(q_true), strict=True):
        result = arm.ik(target, opening=q[5] + q[6])
        position, orientation = pose_errors(arm.fk(result.q), target)
        ok = result.success and position < POSITION_TOL and orientation < ORIENTATION_TOL
        converged += ok and within_limits(arm, result.q)
        if result.success:
            assert np.isclose(result.q[5] + result.q[6], q[5] + q[6])  # requested opening
            assert result.position_error < POSITION_TOL
    assert converged >= 999


@pytest.mark.parametrize("name", joints.ARMS)
def test_plain_lm_from_perturbed_seed(name: str) -> None:
    """Without the closed-form seed: LM alone from q_true + N(0, 0.1 rad / 1 cm)."""
    arm = ARMS[name]
    rng = np.random.default_rng(99)
    q_true = rng.uniform(arm.lower, arm.upper, size=(300, 7))
    noise = rng.normal(0.0, 1.0, size=q_true.shape) * [0.1, 0.1, 0.01, 0.1, 0.1, 0.0, 0.0]
    solved = 0
    for q, seed in zip(q_true, clamp(q_true + noise, arm.lower, arm.upper), strict=True):
        target = arm.fk(q)
        result = arm.ik(target, q_seed=seed, analytic_seed=False)
        position, orientation = pose_errors(arm.fk(result.q), target)
        solved += result.success and position < POSITION_TOL and orientation < ORIENTATION_TOL
    assert solved >= 0.99 * len(q_true)


@pytest.mark.parametrize("name", joints.ARMS)
def test_closed_form_candidates_all_reproduce_the_pose(name: str) -> None:
    arm = ARMS[name]
    rng = np.random.default_rng(5)
    for q in rng.uniform(arm.lower, arm.upper, size=(50, 7)):
        target = arm.fk(q)
        candidates = analytic_candidates(name, target)
        assert 1 <= len(candidates) <= 8
        for chain in candidates:
            jaw1, jaw2 = joints.jaws(chain[5], q[5] + q[6])
            position, orientation = pose_errors(arm.fk(np.append(chain[:5], [jaw1, jaw2])), target)
            assert position < 1e-9 and orientation < 1e-9


def test_seed_selects_the_roll_turn() -> None:
    """Roll spans ±182°: near ±180° the seed decides between q4 and q4 ∓ 2π."""
    arm = ARMS["left"]
    q = np.array([0.6, 1.4, 0.33, np.deg2rad(179.0), 0.2, 0.5, 0.5])
    target = arm.fk(q)
    seed = q.copy()
    seed[3] = np.deg2rad(-178.0)
    assert np.isclose(arm.ik(target, q_seed=q).q[3], np.deg2rad(179.0))
    assert np.isclose(arm.ik(target, q_seed=seed).q[3], np.deg2rad(179.0 - 360.0))


def test_jaws_follow_the_requested_opening_and_yaw_limit() -> None:
    arm = ARMS["right"]
    q = np.array([0.5, 1.3, 0.36, 0.2, -0.3, 0.1, 0.5])  # yaw 0.2
    target = arm.fk(q)
    result = arm.ik(target, opening=1.0)
    assert result.success
    np.testing.assert_allclose(result.q[5:], joints.jaws(0.2, 1.0), atol=1e-9)
    # opening 200° leaves |yaw| <= 5°: yaw 0.2 rad needs a jaw beyond 105°
    assert arm.ik(target, opening=np.deg2rad(200.0)).reason is IKStatus.JOINT_LIMIT
    with pytest.raises(ValueError):
        arm.ik(target, opening=np.deg2rad(220.0))


@pytest.mark.parametrize("analytic", [True, False])
def test_unreachable_pose(analytic: bool) -> None:
    """0.5 m from the RCM: beyond any insertion in 0.23…0.56 m (§6, §7)."""
    arm = ARMS["left"]
    target = arm.fk(arm.home)
    target[:3, 3] *= 0.5 / np.linalg.norm(target[:3, 3])
    result = arm.ik(target, analytic_seed=analytic)
    assert not result.success
    assert result.reason in (
        (IKStatus.UNREACHABLE,) if analytic else (IKStatus.UNREACHABLE, IKStatus.JOINT_LIMIT)
    )
    assert within_limits(arm, result.q)
    assert result.position_error > 0.1
    with pytest.raises(IKError, match=r"unreachable|joint_limit"):
        result.unwrap()


@pytest.mark.parametrize("joint", [0, 1, 4])
def test_pose_beyond_a_joint_limit(joint: int) -> None:
    """A pose made by one joint 10° past its limit is reported as a joint-limit failure."""
    arm = ARMS["right"]
    q = np.array([0.6, 1.4, 0.33, 0.5, 0.2, 0.5, 0.5])
    q[joint] = arm.upper[joint] + np.deg2rad(10.0)
    result = arm.ik(arm.fk(q))
    assert not result.success and result.reason is IKStatus.JOINT_LIMIT
    assert within_limits(arm, result.q)


def test_needle_grasp_frame_target() -> None:
    arm = ARMS["left"]
    q = np.array([0.4, 1.1, 0.3, -0.7, 0.4, 0.2, 0.6])
    result = arm.ik(arm.fk(q, frame="needle_grasp"), frame="needle_grasp", opening=0.8)
    np.testing.assert_allclose(result.unwrap()[:5], q[:5], atol=1e-9)


def test_invalid_targets_raise() -> None:
    arm = ARMS["left"]
    bad = np.eye(4)
    bad[:3, :3] *= 1.1
    for target in (bad, np.eye(3), np.full((4, 4), np.nan)):
        with pytest.raises(ValueError):
            arm.ik(target)
    with pytest.raises(ValueError):
        arm.ik(np.eye(4), q_seed=np.zeros(5))


def smooth_path(arm: RavenArm, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    span = arm.upper - arm.lower
    centre = arm.lower + span * rng.uniform(0.35, 0.65, 7)
    s = np.linspace(0.0, 2.0 * np.pi, count)[:, None]
    path = centre + 0.2 * span * np.sin(s + rng.uniform(0.0, 2.0 * np.pi, 7))
    path[:, 5:] = np.column_stack(joints.jaws(0.3 * np.sin(s[:, 0]), 0.6))  # opening 0.6 rad
    return path


@pytest.mark.parametrize("name", joints.ARMS)
def test_trajectory_follows_the_path_without_branch_flips(name: str) -> None:
    arm = ARMS[name]
    for seed in range(3):
        path = smooth_path(arm, 300, seed)
        result = arm.ik_trajectory(arm.fk(path), q_seed=path[0])
        assert result.ok and result.first_failure is None and result.failure_reason is None
        assert result.q.shape == (300, 7)
        # same branch as the path (joints agree up to the conditioning of J at 1e-9 m / rad)
        np.testing.assert_allclose(result.q, path, atol=1e-4)
        assert np.abs(np.diff(result.q, axis=0)).max() < 0.1  # continuous: no flips
        assert result.position_error.max() < POSITION_TOL


def test_trajectory_keeps_the_roll_turn_past_180_degrees() -> None:
    """Roll sweeping 150° → 181° stays continuous (no jump to −179°)."""
    arm = ARMS["left"]
    path = np.tile([0.6, 1.4, 0.33, 0.0, 0.2, 0.5, 0.5], (100, 1))
    path[:, 3] = np.deg2rad(np.linspace(150.0, 181.0, 100))
    result = arm.ik_trajectory(arm.fk(path), q_seed=path[0])
    np.testing.assert_allclose(result.unwrap(), path, atol=1e-8)


@pytest.mark.parametrize("name", joints.ARMS)
def test_branch_solutions_of_many_poses_are_each_poses_candidates(name: str) -> None:
    arm = ARMS[name]
    q = np.random.default_rng(8).uniform(arm.lower, arm.upper, size=(40, 7))
    targets = arm.fk(q)
    solutions, exists = branch_solutions(name, targets)
    assert solutions.shape == (40, 8, 6) and exists.shape == (40, 8)
    for target, row, valid in zip(targets, solutions, exists, strict=True):
        np.testing.assert_allclose(row[valid], analytic_candidates(name, target), atol=1e-12)
    one, one_exists = branch_solutions(name, targets, (3,))
    np.testing.assert_array_equal(one[:, 0], solutions[:, 3])
    np.testing.assert_array_equal(one_exists[:, 0], exists[:, 3])


@pytest.mark.parametrize("name", joints.ARMS)
def test_branch_ik_follows_the_path_as_the_iterative_solver_does(name: str) -> None:
    """(The third smooth path passes the wrist within 1 mm of the RCM, where the branches swap:
    that one is left to the pose-by-pose solver.)"""
    arm = ARMS[name]
    for seed in range(2):
        path = smooth_path(arm, 300, seed)
        targets = arm.fk(path, frame="needle_grasp")
        q = arm.ik_branch(targets, path[0], 0.6, frame="needle_grasp")
        iterative = arm.ik_trajectory(targets, q_seed=path[0], frame="needle_grasp")
        assert q.shape == path.shape
        np.testing.assert_allclose(q, path, atol=1e-9)
        np.testing.assert_allclose(q, iterative.unwrap(), atol=1e-4)
        for pose, target in zip(arm.fk(q, frame="needle_grasp"), targets, strict=True):
            position, orientation = pose_errors(pose, target)
            assert position < POSITION_TOL and orientation < ORIENTATION_TOL


def test_branch_ik_continues_the_roll_past_180_degrees() -> None:
    arm = ARMS["left"]
    path = np.tile([0.6, 1.4, 0.33, 0.0, 0.2, 0.5, 0.5], (100, 1))
    path[:, 3] = np.deg2rad(np.linspace(150.0, 181.0, 100))
    np.testing.assert_allclose(arm.ik_branch(arm.fk(path), path[0], 1.0), path, atol=1e-9)


def test_branch_ik_stops_before_the_path_leaves_the_limits_or_the_workspace() -> None:
    arm = ARMS["right"]
    path = smooth_path(arm, 60, 4)
    beyond = path.copy()
    beyond[30:, 2] = arm.upper[2] + 0.01  # insertion past its limit
    np.testing.assert_allclose(arm.ik_branch(arm.fk(beyond), path[0], 0.6), path[:30], atol=1e-9)
    far = arm.fk(path)
    far[20, :3, 3] *= 3.0
    assert len(arm.ik_branch(far, path[0], 0.6)) == 20
    assert len(arm.ik_branch(arm.fk(path), path[0] + 0.1, 0.6)) == 0  # not a solution of pose 0
    near_the_rcm = smooth_path(arm, 300, 2)
    met = arm.ik_branch(arm.fk(near_the_rcm), near_the_rcm[0], 0.6)
    assert 0 < len(met) < 300
    np.testing.assert_allclose(met, near_the_rcm[:len(met)], atol=1e-6)


def test_trajectory_reports_first_failure_and_recovers() -> None:
    arm = ARMS["right"]
    path = smooth_path(arm, 60, 4)
    targets = arm.fk(path)
    targets[20, :3, 3] *= 3.0  # far outside the workspace
    result = arm.ik_trajectory(targets, q_seed=path[0])
    assert not result.ok
    assert result.first_failure == 20
    assert result.failure_reason is IKStatus.UNREACHABLE
    assert result.success.sum() == 59
    np.testing.assert_allclose(result.q[21:], path[21:], atol=1e-4)
    with pytest.raises(IKError) as error:
        result.unwrap()
    assert error.value.index == 20


def test_dls_step_solves_the_damped_normal_equations() -> None:
    rng = np.random.default_rng(0)
    jacobian, error = rng.normal(size=(6, 6)), rng.normal(size=6)
    np.testing.assert_allclose(dls_step(jacobian, error, 0.0), np.linalg.solve(jacobian, error))
    damped = dls_step(jacobian, error, 0.5)
    expected = np.linalg.solve(jacobian.T @ jacobian + 0.5 * np.eye(6), jacobian.T @ error)
    np.testing.assert_allclose(damped, expected)


def test_diagnose_classifies_limits_and_singularities() -> None:
    options = IKOptions()
    lower, upper = -np.ones(6), np.ones(6)
    error = np.array([1.0, 0, 0, 0, 0, 0])
    jacobian = np.eye(6)
    q_at_limit = np.array([1.0, 0, 0, 0, 0, 0])  # the error pushes joint 0 further up
    assert diagnose(jacobian, error, q_at_limit, lower, upper, options) is IKStatus.JOINT_LIMIT
    singular = np.eye(6)
    singular[0, 0] = 0.0
    assert diagnose(singular, error, np.zeros(6), lower, upper, options) is IKStatus.SINGULAR
    assert diagnose(jacobian, error, np.zeros(6), lower, upper, options) is IKStatus.UNREACHABLE

"""Every result the science layer hands back follows one convention: ``ok`` (bool) says whether
it succeeded and ``reason`` (str) says why not (docs/architecture.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raven_bridge.robot.bimanual import InstrumentTargets, solve_bimanual
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.trajectory_checks import TrajectoryRejectedError, check_trajectory
from suture_planner import PlanningConstraints, TissueGeometry, plan
from suture_planner.core.paper import PAPER_TISSUE


def _assert_convention(result, ok: bool) -> None:
    assert result.ok is ok
    assert isinstance(result.reason, str)
    assert bool(str(result.reason)) or ok, "a failed result must say why"


def test_plans_say_ok_and_why_not() -> None:
    _assert_convention(plan(PAPER_TISSUE), ok=True)
    assert plan(PAPER_TISSUE).reason == ""
    impossible = plan(TissueGeometry(math.pi, 16.0, 5.5),
                      constraints=PlanningConstraints(min_grasp_length=500.0))
    _assert_convention(impossible, ok=False)
    assert "infeasible" in impossible.reason


@pytest.fixture(scope="module")
def arm() -> RavenArm:
    return RavenArm("right")


def test_ik_results_say_ok_and_why_not(arm: RavenArm) -> None:
    reachable = arm.fk(arm.home)
    _assert_convention(arm.ik(reachable), ok=True)
    far = reachable.copy()
    far[:3, 3] += (2.0, 0.0, 0.0)  # two metres away: beyond any insertion
    _assert_convention(arm.ik(far), ok=False)


def test_bimanual_results_say_ok_and_why_not(arm: RavenArm) -> None:
    left = RavenArm("left")
    times = np.array([0.0, 0.1])
    poses = {name: np.stack([a.fk_base(a.home, "needle_grasp")] * 2)
             for name, a in (("left", left), ("right", arm))}
    held = np.ones(2, dtype=bool)
    targets = {name: InstrumentTargets(poses[name], held) for name in poses}
    _assert_convention(solve_bimanual({"left": left, "right": arm}, targets, times), ok=True)
    poses["left"][1, :3, 3] += (2.0, 0.0, 0.0)
    targets["left"] = InstrumentTargets(poses["left"], held)
    failed = solve_bimanual({"left": left, "right": arm}, targets, times)
    _assert_convention(failed, ok=False)


def test_a_refused_trajectory_carries_its_reason(arm: RavenArm) -> None:
    names = list(arm.joint_names)
    with pytest.raises(TrajectoryRejectedError) as refused:
        check_trajectory(names, [0.0, -1.0], [list(arm.home)] * 2, [], arm_limits(arm),
                         arm.home)
    assert isinstance(refused.value.reason, str) and refused.value.reason
    assert refused.value.reason == str(refused.value)


def arm_limits(arm: RavenArm):
    from raven_bridge.robot.trajectory_checks import JointLimits

    return JointLimits(tuple(arm.joint_names), arm.lower, arm.upper, arm.velocity_limit)


def test_wound_estimates_say_ok_and_why_not() -> None:
    from suture_planner.core.perception.phantom import PhantomSpec, make_phantom
    from suture_planner.core.perception.wound_estimate import estimate_wound

    cloud = make_phantom(PhantomSpec(point_count=20_000)).points_mm
    _assert_convention(estimate_wound(cloud, "raven_base"), ok=True)
    flat = np.column_stack((np.random.default_rng(0).uniform(-10, 10, (5000, 2)),
                            np.zeros(5000)))
    refused = estimate_wound(flat, "raven_base")
    _assert_convention(refused, ok=False)
    assert "no gap" in refused.reason

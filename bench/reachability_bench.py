"""Benchmark: robot-aware wound planning against "plan first, IK after", over the work cell.

Prints figures; it is not a test.

1. Speed: wall and CPU time of a robot-aware plan of the straight example wound (4 stitches,
   built-in catalogue), median and p95 over ``--runs`` runs (one RobotCell, built once).
2. Reachability map: ``--poses`` single-stitch wounds (the paper's tissue) at seeded random
   poses around the work cell's wound pose (position within +-4 cm, tilt +-20 deg, turn about
   the normal +-30 deg). Each is planned both ways:

   * robot-aware: :func:`plan_wound` (one stitch); executable if it says so;
   * plan first, IK after: the model's best needle (:func:`plan`), then raven_ik_node's solve
     (:func:`solve_bimanual`, full joint limits, right arm driving as the node's default).

   Every plan returned as executable is then checked as the robot would: raven_ik_node's solve
   (solve_bimanual on the plan's trajectory with its driving arm) and the mock driver's
   acceptance of each arm's joint trajectory (trajectory_checks.check_trajectory: limits and
   speeds). A plan returned as executable that either refuses is a false positive.

Usage: python bench/reachability_bench.py [--runs N] [--poses N] [--seed S] [--figure PNG]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from raven_bridge.robot.bimanual import InstrumentTargets, solve_bimanual
from raven_bridge.robot.joints import ARMS, LOWER, UPPER, VELOCITY_LIMIT
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.trajectory_checks import (
    JointLimits,
    TrajectoryRejectedError,
    check_trajectory,
)
from suture_planner.apps.wound_report import load_wound_file
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.reachability import RobotCell
from suture_planner.core.trajectory import (
    NeedleTrajectory,
    generate_needle_trajectory,
    in_parent_frame,
)
from suture_planner.core.workcell import default_wound_pose
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import plan_wound

ROOT = Path(__file__).resolve().parents[1]


def machine() -> str:
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    cpu = platform.processor() or platform.machine()
    return (f"machine: nproc {len(os.sched_getaffinity(0))}, {cpu}, python "
            f"{platform.python_version()}; load average {load}")


def speed(runs: int) -> None:
    wound = load_wound_file(ROOT / "config" / "wound_straight.yaml")
    cell = RobotCell()
    plan_wound(wound, constraints=PAPER_CONSTRAINTS, cell=cell)  # warm the caches once
    wall, cpu = [], []
    for _ in range(runs):
        started, started_cpu = time.perf_counter(), time.process_time()
        result = plan_wound(wound, constraints=PAPER_CONSTRAINTS, cell=cell)
        wall.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    assert result.success, result.message
    print(f"robot-aware plan of the 4-stitch straight wound ({result.needle.name}, "
          f"{result.ik_checks} arm checks): wall median {np.median(wall) * 1e3:.0f} ms, p95 "
          f"{np.percentile(wall, 95) * 1e3:.0f} ms; CPU median {np.median(cpu) * 1e3:.0f} ms "
          f"over {runs} runs")


def random_poses(count: int, seed: int) -> np.ndarray:
    """Wound frames (count, 4, 4, mm) around the work cell's: position, tilt, turn."""
    rng = np.random.default_rng(seed)
    base = default_wound_pose()
    poses = np.empty((count, 4, 4))
    for k in range(count):
        tilt, turn = np.radians(rng.uniform(-20, 20)), np.radians(rng.uniform(-30, 30))
        tilt_about_base_y = _rotation([0.0, 1.0, 0.0], tilt)
        turn_about_normal = _rotation([0.0, 0.0, 1.0], turn)
        pose = np.eye(4)
        pose[:3, :3] = tilt_about_base_y @ base[:3, :3] @ turn_about_normal
        pose[:3, 3] = (base[:3, 3] + rng.uniform(-0.04, 0.04, 3)) * 1000
        poses[k] = pose
    return poses


def _rotation(axis, angle: float) -> np.ndarray:
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]], dtype=float)
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@dataclass
class Verdict:
    executable: bool
    false_positive: bool = False
    why: str = ""


def robot_refuses(arms: dict[str, RavenArm], trajectory_mm: NeedleTrajectory,
                  driver: str) -> str:
    """Why raven_ik_node or the mock driver would refuse this trajectory (raven_base, mm)."""
    receiver = next(a for a in ARMS if a != driver)
    metres = {}
    for role, poses, grasping in (
            (driver, trajectory_mm.driver_grasp_poses, trajectory_mm.driver_grasping),
            (receiver, trajectory_mm.receiver_grasp_poses, trajectory_mm.receiver_grasping)):
        scaled = poses.copy()
        scaled[:, :3, 3] /= 1000
        metres[role] = InstrumentTargets(scaled, grasping)
    solved = solve_bimanual(arms, metres, trajectory_mm.times)
    if not solved.success:
        return f"IK node: {solved.failed_arm} at {solved.failed_index}: {solved.reason}"
    for arm in ARMS:
        limits = JointLimits(arms[arm].joint_names, LOWER, UPPER, VELOCITY_LIMIT)
        q = solved.q[arm]
        try:
            check_trajectory(list(limits.names), list(solved.times), q.tolist(), [], limits,
                             start=q[0])
        except TrajectoryRejectedError as error:
            return f"driver: {arm}: {error}"
    return ""


def robot_aware(cell: RobotCell, arms, frame: np.ndarray) -> Verdict:
    along, normal, origin = frame[:3, 1], frame[:3, 2], frame[:3, 3]
    wound = Wound(points_mm=[origin - along, origin + along], normal=normal,
                  tissue_angle=PAPER_TISSUE.tissue_angle,
                  entry_exit_distance_mm=PAPER_TISSUE.entry_exit_distance,
                  wound_width_mm=PAPER_TISSUE.wound_width, count=1)
    result = plan_wound(wound, constraints=PAPER_CONSTRAINTS, cell=cell)
    if not result.success:
        return Verdict(False)
    (stitch,) = result.stitches
    why = robot_refuses(arms, in_parent_frame(stitch.trajectory, stitch.frame),
                        stitch.driver_arm)
    return Verdict(not why, bool(why), why)


def plan_first(arms, model_trajectory: NeedleTrajectory, frame: np.ndarray) -> Verdict:
    trajectory = in_parent_frame(model_trajectory, frame)
    why = robot_refuses(arms, trajectory, "right")
    # "Plan first" returns every model-feasible plan as executable: a refusal is a false one.
    return Verdict(not why, bool(why), why)


def sweep(count: int, seed: int, figure: Path | None) -> None:
    cell = RobotCell()
    arms = {arm: RavenArm(arm) for arm in ARMS}
    frames = random_poses(count, seed)
    # The model's plan does not depend on the pose: "plan first" plans once.
    model_plan = plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS)
    model_trajectory = generate_needle_trajectory(model_plan)
    verdicts = {"robot-aware": [], "plan first, IK after": []}
    started = time.perf_counter()
    for frame in frames:
        verdicts["robot-aware"].append(robot_aware(cell, arms, frame))
        verdicts["plan first, IK after"].append(plan_first(arms, model_trajectory, frame))
    elapsed = time.perf_counter() - started
    print(f"reachability map: {count} wound poses (seed {seed}) in {elapsed:.0f} s")
    for name, results in verdicts.items():
        executable = sum(v.executable for v in results)
        false = [v for v in results if v.false_positive]
        print(f"  {name}: executable {executable}/{count} ({100 * executable / count:.1f} %), "
              f"false positives {len(false)}")
        for verdict in false[:3] if name == "robot-aware" else ():
            print(f"    {verdict.why}")
    if figure is not None:
        draw(frames, verdicts, figure)
        print(f"wrote {figure}")


def draw(frames: np.ndarray, verdicts: dict[str, list[Verdict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), sharey=True)
    x, y = frames[:, 0, 3], frames[:, 1, 3]
    for ax, (name, results) in zip(axes, verdicts.items(), strict=True):
        ok = np.array([v.executable for v in results])
        false = np.array([v.false_positive for v in results])
        ax.scatter(x[ok], y[ok], c="tab:green", s=18, label="executable")
        ax.scatter(x[~ok & ~false], y[~ok & ~false], c="lightgray", s=18,
                   label="answered not executable")
        ax.scatter(x[false], y[false], c="tab:red", marker="x", s=24,
                   label="false positive (robot refuses)")
        ax.set_title(f"{name}: {ok.sum()}/{len(ok)} executable, {false.sum()} false")
        ax.set_xlabel("wound x in raven_base [mm] (forward)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("wound y in raven_base [mm] (left arm +)")
    axes[0].legend(loc="lower left", fontsize=8)
    fig.suptitle("Single-stitch wounds around the work cell's wound pose (position +-4 cm, "
                 "tilt +-20 deg, turn +-30 deg)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=15, help="timed plans of the wound (15)")
    parser.add_argument("--poses", type=int, default=200, help="wound poses swept (200)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--figure", type=Path, help="write the map (PNG) here")
    args = parser.parse_args()
    print(machine())
    speed(args.runs)
    if args.poses > 0:
        sweep(args.poses, args.seed, args.figure)


if __name__ == "__main__":
    main()

"""Regenerate docs/img/trajectory_frames.png from suture_planner.core.trajectory (paper case).

Run from the repository root: `python -m docs.make_trajectory_figure`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from suture_planner.core.model import (
    PlanningConstraints,
    TissueGeometry,
    entry_exit_points,
    evaluate,
)
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.trajectory import (
    NeedleTrajectory,
    Phase,
    generate_needle_trajectory,
)

OUTPUT = Path(__file__).resolve().parent / "img" / "trajectory_frames.png"
PHASE_COLOURS = {
    Phase.APPROACH: "tab:gray",
    Phase.BITE: "black",
    Phase.DRIVE: "tab:blue",
    Phase.HANDOFF: "tab:purple",
    Phase.EXTRACTION: "tab:orange",
    Phase.RELEASE: "tab:green",
}


@dataclass(frozen=True)
class _Needle:
    radius_mm: float
    arc_angle: float


@dataclass(frozen=True)
class _Plan:
    needle: _Needle
    center_mm: np.ndarray
    entry_point_mm: np.ndarray
    exit_point_mm: np.ndarray
    constraints: PlanningConstraints


def paper_plan() -> tuple[_Plan, TissueGeometry]:
    """Table I geometry with the CTX needle at s0 = 0, l0 = 7.97 mm."""
    tissue = PAPER_TISSUE
    constraints = PlanningConstraints(10.0, 8.0)
    d_c = 48 / (math.pi / 2)
    evaluation = evaluate(tissue, constraints, 0.0, 7.97, d_c, 0.5)
    entry, exit_ = entry_exit_points(
        tissue, float(evaluation.entry_offset), float(evaluation.exit_offset)
    )
    plan = _Plan(_Needle(d_c / 2, math.pi), np.array([0.0, 7.97]), entry, exit_, constraints)
    return plan, tissue


def _plane(points_w: np.ndarray) -> np.ndarray:
    return points_w[..., [0, 2]]


def _draw_tissue(axes: plt.Axes, tissue: TissueGeometry) -> None:
    half, phi = tissue.entry_exit_distance / 2, tissue.phi
    edge_x, edge_y = tissue.wound_width / 2, tissue.edge_height
    far = 24.0
    outer_y = -(far - half) * math.tan(phi)
    outline = np.array(
        [
            [far, outer_y],
            [edge_x, edge_y],
            [edge_x, 0.5 * edge_y],
            [-edge_x, 0.5 * edge_y],
            [-edge_x, edge_y],
            [-far, outer_y],
            [-far, -22.0],
            [far, -22.0],
        ]
    )
    axes.fill(*outline.T, color="mistyrose", edgecolor="indianred", zorder=0)
    axes.text(15, -12, "tissue", color="indianred")
    axes.text(0, edge_y + 0.8, "wound", ha="center", fontsize=8, color="indianred")


def _arrow(axes: plt.Axes, start: np.ndarray, vector: np.ndarray, colour: str, label: str) -> None:
    axes.annotate(
        "", xy=start + vector, xytext=start, arrowprops={"arrowstyle": "->", "color": colour}
    )
    axes.text(*(start + 1.15 * vector), label, color=colour, ha="center", va="center")


def _draw_needle(axes: plt.Axes, trajectory: NeedleTrajectory, index: int, **style: object) -> None:
    length = trajectory.needle_radius_mm * trajectory.needle_arc_angle
    arc = np.array(
        [trajectory.needle_point_positions(s)[index] for s in np.linspace(0.0, length, 80)]
    )
    axes.plot(*_plane(arc).T, **style)
    axes.plot(*_plane(arc[0]), marker="o", ms=3, color=style.get("color", "k"))


def _draw_grasp(axes: plt.Axes, pose: np.ndarray, name: str, grasping: bool) -> None:
    origin = _plane(pose[:3, 3])
    colour = "tab:purple" if grasping else "0.55"
    axes.plot(*origin, marker="$\\otimes$", ms=11, color=colour)
    _arrow(axes, origin, 4 * _plane(pose[:3, 1]), "tab:red", "$y_G$")
    _arrow(axes, origin, 4 * _plane(pose[:3, 2]), "tab:green", "$z_G$")
    state = "grasps" if grasping else "waits (open)"
    axes.text(origin[0], origin[1] - 2.4, f"{name} {state}", ha="center", fontsize=8, color=colour)


def _setup_plane(axes: plt.Axes, trajectory: NeedleTrajectory, plan, tissue, title: str) -> None:
    _draw_tissue(axes, tissue)
    centre = plan.center_mm
    turn = np.linspace(0.0, 2 * math.pi, 200)
    radius = trajectory.needle_radius_mm
    axes.plot(
        centre[0] + radius * np.cos(turn),
        centre[1] + radius * np.sin(turn),
        color="0.85",
        lw=0.8,
        zorder=1,
    )
    for point, label in ((plan.entry_point_mm, "$I_a$"), (plan.exit_point_mm, "$O_a$")):
        axes.plot(*point, "kx")
        axes.text(point[0], point[1] - 2.2, label, ha="center")
    half = tissue.entry_exit_distance / 2
    axes.plot([half, -half], [0, 0], "k+", ms=8)
    axes.text(half, 0.8, "$I_d$", ha="center", fontsize=8)
    axes.text(-half, 0.8, "$O_d$", ha="center", fontsize=8)
    _arrow(axes, np.zeros(2), np.array([5.0, 0.0]), "k", "$x_W$")
    _arrow(axes, np.zeros(2), np.array([0.0, 5.0]), "k", "$z_W$")
    axes.text(-23, 27.5, "$y_W$, $z_N$, $x_G$: into the page", fontsize=8)
    axes.set_aspect("equal")
    axes.set_xlim(-24, 24)
    axes.set_ylim(-20, 30)
    axes.set_xlabel("wound x (mm), toward the entry side")
    axes.set_ylabel("wound z (mm), out of the tissue")
    axes.set_title(title)


def draw_bite(axes: plt.Axes, trajectory: NeedleTrajectory, plan, tissue) -> None:
    _setup_plane(axes, trajectory, plan, tissue, "BITE (psi = 0): needle frame N")
    bite = trajectory.phase_slices()[Phase.BITE].start
    _draw_needle(axes, trajectory, bite, color="tab:blue", lw=2.5)
    pose = trajectory.needle_poses[bite]
    centre = _plane(pose[:3, 3])
    _arrow(axes, centre, 8 * _plane(pose[:3, 0]), "tab:blue", "$x_N$ (to tip)")
    _arrow(axes, centre, 8 * _plane(pose[:3, 1]), "tab:blue", "$y_N$")
    axes.plot(*centre, marker="$\\otimes$", ms=12, color="tab:blue")
    axes.text(centre[0] - 1.2, centre[1] + 1.0, "C", ha="right", color="tab:blue")
    turn = np.linspace(math.radians(150), math.radians(30), 30)
    ring = centre[:, None] + 4.5 * np.vstack((np.cos(turn), np.sin(turn)))
    axes.plot(*ring, color="tab:blue", lw=1)
    axes.annotate(
        "", xy=ring[:, -1], xytext=ring[:, -4], arrowprops={"arrowstyle": "->", "color": "tab:blue"}
    )
    axes.text(
        centre[0], centre[1] + 5.5, "+psi about $z_N$", ha="center", color="tab:blue", fontsize=9
    )
    tip = _plane(trajectory.tip_positions()[bite])
    axes.text(tip[0] + 1.0, tip[1] + 1.5, "tip", fontsize=8)
    _draw_grasp(axes, trajectory.driver_grasp_poses[bite], "driver", True)
    _draw_grasp(axes, trajectory.receiver_grasp_poses[bite], "receiver", False)


def draw_handoff(axes: plt.Axes, trajectory: NeedleTrajectory, plan, tissue) -> None:
    _setup_plane(axes, trajectory, plan, tissue, "HANDOFF: tip out of $O_a$ by $l_{ins}$")
    handoff = trajectory.phase_slices()[Phase.HANDOFF].start
    _draw_needle(axes, trajectory, handoff, color="tab:purple", lw=2.5)
    _draw_grasp(axes, trajectory.driver_grasp_poses[handoff], "driver", True)
    _draw_grasp(axes, trajectory.receiver_grasp_poses[handoff], "receiver", True)
    tail = _plane(trajectory.tail_positions()[handoff])
    tip = _plane(trajectory.tip_positions()[handoff])
    axes.text(tail[0] + 1.0, tail[1] + 1.0, "tail", fontsize=8)
    axes.text(tip[0] - 1.0, tip[1] + 1.0, "tip", fontsize=8, ha="right")


def draw_timeline(axes: plt.Axes, trajectory: NeedleTrajectory) -> None:
    for phase, section in trajectory.phase_slices().items():
        axes.plot(
            trajectory.times[section],
            np.degrees(trajectory.rotation_angle[section]),
            ".",
            ms=3,
            color=PHASE_COLOURS[phase],
            label=f"{int(phase)} {phase.name}",
        )
    for row, (flags, name) in enumerate(
        (
            (trajectory.driver_grasping, "driver grasps"),
            (trajectory.receiver_grasping, "receiver grasps"),
        )
    ):
        level = -30 - 20 * row
        axes.fill_between(
            trajectory.times, level - 6, level + 6, where=flags, color="0.6", step="mid"
        )
        axes.text(0.3, level, name, va="center", fontsize=8)
    for angle, label in (
        (trajectory.tip_exit_angle, "tip at $O_a$"),
        (trajectory.handoff_angle, "tip out by $l_{ins}$"),
    ):
        axes.axhline(math.degrees(angle), color="0.8", lw=0.8)
        axes.text(
            trajectory.times[-1], math.degrees(angle), label, ha="right", va="bottom", fontsize=8
        )
    axes.set_xlabel("time (s), default options")
    axes.set_ylabel("needle rotation psi (deg)")
    axes.set_title("Phases and grasp flags")
    axes.legend(loc="upper left", fontsize=8, markerscale=4)


def main() -> None:
    plan, tissue = paper_plan()
    trajectory = generate_needle_trajectory(plan)
    figure, (bite_axes, handoff_axes, time_axes) = plt.subplots(1, 3, figsize=(19, 6.5))
    draw_bite(bite_axes, trajectory, plan, tissue)
    draw_handoff(handoff_axes, trajectory, plan, tissue)
    draw_timeline(time_axes, trajectory)
    figure.tight_layout()
    OUTPUT.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(OUTPUT, dpi=120)
    print(f"wrote {OUTPUT}")


if __name__ == "__main__":
    main()

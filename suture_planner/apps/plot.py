"""Suture-plane figure of a plan: tissue, wound, desired/actual points, needle poses, depth."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from suture_planner.core.optimizer import PlanResult


def _needle_arc(center: np.ndarray, radius: float, tip_angle: float, arc: float,
                samples: int = 80) -> np.ndarray:
    """Points of the needle from tip back to tail (angles measured from straight down)."""
    omega = tip_angle + np.linspace(0.0, arc, samples)
    return np.stack([center[0] + radius * np.sin(omega), center[1] - radius * np.cos(omega)])


def _draw_tissue(ax, result: PlanResult, reach: float) -> None:
    tissue = result.tissue
    h_e, w = tissue.edge_height, 0.5 * tissue.wound_width
    for sign, surface in zip((1.0, -1.0), tissue.surfaces(), strict=True):
        # From the wound edge outward to |x| = reach, along the surface line.
        overhang = (reach - abs(surface.desired[0])) / abs(surface.toward_wound[0])
        line = surface.polyline(overhang)
        ax.plot(line[:, 0], line[:, 1], color="saddlebrown", lw=2,
                label="tissue surface" if sign > 0 else None)
        ax.fill_between(line[:, 0], line[:, 1], -reach, color="peachpuff", alpha=0.6, lw=0)
    ax.fill_between([-w, w], h_e, -reach, color="peachpuff", alpha=0.6, lw=0)
    for edge in tissue.edges():
        ax.plot([edge[0], edge[0]], [h_e, h_e - 1.5], color="firebrick", lw=1.5)
    ax.plot([], [], color="firebrick", lw=1.5, label="wound edges")
    desired = tissue.desired_points()
    ax.plot(desired[:, 0], desired[:, 1], "kx", ms=8, mew=2, label="desired entry/exit")


def plot_plan(result: PlanResult, path: str | Path) -> Path:
    """Draw ``result`` in the suture plane (bite, hand-off, extraction) and save to ``path``."""
    tissue = result.tissue
    reach = max(1.5 * tissue.entry_exit_distance, 10.0)
    if not (result.feasible and result.needle is not None):
        fig, ax = plt.subplots(figsize=(6, 5))
        _draw_tissue(ax, result, reach)
        ax.set_title("infeasible: " + result.message[:60], fontsize=8)
        ax.set_aspect("equal")
        ax.legend(fontsize=7)
    else:
        c, needle, params = result.center_mm, result.needle, result.parameters
        r, arc = needle.radius_mm, needle.arc_angle
        omega_in = 0.5 * math.pi - tissue.phi - (params.beta_in - 0.5 * math.pi)
        omega_out = (params.beta_out - 0.5 * math.pi) - (0.5 * math.pi - tissue.phi)
        theta = omega_in - omega_out
        # The tip leads clockwise (decreasing angle). Bite: tip at Ia. Hand-off: the arc in
        # the tissue is centred on the needle (l_g outside on each side). Extraction: tail at Oa.
        poses = (("bite", omega_in), ("hand-off", omega_out - 0.5 * (arc - theta)),
                 ("extraction", omega_out - arc))
        fig, axes = plt.subplots(1, 3, figsize=(15, 5.5), sharey=True)
        circle = _needle_arc(c, r, 0.0, 2.0 * math.pi, 200)
        bottom = c[1] - r
        for ax, (label, tip) in zip(axes, poses, strict=True):
            _draw_tissue(ax, result, reach)
            ax.plot(circle[0], circle[1], ":", color="grey", lw=1, label="needle path")
            pts = _needle_arc(c, r, tip, arc)
            ax.plot(pts[0], pts[1], color="tab:blue", lw=3, label="needle")
            ax.plot(pts[0, 0], pts[1, 0], "^", color="tab:blue", ms=7, label="needle tip")
            ax.plot(*result.entry_point_mm, "o", color="tab:red", ms=6,
                    label="actual entry/exit")
            ax.plot(*result.exit_point_mm, "o", color="tab:red", ms=6)
            ax.plot(*c, "+", color="k", ms=10)
            ax.set_title(f"{label}")
            ax.set_aspect("equal")
            ax.set_xlim(-max(reach, r + abs(c[0]) + 2), max(reach, r + abs(c[0]) + 2))
            ax.set_ylim(min(bottom, 0.0) - 3.0, max(c[1] + r, tissue.edge_height) + 3.0)
            ax.set_xlabel("x (mm), entry side positive")
            ax.grid(alpha=0.3)
        axes[1].annotate("", xy=(c[0], bottom), xytext=(c[0], tissue.edge_height),
                         arrowprops=dict(arrowstyle="<->", color="k"))
        axes[1].text(c[0] + 0.5, 0.5 * (bottom + tissue.edge_height),
                     f"d_h = {params.d_h:.2f} mm", fontsize=9)
        axes[0].set_ylabel("y (mm)")
        axes[0].legend(loc="upper left", fontsize=7)
        fig.suptitle(f"{needle.name}: d_c = {needle.diameter_mm:.2f} mm, s0 = {c[0]:.2f} mm, "
                     f"l0 = {c[1]:.2f} mm, l_g = {result.grasp_length_mm:.2f} mm, "
                     f"cost {result.cost:.3f}")
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path

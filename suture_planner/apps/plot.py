"""Suture-plane figure of a plan: tissue, wound, desired/actual points, needle poses, depth.

Also the figures' shared style: colour-blind-safe colours (Okabe & Ito's palette for the roles,
Paul Tol's "muted" scheme for the trials) and the suture parameters named in words.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from suture_planner.core.catalog import NeedleSpec
from suture_planner.core.model import entry_exit_points, evaluate
from suture_planner.core.optimizer import PlanResult

#: Colours by role, from Okabe & Ito's colour-blind-safe palette ("Color Universal Design").
COLOURS = {"needle": "#0072B2", "measured": "#D55E00", "desired": "#009E73",
           "simulation": "#CC79A7", "paper": "#E69F00", "trials": "#56B4E9",
           "planned": "#000000", "tissue": "#8C510A", "tissue_fill": "#F6E8C3",
           "wound": "#543005"}
#: Trial colours: Paul Tol's colour-blind-safe "muted" scheme (9 distinct colours).
TRIAL_COLOURS = ("#332288", "#88CCEE", "#44AA99", "#117733", "#999933", "#DDCC77",
                 "#CC6677", "#882255", "#AA4499")
#: The six suture parameters in words, with their symbol.
PARAMETER_TITLES = {"beta_in": "entry angle β_in", "e_in": "entry error e_in",
                    "d_h": "depth d_h", "s_n": "symmetry offset s_n",
                    "beta_out": "exit angle β_out", "e_out": "exit error e_out"}
X_LABEL = "across the wound x [mm] (entry side > 0)"
Y_LABEL = "height y [mm] (out of the tissue > 0)"


def _needle_arc(center: np.ndarray, radius: float, tip_angle: float, arc: float,
                samples: int = 80) -> np.ndarray:
    """Points of the needle from tip back to tail (angles measured from straight down)."""
    omega = tip_angle + np.linspace(0.0, arc, samples)
    return np.stack([center[0] + radius * np.sin(omega), center[1] - radius * np.cos(omega)])


def _draw_tissue(ax, result: PlanResult, reach: float, bottom: float | None = None) -> None:
    """Tissue surfaces and fill down to ``bottom`` (default -reach), wound edges, and the
    desired entry and exit points, labelled (from TissueGeometry's surfaces, edges, points)."""
    tissue = result.tissue
    bottom = -reach if bottom is None else bottom
    lines = []
    for surface in tissue.surfaces():  # entry side, then exit side
        # From |x| = reach to the wound edge, along the surface line.
        overhang = (reach - abs(surface.desired[0])) / abs(surface.toward_wound[0])
        lines.append(surface.polyline(overhang))
    outline = np.vstack([lines[0], lines[1][::-1]])  # entry outer ... edge, exit edge ... outer
    ax.fill([*outline[:, 0], outline[-1, 0], outline[0, 0]], [*outline[:, 1], bottom, bottom],
            color=COLOURS["tissue_fill"], lw=0)
    for i, line in enumerate(lines):
        ax.plot(line[:, 0], line[:, 1], color=COLOURS["tissue"], lw=2,
                label="tissue surface" if i == 0 else None)
    for edge in tissue.edges():
        ax.plot([edge[0], edge[0]], [edge[1], edge[1] - 1.5], color=COLOURS["wound"], lw=1.5)
    ax.plot([], [], color=COLOURS["wound"], lw=1.5, label="wound edges")
    desired = tissue.desired_points()
    ax.plot(desired[:, 0], desired[:, 1], "x", color=COLOURS["desired"], ms=9, mew=2.5,
            label="desired entry / exit")
    for point, name in zip(desired, ("entry", "exit"), strict=True):
        ax.annotate(name, tuple(point), xytext=(0, -16), textcoords="offset points",
                    ha="center", fontsize=9, color=COLOURS["desired"], fontweight="bold")


def _infeasible(result: PlanResult, reach: float):
    fig, ax = plt.subplots(figsize=(6, 5), layout="constrained")
    _draw_tissue(ax, result, reach)
    ax.set_title("infeasible: " + result.message[:60], fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(Y_LABEL)
    ax.legend(fontsize=7)
    return fig


def _needle_poses(result: PlanResult) -> tuple[tuple[str, float], ...]:
    """Tip angle of the needle at bite, hand-off and extraction (from straight down, rad)."""
    tissue, params, arc = result.tissue, result.parameters, result.needle.arc_angle
    omega_in = 0.5 * math.pi - tissue.phi - (params.beta_in - 0.5 * math.pi)
    omega_out = (params.beta_out - 0.5 * math.pi) - (0.5 * math.pi - tissue.phi)
    theta = omega_in - omega_out
    # The tip leads clockwise (decreasing angle). Bite: tip at Ia. Hand-off: the arc in
    # the tissue is centred on the needle (l_g outside on each side). Extraction: tail at Oa.
    return (("bite", omega_in), ("hand-off", omega_out - 0.5 * (arc - theta)),
            ("extraction", omega_out - arc))


def _draw_spread(ax, result: PlanResult) -> None:
    """The predicted band of actual entry and exit points (drawn offsets along the surfaces)."""
    p = result.prediction
    if p is None:
        return
    entry, exit_ = entry_exit_points(result.tissue, p.entry_offsets, p.exit_offsets)
    for points, label in ((entry, "predicted entry/exit spread"), (exit_, None)):
        ax.scatter(points[0], points[1], s=6, color="darkorange", alpha=0.3, lw=0,
                   label=label, zorder=5)


def _success_label(result: PlanResult) -> str:
    p = result.prediction
    if p is None:
        return ""
    text = f"; P(success) {p.success_probability:.2f}"
    if result.robust is not None:
        text += " (robust" + ("" if result.robust.reached else ", target not reached") + ")"
    return text


def _stitch(result: PlanResult, reach: float):
    tissue, c, needle = result.tissue, result.center_mm, result.needle
    r = needle.radius_mm
    half_width = max(reach, r + abs(c[0]) + 2)
    y_low = min(c[1] - r, 0.0) - 3.0
    y_high = max(c[1] + r, tissue.edge_height) + 3.0
    # Panels as tall as the data: no empty band between title and axes.
    fig, axes = plt.subplots(1, 3, sharey=True, layout="constrained",
                             figsize=(15, 15 / 3 * (y_high - y_low) / (2 * half_width) + 1.0))
    circle = _needle_arc(c, r, 0.0, 2.0 * math.pi, 200)
    for ax, (label, tip) in zip(axes, _needle_poses(result), strict=True):
        _draw_tissue(ax, result, half_width, bottom=y_low)
        ax.plot(circle[0], circle[1], ":", color=COLOURS["needle"], lw=1, label="needle path")
        pts = _needle_arc(c, r, tip, needle.arc_angle)
        ax.plot(pts[0], pts[1], color=COLOURS["needle"], lw=3, label="needle")
        ax.plot(pts[0, 0], pts[1, 0], "^", color=COLOURS["needle"], ms=8, label="needle tip")
        ax.plot(*np.stack([result.entry_point_mm, result.exit_point_mm]).T, "o",
                color=COLOURS["measured"], ms=7, label="planned entry / exit")
        _draw_spread(ax, result)
        ax.plot(*c, "+", color="k", ms=10, label="needle centre (s0, l0)")
        ax.set_title(label)
        ax.set_aspect("equal")
        ax.set_xlim(-half_width, half_width)
        ax.set_ylim(y_low, y_high)
        ax.set_xlabel(X_LABEL)
        ax.grid(alpha=0.3)
    bottom = c[1] - r
    axes[1].annotate("", xy=(c[0], bottom), xytext=(c[0], tissue.edge_height),
                     arrowprops=dict(arrowstyle="<->", color="k"))
    axes[1].text(c[0] + 0.5, bottom + 0.25 * (tissue.edge_height - bottom),
                 f"d_h = {result.parameters.d_h:.2f} mm", fontsize=9)
    axes[0].set_ylabel(Y_LABEL)
    axes[0].legend(loc="upper left", fontsize=7)
    fig.suptitle(f"{needle.name}: needle diameter d_c = {needle.diameter_mm:.2f} mm, centre "
                 f"s0 = {c[0]:.2f} mm, l0 = {c[1]:.2f} mm; grasp length l_g = "
                 f"{result.grasp_length_mm:.2f} mm; cost {result.cost:.3f}"
                 + _success_label(result))
    fig.supxlabel("s0: needle centre across the wound, from its midline;  l0: centre height "
                  "above the desired entry and exit points;  l_g: needle length outside the "
                  "tissue on each side at the hand-off;\nd_h: depth of the needle's lowest "
                  "point below the wound edges;  cost: the weighted sum of the six normalised "
                  "parameter errors (0 = every parameter at its ideal).", fontsize=8)
    return fig


def _ranked(result: PlanResult, count: int) -> list[tuple[NeedleSpec, float, np.ndarray]]:
    """The best ``count`` needles of distinct geometry: (needle, cost, centre)."""
    ranked, seen = [], set()
    for needle, cost, center in [(result.needle, result.cost, result.center_mm)] + [
            (a.needle, a.cost, a.center_mm) for a in result.alternatives]:
        if needle.geometry not in seen and len(ranked) < count:
            seen.add(needle.geometry)
            ranked.append((needle, cost, center))
    return ranked


def _draw_needle_choice(ax, result: PlanResult, rank: int, needle: NeedleSpec, cost: float,
                        center: np.ndarray, limits: tuple[float, float, float]) -> None:
    """One panel: the needle at bite on its path, with the entry and exit it makes."""
    tissue = result.tissue
    ev = evaluate(tissue, result.constraints, center[0], center[1], needle.diameter_mm,
                  needle.shape)
    entry, exit_ = entry_exit_points(tissue, float(ev.entry_offset), float(ev.exit_offset))
    r = needle.radius_mm
    omega_in = 0.5 * math.pi - tissue.phi - (float(ev.beta_in) - 0.5 * math.pi)
    half_width, bottom, top = limits
    _draw_tissue(ax, result, half_width)
    circle = _needle_arc(center, r, 0.0, 2.0 * math.pi, 200)
    ax.plot(circle[0], circle[1], ":", color="grey", lw=1, label="needle path")
    pts = _needle_arc(center, r, omega_in, needle.arc_angle)
    ax.plot(pts[0], pts[1], color="tab:blue", lw=3, label="needle at bite")
    ax.plot(*entry, "o", color="tab:red", ms=6, label="actual entry/exit")
    ax.plot(*exit_, "o", color="tab:red", ms=6)
    ax.plot(*center, "+", color="k", ms=10)
    ax.set_xlim(-half_width, half_width)
    ax.set_ylim(bottom, top)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (mm), entry side positive")
    shape = _shape_text(needle.shape)
    ax.set_title(f"{rank}. {needle.code or needle.name}: {shape}, {needle.arc_length_mm:g} mm"
                 f" (d_c {needle.diameter_mm:.1f} mm)\ncost {cost:.4f}, d_h "
                 f"{tissue.edge_height - (center[1] - r):.2f} mm", fontsize=9)


def _shape_text(shape: float) -> str:
    """``0.375`` -> ``'3/8 circle'``."""
    return f"{Fraction(shape).limit_denominator(64)} circle"


def plot_best_needles(result: PlanResult, path: str | Path, count: int = 3) -> Path:
    """Draw the ``count`` best needles of ``result`` (distinct geometries) side by side, each
    at bite on its own optimal path, and save to ``path``."""
    if not (result.feasible and result.needle is not None):
        return plot_plan(result, path)
    ranked = _ranked(result, count)
    tissue = result.tissue
    limits = (max([1.5 * tissue.entry_exit_distance, 10.0]
                  + [n.radius_mm + abs(c[0]) + 2.0 for n, _, c in ranked]),
              min([0.0] + [c[1] - n.radius_mm for n, _, c in ranked]) - 3.0,
              max([tissue.edge_height] + [c[1] + n.radius_mm for n, _, c in ranked]) + 3.0)
    fig, axes = plt.subplots(1, len(ranked), figsize=(5.5 * len(ranked), 5.5), squeeze=False)
    for rank, (ax, (needle, cost, center)) in enumerate(zip(axes[0], ranked, strict=True), 1):
        _draw_needle_choice(ax, result, rank, needle, cost, center, limits)
    axes[0, 0].set_ylabel("y (mm)")
    axes[0, 0].legend(loc="upper left", fontsize=7)
    fig.suptitle(f"The best {len(ranked)} needles ({result.mode} mode), each at its own "
                 "optimal position")
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_plan(result: PlanResult, path: str | Path) -> Path:
    """Draw ``result`` in the suture plane (bite, hand-off, extraction) and save to ``path``."""
    reach = max(1.5 * result.tissue.entry_exit_distance, 10.0)
    feasible = result.feasible and result.needle is not None
    fig = _stitch(result, reach) if feasible else _infeasible(result, reach)
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path

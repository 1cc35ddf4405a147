"""Figure of a needle selection map: one panel per wound width, a colour per winning needle."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from suture_planner.core.catalog import NeedleSpec
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.selection_map import INVALID, NO_COST, NO_NEEDLE, SelectionMap

_NO_WINNER = {NO_NEEDLE: ("#bdbdbd", "infeasible: no needle of the catalogue fits"),
              NO_COST: ("#636363", "infeasible: no feasible continuous candidate (no cost)"),
              INVALID: ("#ffffff", "no wound: wound width >= entry-exit distance")}


def needle_label(needle: NeedleSpec, needles: tuple[NeedleSpec, ...]) -> str:
    """Legend text: the ordering code, shape and length, and its same-geometry twins."""
    twins = [n.code or n.name for n in needles if n.geometry == needle.geometry and n != needle]
    shape = Fraction(needle.shape).limit_denominator(64)
    text = f"{needle.code or needle.name} ({shape}, {needle.arc_length_mm:g} mm)"
    return text + (f" = {', '.join(twins)}" if twins else "")


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sample values (for pcolormesh)."""
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    middle = 0.5 * (values[1:] + values[:-1])
    return np.r_[2 * values[0] - middle[0], middle, 2 * values[-1] - middle[-1]]


def plot_selection_map(result: SelectionMap, path: str | Path) -> Path:
    """Draw ``result`` to ``path`` (PNG): distance across, tissue angle up, one panel per
    wound width; infeasible cells grey, the paper's case starred."""
    labels = sorted({int(v) for v in np.unique(result.winner)})
    colours = [c for c in plt.get_cmap("tab10").colors + plt.get_cmap("Set3").colors
               if len(set(c)) > 1]  # no greys: grey means "no needle"
    palette = {}
    for k, label in enumerate(v for v in labels if v >= 0):
        palette[label] = colours[k % len(colours)]
    palette.update({label: _NO_WINNER[label][0] for label in labels if label < 0})
    code = {label: i for i, label in enumerate(labels)}
    cmap = ListedColormap([palette[label] for label in labels])
    panels = len(result.wound_widths)
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels + 2.5, 4.8), squeeze=False,
                             sharey=True)
    x_edges = _edges(result.entry_exit_distances)
    y_edges = _edges(np.degrees(result.tissue_angles))
    for ax, width, winners in zip(axes[0], result.wound_widths, result.winner, strict=True):
        index = np.vectorize(code.get)(winners)
        ax.pcolormesh(x_edges, y_edges, index, cmap=cmap, vmin=-0.5, vmax=len(labels) - 0.5)
        ax.set_title(f"wound width {width:g} mm")
        ax.set_xlabel("entry-exit distance l_io (mm)")
        if math.isclose(width, PAPER_TISSUE.wound_width):
            ax.plot(PAPER_TISSUE.entry_exit_distance, math.degrees(PAPER_TISSUE.tissue_angle),
                    "*", color="k", ms=12, label="the paper's case")
            ax.legend(loc="lower right", fontsize=7)
    axes[0, 0].set_ylabel("tissue angle (deg)")
    handles = [Patch(color=palette[label],
                     label=needle_label(result.needles[label], result.needles) if label >= 0
                     else _NO_WINNER[label][1]) for label in labels]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8,
               title="winning needle (code)")
    fig.suptitle(f"Needle selection map, {len(result.needles)} catalogue needles "
                 f"(l_ins {result.constraints.min_grasp_length:g} mm, h_ti "
                 f"{result.constraints.tissue_clearance:g} mm)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path

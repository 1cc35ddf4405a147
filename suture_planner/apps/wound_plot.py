"""A figure of a wound read from a cloud: the cloud, the fitted surfaces, the edges, the line."""

from __future__ import annotations

import numpy as np

from suture_planner.core.perception.wound_estimate import WoundEstimate


def plot_estimate(points_mm: np.ndarray, estimate: WoundEstimate, path: str) -> None:
    """Top view (along the mean normal) and a 3-D view, written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    normal = estimate.normal.mean(axis=0)
    normal /= np.linalg.norm(normal)
    along = estimate.line_mm[-1] - estimate.line_mm[0]
    along -= np.dot(along, normal) * normal
    along /= np.linalg.norm(along)
    across = np.cross(along, normal)
    basis = np.column_stack((across, along, normal))
    centre = estimate.line_mm.mean(axis=0)

    def view(p: np.ndarray) -> np.ndarray:
        return (np.asarray(p) - centre) @ basis

    cloud = view(points_mm[:: max(1, len(points_mm) // 10_000)])
    figure = plt.figure(figsize=(12, 5.5))
    top = figure.add_subplot(1, 2, 1)
    top.scatter(cloud[:, 0], cloud[:, 1], c=cloud[:, 2], s=0.3, cmap="viridis")
    for surface in estimate.surfaces_mm:
        outline = view(np.vstack((surface[:, 0], surface[::-1, 1])))
        top.fill(outline[:, 0], outline[:, 1], alpha=0.15, color="tab:orange")
    for edge, colour, label in ((estimate.entry_edge_mm, "tab:red", "entry edge"),
                                (estimate.exit_edge_mm, "tab:blue", "exit edge")):
        e = view(edge)
        top.plot(e[:, 0], e[:, 1], color=colour, label=label)
    line = view(estimate.wound.points_mm)
    top.plot(line[:, 0], line[:, 1], "k.-", label="stitch line (points)")
    top.set_aspect("equal")
    top.set_xlabel("across (mm)")
    top.set_ylabel("along (mm)")
    top.legend(loc="upper right", fontsize=8)
    top.set_title(f"gamma {np.degrees(estimate.tissue_angle.mean()):.1f} deg, w_w "
                  f"{estimate.wound_width_mm.mean():.2f} mm")
    side = figure.add_subplot(1, 2, 2, projection="3d")
    side.scatter(cloud[:, 0], cloud[:, 1], cloud[:, 2], s=0.2, alpha=0.3, color="grey")
    for surface in estimate.surfaces_mm:
        a, b = view(surface[:, 0]), view(surface[:, 1])
        xs, ys, zs = (np.stack((a[:, k], b[:, k])) for k in range(3))
        side.plot_surface(xs, ys, zs, alpha=0.4, color="tab:orange")
    for edge, colour in ((estimate.entry_edge_mm, "tab:red"), (estimate.exit_edge_mm, "tab:blue")):
        e = view(edge)
        side.plot(e[:, 0], e[:, 1], e[:, 2], color=colour)
    side.plot(line[:, 0], line[:, 1], line[:, 2], "k.-")
    side.set_xlabel("across (mm)")
    side.set_ylabel("along (mm)")
    side.set_zlabel("normal (mm)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)

"""The wound read from a point cloud: tissue surfaces, gap, edges, line, gamma, w_w (no ROS).

:func:`estimate_wound` takes an (N, 3) cloud in mm in a named frame and returns a
:class:`WoundEstimate`: the :class:`~suture_planner.core.wound.Wound` the wound planner takes,
the two measured edges, and the uncertainty of gamma, w_w and the line from the fit. The
method (docs/perception.md), all vectorised:

1. drop non-finite points; fit a plane to the cloud (PCA) for a first normal n0; drop isolated
   points (voxels holding fewer than 3 points: outliers);
2. a height map over the plane (cell ~ 10 points): the highest point per cell; a grey closing
   wider than the widest gap the model allows fills the gap, so the gap is where the map is
   empty or lies deeper than 1 mm below its closing. Both signs of n0 are tried; the one with
   the one whose gap has the sharper border faces out of the tissue;
3. the connected, elongated gap regions: none is "no gap", two apart is "two gaps"; a cubic
   through the gap's middle is the first wound line; every point gets its arc length s along
   it and its signed distance d across it;
4. per side, a robust plane in (s, d) separates the tissue surface from the walls, the floor
   and the outliers; per station along the line (every 2 mm, windows of 6 mm):
   * the edge by counting: with the surface points' density rho across the line measured
     away from the edge, the edge is at d_ref - N(d < d_ref) / rho. Noise spreads the points
     across the edge symmetrically, so the count is unbiased whatever the noise;
   * the surface's slope over the model's surface (edge to desired point, (l_io - w_w) / 2
     wide), by least squares: its normal; gamma = pi - the angle between the two normals, the
     wound normal their bisector (in the plane across the line);
5. the stitch origins (the wound file's points) h_e = (l_io - w_w) / 2 tan(phi) below the
   edges' midpoint along the normal, phi = (pi - gamma) / 2 (docs/trajectory.md);
6. the standard deviations from the fits: Poisson counts for the edges, the least-squares
   covariance for the slopes, propagated to gamma, w_w and the line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from suture_planner.core.error_model import ErrorModel, TissueUncertainty
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.wound import Wound

#: Fewer finite points than this is refused.
MIN_POINTS = 500
#: The gap is looked for in a random subset of this many points, and at most
#: MEASURED_POINTS are measured (bench/cloud_bench.py: 50,000 meet the accuracy targets).
DETECTION_POINTS = 30_000
MEASURED_POINTS = 60_000
#: Points per height-map cell aimed at.
POINTS_PER_CELL = 10.0
#: A map cell this far (mm) below its closing is inside the gap.
GAP_DEPTH_MM = 1.0
#: Stations of the result along the line (mm) and the half window of each fit (mm).
STATION_STEP_MM = 2.0
STATION_HALF_WINDOW_MM = 3.0
#: The shortest gap taken for a wound (mm) and how much longer than wide it must be.
MIN_GAP_LENGTH_MM = 6.0
MIN_ELONGATION = 1.5
#: Gaps up to this width (mm, or the entry-exit distance if larger) are found, then refused
#: if not narrower than the entry-exit distance.
MAX_GAP_MM = 16.0
#: Distance (mm) from the gap's first outline beyond which a point is taken for the surface
#: (the walls project onto the edge, inside it).
EDGE_CLEARANCE_MM = 1.5
#: The surface's residual window for the edge count: from LOWER_CUT sigma below to 3 sigma
#: above (a wall hangs below its edge: the tighter the lower cut, the fewer wall points in).
LOWER_CUT = 1.0
#: Depth (mm) below the surface's residual window in which the wall's density is measured.
WALL_BAND_MM = 1.5
#: Floors added (in quadrature) to the fitted stds: what the fit does not see (the line's
#: polynomial, the plane's flatness, for w_w the sliver of a wall seen edge-on, which reads
#: as surface); set from bench/cloud_bench.py (docs/perception.md).
GAMMA_STD_FLOOR = math.radians(0.2)
WIDTH_STD_FLOOR_MM = 0.07


@dataclass(frozen=True)
class WoundEstimate:
    """What was read from a cloud (mm, rad), ``ok``/``reason`` as in docs/architecture.md.

    Per station k along the line: ``entry_edge_mm``/``exit_edge_mm`` (K, 3), ``line_mm`` the
    edges' midpoint, ``normal``, ``tissue_angle``, ``wound_width_mm`` and their stds. The
    scalar stds are the root mean square over the stations. ``wound`` is the planner's input.
    """

    ok: bool
    reason: str
    frame_id: str
    point_count: int = 0
    wound: Wound | None = None
    arc_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    entry_edge_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    exit_edge_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    line_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    normal: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tissue_angle: np.ndarray = field(default_factory=lambda: np.zeros(0))
    wound_width_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tissue_angle_std_k: np.ndarray = field(default_factory=lambda: np.zeros(0))
    wound_width_std_k_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    line_std_k_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    surfaces_mm: np.ndarray = field(default_factory=lambda: np.zeros((2, 0, 2, 3)))

    @property
    def tissue_angle_std(self) -> float:
        return _rms(self.tissue_angle_std_k)

    @property
    def wound_width_std_mm(self) -> float:
        return _rms(self.wound_width_std_k_mm)

    @property
    def line_rms_mm(self) -> float:
        """The line position's std (mm): the root mean square over the stations."""
        return _rms(self.line_std_k_mm)

    def uncertainty(self) -> TissueUncertainty:
        """The estimate's std, as the wound prediction takes them for its tissue terms."""
        return TissueUncertainty(self.tissue_angle_std, self.wound_width_std_mm,
                                 self.line_rms_mm)

    def error_model(self, base: ErrorModel | None = None) -> ErrorModel:
        """``base`` (default: the defaults) with the tissue-measurement terms measured here."""
        return self.uncertainty().applied_to(base or ErrorModel())


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else float("nan")


def _refuse(reason: str, frame_id: str, count: int = 0) -> WoundEstimate:
    return WoundEstimate(False, reason, frame_id, count)


def _plane_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and axes (rows: largest spread first, the last is the plane's normal)."""
    sample = points[:: max(1, len(points) // 8000)]
    centre = np.median(sample, axis=0)
    _, _, vt = np.linalg.svd(sample - centre, full_matrices=False)
    return centre, vt


def _dense(local: np.ndarray, cell: float) -> np.ndarray:
    """Mask of the points in voxels of side ``cell`` holding at least 3 points."""
    keys = np.floor(local / cell).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    return counts[inverse] >= 3


@dataclass(frozen=True)
class _Grid:
    cell: float
    origin: np.ndarray  # (2,) uv of cell (0, 0)'s corner
    shape: tuple[int, int]
    index: np.ndarray   # (N,) flat cell of each point

    def centres(self, flat: np.ndarray) -> np.ndarray:
        i, j = np.unravel_index(flat, self.shape)
        return self.origin + (np.column_stack((i, j)) + 0.5) * self.cell


def _grid(uv: np.ndarray, cell: float, pad: int) -> _Grid:
    origin = uv.min(axis=0) - pad * cell
    ij = np.floor((uv - origin) / cell).astype(np.int64)
    shape = (int(ij[:, 0].max()) + pad + 1, int(ij[:, 1].max()) + pad + 1)
    return _Grid(cell, origin, shape, ij[:, 0] * shape[1] + ij[:, 1])


def _cell_tops(grid: _Grid, height: np.ndarray) -> dict[float, np.ndarray]:
    """The highest point of each cell, seen with +height and with -height up (-inf: empty)."""
    order = np.argsort(grid.index, kind="stable")
    index = grid.index[order]
    starts = np.flatnonzero(np.concatenate(([True], index[1:] != index[:-1])))
    tops = {}
    for sign, reduce in ((1.0, np.maximum), (-1.0, np.minimum)):
        top = np.full(grid.shape[0] * grid.shape[1], -np.inf)
        top[index[starts]] = sign * reduce.reduceat(height[order], starts)
        tops[sign] = top.reshape(grid.shape)
    return tops


def _gap_mask(grid: _Grid, top: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Cells of the gap (inside the closed footprint, empty or deeper than GAP_DEPTH_MM) and
    each cell's depth below the closing (inf where empty, NaN outside the footprint)."""
    closed = ndimage.grey_closing(top, size=(window, window), mode="constant", cval=-np.inf)
    inside = np.isfinite(closed)
    with np.errstate(invalid="ignore"):
        depth = np.where(np.isfinite(top), closed - top, np.inf)
    mask = ndimage.binary_opening(inside & (depth > GAP_DEPTH_MM), structure=np.ones((2, 2)))
    return mask, np.where(inside, depth, np.nan)


@dataclass(frozen=True)
class _Gap:
    cells: np.ndarray   # (M, 2) cell centres (uv)
    length: float
    width: float
    sharpness: float = 0.0  # share of its border cells empty or 2 GAP_DEPTH_MM deep


def _gaps(grid: _Grid, top: np.ndarray, window: int) -> list[_Gap]:
    """The elongated connected gap regions of the height map ``top``, longest first."""
    mask, depth = _gap_mask(grid, top, window)
    labels, count = ndimage.label(mask, structure=np.ones((3, 3)))
    if count == 0:
        return []
    flat = labels.ravel()
    order = np.argsort(flat, kind="stable")
    bounds = np.searchsorted(flat[order], np.arange(1, count + 2))
    area = grid.cell ** 2
    found = []
    for k in range(count):
        members = order[bounds[k]:bounds[k + 1]]
        if len(members) * area < MIN_GAP_LENGTH_MM * grid.cell:
            continue
        cells = grid.centres(members)
        _, axes = _plane_axes(np.column_stack((cells, np.zeros(len(cells)))))
        along = (cells - cells.mean(axis=0)) @ axes[0, :2]
        length = float(np.ptp(along)) + grid.cell
        width = len(members) * area / length
        component = labels == k + 1
        ring = ndimage.binary_dilation(component, iterations=3) & ~component
        if np.mean(np.isnan(depth[ring])) > 0.4:
            continue  # a bay of the cloud's outline, open to the outside along its length
        if length >= MIN_GAP_LENGTH_MM and length >= MIN_ELONGATION * width:
            border = component & ~ndimage.binary_erosion(component)
            sharpness = float(np.mean(depth[border] > 2 * GAP_DEPTH_MM))
            found.append(_Gap(cells, length, width, sharpness))
    return sorted(found, key=lambda gap: -gap.length)


@dataclass(frozen=True)
class _Curve:
    """The wound line in the plane: b = poly(a) in axes (along, across) about ``centre``."""

    centre: np.ndarray
    along: np.ndarray
    across: np.ndarray
    coefficients: np.ndarray
    a_range: tuple[float, float]

    def project(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The foot (its a) and the signed distance (+ toward +across) of each point."""
        rel = uv - self.centre
        a0, b0 = rel @ self.along, rel @ self.across
        a = a0.copy()
        for _ in range(3):  # Newton on (a - a0) + (poly(a) - b0) poly'(a) = 0
            f, f1, f2 = _poly_and_derivatives(self.coefficients, a)
            a -= ((a - a0) + (f - b0) * f1) / (1 + f1 * f1 + (f - b0) * f2)
        f, slope, _ = _poly_and_derivatives(self.coefficients, a)
        return a, (b0 - f) * np.sqrt(1 + slope * slope)

    def frame(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points (n, 2), unit tangents and unit across directions (+across side) at ``a``."""
        p = np.polynomial.polynomial
        b = p.polyval(a, self.coefficients)
        slope = p.polyval(a, p.polyder(self.coefficients))
        points = self.centre + np.outer(a, self.along) + np.outer(b, self.across)
        tangent = np.outer(np.ones_like(a), self.along) + np.outer(slope, self.across)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        normal = np.column_stack((-tangent[:, 1], tangent[:, 0]))
        if np.dot(normal[0], self.across) < 0:
            normal = -normal
        return points, tangent, normal

    def arc_of(self, a: np.ndarray) -> np.ndarray:
        """Arc length from the curve's start at ``a`` (mm)."""
        table = np.linspace(*self.a_range, 400)
        points, _, _ = self.frame(table)
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
        return np.interp(a, table, arc)

    def a_of(self, arc: np.ndarray) -> np.ndarray:
        table = np.linspace(*self.a_range, 400)
        return np.interp(arc, self.arc_of(table), table)


def _poly_and_derivatives(coefficients: np.ndarray, x: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p(x), p'(x) and p''(x) of a polynomial (lowest power first), by one Horner pass."""
    value = np.full_like(x, coefficients[-1])
    first = np.zeros_like(x)
    second = np.zeros_like(x)
    for c in coefficients[-2::-1]:
        second = second * x + 2.0 * first
        first = first * x + value
        value = value * x + c
    return value, first, second


def _robust_polyfit(x: np.ndarray, y: np.ndarray, degree: int) -> np.ndarray:
    keep = np.ones(len(x), dtype=bool)
    coefficients = np.zeros(degree + 1)
    for _ in range(3):
        coefficients = np.polynomial.polynomial.polyfit(x[keep], y[keep], degree)
        residual = y - np.polynomial.polynomial.polyval(x, coefficients)
        scale = 1.4826 * np.median(np.abs(residual[keep])) + 1e-6
        keep = np.abs(residual) < 3 * scale
    return coefficients


def _curve(gap: _Gap, cell: float, max_degree: int = 4) -> _Curve:
    centre = gap.cells.mean(axis=0)
    _, axes = _plane_axes(np.column_stack((gap.cells, np.zeros(len(gap.cells)))))
    along = axes[0, :2] / np.linalg.norm(axes[0, :2])
    across = np.array([-along[1], along[0]])
    a = (gap.cells - centre) @ along
    b = (gap.cells - centre) @ across
    # The middle of the gap per 1 mm slice: the mean of the slice's cells, over the slices
    # that cross the whole gap (at a cropped end the cloud's border cuts slices short).
    slices = np.floor((a - a.min()) / 1.0).astype(int)
    count = np.bincount(slices)
    used = count >= 0.6 * np.median(count[count > 0])
    a_mid = (np.bincount(slices, a) / np.maximum(count, 1))[used]
    b_mid = (np.bincount(slices, b) / np.maximum(count, 1))[used]
    degree = min(max_degree, 4 if len(a_mid) >= 10 else (2 if len(a_mid) >= 5 else 1))
    coefficients = _robust_polyfit(a_mid, b_mid, degree)
    return _Curve(centre, along, across, coefficients,
                  (float(a.min()) + 0.5 * cell, float(a.max()) - 0.5 * cell))


def _robust_plane(s: np.ndarray, d: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, float]:
    """h ~ c0 + c1 d + c2 s + c3 s^2 + c4 s d, fitted with 3-sigma trimming: (coeffs, sigma)."""
    design = np.column_stack((np.ones_like(s), d, s, s * s, s * d))
    keep = np.ones(len(s), dtype=bool)
    coefficients = np.zeros(5)
    scale = 1.0
    for _ in range(4):
        chosen = design[keep]
        coefficients = np.linalg.solve(chosen.T @ chosen, chosen.T @ h[keep])
        residual = h - design @ coefficients
        scale = 1.4826 * np.median(np.abs(residual[keep])) + 1e-6
        keep = np.abs(residual) < 2.5 * scale
    return coefficients, scale


def _windowed(stations: np.ndarray, values: np.ndarray, count: int, spread: int) -> np.ndarray:
    """Per-station sums of ``values`` over the stations within ``spread`` of each station."""
    sums = np.bincount(stations, values, minlength=count)
    return ndimage.uniform_filter1d(sums, 2 * spread + 1, mode="constant") * (2 * spread + 1)


def estimate_wound(points_mm: np.ndarray, frame_id: str, entry_exit_distance_mm: float = 16.0,
                   spacing_mm: float | None = 6.0, count: int | None = None,
                   end_margin_mm: float = 0.0) -> WoundEstimate:
    """The wound in the cloud ``points_mm`` (N, 3, in ``frame_id``); see the module doc.

    ``entry_exit_distance_mm`` and the layout (``spacing_mm`` or ``count``, ``end_margin_mm``)
    are the surgeon's choice, passed through to the Wound. A cloud in which no wound is found
    is an answer with ``ok=False`` and the reason; a bad argument raises InvalidInputError.
    """
    if not isinstance(frame_id, str) or not frame_id:
        raise InvalidInputError("frame_id", f"must be a non-empty string, got {frame_id!r}")
    l_io = float(entry_exit_distance_mm)
    if not (math.isfinite(l_io) and l_io > 0):
        raise InvalidInputError("entry_exit_distance", f"must be a number > 0, got {l_io!r}")
    cloud = np.asarray(points_mm, dtype=float)
    if cloud.size == 0:
        return _refuse("the cloud is empty", frame_id)
    if cloud.ndim != 2 or cloud.shape[1] != 3:
        raise InvalidInputError("points", f"must be N x 3, got shape {cloud.shape}")
    total = len(cloud)
    finite = np.isfinite(cloud).all(axis=1)
    if not finite.all():
        cloud = cloud[finite]
    if len(cloud) == 0:
        return _refuse(f"no finite point: all {total} are NaN or infinite", frame_id, total)
    if len(cloud) < MIN_POINTS:
        return _refuse(f"too few points: {len(cloud)} finite, at least {MIN_POINTS} needed",
                       frame_id, len(cloud))
    # A random subset of MEASURED_POINTS is measured (more cost time and buy less than the
    # model's own error), its first DETECTION_POINTS find the gap.
    if len(cloud) > MEASURED_POINTS:
        cloud = cloud[np.random.default_rng(0).choice(len(cloud), MEASURED_POINTS,
                                                      replace=False)]
    else:
        cloud = cloud[np.random.default_rng(0).permutation(len(cloud))]
    sample = cloud[:DETECTION_POINTS]
    centre, axes = _plane_axes(sample)
    local = (sample - centre) @ axes.T
    square = np.floor(local[:, :2]).astype(np.int64)
    square -= square.min(axis=0)
    occupied = np.unique(square[:, 0] * (square[:, 1].max() + 1) + square[:, 1])
    cell = float(np.clip(math.sqrt(POINTS_PER_CELL * len(occupied) / len(sample)), 0.15, 2.0))
    dense = _dense(local, 1.2 * cell)
    if dense.sum() < MIN_POINTS:
        return _refuse(f"too few points after dropping isolated ones: {dense.sum()}, at least "
                       f"{MIN_POINTS} needed", frame_id, len(cloud))
    centre, axes = _plane_axes(sample[dense])
    local = (sample[dense] - centre) @ axes.T
    window = math.ceil((max(l_io, MAX_GAP_MM) + 2.0) / cell) | 1
    grid = _grid(local[:, :2], cell, pad=window // 2 + 1)
    tops = _cell_tops(grid, local[:, 2])
    found = {sign: _gaps(grid, tops[sign], window) for sign in (1.0, -1.0)}
    sign = _outward_sign(found, grid, local, axes)
    gaps = found[sign]
    if not gaps:
        return _refuse("no gap found: the cloud looks like unbroken tissue (no elongated "
                       f"region empty or deeper than {GAP_DEPTH_MM:g} mm, at most "
                       f"{max(l_io, MAX_GAP_MM):g} mm wide)", frame_id, len(cloud))
    gap, curve, apart = _join_pieces(gaps, cell)
    if apart is not None:
        return _refuse(f"two gaps: wound-like regions {gap.length:.1f} mm and "
                       f"{apart.length:.1f} mm long, side by side; crop the cloud to one wound",
                       frame_id, len(cloud))
    if gap.width >= l_io:
        return _refuse(f"the gap ({gap.width:.1f} mm) is wider than the model allows (less "
                       f"than the entry-exit distance, {l_io:g} mm)", frame_id, len(cloud))
    if sign < 0:
        axes = axes * np.array([[1.0], [-1.0], [-1.0]])  # keep a right-handed frame
        curve = _curve(_Gap(gap.cells * np.array([1.0, -1.0]), gap.length, gap.width), cell)
    local = (cloud - centre) @ axes.T
    try:
        return _measure(cloud, local, centre, axes, curve, gap, frame_id, l_io,
                        spacing_mm, count, end_margin_mm)
    except InvalidInputError as error:
        return _refuse(f"the estimate is not a valid wound: {error}", frame_id, len(cloud))


def _join_pieces(gaps: list[_Gap], cell: float) -> tuple[_Gap, _Curve, _Gap | None]:
    """The longest gap with the pieces on its line (a gap broken by a bridge of points), its
    curve, and the first long gap running beside it with as sharp a border (two wounds), if
    any; a region across the line or with a soft border (a shadow, sparse tissue, holes) is
    neither."""
    gap = gaps[0]
    curve = _curve(gap, cell)
    line = _curve(gap, cell, max_degree=2)  # extrapolates to the other pieces sanely
    pieces = [gap]
    for other in gaps[1:]:
        foot, distance = line.project(other.cells)
        if np.median(np.abs(distance)) <= 0.5 * gap.width + 1.5:
            pieces.append(other)
        elif (other.length >= 0.3 * gap.length and np.ptp(foot) >= 0.7 * other.length
              and other.sharpness >= gap.sharpness - 0.2):
            return gap, curve, other  # long, beside the first, walled like it: a second wound
    if len(pieces) > 1:
        cells = np.vstack([piece.cells for piece in pieces])
        area = sum(piece.length * piece.width for piece in pieces)
        along = (cells - curve.centre) @ curve.along
        length = float(np.ptp(along)) + cell
        gap = _Gap(cells, length, area / length, gap.sharpness)
        curve = _curve(gap, cell)
    return gap, curve, None


def _outward_sign(found: dict, grid: _Grid, local: np.ndarray, axes: np.ndarray) -> float:
    """+1 if n0 faces out of the tissue (module doc): the gap with the sharper border (a wall
    drops, a valley seen from below sinks gently), then the longer gap, then the ridge, then
    the frame's +z."""
    sharp = {s: gaps[0].sharpness if gaps else -1.0 for s, gaps in found.items()}
    if abs(sharp[1.0] - sharp[-1.0]) > 0.15:
        return max(sharp, key=sharp.get)
    length = {s: gaps[0].length if gaps else 0.0 for s, gaps in found.items()}
    if max(length.values()) > 1.1 * min(length.values()):
        return max(length, key=length.get)
    gaps = found[1.0] or found[-1.0]
    if gaps:
        cells = gaps[0].cells
        tree_d = _near_gap(local[:, :2], cells, grid.cell)
        near = tree_d < 2.0
        far = tree_d > 5.0
        if near.any() and far.any():
            rise = np.median(local[near, 2]) - np.median(local[far, 2])
            if abs(rise) > 0.5:
                return 1.0 if rise > 0 else -1.0
    return 1.0 if axes[2, 2] >= 0 else -1.0


def _near_gap(uv: np.ndarray, cells: np.ndarray, cell: float) -> np.ndarray:
    """Distance (mm) of each point to the nearest gap cell, through a distance transform."""
    origin = cells.min(axis=0) - 20.0
    ij = np.floor((cells - origin) / cell).astype(int)
    shape = ij.max(axis=0) + int(40.0 / cell) + 2
    grid = np.ones(shape, dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = False
    distance = ndimage.distance_transform_edt(grid) * cell
    pij = np.clip(np.floor((uv - origin) / cell).astype(int), 0, shape - 1)
    return distance[pij[:, 0], pij[:, 1]]


def _measure(cloud: np.ndarray, local: np.ndarray, centre: np.ndarray, axes: np.ndarray,
             curve: _Curve, gap: _Gap, frame_id: str, l_io: float, spacing_mm: float | None,
             count: int | None, end_margin_mm: float) -> WoundEstimate:
    """Edges, surfaces, gamma, w_w and the line along ``curve`` (steps 3-6 of the module)."""
    foot, d = curve.project(local[:, :2])
    half0 = 0.5 * gap.width
    run = max(0.5 * l_io - half0, EDGE_CLEARANCE_MM + 2.0)  # the surface fitted on each side
    # Only the points beside the line, out to the fitted surfaces' far ends, are measured.
    near = np.flatnonzero((foot >= curve.a_range[0]) & (foot <= curve.a_range[1])
                          & (np.abs(d) < half0 + run + 1.0))
    foot, d, h = foot[near], d[near], local[near, 2]
    arc = curve.arc_of(foot)
    length = float(curve.arc_of(np.array([curve.a_range[1]]))[0])
    station_count = max(2, round(length / STATION_STEP_MM) + 1)
    step = length / (station_count - 1)
    stations = np.clip(np.rint(arc / step).astype(int), 0, station_count - 1)
    spread = max(1, round(STATION_HALF_WINDOW_MM / step - 0.5))
    sides = {}
    for side in (1.0, -1.0):
        outward = side * d
        band = (outward > half0 - 2.0) & (outward < half0 + run + 1.0)
        surface = band & (outward > half0 + EDGE_CLEARANCE_MM)
        chosen = np.flatnonzero(surface)[:: max(1, int(surface.sum()) // 4000)]
        coefficients, sigma = _robust_plane(arc[chosen] - 0.5 * length, outward[chosen],
                                            h[chosen])
        s_c = arc - 0.5 * length
        model = (coefficients[0] + coefficients[1] * outward + coefficients[2] * s_c
                 + coefficients[3] * s_c * s_c + coefficients[4] * s_c * outward)
        residual = h - model
        top = band & (residual > -LOWER_CUT * sigma) & (residual < 3.0 * sigma)
        wall = band & (residual < -LOWER_CUT * sigma)
        wall &= residual > -LOWER_CUT * sigma - WALL_BAND_MM
        wall &= outward < half0 + EDGE_CLEARANCE_MM
        sides[side] = _side_fit(stations[top], outward[top], h[top], station_count, spread,
                                half0, run)
        walls = _windowed(stations[wall], np.ones(int(wall.sum())), station_count, spread)
        _discount_wall(sides[side], walls * LOWER_CUT * sigma / WALL_BAND_MM,
                       WALL_BAND_MM / (LOWER_CUT * sigma))
    station_arc = step * np.arange(station_count)
    a_k = curve.a_of(station_arc)
    line2, tangent2, across2 = curve.frame(a_k)
    plus, minus = sides[1.0], sides[-1.0]
    valid = plus["valid"] & minus["valid"]
    if valid.sum() < 2:
        raise InvalidInputError("cloud", "fewer than 2 stations along the gap have tissue "
                                         "on both sides")
    # 3-D in the plane frame (u, v, h): edges, normals, gamma.
    def lift(uv: np.ndarray, hh: np.ndarray) -> np.ndarray:
        return np.column_stack((uv, hh))

    across3 = lift(across2, np.zeros(station_count))
    up = np.array([0.0, 0.0, 1.0])
    edge_plus = lift(line2 + plus["edge"][:, None] * across2, plus["edge_height"])
    edge_minus = lift(line2 - minus["edge"][:, None] * across2, minus["edge_height"])
    # Outward unit normals in the plane across the line: (-q, 1) on + and (q, 1) on - (across, up).
    n_plus = -plus["slope"][:, None] * across3 + up
    n_minus = minus["slope"][:, None] * across3 + up
    n_plus /= np.linalg.norm(n_plus, axis=1, keepdims=True)
    n_minus /= np.linalg.norm(n_minus, axis=1, keepdims=True)
    between = np.arccos(np.clip(np.einsum("ij,ij->i", n_plus, n_minus), -1.0, 1.0))
    gamma = np.minimum(math.pi - between, math.pi)
    normal = n_plus + n_minus
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    tangent3 = lift(tangent2, np.zeros(station_count))
    chord = edge_plus - edge_minus
    chord -= np.einsum("ij,ij->i", chord, tangent3)[:, None] * tangent3
    width = np.linalg.norm(chord, axis=1)
    mid = 0.5 * (edge_plus + edge_minus)
    phi = 0.5 * (math.pi - gamma)
    h_e = 0.5 * (l_io - width) * np.tan(phi)
    origins = mid - h_e[:, None] * normal
    slope_var = (plus["slope_var"] / (1 + plus["slope"] ** 2) ** 2
                 + minus["slope_var"] / (1 + minus["slope"] ** 2) ** 2)
    gamma_std = np.sqrt(slope_var + GAMMA_STD_FLOOR ** 2)
    width_std = np.sqrt(plus["edge_var"] + minus["edge_var"] + WIDTH_STD_FLOOR_MM ** 2)
    h_e_std = 0.5 * (l_io - width) / np.cos(phi) ** 2 * 0.5 * gamma_std
    line_std = np.sqrt(0.25 * width_std ** 2 + h_e_std ** 2)
    keep = np.flatnonzero(valid)
    keep = keep[_trim_ends(keep)]
    if np.median(width[keep]) >= l_io:
        return _refuse(f"the gap ({np.median(width[keep]):.1f} mm) is wider than the model "
                       f"allows (less than the entry-exit distance, {l_io:g} mm)", frame_id,
                       len(cloud))

    def to_frame(p: np.ndarray) -> np.ndarray:
        return p @ axes + centre

    def direction_to_frame(v: np.ndarray) -> np.ndarray:
        return v @ axes

    points = to_frame(origins[keep])
    normals = direction_to_frame(normal[keep])
    entry_is_plus = _entry_is_plus(points, normals, direction_to_frame(across3[keep]))
    entry, exit_ = (edge_plus, edge_minus) if entry_is_plus else (edge_minus, edge_plus)
    wound = Wound(points_mm=points, normal=normals, tissue_angle=gamma[keep],
                  entry_exit_distance_mm=l_io, wound_width_mm=width[keep],
                  spacing_mm=None if count is not None else spacing_mm, count=count,
                  end_margin_mm=end_margin_mm, frame_id=frame_id)
    surfaces = np.stack([_surface_quads(line2[keep], across2[keep],
                                        {name: v[keep] for name, v in sides[s].items()}, s, run,
                                        to_frame)
                         for s in ((1.0, -1.0) if entry_is_plus else (-1.0, 1.0))])
    return WoundEstimate(
        True, "success", frame_id, len(cloud), wound, station_arc[keep] - station_arc[keep[0]],
        to_frame(entry[keep]), to_frame(exit_[keep]), to_frame(mid[keep]), normals,
        gamma[keep], width[keep], gamma_std[keep], width_std[keep], line_std[keep], surfaces)


def _trim_ends(keep: np.ndarray) -> np.ndarray:
    """The stations kept: the longest run of consecutive valid ones."""
    breaks = np.flatnonzero(np.diff(keep) > 1)
    starts = np.concatenate(([0], breaks + 1))
    stops = np.concatenate((breaks + 1, [len(keep)]))
    longest = int(np.argmax(stops - starts))
    return np.arange(starts[longest], stops[longest])


def _entry_is_plus(points: np.ndarray, normals: np.ndarray, across_plus: np.ndarray) -> bool:
    """Whether the + side is the entry side: x = y x z of docs/wound.md, y along the points."""
    tangent = points[-1] - points[0]
    x_axis = np.cross(tangent, normals.mean(axis=0))
    return bool(np.dot(x_axis, across_plus.mean(axis=0)) > 0)


def _discount_wall(fit: dict, wall_count: np.ndarray, ratio: float) -> None:
    """Move the edge out by the wall points the surface's residual window let in: the wall's
    count per mm of depth, seen just below that window, times the window's depth."""
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = wall_count / fit["rho"]
        fit["edge"] = fit["edge"] + np.where(np.isfinite(shift), shift, 0.0)
        fit["edge_var"] = fit["edge_var"] + np.nan_to_num(wall_count / ratio / fit["rho"] ** 2)


def _side_fit(stations: np.ndarray, outward: np.ndarray, h: np.ndarray, count: int,
              spread: int, half0: float, run: float) -> dict[str, np.ndarray]:
    """One side's edge (counting) and slope (least squares) per station, with variances."""
    reference = half0 + EDGE_CLEARANCE_MM
    near = (outward > half0 - 2.0) & (outward < reference)
    beyond = (outward >= reference) & (outward < reference + 2.0)
    n_near = _windowed(stations, near.astype(float), count, spread)
    n_beyond = _windowed(stations, beyond.astype(float), count, spread)
    rho = n_beyond / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        edge = reference - n_near / rho
        edge_var = n_near / rho ** 2 + (n_near / rho) ** 2 / n_beyond
    # Slope over the model's surface: from the edge out to the desired point.
    band = (outward > reference) & (outward < half0 + max(run, EDGE_CLEARANCE_MM + 2.0))
    x = outward[band] - half0
    y = h[band]
    k = stations[band]
    columns = (np.ones_like(x), x)
    sums = np.empty((count, 2, 2))
    rhs = np.empty((count, 2))
    for i, ci in enumerate(columns):
        rhs[:, i] = _windowed(k, ci * y, count, spread)
        for j, cj in enumerate(columns[i:], start=i):
            sums[:, i, j] = sums[:, j, i] = _windowed(k, ci * cj, count, spread)
    enough = (n_beyond >= 10) & (sums[:, 0, 0] >= 20) & np.isfinite(edge)
    sums[~enough] = np.eye(2)
    rhs[~enough] = 0.0
    solution = np.linalg.solve(sums, rhs[..., None])[..., 0]
    yy = _windowed(k, y * y, count, spread)
    sse = yy - np.einsum("ki,ki->k", solution, rhs)
    dof = np.maximum(sums[:, 0, 0] - 2, 1)
    variance = np.maximum(sse, 0) / dof
    slope_var = variance * np.linalg.inv(sums)[:, 1, 1]
    edge_height = solution[:, 0] + solution[:, 1] * (np.where(enough, edge, half0) - half0)
    return {"valid": enough, "edge": np.where(enough, edge, half0), "edge_var": edge_var,
            "rho": rho,
            "slope": solution[:, 1], "slope_var": slope_var, "edge_height": edge_height,
            "intercept": solution[:, 0]}


def _surface_quads(line2: np.ndarray, across2: np.ndarray, fit: dict, side: float, run: float,
                   to_frame) -> np.ndarray:
    """The fitted surface of one side as a strip (K, 2, 3): its edge and its far line."""
    rows = []
    for offset in (0.0, run):
        out = fit["edge"] + offset
        uv = line2 + side * out[:, None] * across2
        hh = fit["edge_height"] + fit["slope"] * offset
        rows.append(to_frame(np.column_stack((uv, hh))))
    return np.stack(rows, axis=1)

"""Synthetic wound point clouds with known truth, as one camera sees them (no ROS; mm, rad).

A phantom is the tissue model of docs/model.md made solid: two tissue surfaces rising toward
the wound at the inclination phi = (pi - gamma) / 2, a gap of width w_w between their edges,
the wound's walls going straight down (along the tissue normal) from each edge to a floor, and,
optionally, a gentle dome over the whole patch (``surface_radius_mm``). The wound line is
straight or an arc. The surfaces are sampled at an even density (optionally modulated, with
holes), seen from one camera (a z-buffer keeps only the points nearest the camera in each
pixel, so parts of the walls are hidden), then given Gaussian noise and uniform outliers.

Geometry in the phantom's own frame L: x across the wound (+ toward the entry side), y along
the line at its middle, z the tissue normal there; the edges at the middle are at z = 0. The
cloud is returned in ``frame_id`` through ``pose`` (L in that frame, translation in mm). The
truth is given per station along the line in the same frame: both edges, the edge midpoints,
the normal, gamma and w_w, and the stitch origins (the wound file's ``points``, h_e below the
edges for the given entry-exit distance). With a dome, gamma is the chord angle over each
surface from its edge to its desired point, the planar surface the planner's model assumes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.workcell import ROBOT_FRAME, default_wound_pose

#: Stations of the truth along the line (mm between them).
TRUTH_STEP_MM = 0.1


def default_pose_mm() -> np.ndarray:
    """The work cell's wound pose (suture_planner/core/workcell.py) with translation in mm."""
    pose = default_wound_pose()
    pose[:3, 3] *= 1000.0
    return pose


@dataclass(frozen=True)
class PhantomSpec:
    """What to synthesise (mm, rad). ``line_radius_mm`` None is a straight line, otherwise an
    arc bending toward +x (negative: toward -x); ``surface_radius_mm`` None is flat tissue.

    The camera looks at the wound's middle from ``camera_distance_mm`` away, its axis
    ``camera_tilt`` from the normal toward the azimuth ``camera_azimuth`` (0 = +x, the entry
    side); each pixel covers ``pixel_mm`` at that distance. ``density_variation`` in [0, 1)
    modulates the density between 1 - v and 1 + v; ``holes`` discs of ``hole_radius_mm`` are
    cut out; ``outlier_fraction`` of the returned points are uniform in the cloud's bounding box.
    """

    tissue_angle: float = math.radians(144.0)
    wound_width_mm: float = 5.5
    length_mm: float = 24.0
    line_radius_mm: float | None = None
    surface_radius_mm: float | None = None
    wall_depth_mm: float = 4.0
    half_extent_mm: float = 11.0
    entry_exit_distance_mm: float = 16.0
    point_count: int = 50_000
    noise_mm: float = 0.2
    outlier_fraction: float = 0.05
    density_variation: float = 0.0
    holes: int = 0
    hole_radius_mm: float = 1.5
    camera_tilt: float = math.radians(15.0)
    camera_azimuth: float = 0.0
    camera_distance_mm: float = 150.0
    pixel_mm: float = 0.25
    pose_mm: np.ndarray = field(default_factory=default_pose_mm)
    frame_id: str = ROBOT_FRAME
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.tissue_angle <= math.pi:
            raise InvalidInputError("tissue_angle", f"must be in (0, pi], got {self.tissue_angle}")
        for name in ("wound_width_mm", "length_mm", "wall_depth_mm", "camera_distance_mm",
                     "pixel_mm", "hole_radius_mm"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(name, f"must be > 0, got {getattr(self, name)}")
        if not self.wound_width_mm < self.entry_exit_distance_mm <= 2 * self.half_extent_mm:
            raise InvalidInputError("entry_exit_distance_mm", "must lie between the wound width "
                                    "and twice the half extent")
        if self.line_radius_mm is not None and abs(self.line_radius_mm) < self.length_mm / math.pi:
            raise InvalidInputError("line_radius_mm", "the arc would be more than half a circle")
        if not 0.0 <= self.outlier_fraction < 0.5:
            raise InvalidInputError("outlier_fraction", "must be in [0, 0.5)")
        if not 0.0 <= self.density_variation < 1.0:
            raise InvalidInputError("density_variation", "must be in [0, 1)")
        if self.point_count < 1 or self.noise_mm < 0 or self.holes < 0:
            raise InvalidInputError("point_count", "point_count >= 1, noise_mm and holes >= 0")

    @property
    def phi(self) -> float:
        """Inclination of each surface, rising toward the wound."""
        return 0.5 * (math.pi - self.tissue_angle)


@dataclass(frozen=True)
class PhantomTruth:
    """The phantom's truth per station along the line, in ``frame_id`` (mm, rad)."""

    frame_id: str
    arc_mm: np.ndarray             # (K,) arc length along the line
    entry_edge_mm: np.ndarray      # (K, 3)
    exit_edge_mm: np.ndarray       # (K, 3)
    line_mm: np.ndarray            # (K, 3) edge midpoints (the line on the surface)
    points_mm: np.ndarray          # (K, 3) stitch origins for entry_exit_distance_mm
    normal: np.ndarray             # (K, 3)
    tissue_angle: np.ndarray       # (K,)
    wound_width_mm: np.ndarray     # (K,)
    entry_exit_distance_mm: float

    def as_dict(self) -> dict:
        """JSON/YAML-ready truth in SI (m, rad), the wound file's keys plus the edges."""
        m = 1e-3
        return {"frame_id": self.frame_id, "points": (self.points_mm * m).tolist(),
                "normal": self.normal.tolist(), "tissue_angle": self.tissue_angle.tolist(),
                "entry_exit_distance": self.entry_exit_distance_mm * m,
                "wound_width": (self.wound_width_mm * m).tolist(),
                "line": (self.line_mm * m).tolist(),
                "edges": {"entry": (self.entry_edge_mm * m).tolist(),
                          "exit": (self.exit_edge_mm * m).tolist()}}


@dataclass(frozen=True)
class Phantom:
    """A synthetic cloud (N, 3) in ``truth.frame_id`` (mm) with its truth and spec."""

    points_mm: np.ndarray
    truth: PhantomTruth
    spec: PhantomSpec


def _line(spec: PhantomSpec, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 2) and unit across directions (n, 2, toward the entry side) at arc ``s``."""
    if spec.line_radius_mm is None:
        centre = np.column_stack((np.zeros_like(s), s))
        tangent = np.column_stack((np.zeros_like(s), np.ones_like(s)))
    else:
        r = spec.line_radius_mm
        angle = s / r
        centre = np.column_stack((r * (1 - np.cos(angle)), r * np.sin(angle)))
        tangent = np.column_stack((np.sin(angle), np.cos(angle)))
    across = np.column_stack((tangent[:, 1], -tangent[:, 0]))
    return centre, across


def _dome(spec: PhantomSpec, xy: np.ndarray) -> np.ndarray:
    if spec.surface_radius_mm is None:
        return np.zeros(len(xy))
    return -np.einsum("ij,ij->i", xy, xy) / (2.0 * spec.surface_radius_mm)


def _sample(spec: PhantomSpec, count: int, rng: np.random.Generator
            ) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points on the solid wound (surfaces, walls, floor) in L at an even density,
    with the outward normal of the face each lies on (the dome's tilt left out)."""
    half_w = 0.5 * spec.wound_width_mm
    run = spec.half_extent_mm - half_w
    tan_phi = math.tan(spec.phi)
    areas = np.array([2 * run / math.cos(spec.phi), 2 * spec.wall_depth_mm,
                      spec.wound_width_mm]) * spec.length_mm
    parts = rng.multinomial(count, areas / areas.sum())
    chunks = []
    # Top surfaces: d = signed distance across the line, |d| >= w/2.
    s = rng.uniform(-0.5, 0.5, parts[0]) * spec.length_mm
    d = (half_w + rng.uniform(0, run, parts[0])) * rng.choice((-1.0, 1.0), parts[0])
    height = -(np.abs(d) - half_w) * tan_phi
    chunks.append((s, d, height))
    # Walls: at |d| = w/2, from the edge down to the floor.
    s = rng.uniform(-0.5, 0.5, parts[1]) * spec.length_mm
    d = half_w * rng.choice((-1.0, 1.0), parts[1])
    chunks.append((s, d, -rng.uniform(0, spec.wall_depth_mm, parts[1])))
    # Floor.
    s = rng.uniform(-0.5, 0.5, parts[2]) * spec.length_mm
    d = rng.uniform(-half_w, half_w, parts[2])
    chunks.append((s, d, np.full(parts[2], -spec.wall_depth_mm)))
    s, d, height = (np.concatenate(values) for values in zip(*chunks, strict=True))
    centre, across = _line(spec, s)
    side = np.sign(d)
    # Outward normals as (across, up) weights: surfaces tilt away from the wound, each wall
    # faces the gap, the floor faces up.
    weight = np.concatenate((side[:parts[0]] * tan_phi, -side[parts[0]:parts[0] + parts[1]],
                             np.zeros(parts[2])))
    up = np.concatenate((np.ones(parts[0]), np.zeros(parts[1]), np.ones(parts[2])))
    normals = np.column_stack((weight[:, None] * across, up))
    xy = centre + d[:, None] * across
    edge_xy = centre + np.sign(d)[:, None] * half_w * across
    # The dome lifts each column by its value at the column's edge for walls and floor, so
    # the walls stay vertical and the floor follows the edges.
    on_top = np.abs(d) > half_w
    dome = np.where(on_top, _dome(spec, xy), _dome(spec, edge_xy))
    return np.column_stack((xy, height + dome)), normals


def _modulate_and_cut(spec: PhantomSpec, points: np.ndarray, rng: np.random.Generator
                      ) -> np.ndarray:
    keep = np.ones(len(points), dtype=bool)
    if spec.density_variation > 0:
        phase = rng.uniform(0, 2 * math.pi, 2)
        wave = np.sin(points[:, 0] / 4.0 + phase[0]) * np.cos(points[:, 1] / 5.0 + phase[1])
        density = (1 + spec.density_variation * wave) / (1 + spec.density_variation)
        keep &= rng.uniform(size=len(points)) < density
    for _ in range(spec.holes):
        centre = np.array([rng.uniform(-1, 1) * spec.half_extent_mm,
                           rng.uniform(-0.5, 0.5) * spec.length_mm])
        keep &= np.linalg.norm(points[:, :2] - centre, axis=1) > spec.hole_radius_mm
    return points[keep]


def camera_position(spec: PhantomSpec) -> np.ndarray:
    """The camera's centre in L (mm)."""
    t, a = spec.camera_tilt, spec.camera_azimuth
    direction = np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])
    return spec.camera_distance_mm * direction


def visible(spec: PhantomSpec, points: np.ndarray, normals: np.ndarray,
            tolerance_mm: float = 0.15) -> np.ndarray:
    """Mask of the points the camera sees: on a face turned toward it, and within
    ``tolerance_mm`` of the nearest such point in its pixel."""
    camera = camera_position(spec)
    facing = np.einsum("ij,ij->i", normals, camera - points) > 0
    points = points[facing]
    forward = -camera / np.linalg.norm(camera)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    if np.linalg.norm(right) < 1e-6:
        right = np.cross(forward, [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    relative = points - camera
    depth = relative @ forward
    scale = spec.camera_distance_mm / spec.pixel_mm
    u = np.floor(relative @ right / depth * scale).astype(np.int64)
    v = np.floor(relative @ up / depth * scale).astype(np.int64)
    pixel = (u - u.min()) * (v.max() - v.min() + 1) + (v - v.min())
    nearest = np.full(pixel.max() + 1, np.inf)
    np.minimum.at(nearest, pixel, depth)
    seen = np.zeros(len(facing), dtype=bool)
    seen[np.flatnonzero(facing)] = depth <= nearest[pixel] + tolerance_mm
    return seen


def _stations(spec: PhantomSpec) -> PhantomTruth:
    count = max(2, round(spec.length_mm / TRUTH_STEP_MM) + 1)
    s = np.linspace(-0.5, 0.5, count) * spec.length_mm
    centre, across = _line(spec, s)
    half_w = 0.5 * spec.wound_width_mm
    run = 0.5 * spec.entry_exit_distance_mm - half_w
    tan_phi = math.tan(spec.phi)
    sides = []
    for sign in (1.0, -1.0):
        edge_xy = centre + sign * half_w * across
        far_xy = centre + sign * (half_w + run) * across
        edge = np.column_stack((edge_xy, _dome(spec, edge_xy)))
        far = np.column_stack((far_xy, _dome(spec, far_xy) - run * tan_phi))
        sides.append((edge, far))
    (entry_edge, entry_far), (exit_edge, exit_far) = sides
    up = np.array([0.0, 0.0, 1.0])
    across3 = np.column_stack((across, np.zeros(count)))
    tangent = np.cross(up, across3)

    def outward(edge: np.ndarray, far: np.ndarray) -> np.ndarray:
        chord = far - edge
        normal = np.cross(chord, tangent)
        normal *= np.sign(normal[:, 2])[:, None]
        return normal / np.linalg.norm(normal, axis=1, keepdims=True)

    n_entry, n_exit = outward(entry_edge, entry_far), outward(exit_edge, exit_far)
    between = np.arccos(np.clip(np.einsum("ij,ij->i", n_entry, n_exit), -1, 1))
    gamma = math.pi - between
    normal = n_entry + n_exit
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    line = 0.5 * (entry_edge + exit_edge)
    width = np.linalg.norm(entry_edge - exit_edge, axis=1)
    h_e = run * np.tan(0.5 * (math.pi - gamma))
    points = line - h_e[:, None] * normal
    rotation, shift = spec.pose_mm[:3, :3], spec.pose_mm[:3, 3]

    def move(p: np.ndarray) -> np.ndarray:
        return p @ rotation.T + shift

    arc = s - s[0]
    return PhantomTruth(spec.frame_id, arc, move(entry_edge), move(exit_edge), move(line),
                        move(points), normal @ rotation.T, gamma, width,
                        spec.entry_exit_distance_mm)


def make_phantom(spec: PhantomSpec) -> Phantom:
    """The cloud and its truth; the same ``spec`` (with its seed) gives the same cloud."""
    rng = np.random.default_rng(spec.seed)
    inliers = round(spec.point_count * (1 - spec.outlier_fraction))
    raw, normals = _sample(spec, 3 * inliers, rng)
    raw = raw[visible(spec, raw, normals)]
    raw = _modulate_and_cut(spec, raw, rng)
    if len(raw) > inliers:
        raw = raw[rng.choice(len(raw), inliers, replace=False)]
    cloud = raw + rng.normal(0.0, spec.noise_mm, raw.shape)
    outliers = spec.point_count - len(cloud)
    if outliers > 0 and len(cloud):
        low, high = cloud.min(axis=0) - 1.0, cloud.max(axis=0) + 1.0
        cloud = np.vstack((cloud, rng.uniform(low, high, (outliers, 3))))
    cloud = cloud[rng.permutation(len(cloud))]
    pose = spec.pose_mm
    return Phantom(cloud @ pose[:3, :3].T + pose[:3, 3], _stations(spec), spec)

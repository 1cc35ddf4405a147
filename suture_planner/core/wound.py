"""A whole wound and the stitches along it (no ROS; mm and rad).

A :class:`Wound` is a polyline on the tissue surface with the tissue's outward normal and the
per-point tissue geometry (tissue angle, entry-exit distance, wound width), plus the stitch
layout (a spacing or a count, and an end margin). :func:`stitch_layout` places the stitches at
equal arc length along the line and gives each its own wound frame, with the axes of
docs/trajectory.md: y along the wound line (the needle's rotation axis), z the tissue normal
made perpendicular to the line, x = y x z toward the entry side. The suture plane (x-z) is
therefore perpendicular to the line's tangent at the stitch and contains the normal.

The tangent at an arc position is interpolated between the vertex tangents (the mean of the two
segment directions at a vertex), so the frames of a finely sampled arc follow its true tangent
instead of jumping at every vertex. See docs/wound.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import TissueGeometry

DEFAULT_FRAME = "raven_base"
#: The longest wound line planned in one request (mm): 0.2 m, far more than one closure.
MAX_LENGTH_MM = 200.0
#: The normal must make at least this angle with the wound line (rad): 30 degrees.
MIN_NORMAL_ANGLE = math.radians(30.0)
_PER_POINT = ("tissue_angle", "entry_exit_distance_mm", "wound_width_mm")


def _per_point(name: str, value: object, count: int, width: int = 0) -> np.ndarray:
    """``value`` as ``count`` rows (scalars, or vectors of ``width``), broadcast from one row."""
    array = np.asarray(value, dtype=float)
    row_shape = (width,) if width else ()
    if array.shape == row_shape:
        array = np.broadcast_to(array, (count, *row_shape))
    if array.shape != (count, *row_shape):
        what = f"{width}-vector" if width else "number"
        raise InvalidInputError(name, f"must be one {what} or one per point ({count}), got "
                                      f"shape {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(array.reshape(count, -1)), axis=1))[0])
        raise InvalidInputError(f"{name}[{bad}]", f"must be finite, got {array[bad].tolist()}")
    return np.array(array)


def _unit_rows(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Wound:
    """A wound line with its tissue and stitch layout (mm, rad); validated on construction.

    ``points_mm`` (K, 3) in ``frame_id``; ``normal`` one 3-vector or (K, 3); the three tissue
    values one number or K. Give ``spacing_mm`` or ``count`` (not both); ``end_margin_mm`` is
    the arc length kept free at each end.
    """

    points_mm: np.ndarray
    normal: np.ndarray
    tissue_angle: np.ndarray | float
    entry_exit_distance_mm: np.ndarray | float
    wound_width_mm: np.ndarray | float
    spacing_mm: float | None = None
    count: int | None = None
    end_margin_mm: float = 0.0
    frame_id: str = DEFAULT_FRAME
    arc_mm: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        points = np.asarray(self.points_mm, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise InvalidInputError("points", f"must be at least 2 points [x, y, z], got shape "
                                              f"{points.shape}")
        points = _per_point("points", points, len(points), 3)
        count = len(points)
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
        if np.any(steps < 1e-9):
            k = int(np.flatnonzero(steps < 1e-9)[0])
            raise InvalidInputError(f"points[{k + 1}]", "repeats the point before it")
        arc = np.concatenate(([0.0], np.cumsum(steps)))
        if arc[-1] > MAX_LENGTH_MM:
            raise InvalidInputError("points", f"the line is {arc[-1] / 1000:.4g} m long, more "
                                              f"than {MAX_LENGTH_MM / 1000:g} m")
        normal = _per_point("normal", self.normal, count, 3)
        lengths = np.linalg.norm(normal, axis=1)
        if np.any(lengths < 1e-9):
            raise InvalidInputError("normal", "must be non-zero")
        normal = normal / lengths[:, None]
        set_ = object.__setattr__
        set_(self, "points_mm", points)
        set_(self, "normal", normal)
        set_(self, "arc_mm", arc)
        for name in _PER_POINT:
            label = name.removesuffix("_mm")
            set_(self, name, _per_point(label, getattr(self, name), count))
        self._check_layout()
        along = np.abs(np.einsum("ij,ij->i", normal, vertex_tangents(points)))
        if np.any(along > math.cos(MIN_NORMAL_ANGLE)):
            k = int(np.argmax(along))
            angle = math.degrees(math.acos(min(1.0, along[k])))
            raise InvalidInputError(
                "normal", f"at point {k} is {angle:.3g} deg from the wound line; it must make at "
                          f"least {math.degrees(MIN_NORMAL_ANGLE):g} deg with it")
        if not isinstance(self.frame_id, str):
            raise InvalidInputError("frame_id", f"must be a string, got {self.frame_id!r}")
        set_(self, "frame_id", self.frame_id or DEFAULT_FRAME)

    def _check_layout(self) -> None:
        if (self.spacing_mm is None) == (self.count is None):
            raise InvalidInputError("spacing", "give either spacing or count (not both)")
        if self.spacing_mm is not None and not (
                math.isfinite(self.spacing_mm) and self.spacing_mm > 0):
            raise InvalidInputError("spacing", f"must be a number > 0, got {self.spacing_mm!r}")
        if self.count is not None and not (isinstance(self.count, int) and self.count >= 1):
            raise InvalidInputError("count", f"must be a whole number >= 1, got {self.count!r}")
        margin = self.end_margin_mm
        if not (math.isfinite(margin) and margin >= 0):
            raise InvalidInputError("end_margin", f"must be a number >= 0, got {margin!r}")
        if 2 * margin > self.length_mm:
            raise InvalidInputError("end_margin", f"twice the margin ({2 * margin:.4g} mm) is "
                                                  f"longer than the line ({self.length_mm:.4g})")

    @property
    def length_mm(self) -> float:
        """Arc length of the wound line (mm)."""
        return float(self.arc_mm[-1])

    def stitch_arcs(self) -> np.ndarray:
        """Arc positions (mm) of the stitches: equally spaced, centred between the margins."""
        usable = self.length_mm - 2 * self.end_margin_mm
        if self.count is not None:
            if self.count == 1:
                return np.array([0.5 * self.length_mm])
            return self.end_margin_mm + usable * np.arange(self.count) / (self.count - 1)
        count = math.floor(usable / self.spacing_mm + 1e-9) + 1
        start = 0.5 * (self.length_mm - (count - 1) * self.spacing_mm)
        return start + self.spacing_mm * np.arange(count)


def vertex_tangents(points: np.ndarray) -> np.ndarray:
    """Unit tangents (K, 3) at the polyline's vertices: the mean of the adjacent segments'."""
    segments = _unit_rows(np.diff(points, axis=0))
    tangents = np.vstack((segments[:1], segments[:-1] + segments[1:], segments[-1:]))
    norms = np.linalg.norm(tangents, axis=1)
    # A hairpin (segments opposite) has no mean direction: take the incoming segment.
    tangents[norms < 1e-9] = np.vstack((segments[:1], segments))[norms < 1e-9]
    return _unit_rows(tangents)


@dataclass(frozen=True)
class StitchSite:
    """One stitch: its place on the line, its wound frame and its tissue (mm, rad).

    ``frame`` (4, 4) is the stitch's wound frame in the wound's ``frame_id``, translation mm.
    """

    index: int
    arc_mm: float
    frame: np.ndarray
    tissue: TissueGeometry


def _interpolate(wound: Wound, arcs: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per-point ``values`` (K, ...) linearly interpolated in arc length at ``arcs``."""
    segment = np.clip(np.searchsorted(wound.arc_mm, arcs, side="right") - 1, 0,
                      len(wound.arc_mm) - 2)
    start, stop = wound.arc_mm[segment], wound.arc_mm[segment + 1]
    fraction = ((arcs - start) / (stop - start)).reshape(-1, *([1] * (values.ndim - 1)))
    return (1 - fraction) * values[segment] + fraction * values[segment + 1]


def stitch_frames(wound: Wound, arcs: np.ndarray) -> np.ndarray:
    """Wound frames (N, 4, 4) at arc positions ``arcs`` (mm) along the line."""
    arcs = np.asarray(arcs, dtype=float)
    origin = _interpolate(wound, arcs, wound.points_mm)
    tangent = _unit_rows(_interpolate(wound, arcs, vertex_tangents(wound.points_mm)))
    normal = _interpolate(wound, arcs, wound.normal)
    normal = _unit_rows(normal - np.einsum("ij,ij->i", normal, tangent)[:, None] * tangent)
    frames = np.zeros((len(arcs), 4, 4))
    frames[:, :3, 0] = np.cross(tangent, normal)
    frames[:, :3, 1] = tangent
    frames[:, :3, 2] = normal
    frames[:, :3, 3] = origin
    frames[:, 3, 3] = 1.0
    return frames


def stitch_tissues(wound: Wound, arcs: np.ndarray) -> list[TissueGeometry]:
    """The tissue at arc positions ``arcs`` (mm); InvalidInputError names a bad one."""
    values = {name: _interpolate(wound, np.asarray(arcs, float), getattr(wound, name))
              for name in _PER_POINT}
    tissues = []
    for index in range(len(arcs)):
        try:
            tissues.append(TissueGeometry(
                tissue_angle=float(values["tissue_angle"][index]),
                entry_exit_distance=float(values["entry_exit_distance_mm"][index]),
                wound_width=float(values["wound_width_mm"][index])))
        except InvalidInputError as error:
            raise InvalidInputError(f"{error.field} (stitch {index})", error.reason) from error
    return tissues


def stitch_layout(wound: Wound) -> tuple[StitchSite, ...]:
    """The wound's stitches, in order along the line; InvalidInputError names a bad tissue."""
    arcs = wound.stitch_arcs()
    frames = stitch_frames(wound, arcs)
    return tuple(StitchSite(index, float(arc), frames[index], tissue)
                 for index, (arc, tissue) in enumerate(zip(arcs, stitch_tissues(wound, arcs),
                                                           strict=True)))

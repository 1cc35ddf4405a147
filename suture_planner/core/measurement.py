"""Measure the six suture parameters from a recorded needle-tip path in the suture plane (no ROS).

Input: the tip path (N, 2), time-ordered, in the suture plane of docs/model.md
(mm; x across the wound, + on the entry side; y up, out of the tissue) and the
:class:`~suture_planner.core.model.TissueGeometry`. The parameters are measured as the model
defines them, so for a path on the model's own circle they equal
:func:`~suture_planner.core.model.evaluate`:

* Actual entry point Ia: the first crossing of the entry-side surface line *into* the tissue at a
  point on the tissue (not in the wound: offset from Id at most ``t``; beyond Id the surface
  continues), linearly interpolated between the two samples around it. The actual exit point Oa:
  the first crossing of the exit-side surface line *out of* the tissue after that.
* The needle turns about a fixed centre, so the samples inside the tissue (at least 3; the
  interpolated Ia and Oa lie on chords, not on the circle, and are left out) are fitted with a
  least-squares circle (algebraic fit refined geometrically). The tip's direction of travel at
  Ia and Oa is that circle's tangent there, oriented by the path's sense of rotation: it is the
  needle's direction *in the tissue*, unaffected by an approach motion that meets Ia from another
  direction, and has no sampling error on a circular path.
* ``beta_in``: angle between the travel direction at Ia and the entry surface pointing away from
  the wound (ideal pi/2). ``beta_out``: its mirror image, the angle between the travel direction
  at Oa and the exit surface pointing *toward* the wound; both equal the model's
  ``pi/2 + alpha``.
* ``e_in``/``e_out``: distance along the surface from Id/Od to Ia/Oa (the signed offsets,
  + toward the wound, are kept in :class:`Measurement`, as in the model's ``Evaluation``).
* ``d_h = h_e - min y`` of the path inside the tissue. It equals the model's ``h_e - (l0 - r)``
  when the circle's lowest point lies on the arc in the tissue (the usual case: the needle passes
  under the wound); otherwise the path's lowest point is Ia or Oa and the measured depth is the
  honest one.
* ``s_n = |x|`` of the needle centre: the mean centre over the in-tissue samples when the centre
  path is given (the direct measurement), else the fitted circle's centre. For a circular path
  both equal ``|s0|``, which is also the x of the lowest point (reported too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from suture_planner.core.errors import SuturePlannerError
from suture_planner.core.model import SurfaceLine, SutureParameters, TissueGeometry


class MeasurementError(SuturePlannerError, ValueError):
    """The path cannot be measured (never enters or leaves the tissue, malformed input)."""


@dataclass(frozen=True)
class Circle:
    """Least-squares circle: centre (2,), radius and RMS geometric residual (mm)."""

    center: np.ndarray
    radius: float
    residual_rms: float


@dataclass(frozen=True)
class Measurement:
    """Suture parameters measured from a tip path, with the geometry they came from (mm, rad).

    ``entry_index``/``exit_index``: the sample just before the entry/exit crossing.
    ``center`` is the centre ``s_n`` was taken from (see the module docstring).
    """

    parameters: SutureParameters
    entry_point: np.ndarray
    exit_point: np.ndarray
    entry_offset: float
    exit_offset: float
    lowest_point: np.ndarray
    center: np.ndarray
    circle: Circle
    entry_index: int
    exit_index: int


def suture_plane(points_w: np.ndarray) -> np.ndarray:
    """Wound-frame points (..., 3) as suture-plane points (..., 2): (x, y) = (x_W, z_W)."""
    return np.asarray(points_w, dtype=float)[..., [0, 2]]


def _first_crossing(surface: SurfaceLine, path: np.ndarray, inward: bool, start: int
                    ) -> tuple[int, np.ndarray] | None:
    """First segment k >= start crossing the surface (into the tissue if ``inward``) at a point
    on the tissue; returns k and the interpolated crossing point."""
    side = surface.side(path)
    before, after = side[:-1], side[1:]
    crosses = (before > 0.0) & (after <= 0.0) if inward else (before <= 0.0) & (after > 0.0)
    crosses[:start] = False
    k = np.flatnonzero(crosses)
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = before[k] / (before[k] - after[k])
    points = path[k] + fraction[:, None] * (path[k + 1] - path[k])
    on_tissue = np.flatnonzero(surface.offset(points) <= surface.length)
    if on_tissue.size == 0:
        return None
    first = on_tissue[0]
    return int(k[first]), points[first]


def fit_circle(points: np.ndarray) -> Circle:
    """Least-squares circle through points (M >= 3, 2): algebraic (Kasa) fit, then geometric."""
    points = np.asarray(points, dtype=float)
    if len(points) < 3:
        raise MeasurementError(f"a circle fit needs at least 3 points, got {len(points)}")
    mean = points.mean(axis=0)
    local = points - mean
    design = np.column_stack([2.0 * local, np.ones(len(local))])
    (a, b, c), *_ = np.linalg.lstsq(design, (local * local).sum(axis=1), rcond=None)
    start = np.array([a, b, math.sqrt(max(c + a * a + b * b, 0.0))])

    def residuals(x: np.ndarray) -> np.ndarray:
        return np.hypot(*(local - x[:2]).T) - x[2]

    def jacobian(x: np.ndarray) -> np.ndarray:
        delta = local - x[:2]
        distance = np.maximum(np.hypot(*delta.T), 1e-12)
        return np.column_stack([-delta / distance[:, None], -np.ones(len(local))])

    fit = least_squares(residuals, start, jac=jacobian, method="lm", xtol=1e-15, ftol=1e-15)
    rms = float(np.sqrt(np.mean(fit.fun ** 2)))
    return Circle(center=fit.x[:2] + mean, radius=abs(float(fit.x[2])), residual_rms=rms)


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    """Unsigned angle between two plane vectors (rad, in [0, pi])."""
    return math.atan2(abs(float(u[0] * v[1] - u[1] * v[0])), float(u @ v))


def measure(tissue: TissueGeometry, tip_path: np.ndarray,
            center_path: np.ndarray | None = None) -> Measurement:
    """Measure the six suture parameters of a time-ordered tip path (N, 2) in the suture plane.

    ``center_path`` (N, 2), the needle centre at the same samples, is optional (see the module
    docstring for what it changes). Raises :class:`MeasurementError` if the path never enters
    the tissue through the entry-side surface or never leaves it through the exit side.
    """
    path = np.asarray(tip_path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 3:
        raise MeasurementError(f"tip_path must have shape (N >= 3, 2), got {path.shape}")
    if not np.all(np.isfinite(path)):
        raise MeasurementError("tip_path has non-finite samples")
    entry_surface, exit_surface = tissue.surfaces()
    entry = _first_crossing(entry_surface, path, inward=True, start=0)
    if entry is None:
        raise MeasurementError("the tip path never enters the tissue through the entry-side "
                               "surface (it misses the tissue or only passes the wound)")
    k_in, entry_point = entry
    exit_ = _first_crossing(exit_surface, path, inward=False, start=k_in + 1)
    if exit_ is None:
        raise MeasurementError(f"the tip path enters the tissue (sample {k_in}) but never "
                               "leaves it through the exit-side surface")
    k_out, exit_point = exit_
    samples = path[k_in + 1:k_out + 1]
    if len(samples) < 3:
        raise MeasurementError(f"only {len(samples)} samples of the tip path lie in the tissue; "
                               "at least 3 are needed to fit the needle circle")
    circle = fit_circle(samples)

    steps = np.diff(samples, axis=0)
    turn = np.sum((samples[:-1, 0] - circle.center[0]) * steps[:, 1]
                  - (samples[:-1, 1] - circle.center[1]) * steps[:, 0])
    sense = 1.0 if turn >= 0.0 else -1.0  # +1: counter-clockwise

    def travel(point: np.ndarray) -> np.ndarray:
        radial = point - circle.center
        return sense * np.array([-radial[1], radial[0]])

    beta_in = _angle(travel(entry_point), -entry_surface.toward_wound)
    beta_out = _angle(travel(exit_point), exit_surface.toward_wound)
    entry_offset = float(entry_surface.offset(entry_point))
    exit_offset = float(exit_surface.offset(exit_point))
    inside = np.vstack([entry_point, samples, exit_point])
    lowest = inside[np.argmin(inside[:, 1])]
    if center_path is None:
        center = circle.center
    else:
        centers = np.asarray(center_path, dtype=float)
        if centers.shape != path.shape:
            raise MeasurementError(f"center_path must have the tip path's shape {path.shape}, "
                                   f"got {centers.shape}")
        center = centers[k_in + 1:k_out + 1].mean(axis=0)  # the samples in the tissue
    parameters = SutureParameters(
        beta_in=beta_in, e_in=abs(entry_offset), d_h=tissue.edge_height - float(lowest[1]),
        s_n=abs(float(center[0])), beta_out=beta_out, e_out=abs(exit_offset))
    return Measurement(parameters=parameters, entry_point=entry_point, exit_point=exit_point,
                       entry_offset=entry_offset, exit_offset=exit_offset, lowest_point=lowest,
                       center=center, circle=circle, entry_index=k_in, exit_index=k_out)

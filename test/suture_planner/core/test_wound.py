"""The wound type and its stitch layout: frames on straight and curved lines, bad wounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.wound import Wound, stitch_layout

PAPER = dict(tissue_angle=4 * math.pi / 5, entry_exit_distance_mm=16.0, wound_width_mm=5.5)


def _arc_wound(radius: float = 30.0, span: float = math.radians(60), samples: int = 41,
               **layout) -> Wound:
    """A wound on a circle of ``radius`` in the plane z = 0, tissue facing +z."""
    angles = np.linspace(0.0, span, samples)
    points = np.column_stack((radius * np.cos(angles), radius * np.sin(angles),
                              np.zeros(samples)))
    return Wound(points_mm=points, normal=[0.0, 0.0, 1.0], **PAPER, **(layout or
                 {"spacing_mm": 6.0}))


def _distance_to_polyline(point: np.ndarray, points: np.ndarray) -> float:
    starts, ends = points[:-1], points[1:]
    direction = ends - starts
    t = np.clip(np.einsum("ij,ij->i", point - starts, direction)
                / np.einsum("ij,ij->i", direction, direction), 0.0, 1.0)
    return float(np.min(np.linalg.norm(starts + t[:, None] * direction - point, axis=1)))


def _assert_frames(wound: Wound, tangent_at, tolerance: float = 1e-9) -> None:
    sites = stitch_layout(wound)
    for site in sites:
        rotation, origin = site.frame[:3, :3], site.frame[:3, 3]
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
        assert _distance_to_polyline(origin, wound.points_mm) < 1e-9
        tangent = tangent_at(origin)
        # The suture plane (x-z) is perpendicular to the tangent: y is the tangent.
        np.testing.assert_allclose(rotation[:, 1], tangent, atol=tolerance)
        assert abs(rotation[:, 0] @ tangent) < tolerance
        assert abs(rotation[:, 2] @ tangent) < tolerance
        # ... and contains the tissue normal.
        assert rotation[:, 2] @ wound.normal[0] > 1 - 1e-6


def test_straight_wound_frames_are_on_the_line_with_y_along_it():
    wound = Wound(points_mm=[[0, 0, 0], [0, 24, 0]], normal=[0, 0, 1], spacing_mm=6.0,
                  end_margin_mm=3.0, **PAPER)
    sites = stitch_layout(wound)
    assert [site.arc_mm for site in sites] == pytest.approx([3.0, 9.0, 15.0, 21.0])
    _assert_frames(wound, lambda origin: np.array([0.0, 1.0, 0.0]))
    # x = y x z points across the wound.
    np.testing.assert_allclose(sites[0].frame[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)


def test_arc_of_30_mm_radius_frames_follow_the_true_tangent():
    wound = _arc_wound(radius=30.0)

    def circle_tangent(origin: np.ndarray) -> np.ndarray:
        angle = math.atan2(origin[1], origin[0])
        return np.array([-math.sin(angle), math.cos(angle), 0.0])

    # Between vertices the line is a chord: its frames follow the circle to well within the
    # turn of one segment (1.5 degrees here).
    _assert_frames(wound, circle_tangent, tolerance=math.radians(1.5) / 8)
    sites = stitch_layout(wound)
    spacing = np.diff([site.arc_mm for site in sites])
    np.testing.assert_allclose(spacing, 6.0)
    assert len(sites) == math.floor(wound.length_mm / 6.0) + 1


@settings(max_examples=40, deadline=None)
@given(direction=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
       count=st.integers(1, 8), margin=st.floats(0.0, 10.0))
def test_stitches_at_equal_arc_length_on_any_straight_line(direction, count, margin):
    direction = np.asarray(direction) / np.linalg.norm(direction)
    normal = np.cross(direction, [1.0, 0.0, 0.0])
    if np.linalg.norm(normal) < 0.1:
        normal = np.cross(direction, [0.0, 1.0, 0.0])
    start = np.array([10.0, 0.0, 0.0])
    wound = Wound(points_mm=[start, start + 30 * direction], normal=normal, count=count,
                  end_margin_mm=margin, **PAPER)
    arcs = [site.arc_mm for site in stitch_layout(wound)]
    if count > 1:
        np.testing.assert_allclose(np.diff(arcs), (30 - 2 * margin) / (count - 1))
        assert arcs[0] == pytest.approx(margin)
    _assert_frames(wound, lambda origin: direction)


def test_per_point_tissue_is_interpolated_along_the_line():
    wound = Wound(points_mm=[[0, 0, 0], [0, 20, 0]], normal=[0, 0, 1], count=3,
                  tissue_angle=math.pi, entry_exit_distance_mm=[14.0, 18.0],
                  wound_width_mm=5.0)
    sites = stitch_layout(wound)
    assert [s.tissue.entry_exit_distance for s in sites] == pytest.approx([14.0, 16.0, 18.0])


@pytest.mark.parametrize(("changes", "field"), [
    (dict(points_mm=[[0, 0, 0]]), "points"),
    (dict(points_mm=[[0, 0, 0], [0, math.nan, 0]]), "points[1]"),
    (dict(normal=[0, 0, 0]), "normal"),
    (dict(normal=[0, 1, 0]), "normal"),
    (dict(spacing_mm=0.0), "spacing"),
    (dict(spacing_mm=-2.0), "spacing"),
    (dict(points_mm=[[0, 0, 0], [0, 250, 0]]), "points"),
    (dict(end_margin_mm=20.0), "end_margin"),
    (dict(wound_width_mm=20.0), "wound_width (stitch 0)"),
])
def test_bad_wounds_name_the_field(changes, field):
    values = dict(points_mm=[[0, 0, 0], [0, 24, 0]], normal=[0, 0, 1], spacing_mm=6.0, **PAPER)
    values.update(changes)
    with pytest.raises(InvalidInputError) as raised:
        stitch_layout(Wound(**values))
    assert raised.value.field == field

"""Phantoms: the truth agrees with the tissue model, the camera hides what it cannot see."""

from __future__ import annotations

import math

import numpy as np
import pytest

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import TissueGeometry
from suture_planner.core.perception.phantom import PhantomSpec, make_phantom


def test_truth_matches_the_tissue_model():
    spec = PhantomSpec(tissue_angle=math.radians(130), wound_width_mm=4.0, pose_mm=np.eye(4))
    truth = make_phantom(spec).truth
    tissue = TissueGeometry(spec.tissue_angle, spec.entry_exit_distance_mm, spec.wound_width_mm)
    np.testing.assert_allclose(truth.tissue_angle, spec.tissue_angle)
    np.testing.assert_allclose(truth.wound_width_mm, 4.0)
    # The stitch origins are h_e below the edges' midpoint.
    np.testing.assert_allclose(truth.line_mm[:, 2] - truth.points_mm[:, 2], tissue.edge_height)
    np.testing.assert_allclose(truth.normal, np.tile([0.0, 0.0, 1.0], (len(truth.normal), 1)),
                               atol=1e-12)


def test_same_seed_same_cloud_and_counts():
    spec = PhantomSpec(point_count=20_000, outlier_fraction=0.1)
    first, second = make_phantom(spec), make_phantom(spec)
    np.testing.assert_array_equal(first.points_mm, second.points_mm)
    assert len(first.points_mm) == 20_000


def test_the_camera_hides_the_wall_facing_away():
    spec = PhantomSpec(pose_mm=np.eye(4), noise_mm=0.0, outlier_fraction=0.0,
                       camera_tilt=math.radians(30), camera_azimuth=0.0)
    cloud = make_phantom(spec).points_mm
    half = 0.5 * spec.wound_width_mm
    deep = cloud[:, 2] < -1.0
    near_minus_wall = np.abs(cloud[:, 0] + half) < 0.05
    near_plus_wall = np.abs(cloud[:, 0] - half) < 0.05
    assert np.sum(deep & near_minus_wall) > 100     # faces the camera
    assert np.sum(deep & near_plus_wall) == 0       # faces away


def test_bad_specs_are_refused():
    with pytest.raises(InvalidInputError, match="tissue_angle"):
        PhantomSpec(tissue_angle=4.0)
    with pytest.raises(InvalidInputError, match="line_radius_mm"):
        PhantomSpec(line_radius_mm=5.0, length_mm=30.0)

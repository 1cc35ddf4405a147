"""The wound read from phantom clouds: known truth within tolerances; bad clouds refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.perception.phantom import PhantomSpec, make_phantom
from suture_planner.core.perception.wound_estimate import estimate_wound
from suture_planner.core.wound import stitch_layout


def _errors(spec: PhantomSpec) -> dict[str, float]:
    phantom = make_phantom(spec)
    estimate = estimate_wound(phantom.points_mm, phantom.truth.frame_id,
                              spec.entry_exit_distance_mm)
    assert estimate.ok, estimate.reason
    truth = phantom.truth
    distance, nearest = cKDTree(truth.line_mm).query(estimate.line_mm)
    cosine = np.einsum("ij,ij->i", estimate.normal, truth.normal[nearest])
    return {
        "gamma_deg": abs(math.degrees(np.mean(estimate.tissue_angle
                                              - truth.tissue_angle[nearest]))),
        "width_mm": abs(float(np.mean(estimate.wound_width_mm
                                      - truth.wound_width_mm[nearest]))),
        "line_mm": float(np.sqrt(np.mean(distance ** 2))),
        "points_mm": float(np.sqrt(np.mean(np.sum(
            (estimate.wound.points_mm - truth.points_mm[nearest]) ** 2, axis=1)))),
        "normal_deg": math.degrees(float(np.max(np.arccos(np.clip(cosine, -1, 1))))),
        "length_mm": abs(estimate.wound.length_mm - spec.length_mm),
    }


CASES = {
    "straight, paper tissue": PhantomSpec(),
    "flat tissue": PhantomSpec(tissue_angle=math.pi),
    "steep tissue": PhantomSpec(tissue_angle=math.radians(100)),
    "narrow wound": PhantomSpec(wound_width_mm=2.0),
    "wide wound": PhantomSpec(wound_width_mm=8.0),
    "curved wound": PhantomSpec(line_radius_mm=-40.0, length_mm=20.0),
    "domed tissue": PhantomSpec(surface_radius_mm=80.0),
    "camera from the side": PhantomSpec(camera_tilt=math.radians(35), camera_azimuth=2.0),
}


@pytest.mark.parametrize("name", CASES)
def test_known_phantoms_are_measured_within_tolerance(name):
    errors = _errors(CASES[name])
    assert errors["gamma_deg"] < 2.0, errors
    assert errors["width_mm"] < 0.4, errors
    assert errors["line_mm"] < 0.6, errors
    assert errors["points_mm"] < 0.6, errors
    assert errors["normal_deg"] < 2.0, errors
    assert errors["length_mm"] < 2.5, errors


def test_a_hard_cloud_still_gives_a_wound():
    """0.5 mm noise, 10 % outliers, holes and uneven density, all at once."""
    errors = _errors(PhantomSpec(noise_mm=0.5, outlier_fraction=0.1, holes=4,
                                 density_variation=0.6, seed=3))
    assert errors["gamma_deg"] < 3.0 and errors["width_mm"] < 0.6, errors
    assert errors["line_mm"] < 0.8, errors


def test_the_estimate_is_a_plannable_wound_with_its_uncertainty():
    phantom = make_phantom(PhantomSpec())
    estimate = estimate_wound(phantom.points_mm, "raven_base", 16.0, spacing_mm=6.0)
    sites = stitch_layout(estimate.wound)
    assert len(sites) >= 3
    assert estimate.wound.frame_id == "raven_base"
    assert 0 < estimate.tissue_angle_std < math.radians(2)
    assert 0 < estimate.wound_width_std_mm < 0.3 and 0 < estimate.line_rms_mm < 0.3
    model = estimate.error_model(ErrorModel())
    assert model.tissue_angle_std == pytest.approx(estimate.tissue_angle_std)
    assert model.wound_width_std == pytest.approx(estimate.wound_width_std_mm)
    # Entry edge on +x of the stitch frames (x = y cross z), exit on -x.
    frame = sites[1].frame
    assert np.dot(estimate.entry_edge_mm[1] - estimate.line_mm[1], frame[:3, 0]) > 0
    # The stitch origins lie below the edges (gamma < pi).
    below = np.einsum("ij,ij->i", estimate.line_mm - estimate.wound.points_mm, estimate.normal)
    assert np.all(below > 0.5)


def _flat_cloud(count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack((rng.uniform(-10, 10, (count, 2)), rng.normal(0, 0.2, count)))


@pytest.mark.parametrize(("cloud", "words"), [
    (np.zeros((0, 3)), "empty"),
    (np.full((2000, 3), np.nan), "all 2000 are NaN"),
    (_flat_cloud(100), "too few points"),
    (_flat_cloud(20_000), "no gap"),
])
def test_clouds_without_a_wound_are_answered_with_the_reason(cloud, words):
    estimate = estimate_wound(cloud, "raven_base")
    assert not estimate.ok and words in estimate.reason
    assert estimate.wound is None


def test_two_wounds_are_refused():
    one = make_phantom(PhantomSpec(pose_mm=np.eye(4), half_extent_mm=9.0, seed=1)).points_mm
    shifted = one + np.array([18.0, 0.0, 0.0])
    estimate = estimate_wound(np.vstack((one, shifted)), "raven_base")
    assert not estimate.ok and "two gaps" in estimate.reason


def test_a_gap_wider_than_the_entry_exit_distance_is_refused():
    phantom = make_phantom(PhantomSpec(wound_width_mm=10.0, entry_exit_distance_mm=14.0,
                                       half_extent_mm=12.0))
    estimate = estimate_wound(phantom.points_mm, "raven_base", entry_exit_distance_mm=9.5)
    assert not estimate.ok and "wider than the model allows" in estimate.reason


def test_bad_arguments_raise_naming_the_field():
    with pytest.raises(InvalidInputError, match="frame_id"):
        estimate_wound(_flat_cloud(1000), "")
    with pytest.raises(InvalidInputError, match="points"):
        estimate_wound(np.zeros((10, 2)), "raven_base")
    with pytest.raises(InvalidInputError, match="entry_exit_distance"):
        estimate_wound(_flat_cloud(1000), "raven_base", entry_exit_distance_mm=-1.0)


@settings(max_examples=8, deadline=None)
@given(gamma_deg=st.floats(110, 180), width=st.floats(2.5, 7.5), seed=st.integers(0, 1000),
       length=st.floats(15, 30))
def test_random_straight_phantoms(gamma_deg, width, seed, length):
    errors = _errors(PhantomSpec(tissue_angle=math.radians(gamma_deg), wound_width_mm=width,
                                 length_mm=length, seed=seed, point_count=30_000))
    assert errors["gamma_deg"] < 2.5 and errors["width_mm"] < 0.5, errors
    assert errors["line_mm"] < 0.6, errors

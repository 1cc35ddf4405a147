"""Measuring suture parameters from tip paths: the model's own circles, symmetry, misses."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from suture_planner.core.measurement import MeasurementError, fit_circle, measure, suture_plane
from suture_planner.core.model import (
    PARAMETER_NAMES,
    PlanningConstraints,
    TissueGeometry,
    entry_exit_points,
    evaluate,
)
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.trajectory import TrajectoryOptions, generate_needle_trajectory

PAPER = PAPER_TISSUE
LIMITS = PlanningConstraints()


def values(parameters) -> np.ndarray:
    return np.array([getattr(parameters, name) for name in PARAMETER_NAMES])


def circle_path(center, radius, start_angle, stop_angle, step) -> np.ndarray:
    """Tip path turning clockwise about ``center`` from start_angle down to stop_angle."""
    angles = np.arange(start_angle, stop_angle, -step)
    return np.column_stack([center[0] + radius * np.cos(angles),
                            center[1] + radius * np.sin(angles)])


def candidate_path(tissue, s0, l0, d_c, a_n, step, phase):
    """Clockwise path about the candidate's centre, from 15 deg before Ia to 15 deg after Oa;
    ``phase`` (0..1 of a step) shifts the samples off Ia and Oa."""
    ev = evaluate(tissue, LIMITS, s0, l0, d_c, a_n)
    entry, exit_ = entry_exit_points(tissue, float(ev.entry_offset), float(ev.exit_offset))
    center = np.array([s0, l0])
    a_entry = math.atan2(*(entry - center)[::-1])
    arc = (a_entry - math.atan2(*(exit_ - center)[::-1])) % (2 * math.pi)
    margin = math.radians(15.0)
    start = a_entry + margin + phase * step
    return ev, circle_path(center, 0.5 * d_c, start, a_entry - arc - margin, step)


@st.composite
def feasible_candidates(draw):
    """A tissue and a feasible candidate whose circle's lowest point lies in the tissue and
    whose arc in the tissue spans more than 0.2 rad."""
    gamma = draw(st.floats(0.6 * math.pi, math.pi))
    l_io = draw(st.floats(10.0, 24.0))
    tissue = TissueGeometry(gamma, l_io, draw(st.floats(0.15, 0.6)) * l_io)
    s0 = np.linspace(-0.5 * l_io, 0.5 * l_io, 9)[:, None, None, None]
    l0 = np.linspace(-l_io, 2 * l_io, 25)[None, :, None, None]
    d_c = np.linspace(10.0, 77.0, 12)[None, None, :, None]
    a_n = np.array([0.25, 0.375, 0.5, 0.625])[None, None, None, :]
    ev = evaluate(tissue, LIMITS, s0, l0, d_c, a_n)
    bottom = np.stack(np.broadcast_arrays(s0, l0 - 0.5 * d_c), axis=-1)
    half, phi = 0.5 * l_io, tissue.phi
    below_entry = (bottom[..., 0] - half) * math.sin(phi) + bottom[..., 1] * math.cos(phi) < 0
    below_exit = -(bottom[..., 0] + half) * math.sin(phi) + bottom[..., 1] * math.cos(phi) < 0
    long_arc = ev.margins["passes_under_wound"] > 0.2  # >= 11 samples in the tissue at 1 deg
    ok = np.argwhere(ev.feasible & below_entry & below_exit & long_arc)
    assume(len(ok) > 0)
    i, j, k, m = ok[draw(st.integers(0, len(ok) - 1))]
    return tissue, (float(s0[i, 0, 0, 0]), float(l0[0, j, 0, 0]), float(d_c[0, 0, k, 0]),
                    float(a_n[0, 0, 0, m]))


@pytest.mark.parametrize(("step_deg", "tol_mm", "tol_rad"), [(0.01, 1e-6, 1e-6),
                                                             (1.0, 0.05, 0.005)])
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(case=feasible_candidates(), phase=st.floats(0.0, 1.0))
def test_model_circle_measures_as_evaluate_predicts(case, phase, step_deg, tol_mm, tol_rad):
    tissue, candidate = case
    ev, path = candidate_path(tissue, *candidate, math.radians(step_deg), phase)
    m = measure(tissue, path)
    expected = np.array([ev.beta_in, abs(ev.entry_offset), ev.d_h, ev.s_n, ev.beta_out,
                         abs(ev.exit_offset)], dtype=float)
    tolerance = np.array([tol_rad, tol_mm, tol_mm, tol_mm, tol_rad, tol_mm])
    np.testing.assert_array_less(np.abs(values(m.parameters) - expected), tolerance)
    assert m.entry_offset == pytest.approx(float(ev.entry_offset), abs=tol_mm)
    assert m.exit_offset == pytest.approx(float(ev.exit_offset), abs=tol_mm)
    assert m.circle.radius == pytest.approx(0.5 * candidate[2], abs=1e-6)
    np.testing.assert_allclose(m.circle.center, candidate[:2], atol=1e-6)
    half_step_arc = 0.5 * math.radians(step_deg) * 0.5 * candidate[2]
    assert m.lowest_point[0] == pytest.approx(candidate[0], abs=half_step_arc + 1e-9)


def test_paper_plan_trajectory_measures_the_plan():
    result = plan(PAPER)
    trajectory = generate_needle_trajectory(result, TrajectoryOptions(angle_step=1e-4))
    tip = suture_plane(trajectory.tip_positions())
    m = measure(PAPER, tip)
    np.testing.assert_allclose(values(m.parameters), values(result.parameters), atol=1e-6)
    np.testing.assert_allclose(m.entry_point, result.entry_point_mm, atol=1e-9)
    np.testing.assert_allclose(m.exit_point, result.exit_point_mm, atol=1e-9)
    # The approach reaches Ia straight from above; the entry angle is still the needle's.
    assert m.parameters.beta_in == pytest.approx(result.parameters.beta_in, abs=1e-9)


def noisy_paper_path(seed: int, sigma: float) -> np.ndarray:
    result = plan(PAPER)
    tip = suture_plane(generate_needle_trajectory(result).tip_positions())
    return tip + np.random.default_rng(seed).normal(0.0, sigma, tip.shape)


def test_mirror_and_reverse_swaps_entry_and_exit():
    path = noisy_paper_path(3, 0.02)
    path[:, 0] += 0.7  # off-centre, so s_n and the two sides differ
    m = measure(PAPER, path)
    mirrored = measure(PAPER, (path * [-1.0, 1.0])[::-1])
    p, q = m.parameters, mirrored.parameters
    assert (q.beta_in, q.e_in, q.beta_out, q.e_out) == pytest.approx(
        (p.beta_out, p.e_out, p.beta_in, p.e_in), abs=1e-9)
    assert (q.d_h, q.s_n) == pytest.approx((p.d_h, p.s_n), abs=1e-9)
    assert p.s_n == pytest.approx(0.7, abs=0.05)
    assert p.e_in != pytest.approx(p.e_out, abs=0.1)


def test_noise_is_absorbed_by_the_circle_fit():
    result = plan(PAPER)
    m = measure(PAPER, noisy_paper_path(0, 0.02))
    errors = np.abs(values(m.parameters) - values(result.parameters))
    np.testing.assert_array_less(errors, [0.02, 0.1, 0.1, 0.05, 0.02, 0.1])
    assert 0.005 < m.circle.residual_rms < 0.05


def test_centre_path_gives_the_symmetry():
    result = plan(PAPER)
    trajectory = generate_needle_trajectory(result)
    tip = suture_plane(trajectory.tip_positions())
    centre = suture_plane(trajectory.needle_poses[:, :3, 3]) + np.array([0.4, 0.0])
    m = measure(PAPER, tip, centre)
    assert m.parameters.s_n == pytest.approx(0.4, abs=1e-12)
    assert m.circle.center[0] == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(MeasurementError, match="center_path"):
        measure(PAPER, tip, centre[:-1])


def test_offsets_are_signed_but_errors_are_distances():
    # A needle pushed out to the entry side enters beyond Id (offset < 0) and exits between
    # Od and the wound (offset > 0).
    ev, path = candidate_path(PAPER, 3.0, 2.0, 22.0, 0.5, math.radians(0.5), 0.3)
    m = measure(PAPER, path)
    assert float(ev.entry_offset) < 0 < float(ev.exit_offset)
    assert m.entry_offset == pytest.approx(float(ev.entry_offset), abs=1e-3)
    assert m.parameters.e_in == pytest.approx(-m.entry_offset)


def test_path_missing_the_tissue_raises():
    above = circle_path((0.0, 30.0), 10.0, math.pi, -math.pi, math.radians(1.0))
    with pytest.raises(MeasurementError, match="never enters"):
        measure(PAPER, above)


def test_path_through_the_wound_is_not_an_entry():
    down = np.column_stack([np.zeros(50), np.linspace(10.0, -10.0, 50)])
    with pytest.raises(MeasurementError, match="never enters"):
        measure(PAPER, down)


def test_path_that_stays_in_the_tissue_raises():
    path = noisy_paper_path(1, 0.0)
    m = measure(PAPER, path)
    with pytest.raises(MeasurementError, match="never leaves"):
        measure(PAPER, path[:m.exit_index])


def test_too_coarse_a_path_cannot_be_fitted():
    result = plan(PAPER)
    center, entry = result.center_mm, result.entry_point_mm
    a_entry = math.atan2(*(entry - center)[::-1])
    # Samples 10 deg before Ia, then every 50 deg: two of them fall in the ~105 deg arc.
    path = circle_path(center, result.needle.radius_mm, a_entry + math.radians(10.0),
                       a_entry - math.radians(200.0), math.radians(50.0))
    with pytest.raises(MeasurementError, match="only 2 samples"):
        measure(PAPER, path)


@pytest.mark.parametrize("bad", [np.zeros((2, 2)), np.zeros((5, 3)),
                                 np.full((5, 2), np.nan)])
def test_malformed_path_raises(bad):
    with pytest.raises(MeasurementError, match="tip_path"):
        measure(PAPER, bad)


def test_circle_fit_recovers_a_short_noisy_arc():
    rng = np.random.default_rng(7)
    angles = np.linspace(0.2, 1.4, 60)
    points = np.column_stack([2.0 + 12.0 * np.cos(angles), -1.0 + 12.0 * np.sin(angles)])
    circle = fit_circle(points + rng.normal(0.0, 0.01, points.shape))
    np.testing.assert_allclose(circle.center, [2.0, -1.0], atol=0.05)
    assert circle.radius == pytest.approx(12.0, abs=0.05)
    with pytest.raises(MeasurementError, match="at least 3"):
        fit_circle(points[:2])

"""Model geometry: closed forms on flat tissue, symmetry and point properties, validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    CONSTRAINT_NAMES,
    MIRRORED_CONSTRAINT,
    PlanningConstraints,
    SearchDomain,
    SutureParameters,
    SutureWeights,
    TissueGeometry,
    constraint_violations,
    entry_exit_points,
    evaluate,
)
from suture_planner.core.paper import PAPER_TISSUE

LIMITS = PlanningConstraints()
PAPER = PAPER_TISSUE


def test_flat_tissue_hand_worked_case():
    # gamma = pi: both surfaces are y = 0. r = 10, C = (0, 6): alpha = asin(0.6), the circle
    # meets y = 0 at x = +-8, exactly the desired points for l_io = 16.
    flat = TissueGeometry(math.pi, 16.0, 4.0)
    ev = evaluate(flat, LIMITS, 0.0, 6.0, 20.0, 0.5)
    alpha = math.asin(0.6)
    assert flat.phi == 0.0 and flat.edge_height == 0.0 and flat.surface_length == 6.0
    assert float(ev.beta_in) == pytest.approx(math.pi / 2 + alpha)
    assert float(ev.beta_out) == pytest.approx(math.pi / 2 + alpha)
    assert float(ev.entry_offset) == pytest.approx(0.0, abs=1e-12)
    assert float(ev.d_h) == pytest.approx(4.0)  # lowest point y = 6 - 10 = -4
    theta = math.pi - 2 * alpha
    assert float(ev.grasp_length) == pytest.approx(0.5 * 10 * (math.pi - theta))
    # Tail at bite is diametrically opposite Ia = (8, 0) about C = (0, 6): y = 12.
    assert float(ev.margins["bite_clearance"]) == pytest.approx(12.0 - 8.0)


def test_flat_tissue_offsets_follow_closed_form():
    flat = TissueGeometry(math.pi, 20.0, 2.0)
    s0 = np.array([-3.0, 0.0, 2.5])
    l0, r = 4.0, 9.0
    ev = evaluate(flat, LIMITS, s0, l0, 2 * r, 0.625)
    half_chord = math.sqrt(r * r - l0 * l0)
    np.testing.assert_allclose(ev.entry_offset, (10.0 - s0) - half_chord)
    np.testing.assert_allclose(ev.exit_offset, (10.0 + s0) - half_chord)
    np.testing.assert_allclose(ev.s_n, np.abs(s0))


def test_paper_case_ctx_on_switching_boundary():
    ev = evaluate(PAPER, LIMITS, 0.0, 7.9634, 48.0 / (math.pi * 0.5), 0.5)
    assert float(ev.grasp_length) == pytest.approx(10.0, abs=2e-3)
    assert float(ev.beta_in) == pytest.approx(1.911, abs=2e-3)
    assert abs(float(ev.entry_offset)) == pytest.approx(4.333, abs=2e-3)
    assert float(ev.d_h) == pytest.approx(9.021, abs=2e-3)
    assert bool(ev.feasible)


def test_missed_circle_is_infeasible_not_an_error():
    ev = evaluate(PAPER, LIMITS, 0.0, 30.0, 10.0, 0.5)  # circle far above the tissue
    assert not bool(ev.feasible)
    assert float(ev.margins["entry_reach"]) < 0


candidates = st.tuples(
    st.floats(0.35 * math.pi, math.pi),  # gamma
    st.floats(8.0, 30.0),  # l_io
    st.floats(0.05, 0.8),  # w_w / l_io
    st.floats(-1.0, 1.0),  # s0 / (l_io/2)
    st.floats(-1.0, 2.0),  # l0 / l_io
    st.floats(10.0, 77.0),  # d_c
    st.sampled_from([0.25, 0.375, 0.5, 0.625]),
)


@settings(max_examples=150, deadline=None)
@given(candidates)
def test_mirroring_flips_s0_and_swaps_entry_and_exit(c):
    gamma, l_io, ww, s, height, d, a = c
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    s0, l0 = s * l_io / 2, height * l_io
    ev, mirror = evaluate(tissue, LIMITS, s0, l0, d, a), evaluate(tissue, LIMITS, -s0, l0, d, a)
    np.testing.assert_allclose(ev.beta_in, mirror.beta_out, equal_nan=True)
    np.testing.assert_allclose(ev.entry_offset, mirror.exit_offset, equal_nan=True)
    np.testing.assert_allclose(ev.d_h, mirror.d_h)
    for name in CONSTRAINT_NAMES:
        np.testing.assert_allclose(ev.margins[name], mirror.margins[MIRRORED_CONSTRAINT[name]],
                                   atol=1e-9, equal_nan=True)
    assert bool(ev.feasible) == bool(mirror.feasible)


@settings(max_examples=150, deadline=None)
@given(candidates)
def test_actual_points_lie_on_surfaces_and_needle_circle(c):
    gamma, l_io, ww, s, height, d, a = c
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    s0, l0, r = s * l_io / 2, height * l_io, d / 2
    ev = evaluate(tissue, LIMITS, s0, l0, d, a)
    if np.isnan(ev.entry_offset) or np.isnan(ev.exit_offset):
        return
    entry, exit_ = entry_exit_points(tissue, float(ev.entry_offset), float(ev.exit_offset))
    half, slope = l_io / 2, math.tan(tissue.phi)
    assert math.hypot(entry[0] - s0, entry[1] - l0) == pytest.approx(r, rel=1e-9, abs=1e-9)
    assert math.hypot(exit_[0] - s0, exit_[1] - l0) == pytest.approx(r, rel=1e-9, abs=1e-9)
    assert entry[1] == pytest.approx((half - entry[0]) * slope, abs=1e-9)  # entry surface line
    assert exit_[1] == pytest.approx((half + exit_[0]) * slope, abs=1e-9)  # exit surface line
    if bool(ev.feasible):  # on the tissue, outside the wound
        assert entry[0] >= tissue.wound_width / 2 - 1e-9
        assert exit_[0] <= -tissue.wound_width / 2 + 1e-9


@settings(max_examples=150, deadline=None)
@given(candidates)
def test_feasible_arc_stays_inside_the_tissue(c):
    """The arc from Ia to Oa never leaves the tissue (why no extra path constraint exists)."""
    gamma, l_io, ww, s, height, d, a = c
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    s0, l0, r = s * l_io / 2, height * l_io, d / 2
    ev = evaluate(tissue, PlanningConstraints(0.0, 0.0), s0, l0, d, a)
    if not bool(ev.feasible):
        return
    phi, half = tissue.phi, l_io / 2
    omega_in = math.pi / 2 - phi - (float(ev.beta_in) - math.pi / 2)
    omega_out = (float(ev.beta_out) - math.pi / 2) - (math.pi / 2 - phi)
    omega = np.linspace(omega_out, omega_in, 400)[1:-1]
    x, y = s0 + r * np.sin(omega), l0 - r * np.cos(omega)
    tol = 1e-7
    assert np.all(y <= (half - x) * math.tan(phi) + tol)  # below the entry surface line
    assert np.all(y <= (half + x) * math.tan(phi) + tol)  # below the exit surface line
    assert np.all(y <= tissue.edge_height + tol)  # below the wound edges


def test_depth_target_default_and_override():
    assert PAPER.depth_target == 8.0
    assert TissueGeometry(2.0, 16.0, 5.5, desired_depth=0).depth_target == 8.0
    assert TissueGeometry(2.0, 16.0, 5.5, desired_depth=6.5).depth_target == 6.5
    assert SutureParameters.ideal(PAPER).as_dict() == {
        "beta_in": math.pi / 2, "e_in": 0.0, "d_h": 8.0, "s_n": 0.0, "beta_out": math.pi / 2,
        "e_out": 0.0}


@pytest.mark.parametrize(("build", "field"), [
    (lambda: TissueGeometry(float("nan"), 16, 5.5), "tissue_angle"),
    (lambda: TissueGeometry(0.0, 16, 5.5), "tissue_angle"),
    (lambda: TissueGeometry(3.2, 16, 5.5), "tissue_angle"),
    (lambda: TissueGeometry(2.0, float("inf"), 5.5), "entry_exit_distance"),
    (lambda: TissueGeometry(2.0, -16, 5.5), "entry_exit_distance"),
    (lambda: TissueGeometry(2.0, 16, 0.0), "wound_width"),
    (lambda: TissueGeometry(2.0, 16, 16.0), "wound_width"),
    (lambda: TissueGeometry(2.0, 16, 5.5, desired_depth=-1), "desired_depth"),
    (lambda: TissueGeometry("2", 16, 5.5), "tissue_angle"),
    (lambda: SutureWeights(depth=-1.0), "depth"),
    (lambda: SutureWeights(0, 0, 0, 0, 0, 0), "weights"),
    (lambda: SutureWeights(entry_angle=float("nan")), "entry_angle"),
    (lambda: PlanningConstraints(min_grasp_length=-1), "min_grasp_length"),
    (lambda: PlanningConstraints(tissue_clearance=-0.1), "tissue_clearance"),
    (lambda: SearchDomain(diameter_min=30, diameter_max=20), "diameter_max"),
    (lambda: SearchDomain(shapes=(0.5, 1.5)), "shapes"),
])
def test_bad_input_raises_typed_error_naming_the_field(build, field):
    with pytest.raises(InvalidInputError) as info:
        build()
    assert info.value.field == field
    assert isinstance(info.value, ValueError)
    assert field in str(info.value) and info.value.reason


@settings(deadline=None)
@given(gamma=st.floats(0.3, math.pi), l_io=st.floats(4.0, 30.0), ratio=st.floats(0.05, 0.9))
def test_surfaces_edges_and_desired_points_agree(gamma: float, l_io: float, ratio: float) -> None:
    """Each surface runs from its desired point to its wound edge, at the tissue's inclination,
    with its normal pointing out of the tissue, and the two sides mirror each other."""
    tissue = TissueGeometry(gamma, l_io, ratio * l_io)
    entry, exit_ = tissue.surfaces()
    np.testing.assert_allclose(np.stack([entry.desired, exit_.desired]), tissue.desired_points())
    np.testing.assert_allclose(np.stack([entry.edge, exit_.edge]), tissue.edges(), atol=1e-9)
    for surface in (entry, exit_):
        assert np.linalg.norm(surface.normal) == pytest.approx(1.0)
        assert surface.normal @ surface.toward_wound == pytest.approx(0.0, abs=1e-12)
        assert surface.normal[1] > 0.0  # air side is up
        assert surface.side(surface.edge) == pytest.approx(0.0, abs=1e-9)
        assert surface.offset(surface.edge) == pytest.approx(tissue.surface_length)
    # The surfaces rise toward the wound by phi = (pi - gamma) / 2.
    assert math.atan2(entry.toward_wound[1], -entry.toward_wound[0]) == pytest.approx(tissue.phi)
    np.testing.assert_allclose(exit_.polyline(2.0) * [-1.0, 1.0], entry.polyline(2.0), atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.55 * math.pi, math.pi), st.floats(8.0, 24.0), st.floats(0.2, 0.45),
       st.sampled_from([0.0, 8.0, 10.0]), st.sampled_from([0.0, 6.0, 8.0]),
       st.integers(0, 2**31 - 1))
def test_constraint_violations_match_the_margins_bit_for_bit(gamma, l_io, ratio, l_ins, h_ti,
                                                             seed):
    """Where each margin of evaluate() is < 0, and where all are >= 0, also right at the
    constraints' roots (a circle that misses a surface: NaN margins, not violations)."""
    from suture_planner.core.boundaries import constraint_roots

    tissue = TissueGeometry(gamma, l_io, ratio * l_io)
    constraints = PlanningConstraints(l_ins, h_ti)
    rng = np.random.default_rng(seed)
    s0 = rng.uniform(-l_io / 2, l_io / 2, (1, 1, 6, 1))
    d_c = rng.uniform(10.0, 77.0, (1, 8, 1, 1))
    a_n = np.array([0.25, 0.375, 0.5, 0.625]).reshape(4, 1, 1, 1)
    roots = np.moveaxis(constraint_roots(tissue, constraints, s0[..., 0], d_c[..., 0],
                                         a_n[..., 0]), 0, -1)
    at_roots = roots + rng.choice([-1e-9, 0.0, 1e-9], roots.shape)
    l0 = np.concatenate([rng.uniform(-l_io, 2 * l_io, (4, 8, 6, 40)),
                         np.where(np.isnan(at_roots), 0.0, at_roots)], axis=-1)
    violated, feasible = constraint_violations(tissue, constraints, s0, l0, d_c, a_n)
    with np.errstate(invalid="ignore"):
        ev = evaluate(tissue, constraints, s0, l0, d_c, a_n)
    assert np.array_equal(feasible, ev.feasible)
    for name in CONSTRAINT_NAMES:
        assert np.array_equal(violated[name], ev.margins[name] < 0.0), name

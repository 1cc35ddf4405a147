"""Planner: paper case, refinement vs grid and brute force, symmetry, determinism, errors."""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from suture_planner import (
    CatalogError,
    InvalidInputError,
    NeedleSpec,
    PlanningConstraints,
    SutureWeights,
    TissueGeometry,
    plan,
)
from suture_planner.apps.report import to_dict
from suture_planner.core.model import (
    STANDARD_SHAPES,
    SearchDomain,
    deviations_and_feasibility,
    evaluate,
)
from suture_planner.core.optimizer import _Problem, _switching_l0, clear_cache
from suture_planner.core.paper import PAPER_TABLE_I, PAPER_TISSUE

PAPER = PAPER_TISSUE
CTX = NeedleSpec("Ethicon CTX", "Ethicon", 0.5, 48.0)
#: A catalogue of the size the planner must handle: 36 needles, the four shapes, d_c 10-77 mm.
LARGE_CATALOG = [CTX] + [
    NeedleSpec(f"synthetic {k}", "test", shape, round(math.pi * shape * d_c, 1))
    for k, (shape, d_c) in enumerate(
        (STANDARD_SHAPES[i % 4], d) for i, d in enumerate(np.linspace(10.0, 77.0, 35)))
]


def independent_cost(result, s0, l0, d_c, a_n):
    """Cost recomputed from the model and the result's normalisation (not the planner's code)."""
    ev = evaluate(result.tissue, result.constraints, s0, l0, d_c, a_n)
    w = result.weights
    ideal = result.ideal
    terms = [
        (w.entry_angle, np.abs(ev.beta_in - ideal.beta_in)),
        (w.entry_error, np.abs(ev.entry_offset)),
        (w.depth, np.abs(ev.d_h - ideal.d_h)),
        (w.symmetry, np.abs(ev.s_n)),
        (w.exit_angle, np.abs(ev.beta_out - ideal.beta_out)),
        (w.exit_error, np.abs(ev.exit_offset)),
    ]
    lo, hi = result.normalization.minimum, result.normalization.maximum
    cost = sum(lam * (dev - lo[i]) / (hi[i] - lo[i]) for i, (lam, dev) in enumerate(terms))
    return np.where(ev.feasible, cost, np.inf)


def test_paper_case_catalog_picks_ctx_and_matches_table_one():
    result = plan(PAPER)
    assert result.feasible and result.needle.name == "Ethicon CTX"
    p = result.parameters
    sim = PAPER_TABLE_I.simulation.as_dict()
    assert p.beta_in == pytest.approx(sim["beta_in"], abs=0.03)
    assert p.beta_out == pytest.approx(sim["beta_out"], abs=0.03)
    assert p.e_in == pytest.approx(sim["e_in"], abs=0.35)
    assert p.e_out == pytest.approx(sim["e_out"], abs=0.35)
    assert p.d_h == pytest.approx(sim["d_h"], abs=0.3)
    assert p.s_n == pytest.approx(sim["s_n"], abs=0.05)
    assert "grasp_switching" in result.active_constraints
    assert result.grasp_length_mm == pytest.approx(10.0, abs=0.01)
    assert result.cost == pytest.approx(float(independent_cost(result, *result.center_mm,
                                                                CTX.diameter_mm, 0.5)))


def test_paper_case_continuous_picks_half_circle_and_names_real_needles():
    result = plan(PAPER, mode="continuous")
    assert result.feasible and result.needle.shape == 0.5
    assert 25.0 < result.needle.diameter_mm < 33.0
    assert result.nearest_needles and all(n.shape == 0.5 for n in result.nearest_needles)
    assert {a.needle.shape for a in result.alternatives} <= {0.25, 0.375, 0.625}


def test_paper_case_beats_dense_brute_force():
    """Catalogue optimum of CTX vs a 0.02 mm brute-force grid around the whole feasible band."""
    result = plan(PAPER, catalog=[CTX])
    s0 = np.arange(-2.0, 2.0 + 1e-9, 0.02)
    l0 = np.arange(6.0, 18.0 + 1e-9, 0.02)
    cost = independent_cost(result, s0[None, :], l0[:, None], CTX.diameter_mm, 0.5)
    k = np.unravel_index(np.argmin(cost), cost.shape)
    assert result.cost <= cost[k] + 1e-12
    assert abs(result.center_mm[0] - s0[k[1]]) < 0.03
    assert abs(result.center_mm[1] - l0[k[0]]) < 0.03


geometries = st.tuples(st.floats(0.45 * math.pi, math.pi), st.floats(10.0, 24.0),
                       st.floats(0.1, 0.6), st.floats(0.0, 3.0), st.floats(0.0, 3.0))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(geometries)
def test_refined_optimum_never_worse_than_grid(g):
    gamma, l_io, ww, w_angle, w_error = g
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    weights = SutureWeights(entry_angle=w_angle, entry_error=w_error)
    result = plan(tissue, weights=weights, catalog=[CTX])
    s0 = np.linspace(-l_io / 2, l_io / 2, 81)
    l0 = np.linspace(-l_io, 2 * l_io, 241)
    grid = independent_cost(result, s0[None, :], l0[:, None], CTX.diameter_mm, 0.5)
    if not result.feasible:
        assert not np.isfinite(grid).any()
        return
    assert result.cost <= grid.min() + 1e-12


def test_refined_optimum_on_slanted_boundary_beats_fine_brute_force():
    """Regression: a plain compass search stalled 0.03 mm inside the switching boundary here
    (cost +4e-4); the search sheared along the boundary reaches it."""
    tissue = TissueGeometry(2.084247870637672, 9.006327975279541, 4.169393362599882)
    weights = SutureWeights(0.5, 0.5, 1.0, 0.0, 2.0, 0.5)
    result = plan(tissue, weights=weights, catalog=[CTX])
    assert "grasp_switching" in result.active_constraints
    s0 = np.arange(3.5, 4.1, 0.002)
    l0 = np.arange(4.6, 5.1, 0.002)
    cost = independent_cost(result, s0[None, :], l0[:, None], CTX.diameter_mm, 0.5)
    assert result.cost <= cost.min() + 1e-12


def test_large_catalogue_every_needle_refined_beyond_its_grid():
    result = plan(PAPER, catalog=LARGE_CATALOG)
    assert len(LARGE_CATALOG) >= 30 and {n.shape for n in LARGE_CATALOG} == set(STANDARD_SHAPES)
    assert result.needle.shape == 0.5 and len(result.alternatives) >= 25
    s0 = np.linspace(-8.0, 8.0, 81)
    l0 = np.linspace(-16.0, 32.0, 241)
    ranked = [(result.needle, result.cost, result.center_mm)] + [
        (a.needle, a.cost, a.center_mm) for a in result.alternatives]
    assert [c for _, c, _ in ranked] == sorted(c for _, c, _ in ranked)
    for needle, cost, center in ranked:
        grid = independent_cost(result, s0[None, :], l0[:, None], needle.diameter_mm,
                                needle.shape)
        assert cost <= grid.min() + 1e-12, needle.name
        assert cost == pytest.approx(float(independent_cost(result, *center, needle.diameter_mm,
                                                            needle.shape)), abs=1e-12)


def test_search_kernel_agrees_with_model():
    """The optimiser's lean kernel: feasibility bit for bit, errors to rounding."""
    rng = np.random.default_rng(7)
    for gamma, l_io, w_w, depth, l_ins, h_ti in [(4 * math.pi / 5, 16.0, 5.5, None, 10.0, 8.0),
                                                 (math.pi, 10.0, 1.0, 3.0, 0.0, 0.0),
                                                 (0.5 * math.pi, 24.0, 12.0, None, 15.0, 2.0)]:
        tissue = TissueGeometry(gamma, l_io, w_w, depth)
        constraints = PlanningConstraints(l_ins, h_ti)
        s0 = rng.uniform(-l_io / 2, l_io / 2, (40, 50))
        l0 = rng.uniform(-l_io, 2 * l_io, (40, 50))
        d_c = rng.uniform(10.0, 77.0, (40, 1))
        a_n = rng.choice(STANDARD_SHAPES, (40, 1))
        deviations, feasible = deviations_and_feasibility(tissue, constraints, s0, l0, d_c, a_n)
        ev = evaluate(tissue, constraints, s0, l0, d_c, a_n)
        assert np.array_equal(feasible, ev.feasible) and feasible.any()
        reference = ev.deviations(tissue)
        for row, value in zip(reference, deviations, strict=True):
            np.testing.assert_allclose(value[feasible], row[feasible], rtol=1e-12, atol=1e-12)


def test_switching_boundary_in_closed_form():
    problem = _Problem(PAPER, SutureWeights(), PlanningConstraints(), SearchDomain())
    s0 = np.linspace(-3.0, 3.0, 13)
    d_c = np.full_like(s0, CTX.diameter_mm)
    a_n = np.full_like(s0, 0.5)
    l0 = _switching_l0(problem, s0, d_c, a_n)
    grasp = evaluate(PAPER, problem.constraints, s0, l0, d_c, a_n).grasp_length
    np.testing.assert_allclose(grasp, 10.0 + 1e-7, atol=1e-9)
    assert np.isnan(_switching_l0(problem, np.array([0.0]), np.array([10.0]),
                                  np.array([0.25]))).all()  # too short to reach l_ins


def test_mirrored_weights_mirror_the_plan():
    heavy_entry = SutureWeights(entry_angle=3.0, entry_error=2.0)
    a = plan(PAPER, weights=heavy_entry, catalog=[CTX])
    b = plan(PAPER, weights=heavy_entry.mirrored(), catalog=[CTX])
    assert a.cost == pytest.approx(b.cost, rel=1e-6)
    assert a.center_mm[0] == pytest.approx(-b.center_mm[0], abs=2e-3)
    assert a.parameters.beta_in == pytest.approx(b.parameters.beta_out, abs=1e-3)


def test_deterministic_bit_for_bit():
    clear_cache()
    first = json.dumps(to_dict(plan(PAPER, mode="continuous")) | {"stats": None})
    clear_cache()
    second = json.dumps(to_dict(plan(PAPER, mode="continuous")) | {"stats": None})
    assert first == second


def test_infeasible_geometry_is_reported_not_raised():
    result = plan(PAPER, constraints=PlanningConstraints(min_grasp_length=200.0))
    assert not result.feasible and result.cost == math.inf and result.needle is None
    assert result.eliminated_by["grasp_switching"] > 0
    assert "infeasible" in result.message


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"mode": "fast"}, "mode"),
    ({"catalog": []}, "catalog"),
    ({"needle_names": ["NoSuchNeedle"]}, "needle_names"),
    ({"needle_names": []}, "needle_names"),
    ({"weights": {"depth": -2.0}}, "depth"),
    ({"weights": {"speed": 1.0}}, "weights"),
    ({"constraints": PlanningConstraints(tissue_clearance=1.0), "catalog": [{"name": "x"}]},
     "catalog row 1, name 'x', column shape"),
])
def test_plan_bad_input(kwargs, field):
    with pytest.raises(InvalidInputError) as info:
        plan(PAPER, **kwargs)
    assert info.value.field == field


def test_unknown_needle_is_a_catalog_error_listing_known_needles():
    with pytest.raises(CatalogError, match="Ethicon CTX"):
        plan(PAPER, needle_names=["CT-9"])


def test_tissue_must_be_geometry():
    with pytest.raises(InvalidInputError):
        plan({"tissue_angle": 2.0})

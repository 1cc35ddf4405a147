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
    deviations_and_feasibility,
    evaluate,
)
from suture_planner.core.optimizer import clear_cache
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


#: A stock of the four shapes, short to long, with needles whose feasible bands are thin.
STOCK = [NeedleSpec(f"{shape} x {length} mm", "test", shape, length) for shape, length in (
    (0.25, 20.0), (0.375, 19.0), (0.375, 24.0), (0.375, 30.0), (0.375, 39.0), (0.5, 26.0),
    (0.5, 37.0), (0.5, 48.0), (0.625, 26.0), (0.625, 40.0))]


def dense_catalogue_optimum(result, needle, s0_points=201, l0_points=1201):
    """Brute force of one needle: a dense (s0, l0) grid of the whole domain, then a 0.002 mm
    grid around its best point; returns (any feasible point, best cost)."""
    l_io = result.tissue.entry_exit_distance
    s0 = np.linspace(-l_io / 2, l_io / 2, s0_points)
    l0 = np.linspace(-l_io, 2 * l_io, l0_points)
    cost = independent_cost(result, s0[None, :], l0[:, None], needle.diameter_mm, needle.shape)
    if not np.isfinite(cost).any():
        return False, math.inf
    j, i = np.unravel_index(np.argmin(cost), cost.shape)
    fine_s0 = np.clip(np.arange(s0[i] - (s0[1] - s0[0]), s0[i] + (s0[1] - s0[0]), 0.002),
                      -l_io / 2, l_io / 2)  # the domain bounds s0 and l0
    fine_l0 = np.clip(np.arange(l0[j] - (l0[1] - l0[0]), l0[j] + (l0[1] - l0[0]), 0.002),
                      -l_io, 2 * l_io)
    fine = independent_cost(result, fine_s0[None, :], fine_l0[:, None], needle.diameter_mm,
                            needle.shape)
    return True, float(min(cost.min(), fine.min()))


stitches = st.tuples(st.floats(0.55 * math.pi, math.pi), st.floats(8.0, 24.0),
                     st.floats(0.2, 0.45), st.sampled_from([8.0, 10.0]),
                     st.sampled_from([6.0, 8.0]), st.booleans(), st.integers(0, 2**31 - 1))


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(stitches)
def test_every_usable_needle_found_and_every_optimum_matches_dense_brute_force(case):
    gamma, l_io, ww, l_ins, h_ti, unit, seed = case
    weights = SutureWeights() if unit else SutureWeights(
        *np.random.default_rng(seed).uniform(0.0, 3.0, 6))
    result = plan(TissueGeometry(gamma, l_io, ww * l_io), weights=weights,
                  constraints=PlanningConstraints(l_ins, h_ti), catalog=STOCK)
    if result.normalization is None:
        return
    costs = {result.needle.name: result.cost} if result.feasible else {}
    costs |= {a.needle.name: a.cost for a in result.alternatives}
    for report in result.needle_reports:
        usable, best = dense_catalogue_optimum(result, report.needle)
        assert report.feasible or not usable, f"{report.needle.name} is usable"
        if report.feasible:
            assert costs[report.needle.name] == report.cost
            assert report.cost <= best + 1e-4, report.needle.name
        else:
            assert report.ruled_out_by and report.needle.name not in costs


NORMALISATION_CASES = [tuple(float(v) for v in row) for row in np.random.default_rng(16).uniform(
    [0.55 * math.pi, 8.0, 0.2, 6.0, 4.0], [math.pi, 24.0, 0.45, 12.0, 8.0], (10, 5))]


@pytest.mark.parametrize("case", NORMALISATION_CASES)
def test_normalisation_extremes_bound_a_dense_brute_force(case):
    """The min/max of each error bound those of a dense 4-D grid of the continuous domain,
    and lie within its resolution of them (they are attained values)."""
    gamma, l_io, ww, l_ins, h_ti = case
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    constraints = PlanningConstraints(l_ins, h_ti)
    norm = plan(tissue, constraints=constraints, mode="continuous").normalization
    s0 = np.linspace(-l_io / 2, l_io / 2, 25)
    l0 = np.linspace(-l_io, 2 * l_io, 601)
    low, high = np.full(6, np.inf), np.full(6, -np.inf)
    for a_n in STANDARD_SHAPES:
        for d_c in np.linspace(10.0, 77.0, 28):
            ev = evaluate(tissue, constraints, s0[None, :], l0[:, None], d_c, a_n)
            if ev.feasible.any():
                dev = ev.deviations(tissue)[:, ev.feasible]
                low, high = np.minimum(low, dev.min(axis=1)), np.maximum(high, dev.max(axis=1))
    assert np.all(norm.minimum <= low + 1e-9) and np.all(norm.maximum >= high - 1e-9)
    assert np.all(norm.minimum >= 0.0)
    np.testing.assert_allclose(norm.maximum, high, rtol=0.05, atol=0.05)


@settings(max_examples=10, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(stitches, st.lists(st.floats(0.0, 1e6), min_size=6, max_size=6))
def test_costs_are_never_negative(case, weights):
    gamma, l_io, ww, l_ins, h_ti = case[:5]
    if not any(weights):
        return
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    stock = [*STOCK, NeedleSpec("tiny", "test", 0.375, 6.0), NeedleSpec("huge", "test", 0.5,
                                                                          150.0)]
    for mode in ("catalog", "continuous"):
        result = plan(tissue, weights=SutureWeights(*weights), mode=mode, catalog=stock,
                      constraints=PlanningConstraints(l_ins, h_ti))
        assert all(c >= 0.0 for c in [result.cost] + [a.cost for a in result.alternatives])


def test_needle_reports_rank_every_needle_and_name_what_rules_one_out():
    result = plan(PAPER, catalog=[*STOCK, NeedleSpec("too short", "test", 0.25, 12.0)])
    reports = {r.needle.name: r for r in result.needle_reports}
    assert list(reports) == [n.name for n in STOCK] + ["too short"]
    ranked = [result.needle] + [a.needle for a in result.alternatives]
    assert [reports[n.name].rank for n in ranked] == list(range(1, len(ranked) + 1))
    chosen = reports[result.needle.name]
    assert chosen.l0_interval_mm[0] <= result.center_mm[1] <= chosen.l0_interval_mm[1]
    assert chosen.s0_interval_mm[0] <= result.center_mm[0] <= chosen.s0_interval_mm[1]
    short = reports["too short"]
    assert not short.feasible and short.rank is None and short.cost == math.inf
    assert "grasp_switching" in short.ruled_out_by
    assert all(math.isnan(v) for v in short.l0_interval_mm)
    as_json = json.loads(json.dumps(to_dict(result)))
    by_name = {n["needle"]: n for n in as_json["needles"]}
    assert by_name[chosen.needle.name]["l0_interval_mm"] == list(chosen.l0_interval_mm)
    assert by_name[chosen.needle.name]["rank"] == 1
    assert by_name["too short"]["l0_interval_mm"] == [None, None]
    assert "grasp_switching" in by_name["too short"]["ruled_out_by"]


def test_weights_above_the_bound_are_refused_by_name():
    with pytest.raises(InvalidInputError) as info:
        plan(PAPER, weights={"depth": 1e9})
    assert info.value.field == "depth"


@pytest.mark.parametrize("case", NORMALISATION_CASES[:4])
@pytest.mark.parametrize("diameter_max", [77.0, 1.0])  # 1 mm: no needle meets the tissue
def test_extreme_starts_are_the_extremes_of_the_feasible_candidates(case, diameter_max):
    """The normalisation starts from each error's least and greatest value over the feasible
    candidates of the lines (+-inf, nothing to refine, when none is feasible)."""
    from suture_planner.core.model import SearchDomain
    from suture_planner.core.optimizer import _extreme_starts, _Lines, _Problem

    gamma, l_io, ww, l_ins, h_ti = case
    domain = SearchDomain(diameter_min=min(10.0, diameter_max / 2), diameter_max=diameter_max)
    problem = _Problem(TissueGeometry(gamma, l_io, ww * l_io), SutureWeights(),
                       PlanningConstraints(l_ins, h_ti), domain)
    diameters = np.linspace(domain.diameter_min, domain.diameter_max, 6)
    lines = _Lines.build(problem, np.linspace(0.0, l_io / 2, 5)[None, None, :],
                         diameters[None, :, None], np.array(STANDARD_SHAPES)[:, None, None],
                         5, diameters[1] - diameters[0])
    starts, signs, values = _extreme_starts(problem, lines)
    points = lines.evaluated(problem, "candidates")
    errors = np.stack(np.broadcast_arrays(points.feasible, *points.deviations)[1:])
    least = np.where(points.feasible, errors, np.inf).reshape(6, -1).min(axis=1)
    greatest = np.where(points.feasible, errors, -np.inf).reshape(6, -1).max(axis=1)
    mirror = [4, 5, 2, 3, 0, 1]
    for k, (which, sign) in enumerate(zip(np.repeat(np.arange(4), 2), signs, strict=True)):
        expected = (min(least[which], least[mirror[which]]) if sign > 0
                    else -max(greatest[which], greatest[mirror[which]]))
        assert values[k] == expected
    if diameter_max == 1.0:
        assert np.all(values == np.inf)
    else:  # each start is the candidate it names: its own error there is the value
        dev, feasible = deviations_and_feasibility(problem.tissue, problem.constraints,
                                                   *starts.x.T)
        own = np.array([dev[w][k] for k, w in enumerate(np.repeat(np.arange(4), 2))])
        assert feasible.all()
        np.testing.assert_allclose(signs * own, values, rtol=0, atol=1e-12)


def cheapest_kinds_by_sorting(cost, kind, per_group):
    """Reference: per group, sort its points by cost (stably) and keep the first point of
    each kind, up to ``per_group`` kinds."""
    found = []
    for group in range(cost.shape[0]):
        seen = []
        for point in np.argsort(cost[group], kind="stable"):
            if np.isfinite(cost[group, point]) and kind[group, point] not in seen:
                seen.append(kind[group, point])
                found.append((group, kind[group, point], point))
            if len(seen) == per_group:
                break
    return found


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1))
def test_cheapest_curve_kinds_match_a_sort_with_ties_and_infeasible_points(seed):
    from suture_planner.core.optimizer import _CURVES_PER_GROUP, _cheapest_kinds

    rng = np.random.default_rng(seed)
    groups, points = int(rng.integers(1, 6)), int(rng.integers(1, 80))
    cost = rng.integers(0, 6, (groups, points)).astype(float)  # many ties
    cost[rng.random((groups, points)) < 0.3] = np.inf
    kind = rng.integers(0, 25, (groups, points))
    group, chosen, point = _cheapest_kinds(cost, kind)
    assert list(zip(group.tolist(), chosen.tolist(), point.tolist(), strict=True)) == \
        cheapest_kinds_by_sorting(cost, kind, _CURVES_PER_GROUP)


@given(st.lists(st.floats(1e-3, 50.0), min_size=1, max_size=3), st.integers(1, 40),
       st.booleans())
def test_stencil_widths_reach_the_tolerance_together(spans, starts, following):
    from suture_planner.core.optimizer import STEP_TOLERANCE_MM, _half_widths

    widths = _half_widths(np.array(spans), STEP_TOLERANCE_MM, starts, following)
    assert len(widths) == len(spans) and min(widths) >= 2
    # Some number of shrinks takes every coordinate's span below the tolerance, and no
    # narrower width would do it for that number.
    shrinks = [n for n in range(1, 13)
               if all(s / m ** n <= STEP_TOLERANCE_MM * (1 + 1e-9)
                      for s, m in zip(spans, widths, strict=True))]
    assert shrinks
    n = shrinks[0]
    assert all(m == 2 or s / (m - 1) ** n > STEP_TOLERANCE_MM
               for s, m in zip(spans, widths, strict=True))

"""Closed-form roots along l0: each one is a zero of its margin or error, and the segments
between them are exactly feasible or infeasible (checked against a dense 1-D sampling)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suture_planner.core.boundaries import (
    CONSTRAINT_ROOTS,
    MIRRORED_ROOT,
    ROOT_KINDS,
    RowRoots,
    all_roots,
    family_order,
    line_segments,
    root_l0,
    roots_by_row,
)
from suture_planner.core.model import (
    STANDARD_SHAPES,
    PlanningConstraints,
    TissueGeometry,
    evaluate,
)

cases = st.tuples(st.floats(0.3 * math.pi, math.pi), st.floats(8.0, 24.0), st.floats(0.1, 0.6),
                  st.sampled_from([0.0, 8.0, 10.0]), st.sampled_from([0.0, 6.0, 8.0]),
                  st.integers(0, 2**31 - 1))


def random_lines(l_io, seed, count=40):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-l_io / 2, l_io / 2, count), rng.uniform(10.0, 77.0, count),
            rng.choice(STANDARD_SHAPES, count))


@settings(max_examples=12, deadline=None, derandomize=True)
@given(cases)
def test_segments_are_exactly_feasible_or_infeasible(case):
    gamma, l_io, ww, l_ins, h_ti = case[:5]
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    constraints = PlanningConstraints(l_ins, h_ti)
    s0, d_c, a_n = random_lines(l_io, case[5])
    segments = line_segments(tissue, constraints, s0, d_c, a_n)
    l0 = np.linspace(-l_io, 2 * l_io, 6001)
    dense = evaluate(tissue, constraints, s0, l0[:, None], d_c, a_n).feasible
    for j in range(len(s0)):
        index = np.clip(np.searchsorted(segments.end[:, j], l0), 0, len(segments.end) - 1)
        cuts = np.concatenate([segments.start[:, j], segments.end[:, j]])
        clear = np.min(np.abs(l0[:, None] - cuts), axis=1) > 1e-6
        np.testing.assert_array_equal(segments.feasible[index, j][clear], dense[clear, j])


@settings(max_examples=8, deadline=None, derandomize=True)
@given(cases)
def test_every_root_is_a_zero_of_its_margin_or_error(case):
    gamma, l_io, ww, l_ins, h_ti = case[:5]
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    constraints = PlanningConstraints(l_ins, h_ti)
    s0, d_c, a_n = random_lines(l_io, case[5])
    roots = all_roots(tissue, constraints, s0, d_c, a_n)
    values = {
        "beta_in": lambda ev: ev.beta_in - math.pi / 2,
        "beta_out": lambda ev: ev.beta_out - math.pi / 2,
        "e_in": lambda ev: ev.entry_offset, "e_out": lambda ev: ev.exit_offset,
        "d_h": lambda ev: ev.d_h - tissue.depth_target,
    }
    for kind, name in enumerate(ROOT_KINDS):
        found = np.isfinite(roots[kind])
        ev = evaluate(tissue, constraints, s0[found], roots[kind][found], d_c[found], a_n[found])
        if name.startswith("domain") or name.endswith("stationary"):
            continue
        value = ev.margins[name] if name in ev.margins else values[name](ev)
        np.testing.assert_allclose(value, 0.0, atol=1e-8, err_msg=name)
    np.testing.assert_allclose(root_l0(tissue, constraints, 15, s0, d_c, a_n), roots[15])
    mirrored = all_roots(tissue, constraints, -s0, d_c, a_n)
    np.testing.assert_allclose(roots[MIRRORED_ROOT], mirrored, equal_nan=True, atol=1e-9)


def test_offsets_are_stationary_at_their_roots():
    tissue = TissueGeometry(0.7 * math.pi, 16.0, 5.5)
    constraints = PlanningConstraints()
    s0, d_c, a_n = np.array([1.0]), np.array([40.0]), np.array([0.5])
    kind = ROOT_KINDS.index("e_in_stationary")
    l0 = root_l0(tissue, constraints, kind, s0, d_c, a_n)
    offsets = evaluate(tissue, constraints, s0, l0 + np.array([-1e-3, 0.0, 1e-3]), d_c,
                       a_n).entry_offset
    assert offsets[1] < offsets[0] and offsets[1] < offsets[2]  # the offset's minimum


def test_grasp_root_is_the_switching_boundary():
    tissue = TissueGeometry(4 * math.pi / 5, 16.0, 5.5)
    constraints = PlanningConstraints()
    s0 = np.linspace(-3.0, 3.0, 13)
    kind = CONSTRAINT_ROOTS.index("grasp_switching")
    l0 = root_l0(tissue, constraints, kind, s0, 48.0 / (0.5 * math.pi), 0.5)
    grasp = evaluate(tissue, constraints, s0, l0, 48.0 / (0.5 * math.pi), 0.5).grasp_length
    np.testing.assert_allclose(grasp, 10.0, atol=1e-9)
    assert np.isnan(root_l0(tissue, constraints, kind, 0.0, 10.0, 0.25))  # never long enough


def test_hull_of_an_unusable_line_is_nan():
    tissue = TissueGeometry(4 * math.pi / 5, 16.0, 5.5)
    segments = line_segments(tissue, PlanningConstraints(), np.array([0.0]), np.array([10.0]),
                             np.array([0.25]))
    low, high = segments.hull()
    assert not segments.feasible.any() and np.isnan(low).all() and np.isnan(high).all()
    assert segments.violated["grasp_switching"].any()


@pytest.mark.parametrize("gamma", [math.pi, 0.5 * math.pi])
def test_segments_cover_the_whole_domain(gamma):
    tissue = TissueGeometry(gamma, 12.0, 3.0)
    segments = line_segments(tissue, PlanningConstraints(), np.array([0.0, 2.0]),
                             np.array([30.0, 30.0]), np.array([0.5, 0.5]))
    np.testing.assert_allclose(segments.start[0], -12.0)
    np.testing.assert_allclose(segments.end[-1], 24.0)
    np.testing.assert_array_equal(segments.start[1:], segments.end[:-1])


def test_roots_by_row_match_each_kind_in_any_order_and_with_no_rows():
    tissue, constraints = TissueGeometry(0.8 * math.pi, 16.0, 5.5), PlanningConstraints()
    rng = np.random.default_rng(7)
    kind = rng.integers(-1, len(ROOT_KINDS), 40)
    s0 = rng.uniform(-8.0, 8.0, (40, 5))
    d_c = rng.uniform(10.0, 77.0, (40, 1))
    a_n = rng.choice(STANDARD_SHAPES, (40, 1))
    for rows in (np.arange(40), family_order(kind)):  # shuffled kinds, then grouped
        l0 = roots_by_row(tissue, constraints, kind[rows], s0[rows], d_c[rows], a_n[rows])
        for i, k in enumerate(kind[rows]):
            expected = (np.zeros(5) if k < 0 else
                        root_l0(tissue, constraints, int(k), s0[rows][i], d_c[rows][i],
                                a_n[rows][i]))
            np.testing.assert_array_equal(l0[i], expected)
    empty = roots_by_row(tissue, constraints, kind[:0], s0[:0], d_c[:0], a_n[:0])
    assert empty.shape == (0, 5)


@settings(max_examples=20, deadline=None, derandomize=True)
@given(cases)
def test_row_roots_of_a_search_match_roots_by_row_for_any_rows(case):
    """The roots a search solves again and again (prepared once) are those of
    roots_by_row, bit for bit, for any subset of its rows and any stencil shape."""
    gamma, l_io, ww, l_ins, h_ti, seed = case
    tissue = TissueGeometry(gamma, l_io, ww * l_io)
    constraints = PlanningConstraints(l_ins, h_ti)
    rng = np.random.default_rng(seed)
    count = int(rng.integers(1, 14))
    kind = rng.integers(-1, len(ROOT_KINDS), count)
    order = family_order(kind)
    kind, a_n = kind[order], rng.choice(STANDARD_SHAPES, count)
    roots = RowRoots(tissue, constraints, kind, a_n)
    for _ in range(3):  # again: prepared values are reused
        rows = np.sort(rng.choice(count, int(rng.integers(1, count + 1)), replace=False))
        s0 = rng.uniform(-l_io / 2, l_io / 2, (rows.size, 5, 1))
        d_c = rng.uniform(10.0, 77.0, (rows.size, 1, 3))
        expected = roots_by_row(tissue, constraints, kind[rows], s0, d_c,
                                a_n[rows].reshape(-1, 1, 1))
        np.testing.assert_array_equal(roots(rows, s0, d_c), expected)


def test_segments_of_some_groups_are_those_of_their_lines():
    tissue, constraints = TissueGeometry(0.8 * math.pi, 16.0, 5.5), PlanningConstraints()
    d_c = np.array([20.0, 30.0, 45.0, 60.0])[:, None]
    a_n = np.array([0.25, 0.375, 0.5, 0.625])[:, None]
    s0 = np.linspace(0.0, 8.0, 9)[None, :]
    groups = np.array([1, 3])
    picked = line_segments(tissue, constraints, s0, d_c, a_n).of_groups(groups)
    alone = line_segments(tissue, constraints, s0, d_c[groups], a_n[groups])
    for field in ("start", "end", "feasible", "low_root", "high_root"):
        np.testing.assert_array_equal(getattr(picked, field), getattr(alone, field))
    for name, flags in alone.violated.items():
        np.testing.assert_array_equal(picked.violated[name], flags)

"""Needle selection map: the sweep picks what plan() picks, and marks where nothing fits."""

import math

import numpy as np
import pytest

from suture_planner.core.catalog import load_catalog, select_needles
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    PlanningConstraints,
    SutureWeights,
    TissueGeometry,
    evaluate,
)
from suture_planner.core.optimizer import plan
from suture_planner.core.selection_map import INVALID, NO_COST, NO_NEEDLE, selection_map

# Three wounds of width 5.5 mm where three different built-in needles win (see
# docs/catalog.md): (tissue angle deg, entry-exit distance mm).
POINTS = [(144.0, 16.0), (100.0, 10.0), (120.0, 38.0)]


def test_winner_equals_the_planners_choice_at_three_points():
    angles = np.radians([a for a, _ in POINTS])
    distances = [d for _, d in POINTS]
    # The sweep's own answer (no cell handed to plan()).
    result = selection_map(angles, distances, [5.5], settle_close_races=False)
    assert not result.settled_by_planner.any()
    chosen = []
    for k, (angle, distance) in enumerate(POINTS):
        planned = plan(TissueGeometry(math.radians(angle), distance, 5.5))
        assert planned.feasible
        assert result.winner_at(0, k, k) == planned.needle, (angle, distance)
        chosen.append(planned.needle.code)
    assert len(set(chosen)) == 3, "the three points should exercise three different needles"


def test_asymmetric_weights_follow_the_planner():
    weights = SutureWeights(entry_angle=3.0, entry_error=0.2, exit_error=2.0)
    result = selection_map([math.radians(120.0)], [14.0], [5.5], weights=weights,
                           settle_close_races=False)
    planned = plan(TissueGeometry(math.radians(120.0), 14.0, 5.5), weights=weights)
    assert result.winner_at(0, 0, 0) == planned.needle


def test_same_geometry_rows_go_to_the_first_row():
    needles = load_catalog()
    result = selection_map([math.radians(144.0)], [16.0], [5.5])
    ctx, twin = select_needles(needles, ["CTX", "MSNSABSB2R4"])
    assert result.winner_at(0, 0, 0) == ctx
    row = {n: i for i, n in enumerate(needles)}
    assert result.costs[0, 0, 0, row[ctx]] == result.costs[0, 0, 0, row[twin]]


def test_cells_without_a_winner_are_marked():
    micro = select_needles(load_catalog(), ["DSP 6"])  # 3/8 circle, 6 mm: far too small
    result = selection_map([math.radians(144.0)], [4.0, 16.0], [5.5], catalog=micro)
    assert result.winner[0, 0, 0] == INVALID  # the wound is wider than l_io
    assert result.winner[0, 0, 1] == NO_NEEDLE
    assert not plan(TissueGeometry(math.radians(144.0), 16.0, 5.5), catalog=micro).feasible
    limits = PlanningConstraints(min_grasp_length=200.0)
    unreachable = selection_map([math.radians(144.0)], [16.0], [5.5], constraints=limits)
    assert unreachable.winner[0, 0, 0] == NO_COST
    assert plan(TissueGeometry(math.radians(144.0), 16.0, 5.5),
                constraints=limits).normalization is None


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"tissue_angles": []}, "tissue_angles"),
    ({"tissue_angles": [4.0]}, "tissue_angles"),
    ({"entry_exit_distances": [float("nan")]}, "entry_exit_distances"),
    ({"wound_widths": [-1.0]}, "wound_widths"),
])
def test_bad_sweep_is_refused_naming_the_field(kwargs, field):
    arguments = {"tissue_angles": [2.0], "entry_exit_distances": [16.0],
                 "wound_widths": [5.5], **kwargs}
    with pytest.raises(InvalidInputError) as info:
        selection_map(**arguments)
    assert info.value.field == field


def test_a_needle_that_fits_only_in_a_thin_band_is_found():
    """B. Braun HR 26 fits the paper's wound only within ~0.1 mm of l0 (a dense grid of the
    model shows it); the sweep finds it, however coarse its grid."""
    tissue = TissueGeometry(math.radians(144.0), 16.0, 5.5)
    hr26 = select_needles(load_catalog(), ["HR 26"])
    s0 = np.linspace(-8.0, 8.0, 401)[None, :]
    l0 = np.linspace(-16.0, 32.0, 4801)[:, None]
    dense = evaluate(tissue, PlanningConstraints(), s0, l0, hr26[0].diameter_mm, 0.5)
    band = l0[:, 0][dense.feasible.any(axis=1)]
    assert band.size and band.max() - band.min() < 0.5
    result = selection_map([tissue.tissue_angle], [16.0], [5.5], catalog=hr26,
                           settle_close_races=False)
    assert result.winner_at(0, 0, 0) == hr26[0]

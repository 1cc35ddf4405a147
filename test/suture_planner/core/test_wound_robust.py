"""The robust wound choice: per stitch or for the whole wound, and what it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.reachability import RobotCell
from suture_planner.core.wound import Wound
from suture_planner.core.wound_prediction import predict_wound
from suture_planner.core.wound_robust import plan_wound_with_uncertainty

STRAIGHT = dict(points_mm=np.array([[39.124, 0.0, -124.929], [60.876, 0.0, -135.071]]),
                normal=[0.422618, 0.0, 0.906308], tissue_angle=PAPER_TISSUE.tissue_angle,
                entry_exit_distance_mm=16.0, wound_width_mm=5.5, spacing_mm=6.0,
                end_margin_mm=3.0)  # config/wound_straight.yaml in mm
ASKED = 0.9


@pytest.fixture(scope="module")
def cell() -> RobotCell:
    return RobotCell()


@pytest.fixture(scope="module")
def plans(cell):
    wound = Wound(**STRAIGHT)
    common = dict(constraints=PAPER_CONSTRAINTS, cell=cell)
    return {"nominal": plan_wound_with_uncertainty(wound, **common),
            "stitch": plan_wound_with_uncertainty(wound, robust=True, min_success=ASKED,
                                                  **common),
            "wound": plan_wound_with_uncertainty(wound, robust=True, min_success=ASKED,
                                                 scope="wound", **common)}


def _binomial_se(p: float, samples: int) -> float:
    return float(np.sqrt(p * (1 - p) / samples))


def test_the_nominal_wound_sits_on_a_constraint_and_misses_the_asked_probability(plans):
    nominal = plans["nominal"]
    assert nominal.success and nominal.robust is None
    probabilities = [s.success_probability for s in nominal.prediction.stitches]
    assert max(probabilities) < 0.7  # about half the stitches leave less than l_ins
    assert all(p["grasp_switching"] < 0.7 for p in
               (s.constraint_probability for s in nominal.prediction.stitches))


@pytest.mark.parametrize("scope", ["stitch", "wound"])
def test_robust_moves_the_stitches_and_reaches_the_asked_probability(plans, scope):
    nominal, robust = plans["nominal"], plans[scope]
    assert robust.success and robust.robust.reached and robust.robust.scope == scope
    moved = [abs(r.model.center_mm[1] - n.model.center_mm[1])
             for r, n in zip(robust.stitches, nominal.stitches, strict=True)]
    assert min(moved) > 0.1  # mm: every stitch placed away from the constraint
    assert robust.cost > nominal.cost  # robustness costs a little of the nominal optimum
    # Checked on draws the choice never saw.
    check = predict_wound(robust, samples=20_000, seed=11)
    if scope == "stitch":
        for stitch in check.stitches:
            assert stitch.success_probability > ASKED - 2 * _binomial_se(ASKED, 20_000)
    else:
        assert check.success_probability > ASKED - 2 * _binomial_se(ASKED, 20_000)
        assert check.success_probability < 0.995  # not bought with far more than asked
    assert robust.prediction.success_probability > nominal.prediction.success_probability


def test_a_wound_that_already_reaches_the_probability_is_kept(cell):
    easy = plan_wound_with_uncertainty(Wound(**STRAIGHT), constraints=PAPER_CONSTRAINTS,
                                       cell=cell, robust=True, min_success=0.3)
    nominal = plan_wound_with_uncertainty(Wound(**STRAIGHT), constraints=PAPER_CONSTRAINTS,
                                          cell=cell)
    assert easy.robust.reached
    assert [s.model.center_mm.tolist() for s in easy.stitches] == [
        s.model.center_mm.tolist() for s in nominal.stitches]


@pytest.mark.parametrize("value", [0.0, 1.0, 1.5, -0.2, True])
def test_min_success_outside_zero_one_is_refused(value):
    with pytest.raises(InvalidInputError, match="min_success"):
        plan_wound_with_uncertainty(Wound(**STRAIGHT), robust=True, min_success=value)


def test_what_the_robust_wound_cannot_honour_is_refused():
    with pytest.raises(InvalidInputError, match="scope"):
        plan_wound_with_uncertainty(Wound(**STRAIGHT), robust=True, scope="each")
    with pytest.raises(InvalidInputError, match=r"mode.*catalogue"):
        plan_wound_with_uncertainty(Wound(**STRAIGHT), robust=True, mode="continuous")

"""Robust choice: reaches min_success, pays for it in cost, says so when it cannot."""

import pytest

from suture_planner import InvalidInputError, plan
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.prediction import predict


@pytest.fixture(scope="module")
def nominal():
    return plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS, error_model=ErrorModel())


@pytest.fixture(scope="module")
def robust():
    return plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS, robust=True, min_success=0.95)


def test_a_nominal_plan_reports_its_success_probability(nominal) -> None:
    assert nominal.robust is None
    assert 0.3 <= nominal.prediction.success_probability <= 0.7
    assert plan(PAPER_TISSUE).prediction is None  # no error model asked for: no prediction


def test_the_robust_plan_reaches_min_success(robust, nominal) -> None:
    assert robust.feasible and robust.robust.reached
    assert robust.prediction.success_probability >= 0.95
    # An independent set of draws agrees (within Monte Carlo error).
    assert predict(robust, seed=99).success_probability >= 0.94
    assert robust.cost >= nominal.cost
    assert robust.robust.nominal_cost == pytest.approx(nominal.cost)
    assert robust.robust.nominal_success_probability == pytest.approx(
        nominal.prediction.success_probability)
    assert robust.grasp_length_mm > PAPER_CONSTRAINTS.min_grasp_length + 0.5
    assert "robust: P(success)" in robust.message


def test_an_unreachable_target_returns_the_most_probable_plan_and_says_so(nominal) -> None:
    result = plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS, robust=True,
                  error_model=ErrorModel().scaled(6.0))
    assert not result.robust.reached
    assert "no candidate reaches" in result.message
    assert result.prediction.success_probability < 0.95
    assert result.prediction.success_probability >= result.robust.nominal_success_probability


def test_continuous_mode_is_robust_too() -> None:
    result = plan(PAPER_TISSUE, mode="continuous", robust=True, min_success=0.9)
    assert result.robust.reached and result.prediction.success_probability >= 0.9


@pytest.mark.parametrize("bad", [0.0, 1.5, -0.2, float("nan"), "high"])
def test_a_bad_min_success_is_refused(bad) -> None:
    with pytest.raises(InvalidInputError) as error:
        plan(PAPER_TISSUE, robust=True, min_success=bad)
    assert error.value.field == "min_success"


def test_an_infeasible_stitch_stays_infeasible() -> None:
    result = plan(PAPER_TISSUE, constraints={"min_grasp_length": 60.0}, robust=True)
    assert not result.feasible and result.prediction is None

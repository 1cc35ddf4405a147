"""Prediction: zero errors, the paper's boundary plan, monotonicity, seeds, first order."""

import math
from dataclasses import replace

import numpy as np
import pytest

from suture_planner import plan
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.model import evaluate
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.prediction import predict, predict_stitch, stitch_of


@pytest.fixture(scope="module")
def paper_plan():
    return plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS)


@pytest.fixture(scope="module")
def paper_stitch(paper_plan):
    stitch, _ = stitch_of(paper_plan, ErrorModel())
    return stitch


def _moved(stitch, s0, l0):
    return replace(stitch, s0=s0, l0=l0)


@pytest.mark.parametrize(("s0", "l0"), [(0.0, 7.962), (0.0, 7.9), (1.0, 9.0), (0.5, 12.0),
                                        (3.0, 8.5), (0.0, 30.0)])
def test_zero_errors_give_no_spread_and_the_nominal_feasibility(paper_stitch, s0, l0) -> None:
    stitch = replace(_moved(paper_stitch, s0, l0), robot_matrix=np.zeros((3, 7)))
    prediction = predict_stitch(stitch, ErrorModel.zero(), samples=500)
    nominal = evaluate(PAPER_TISSUE, PAPER_CONSTRAINTS, s0, l0, stitch.d_c, stitch.a_n)
    assert prediction.success_probability == float(bool(nominal.feasible))
    assert prediction.success_probability in (0.0, 1.0)
    if nominal.feasible:
        assert max(prediction.std.as_dict().values()) < 1e-12
        assert prediction.first_order.success_probability == 1.0


def test_zero_errors_on_the_nominal_plan(paper_plan) -> None:
    prediction = predict(paper_plan, ErrorModel.zero())
    assert prediction.success_probability == 1.0
    assert max(prediction.std.as_dict().values()) < 1e-12
    for name, value in paper_plan.parameters.as_dict().items():
        assert getattr(prediction.mean, name) == pytest.approx(value, abs=1e-9)


def test_the_paper_plan_on_the_switching_boundary_is_a_coin_toss(paper_plan) -> None:
    prediction = predict(paper_plan)
    assert 0.3 <= prediction.success_probability <= 0.7
    assert prediction.constraint_probability["grasp_switching"] == pytest.approx(
        prediction.success_probability)
    assert prediction.samples >= 10_000
    assert "linearised" in prediction.note


@pytest.mark.parametrize(("s0", "l0"), [(0.0, 7.962), (0.0, 9.0), (1.0, 9.5), (0.0, 8.3),
                                        (2.0, 10.0)])
def test_doubling_every_std_never_raises_the_success_probability(paper_stitch, s0, l0) -> None:
    stitch = _moved(paper_stitch, s0, l0)
    single = predict_stitch(stitch, ErrorModel(), seed=3).success_probability
    double = predict_stitch(stitch, ErrorModel().scaled(2.0), seed=3).success_probability
    tolerance = 3.0 * math.sqrt(max(single * (1.0 - single), 1e-4) / 10_000)  # MC error
    assert double <= single + tolerance


def test_seeded_runs_repeat_and_seeds_differ(paper_plan) -> None:
    first, again = predict(paper_plan, seed=7), predict(paper_plan, seed=7)
    assert first.success_probability == again.success_probability
    assert first.std == again.std and first.mean == again.mean
    assert np.array_equal(first.entry_offsets, again.entry_offsets)
    assert predict(paper_plan, seed=8).std != first.std


def test_monte_carlo_and_first_order_agree_where_the_model_is_smooth(paper_stitch) -> None:
    # Off the symmetry line and the kinks of |e| (s0 = 2: e offsets -4.4, -1.3 mm), inside.
    stitch = _moved(paper_stitch, 2.0, 10.0)
    prediction = predict_stitch(stitch, ErrorModel().scaled(0.5), samples=20_000)
    linear = prediction.first_order
    for name, value in prediction.std.as_dict().items():
        assert getattr(linear.std, name) == pytest.approx(value, rel=0.08), name
    for name, p in prediction.constraint_probability.items():
        assert linear.constraint_probability[name] == pytest.approx(p, abs=0.03), name
    assert linear.success_probability == pytest.approx(prediction.success_probability, abs=0.04)


def test_s_n_is_predicted_signed_about_the_planned_centre(paper_plan) -> None:
    # On the symmetry line (s0 = 0) the centre lands either side: the folded |s0| would give
    # a mean of 0.8 and a std of 0.6 times the signed spread, which the first order gives.
    prediction = predict(paper_plan, samples=20_000)
    assert paper_plan.center_mm[0] == pytest.approx(0.0, abs=1e-9)
    spread = prediction.first_order.std.s_n
    assert abs(prediction.mean.s_n) < 3.0 * spread / math.sqrt(20_000)
    assert prediction.std.s_n == pytest.approx(spread, rel=0.05)


def test_an_infeasible_plan_is_not_predicted() -> None:
    result = plan(PAPER_TISSUE, constraints={"min_grasp_length": 60.0})
    assert not result.feasible
    with pytest.raises(ValueError, match="infeasible"):
        predict(result)

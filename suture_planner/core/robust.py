"""The robust choice: the needle and centre of least expected cost that succeed often enough.

From a nominal plan (:func:`~suture_planner.core.optimizer.plan`'s public result: its needle,
the runners-up and the cost's normalisation) this module searches a grid of centres around
every needle's nominal optimum. Each candidate is scored under the error model with common
random draws (:mod:`suture_planner.core.prediction`): its P(success) and its expected cost
(the plan's cost, averaged over the draws on the true tissue). Among the nominally feasible
candidates with P(success) >= ``min_success`` it takes the one of least expected cost, checked
with a full prediction; when none gets there it returns the most probable one and says so.
The robot's linear map is the nominal plan's, reused for the nearby candidates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    CONSTRAINT_NAMES,
    SutureParameters,
    entry_exit_points,
    evaluate,
)
from suture_planner.core.prediction import (
    Prediction,
    Stitch,
    error_scales,
    outcome,
    predict,
    predict_with_outcome,
    standard_draws,
    stitch_of,
)

SCREEN_SAMPLES = 500  # draws per candidate of the coarse screen (common to all candidates)
FINE_SAMPLES = 2000  # ... and of the finer screen around the best coarse candidate
_CHECKED = 6  # best screened candidates confirmed with a full prediction, at most
# Centre grid around each needle's nominal optimum (mm): l0 mostly upward, where l_g grows.
_S0_OFFSETS = np.linspace(-1.0, 1.0, 3)
_L0_OFFSETS = np.linspace(-1.0, 6.0, 15)
_ACTIVE_TOLERANCE = 1e-2


@dataclass(frozen=True)
class RobustOutcome:
    """What the robust choice found: whether ``min_success`` was reached, and what it cost."""

    min_success: float
    reached: bool
    nominal_cost: float
    nominal_success_probability: float
    nominal_expected_cost: float
    expected_cost: float
    candidates: int
    message: str


def check_min_success(value: object) -> float:
    """``min_success`` as a probability in (0, 1], else an error naming the field."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise InvalidInputError("min_success", f"must be a number, got {value!r}")
    number = float(value)
    if not 0.0 < number <= 1.0:
        raise InvalidInputError("min_success", f"must be in (0, 1], got {number!r}")
    return number


def _cost(result, deviations: np.ndarray) -> np.ndarray:
    """The plan's normalised cost of deviations ``(6, ...)`` (its weights and normalisation)."""
    norm = result.normalization
    span = norm.maximum - norm.minimum
    scale = np.divide(result.weights.as_array(), span, out=np.zeros(6), where=span > 0.0)
    shifted = deviations - norm.minimum.reshape((6,) + (1,) * (deviations.ndim - 1))
    # einsum, not tensordot: a threaded BLAS product of 6 rows costs more than it saves.
    return np.einsum("i,i...->...", scale, shifted)


def candidate_rows(result) -> tuple[np.ndarray, list]:
    """Candidate rows ``(s0, l0, d_c, a_n)`` on a grid around every needle's optimum."""
    entries = [(result.needle, result.center_mm)]
    entries += [(a.needle, a.center_mm) for a in result.alternatives]
    rows, needles = [], []
    s_grid, l_grid = np.meshgrid(_S0_OFFSETS, _L0_OFFSETS, indexing="ij")
    for needle, center in entries:
        count = s_grid.size
        rows.append(np.column_stack([center[0] + s_grid.ravel(), center[1] + l_grid.ravel(),
                                     np.full(count, needle.diameter_mm),
                                     np.full(count, needle.shape)]))
        needles += [needle] * count
    return np.vstack(rows), needles


def fine_rows(row: np.ndarray) -> np.ndarray:
    """Rows around ``row`` at a quarter of the coarse grid's steps."""
    ds = 0.25 * (_S0_OFFSETS[1] - _S0_OFFSETS[0])
    dl = 0.25 * (_L0_OFFSETS[1] - _L0_OFFSETS[0])
    s_grid, l_grid = np.meshgrid(ds * np.arange(-2, 3), dl * np.arange(-4, 5), indexing="ij")
    fine = np.tile(row, (s_grid.size, 1))
    fine[:, 0] += s_grid.ravel()
    fine[:, 1] += l_grid.ravel()
    return fine


def screen_rows(result, stitch: Stitch, model: ErrorModel, rows: np.ndarray, seed: int,
            samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nominal feasibility, P(success) and expected cost of every candidate row (NaN where
    the row is nominally infeasible: no caller takes those)."""
    tissue, limits = result.tissue, result.constraints
    nominal = evaluate(tissue, limits, rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3])
    feasible = nominal.feasible
    probability, expected = np.full(len(rows), math.nan), np.full(len(rows), math.nan)
    kept = rows[feasible]
    if not len(kept):
        return feasible, probability, expected
    draws = standard_draws(samples, seed + 1) * error_scales(model)
    grid = replace(stitch, s0=kept[:, 0, None], l0=kept[:, 1, None],
                   d_c=_smallest(kept[:, 2]), a_n=_smallest(kept[:, 3]))
    out = outcome(grid, draws[None, :, :], parameters=False)
    ok = np.ones(out.handoff_length.shape, dtype=bool)
    for name in CONSTRAINT_NAMES:
        ok &= out.margins[name] >= 0.0
    costs = _cost(result, out.deviations)
    finite = np.isfinite(costs)
    probability[feasible] = ok.mean(axis=1)
    expected[feasible] = np.where(finite, costs, 0.0).sum(axis=1) / np.maximum(
        finite.sum(axis=1), 1)
    return feasible, probability, expected


def _smallest(column: np.ndarray) -> np.ndarray:
    """A column of rows as a (K, 1) grid axis, or as one value when every row holds it (the
    same numbers broadcast, and the draws' terms of one needle are computed once)."""
    return column[:1, None] if np.all(column == column[0]) else column[:, None]


def robust_choice(result, model: ErrorModel, min_success: float = 0.95, seed: int = 0):
    """The robust plan for a feasible nominal ``result`` (a PlanResult), with its prediction
    and a :class:`RobustOutcome`; the nominal result is returned unchanged if infeasible."""
    min_success = check_min_success(min_success)
    if not result.feasible:
        return result
    stitch, note = stitch_of(result, model)
    nominal, nominal_expected = _assess(result, stitch, model, seed, note)
    rows, needles = candidate_rows(result)
    order = _search(result, stitch, model, rows, needles, min_success, seed)
    rows, needles = order[1], order[2]
    best = None  # (prediction, expected cost, row index)
    for k in order[0][:_CHECKED]:
        prediction, expected = _assess(result, _at(stitch, rows[k]), model, seed, note)
        if best is None or _better(prediction, best[0], min_success):
            best = (prediction, expected, k)
        if prediction.success_probability >= min_success:
            break
    if best is None or (nominal.success_probability >= best[0].success_probability and (
            nominal.success_probability >= min_success
            or best[0].success_probability < min_success)):
        chosen, prediction, expected_cost = result, nominal, nominal_expected
    else:  # the nominal plan is not robust enough, or a candidate is more probable
        prediction, expected_cost, k = best
        chosen = plan_at(result, needles[k], rows[k])
    reached = prediction.success_probability >= min_success
    p = prediction.success_probability
    message = (f"robust: P(success) {p:.3f} >= {min_success:g} at cost {chosen.cost:.4f} "
               f"(nominal {result.cost:.4f}, P {nominal.success_probability:.3f})" if reached
               else f"robust: no candidate reaches P(success) >= {min_success:g}; the most "
                    f"probable plan has P {p:.3f} at cost {chosen.cost:.4f}")
    outcome_ = RobustOutcome(min_success, reached, float(result.cost),
                             nominal.success_probability, nominal_expected, expected_cost,
                             len(rows), message)
    return replace(chosen, prediction=prediction, robust=outcome_,
                   message=f"{chosen.message}; {message}")


def _at(stitch: Stitch, row: np.ndarray) -> Stitch:
    return replace(stitch, s0=float(row[0]), l0=float(row[1]), d_c=float(row[2]),
                   a_n=float(row[3]))


def _assess(result, stitch: Stitch, model: ErrorModel, seed: int, note: str
            ) -> tuple[Prediction, float]:
    """Full prediction and expected cost of one stitch, from one set of draws."""
    prediction, out = predict_with_outcome(stitch, model, seed=seed, note=note)
    costs = _cost(result, out.deviations)
    finite = np.isfinite(costs)
    return prediction, float(np.mean(costs[finite])) if finite.any() else math.inf


def _search(result, stitch: Stitch, model: ErrorModel, rows: np.ndarray, needles: list,
            min_success: float, seed: int) -> tuple[np.ndarray, np.ndarray, list]:
    """Ranked candidate indices after a coarse screen and a finer one around its best, with
    the rows and needles they index."""
    feasible, probability, expected = screen_rows(result, stitch, model, rows, seed,
                                              SCREEN_SAMPLES)
    first = _ranked(feasible, probability, expected, min_success, SCREEN_SAMPLES)
    if first.size == 0:
        return first, rows, needles
    fine = fine_rows(rows[first[0]])
    fine_screen = screen_rows(result, stitch, model, fine, seed, FINE_SAMPLES)
    order = _ranked(*fine_screen, min_success, FINE_SAMPLES)
    rows = np.vstack([fine, rows])
    needles = [needles[first[0]]] * len(fine) + needles
    # The fine candidates first, then the coarse ones as a fall-back.
    return np.concatenate([order, len(fine) + first]), rows, needles


def _ranked(feasible: np.ndarray, probability: np.ndarray, expected: np.ndarray,
            min_success: float, samples: int) -> np.ndarray:
    """Candidate indices, best first: those surely reaching ``min_success`` by expected cost,
    then the rest by P(success) (nominally infeasible candidates are left out)."""
    index = np.flatnonzero(feasible)
    # Screened on few draws: ask for one standard error more, so the check mostly passes.
    needed = min_success + math.sqrt(min_success * (1.0 - min_success) / samples)
    sure = probability[index] >= min(needed, 1.0)
    reaching, rest = index[sure], index[~sure]
    return np.concatenate([reaching[np.argsort(expected[reaching], kind="stable")],
                           rest[np.lexsort((expected[rest], -probability[rest]))]])


def _better(a: Prediction, b: Prediction, min_success: float) -> bool:
    """Whether ``a`` beats ``b`` among the checked candidates (reaching first, then P)."""
    return (a.success_probability >= min_success) > (b.success_probability >= min_success) or (
        a.success_probability > b.success_probability and b.success_probability < min_success)


def plan_at(result, needle, row: np.ndarray):
    """``result`` moved to another needle and centre: parameters, points, margins, cost."""
    ev = evaluate(result.tissue, result.constraints, *row)
    margins = {name: float(m) for name, m in ev.margins.items()}
    entry, exit_ = entry_exit_points(result.tissue, float(ev.entry_offset), float(ev.exit_offset))
    parameters = SutureParameters(float(ev.beta_in), abs(float(ev.entry_offset)), float(ev.d_h),
                                  float(ev.s_n), float(ev.beta_out), abs(float(ev.exit_offset)))
    cost = float(_cost(result, ev.deviations(result.tissue)))
    active = tuple(n for n in CONSTRAINT_NAMES if margins[n] < _ACTIVE_TOLERANCE)
    return replace(result, needle=needle, center_mm=row[:2].copy(), parameters=parameters,
                   entry_point_mm=entry, exit_point_mm=exit_,
                   grasp_length_mm=float(ev.grasp_length),
                   cost=cost, active_constraints=active, constraint_margins=margins,
                   message=f"{needle.name}: cost {cost:.4f}" + (
                       f"; active constraints: {', '.join(active)}" if active else ""))


def with_uncertainty(result, model: ErrorModel | None, robust: bool, min_success: float):
    """The plan with its prediction (and, if ``robust``, the robust choice) under ``model``."""
    model = ErrorModel() if model is None else model
    if not isinstance(model, ErrorModel):
        raise InvalidInputError("error_model", f"must be an ErrorModel, got {model!r}")
    if robust:
        return robust_choice(result, model, min_success)
    check_min_success(min_success)
    if not result.feasible:
        return result
    return replace(result, prediction=predict(result, model))

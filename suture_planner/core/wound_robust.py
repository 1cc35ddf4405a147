"""A wound plan that knows how sure it is, and the robust choice of a whole wound (no ROS).

:func:`plan_wound_with_uncertainty` plans the wound (:func:`~suture_planner.core.wound_planner.
plan_wound`) and predicts it jointly (:mod:`suture_planner.core.wound_prediction`). With
``robust=True`` it then picks the needle and every stitch's placement (needle centre) of least
expected cost such that every stitch reaches ``min_success`` (``scope="stitch"``) or the whole
wound does (``scope="wound"``), or else the most probable plan, saying so:

1. per distinct tissue, the single-stitch screen (:mod:`suture_planner.core.robust`: a grid of
   centres around every needle's optimum, common random draws) scores each candidate's
   P(success) and expected cost, with the robot linearised at the nominal plan's most
   sensitive stitch of that tissue; each needle keeps its cheapest centre reaching the
   per-stitch target (else its most probable one), refined on a finer grid;
2. needles reaching the target at every stitch are taken by summed expected cost, the others
   by their least probable stitch; each is checked on the robot (the same search as the
   nominal plan: arms, grasps, direction) and predicted jointly with every stitch linearised
   at its own driver;
3. a stitch that misses the target under its own robot map is screened again with that map;
   for ``scope="wound"`` the per-stitch target starts at ``min_success ** (1 / n)`` and is
   raised while the joint probability falls short.

See docs/wound.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from suture_planner.core.catalog import CatalogSource, load_catalog, select_needles
from suture_planner.core.error_model import ErrorModel, TissueUncertainty
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import PlanningConstraints, SutureWeights, TissueGeometry
from suture_planner.core.optimizer import plan
from suture_planner.core.prediction import DEFAULT_SAMPLES, Stitch, stitch_of
from suture_planner.core.reachability import RobotCell
from suture_planner.core.robust import (
    FINE_SAMPLES,
    SCREEN_SAMPLES,
    candidate_rows,
    check_min_success,
    fine_rows,
    plan_at,
    screen_rows,
)
from suture_planner.core.trajectory import TrajectoryOptions
from suture_planner.core.wound import StitchSite, Wound, stitch_layout
from suture_planner.core.wound_planner import (
    ModelStitch,
    WoundPlan,
    plan_wound,
    serve_placements,
)
from suture_planner.core.wound_prediction import (
    WoundPrediction,
    model_stitch,
    predict_wound,
)

SCOPES = ("stitch", "wound")
#: Needles checked on the robot and predicted jointly, at most (cheapest screened first).
ROBUST_NEEDLES = 3
_TARGET_RAISES = 3  # scope "wound": times the per-stitch target is raised


@dataclass(frozen=True)
class WoundRobustOutcome:
    """What the robust wound choice found (probabilities from the joint prediction)."""

    min_success: float
    scope: str
    reached: bool
    nominal_cost: float
    nominal_success_probability: float
    nominal_min_stitch_probability: float
    expected_cost: float
    message: str


def check_wound_min_success(value: object) -> float:
    """``min_success`` of a wound as a probability in (0, 1), else an error naming the field
    (a single stitch's check, and 1 refused too)."""
    number = check_min_success(value)
    if number == 1.0:
        raise InvalidInputError("min_success", f"must be in (0, 1), got {number!r}: a "
                                               f"probability of 1 is never reached under "
                                               f"Gaussian errors")
    return number


def check_scope(value: object) -> str:
    """``scope``: what ``min_success`` applies to, each stitch or the whole wound."""
    if value not in SCOPES:
        raise InvalidInputError("scope", f"must be one of {SCOPES}, got {value!r}")
    return str(value)


def _reaches(prediction: WoundPrediction, min_success: float, scope: str) -> bool:
    if scope == "wound":
        return prediction.success_probability >= min_success
    return all(s.success_probability >= min_success for s in prediction.stitches)


def _score(prediction: WoundPrediction, scope: str) -> float:
    """The probability the scope asks about: the wound's, or its least probable stitch's."""
    return (prediction.success_probability if scope == "wound"
            else prediction.min_stitch_probability)


@dataclass
class _Screen:
    """One distinct tissue's screen: its catalogue plan, candidate rows and their scores."""

    result: object
    stitch: Stitch
    rows: np.ndarray
    needles: list
    feasible: np.ndarray
    probability: np.ndarray
    expected: np.ndarray


def _screen(result, stitch: Stitch, model: ErrorModel, seed: int) -> _Screen:
    """Score the grids of one needle per geometry (shape, arc length): needles of equal
    geometry score alike in the model and move alike on the robot."""
    rows, needles = candidate_rows(result)
    first: dict[tuple[float, float], str] = {}
    for needle in needles:
        first.setdefault((needle.shape, needle.arc_length_mm), needle.name)
    keep = np.array([first[(n.shape, n.arc_length_mm)] == n.name for n in needles])
    rows, needles = rows[keep], [n for n, k in zip(needles, keep, strict=True) if k]
    return _Screen(result, stitch, rows, needles,
                   *screen_rows(result, stitch, model, rows, seed, SCREEN_SAMPLES))


def _choose(feasible: np.ndarray, probability: np.ndarray, expected: np.ndarray,
            target: float, samples: int) -> int | None:
    """Index of least expected cost surely reaching ``target`` (one standard error above it,
    the screen's draws are few), else the most probable; None if nothing is feasible."""
    index = np.flatnonzero(feasible)
    if index.size == 0:
        return None
    needed = min(target + math.sqrt(target * (1.0 - target) / samples), 1.0)
    sure = index[probability[index] >= needed]
    if sure.size:
        return int(sure[np.argmin(expected[sure])])
    return int(index[np.lexsort((expected[index], -probability[index]))[0]])


def _pick(screen: _Screen, name: str, target: float, model: ErrorModel, seed: int,
          refine: bool = True) -> tuple[np.ndarray, float, float] | None:
    """Needle ``name``'s centre (row), P and expected cost at this tissue: chosen on the
    coarse grid, then (``refine``) on a finer grid around that choice; None if it has no
    feasible row."""
    mine = np.flatnonzero([n.name == name for n in screen.needles])
    coarse = _choose(screen.feasible[mine], screen.probability[mine], screen.expected[mine],
                     target, SCREEN_SAMPLES)
    if coarse is None:
        return None
    if not refine:
        k = mine[coarse]
        return screen.rows[k], float(screen.probability[k]), float(screen.expected[k])
    fine = fine_rows(screen.rows[mine[coarse]])
    feasible, probability, expected = screen_rows(screen.result, screen.stitch, model, fine,
                                                  seed, FINE_SAMPLES)
    k = _choose(feasible, probability, expected, target, FINE_SAMPLES)
    if k is None:
        k_coarse = mine[coarse]
        return screen.rows[k_coarse], float(screen.probability[k_coarse]), float(
            screen.expected[k_coarse])
    return fine[k], float(probability[k]), float(expected[k])


def _own_screen(screen: _Screen, matrix: np.ndarray | None) -> _Screen:
    """The screen refined with a stitch's own robot map (the coarse scores stay the tissue's:
    they only choose where the fine grid goes)."""
    if matrix is None:
        return screen
    return replace(screen, stitch=replace(screen.stitch, robot_matrix=matrix))


def _placement(result, needle, row: np.ndarray) -> ModelStitch:
    """The model stitch of ``needle`` centred at ``row`` (s0, l0, d_c, a_n)."""
    moved = plan_at(result, needle, row)
    return ModelStitch(needle, np.asarray(moved.center_mm, float), moved.entry_point_mm,
                       moved.exit_point_mm, moved.parameters, moved.grasp_length_mm,
                       moved.cost, moved.constraints)


def _representative_stitch(result, nominal: WoundPlan, own_maps: dict[int, np.ndarray],
                           tissue: TissueGeometry, model: ErrorModel) -> Stitch:
    """The screen's stitch of one tissue: the robot map of the nominal plan's most sensitive
    served stitch of that tissue, else the default work cell's (right arm)."""
    maps = [own_maps[s.index] for s in nominal.stitches
            if s.site.tissue == tissue and s.index in own_maps]
    stitch, _ = stitch_of(result, model)
    if maps:
        stitch = replace(stitch, robot_matrix=max(maps, key=lambda m: float(np.abs(m).sum())))
    return stitch


def _needles_everywhere(screens: dict[TissueGeometry, _Screen]) -> list:
    """Needles with a feasible candidate at every tissue, one per geometry (shape, arc)."""
    first = next(iter(screens.values()))
    by_geometry: dict[tuple[float, float], object] = {}
    for needle in dict.fromkeys(first.needles):
        if all(np.any(sc.feasible[[n.name == needle.name for n in sc.needles]])
               for sc in screens.values()):
            by_geometry.setdefault((needle.shape, needle.arc_length_mm), needle)
    return list(by_geometry.values())


def _robust_plan(wound: Wound, nominal: WoundPlan, nominal_prediction: WoundPrediction,
                 sites: Sequence[StitchSite], results: dict, model: ErrorModel,
                 min_success: float, scope: str, cell: RobotCell,
                 trajectory_options: TrajectoryOptions | None, seed: int, samples: int
                 ) -> tuple[WoundPlan, WoundPrediction, float]:
    """The robust wound plan, its joint prediction and summed expected cost (module doc)."""
    own_maps = {p.index: p.robot.matrix for p in nominal_prediction.stitches
                if p.robot is not None}  # each served stitch's map at its own driver
    screens = {t: _screen(r, _representative_stitch(r, nominal, own_maps, t, model), model,
                          seed) for t, r in results.items()}
    target = min_success if scope == "stitch" else min_success ** (1.0 / len(sites))
    best: tuple[WoundPlan, WoundPrediction, float] | None = None
    for _ in range(_TARGET_RAISES + 1 if scope == "wound" else 1):
        ranked = []
        for needle in _needles_everywhere(screens):
            picks = {t: _pick(sc, needle.name, target, model, seed, refine=False)
                     for t, sc in screens.items()}
            if any(p is None for p in picks.values()):
                continue
            per_site = [picks[site.tissue] for site in sites]
            reaching = all(p[1] >= target for p in per_site)
            ranked.append((not reaching, sum(p[2] for p in per_site) if reaching
                           else -min(p[1] for p in per_site), needle.name, needle))
        ranked.sort(key=lambda item: item[:3])
        for _, _, _, needle in ranked[:ROBUST_NEEDLES]:
            per_site = [_pick(_own_screen(screens[site.tissue], own_maps.get(site.index)),
                              needle.name, target, model, seed) for site in sites]
            placements = [_placement(results[site.tissue], needle, pick[0])
                          for site, pick in zip(sites, per_site, strict=True)]
            candidate = serve_placements(wound, placements, cell, trajectory_options,
                                         hint=nominal)
            if not candidate.success:
                continue
            prediction = predict_wound(candidate, model, samples, seed)
            candidate, prediction = _own_maps(wound, candidate, prediction, placements, results,
                                              screens, needle, target, model, cell,
                                              trajectory_options, seed, samples)
            expected = float(sum(p[2] for p in per_site))
            if best is None or _better(prediction, expected, best, min_success, scope):
                best = (candidate, prediction, expected)
            if _reaches(prediction, min_success, scope):
                return best
        if best is not None and _reaches(best[1], min_success, scope):
            break
        target = 1.0 - 0.5 * (1.0 - target)
    if best is None or _score(nominal_prediction, scope) >= _score(best[1], scope):
        return nominal, nominal_prediction, math.nan
    return best


def _better(prediction: WoundPrediction, expected: float, best, min_success: float,
            scope: str) -> bool:
    reaches, best_reaches = (_reaches(prediction, min_success, scope),
                             _reaches(best[1], min_success, scope))
    if reaches != best_reaches:
        return reaches
    if reaches:
        return expected < best[2]
    return _score(prediction, scope) > _score(best[1], scope)


def _own_maps(wound: Wound, candidate: WoundPlan, prediction: WoundPrediction,
              placements: list[ModelStitch], results: dict, screens: dict, needle,
              target: float, model: ErrorModel, cell: RobotCell,
              trajectory_options: TrajectoryOptions | None, seed: int, samples: int
              ) -> tuple[WoundPlan, WoundPrediction]:
    """Screen again, each with its own robot map, the stitches that miss ``target`` under it;
    the re-placed plan if it is served and more probable at its least probable stitch."""
    missing = {s.index: (s, p.robot)
               for s, p in zip(candidate.stitches, prediction.stitches, strict=True)
               if p.success_probability < target and p.robot is not None}
    if not missing:
        return candidate, prediction
    moved = list(placements)
    for index, (stitch, robot) in missing.items():
        site = stitch.site
        own = model_stitch(stitch, robot.matrix)
        screen = _screen(results[site.tissue], own, model, seed)
        pick = _pick(screen, needle.name, target, model, seed)
        if pick is not None:
            moved[index] = _placement(results[site.tissue], needle, pick[0])
    again = serve_placements(wound, moved, cell, trajectory_options, hint=candidate)
    if not again.success:
        return candidate, prediction
    predicted = predict_wound(again, model, samples, seed)
    if predicted.min_stitch_probability > prediction.min_stitch_probability:
        return again, predicted
    return candidate, prediction


def plan_wound_with_uncertainty(
    wound: Wound,
    weights: SutureWeights | None = None,
    constraints: PlanningConstraints | None = None,
    mode: str = "catalog",
    catalog: CatalogSource = None,
    needle_names: Iterable[str] | None = None,
    cell: RobotCell | None = None,
    trajectory_options: TrajectoryOptions | None = None,
    error_model: ErrorModel | None = None,
    robust: bool = False,
    min_success: float = 0.95,
    scope: str = "stitch",
    tissue: TissueUncertainty | None = None,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
) -> WoundPlan:
    """:func:`plan_wound` with its joint prediction; with ``robust``, the robust wound choice
    (module doc). ``tissue``: a wound estimate's uncertainty (replaces the tissue terms).
    ``elapsed_s`` of the answer is the whole call's.
    Robust planning needs catalogue mode; invalid input raises InvalidInputError."""
    started = time.perf_counter()
    model = ErrorModel() if error_model is None else error_model
    if not isinstance(model, ErrorModel):
        raise InvalidInputError("error_model", f"must be an ErrorModel, got {model!r}")
    if tissue is not None:
        model = tissue.applied_to(model)
    if robust:
        min_success = check_wound_min_success(min_success)
        scope = check_scope(scope)
        if mode != "catalog":
            raise InvalidInputError("mode", "a robust wound plan needs catalogue mode (the "
                                            "continuous optimum differs at every tissue)")
    weights = weights or SutureWeights()
    constraints = constraints or PlanningConstraints()
    cell = cell or RobotCell()
    nominal = plan_wound(wound, weights, constraints, mode, catalog, needle_names, cell,
                         trajectory_options)
    nominal_prediction = predict_wound(nominal, model, samples, seed)
    if not robust:
        return replace(nominal, prediction=nominal_prediction,
                       elapsed_s=time.perf_counter() - started)
    if _reaches(nominal_prediction, min_success, scope) or nominal.needle is None:
        chosen, prediction, expected = nominal, nominal_prediction, math.nan
    else:
        needles = load_catalog(catalog)
        if needle_names is not None and list(needle_names):
            needles = select_needles(needles, needle_names)
        sites = stitch_layout(wound)
        results = {t: plan(t, weights=weights, constraints=constraints, mode="catalog",
                           catalog=list(needles))
                   for t in dict.fromkeys(site.tissue for site in sites)}
        if not all(r.feasible for r in results.values()):
            chosen, prediction, expected = nominal, nominal_prediction, math.nan
        else:
            chosen, prediction, expected = _robust_plan(
                wound, nominal, nominal_prediction, sites, results, model, min_success, scope,
                cell, trajectory_options, seed, samples)
    reached = _reaches(prediction, min_success, scope)
    what = "every stitch" if scope == "stitch" else "the wound"
    p = _score(prediction, scope)
    text = (f"robust: {what} reaches P(success) >= {min_success:g} (P {p:.3f}, wound "
            f"{prediction.success_probability:.3f}) at cost {chosen.cost:.4f} (nominal "
            f"{nominal.cost:.4f}, P {_score(nominal_prediction, scope):.3f})" if reached
            else f"robust: no plan found where {what} reaches P(success) >= {min_success:g}; "
                 f"the most probable plan has P {p:.3f} at cost {chosen.cost:.4f}")
    outcome = WoundRobustOutcome(min_success, scope, reached, float(nominal.cost),
                                 nominal_prediction.success_probability,
                                 nominal_prediction.min_stitch_probability, expected, text)
    return replace(chosen, prediction=prediction, robust=outcome,
                   message=f"{chosen.message}; {text}", elapsed_s=time.perf_counter() - started)

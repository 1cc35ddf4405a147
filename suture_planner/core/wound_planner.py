"""Robot-aware planning of a whole wound: one needle, every stitch executable (no ROS).

:func:`plan_wound` lays the stitches out (:mod:`suture_planner.core.wound`), plans each stitch
in the needle-tissue model (:func:`~suture_planner.core.optimizer.plan`, one call per distinct
tissue), keeps the needles feasible at every stitch (the model prunes before any IK), and tries
them in order of their summed cost. For a needle, each stitch's trajectory is checked on both
Raven II arms in-process (:mod:`suture_planner.core.reachability`), searching the freedoms the
model leaves open: the direction of travel along the wound (one for the wound), and per stitch
the driving arm and each instrument's grasp on the needle (roll about the needle tangent, and
which jaw is on which side). The first needle and direction serving every stitch is the answer;
otherwise the best partial plan, with the reason of each stitch that cannot be served.
See docs/wound.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from suture_planner.core.catalog import CatalogSource, NeedleSpec, load_catalog, select_needles
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    PlanningConstraints,
    SutureParameters,
    SutureWeights,
    TissueGeometry,
    entry_exit_points,
    evaluate,
)
from suture_planner.core.optimizer import plan
from suture_planner.core.reachability import ArmCheck, RobotCell, check_arm
from suture_planner.core.trajectory import (
    NeedleTrajectory,
    Phase,
    TrajectoryOptions,
    generate_needle_trajectory,
    in_parent_frame,
)
from suture_planner.core.wound import StitchSite, Wound, stitch_layout

if TYPE_CHECKING:
    from suture_planner.core.wound_prediction import WoundPrediction
    from suture_planner.core.wound_robust import WoundRobustOutcome

ARM_ORDER = ("right", "left")
#: Needle geometries tried on the robot, cheapest first: a wound none of the 6 cheapest can
#: serve is answered "not executable" without trying the whole catalogue (docs/wound.md).
MAX_NEEDLES = 6
_FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # half a turn about the jaw bisector x_G
_TURN = np.diag([-1.0, -1.0, 1.0, 1.0])  # half a turn about the wound normal z_W


@dataclass(frozen=True)
class Grasp:
    """How an instrument holds the needle: roll about the tangent (rad), jaws swapped or not."""

    roll: float = 0.0
    flipped: bool = False

    def transform(self) -> np.ndarray:
        """This grasp's frame in the trajectory's nominal grasp frame (4, 4)."""
        turn = np.eye(4)
        turn[:2, :2] = [[math.cos(self.roll), -math.sin(self.roll)],
                        [math.sin(self.roll), math.cos(self.roll)]]
        return (_FLIP @ turn) if self.flipped else turn


@dataclass(frozen=True)
class ModelStitch:
    """A needle's optimum at one stitch in the model (suture plane, mm); the PlanLike of a
    trajectory. ``needle`` is None where the needle has no feasible position."""

    needle: NeedleSpec | None
    center_mm: np.ndarray
    entry_point_mm: np.ndarray
    exit_point_mm: np.ndarray
    parameters: SutureParameters | None
    grasp_length_mm: float
    cost: float
    constraints: PlanningConstraints
    reason: str = ""


@dataclass(frozen=True)
class StitchPlan:
    """One stitch of a wound plan; ``trajectory`` is in ``frame`` (the stitch's wound frame as
    executed, mm in the wound's frame_id), with each instrument's chosen grasp applied."""

    index: int
    site: StitchSite
    frame: np.ndarray
    model: ModelStitch
    feasible: bool
    reachable: bool
    reason: str = ""
    driver_arm: str = ""
    driver_grasp: Grasp = field(default_factory=Grasp)
    receiver_grasp: Grasp = field(default_factory=Grasp)
    trajectory: NeedleTrajectory | None = None
    joints: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """The project's result convention (docs/architecture.md): the stitch can be made."""
        return self.feasible and self.reachable


@dataclass(frozen=True)
class WoundPlan:
    """Outcome of :func:`plan_wound`. ``success``: every stitch feasible and reachable.

    ``stitches`` are in execution order (along the line, or against it when ``direction`` is
    -1); ``cost`` is the sum of the stitch costs (inf if a stitch is infeasible).
    """

    success: bool
    message: str
    needle: NeedleSpec | None
    stitches: tuple[StitchPlan, ...]
    cost: float
    direction: int
    frame_id: str
    elapsed_s: float
    ik_checks: int
    #: Joint prediction under an error model (:mod:`suture_planner.core.wound_prediction`).
    prediction: WoundPrediction | None = None
    #: What the robust choice found (:mod:`suture_planner.core.wound_robust`).
    robust: WoundRobustOutcome | None = None

    @property
    def ok(self) -> bool:
        """The project's result convention (docs/architecture.md): every stitch can be made."""
        return self.success

    @property
    def reason(self) -> str:
        """Why not every stitch can be made ("" when they can)."""
        return "" if self.success else self.message


@dataclass
class _Search:
    """State shared by the stitches of one search: the robot, options and the last choice."""

    cell: RobotCell
    options: TrajectoryOptions
    grasps: tuple[Grasp, ...]
    arm_order: tuple[str, ...] = ARM_ORDER
    checks: int = 0
    preferred: dict[str, Grasp] = field(default_factory=dict)
    trajectories: dict[tuple, NeedleTrajectory] = field(default_factory=dict)
    first_solves: dict = field(default_factory=dict)  # check_arm's, over this search


def grasp_options(rolls: Iterable[float]) -> tuple[Grasp, ...]:
    """Every roll, plain and with the jaws swapped, nearest the nominal grasp first."""
    return tuple(Grasp(roll, flipped) for roll in rolls for flipped in (False, True))


def _model_stitches(sites: Sequence[StitchSite], needles: tuple[NeedleSpec, ...],
                    weights: SutureWeights, constraints: PlanningConstraints
                    ) -> dict[str, list[ModelStitch]]:
    """Each needle's model optimum at every stitch; one plan() per distinct tissue."""
    by_tissue: dict[TissueGeometry, dict[str, ModelStitch]] = {}
    for site in sites:
        if site.tissue not in by_tissue:
            by_tissue[site.tissue] = _needle_optima(site.tissue, needles, weights, constraints)
    return {needle.name: [by_tissue[site.tissue][needle.name] for site in sites]
            for needle in needles}


def _needle_optima(tissue: TissueGeometry, needles: tuple[NeedleSpec, ...],
                   weights: SutureWeights, constraints: PlanningConstraints
                   ) -> dict[str, ModelStitch]:
    result = plan(tissue, weights=weights, constraints=constraints, mode="catalog",
                  catalog=list(needles))
    ranked = [] if not result.feasible else [
        (result.needle, result.center_mm, result.parameters, result.cost),
        *((a.needle, a.center_mm, a.parameters, a.cost) for a in result.alternatives)]
    optima = {}
    for needle, center, parameters, cost in ranked:
        ev = evaluate(tissue, constraints, center[0], center[1], needle.diameter_mm, needle.shape)
        entry, exit_ = entry_exit_points(tissue, float(ev.entry_offset), float(ev.exit_offset))
        optima[needle.name] = ModelStitch(needle, np.asarray(center), entry, exit_, parameters,
                                          float(ev.grasp_length), float(cost), constraints)
    nan2 = np.full(2, math.nan)
    for needle in needles:
        if needle.name not in optima:
            optima[needle.name] = ModelStitch(
                None, nan2, nan2, nan2, None, math.nan, math.inf, constraints,
                reason=f"model: {needle.name} has no position meeting every constraint "
                       f"at this stitch ({result.message})")
    return optima


def _continuous_candidates(sites: Sequence[StitchSite], weights: SutureWeights,
                           constraints: PlanningConstraints, catalog: CatalogSource
                           ) -> tuple[NeedleSpec, ...]:
    """Continuous mode: each stitch's best needle of each shape, as candidates for all."""
    candidates: dict[str, NeedleSpec] = {}
    for tissue in dict.fromkeys(site.tissue for site in sites):
        result = plan(tissue, weights=weights, constraints=constraints, mode="continuous",
                      catalog=catalog)
        if result.feasible:
            for needle in (result.needle, *(a.needle for a in result.alternatives)):
                candidates.setdefault(needle.name, needle)
    return tuple(candidates.values())


def _trajectory(search: _Search, model: ModelStitch) -> NeedleTrajectory:
    """The stitch's trajectory in its wound frame (cached: equal tissues share it)."""
    key = (model.needle.name, *model.center_mm.tolist(), *model.entry_point_mm.tolist())
    if key not in search.trajectories:
        search.trajectories[key] = generate_needle_trajectory(model, search.options)
    return search.trajectories[key]


def _serve_role(search: _Search, arm: str, poses: np.ndarray, grasping: np.ndarray,
                role: str) -> tuple[ArmCheck, Grasp | None]:
    """The first grasp with which ``arm`` follows ``poses``; else the furthest failure."""
    key = f"{role}:{arm}"
    order = [search.preferred[key]] if key in search.preferred else []
    order += [g for g in search.grasps if g not in order]
    furthest: ArmCheck | None = None
    for grasp in order:
        targets = poses @ grasp.transform()
        for stride in dict.fromkeys((search.cell.options.screen_stride, 1)):
            search.checks += 1
            check = check_arm(search.cell, arm, targets, grasping, stride=stride,
                              first_solves=search.first_solves)
            if not check.ok:
                break
        if check.ok:
            search.preferred[key] = grasp
            return check, grasp
        if furthest is None or check.sample > furthest.sample:
            furthest = check
    return furthest, None


def _serve_stitch(search: _Search, index: int, site: StitchSite, frame: np.ndarray,
                  model: ModelStitch) -> StitchPlan:
    """Check one stitch on the robot: driving arm and grasps searched; reasons if none."""
    if model.needle is None:
        return StitchPlan(index, site, frame, model, feasible=False, reachable=False,
                          reason=model.reason)
    wound_frame = _trajectory(search, model)
    in_robot = in_parent_frame(wound_frame, frame)
    reasons = []
    arms = list(search.arm_order)
    if "driver" in search.preferred:
        arms.sort(key=lambda a: a != search.preferred["driver"])
    for driver in arms:
        receiver = next(a for a in ARM_ORDER if a != driver)
        drive, drive_grasp = _serve_role(search, driver, in_robot.driver_grasp_poses,
                                         in_robot.driver_grasping, "driver")
        if drive_grasp is None:
            reasons.append(_describe(drive, "driver", in_robot))
            continue
        receive, receive_grasp = _serve_role(search, receiver, in_robot.receiver_grasp_poses,
                                             in_robot.receiver_grasping, "receiver")
        if receive_grasp is None:
            reasons.append(_describe(receive, "receiver", in_robot))
            continue
        search.preferred["driver"] = driver
        trajectory = replace(
            wound_frame,
            driver_grasp_poses=wound_frame.driver_grasp_poses @ drive_grasp.transform(),
            receiver_grasp_poses=wound_frame.receiver_grasp_poses @ receive_grasp.transform())
        return StitchPlan(index, site, frame, model, feasible=True, reachable=True,
                          driver_arm=driver, driver_grasp=drive_grasp,
                          receiver_grasp=receive_grasp, trajectory=trajectory,
                          joints={driver: drive.q, receiver: receive.q})
    return StitchPlan(index, site, frame, model, feasible=True, reachable=False,
                      reason="robot: " + "; ".join(reasons), trajectory=wound_frame)


def _describe(check: ArmCheck, role: str, trajectory: NeedleTrajectory) -> str:
    phase = Phase(int(trajectory.phase[check.sample])).name
    return (f"{check.arm} arm as {role} fails at sample {check.sample} ({phase}) with every "
            f"grasp tried; furthest: {check.reason}")


def _executable_frames(sites: Sequence[StitchSite], direction: int) -> list[np.ndarray]:
    """The stitches' frames in mm for a direction of travel (-1: half a turn about z)."""
    frames = [site.frame if direction > 0 else site.frame @ _TURN for site in sites]
    return frames if direction > 0 else frames[::-1]


def _try_needle(search: _Search, sites: Sequence[StitchSite], optima: list[ModelStitch],
                direction: int, stop_at_failure: bool,
                start: dict[str, object] | None = None) -> list[StitchPlan]:
    """Each stitch on the robot in execution order; ``start``: the choices tried first."""
    ordered = list(zip(sites, optima, strict=True))
    if direction < 0:
        ordered.reverse()
    frames = _executable_frames(sites, direction)
    search.preferred.clear()
    search.preferred.update(start or {})
    stitches = []
    for (site, model), frame in zip(ordered, frames, strict=True):
        stitch = _serve_stitch(search, site.index, site, frame, model)
        stitches.append(stitch)
        if stop_at_failure and not stitch.reachable:
            break
    return stitches


def _ranked_needles(optima: dict[str, list[ModelStitch]]) -> list[str]:
    """Needles by the number of stitches they serve in the model (most first), then cost."""
    def key(name: str) -> tuple[int, float]:
        stitches = optima[name]
        served = [m.cost for m in stitches if m.needle is not None]
        return (-len(served), float(sum(served)))

    return sorted(optima, key=key)


def _robot_candidates(optima: dict[str, list[ModelStitch]], ranked: list[str],
                      max_needles: int) -> list[str]:
    """The needles to try on the robot: feasible at every stitch in the model, cheapest first,
    one per geometry (needles of equal shape and arc length move alike), at most
    ``max_needles`` of them."""
    geometries: dict[tuple[float, float], str] = {}
    for name in ranked:
        stitches = optima[name]
        if all(m.needle is not None for m in stitches):
            needle = stitches[0].needle
            geometries.setdefault((needle.shape, needle.arc_length_mm), name)
    return list(geometries.values())[:max_needles]


def plan_wound(
    wound: Wound,
    weights: SutureWeights | None = None,
    constraints: PlanningConstraints | None = None,
    mode: str = "catalog",
    catalog: CatalogSource = None,
    needle_names: Iterable[str] | None = None,
    cell: RobotCell | None = None,
    trajectory_options: TrajectoryOptions | None = None,
    directions: Sequence[int] = (1, -1),
    max_needles: int = MAX_NEEDLES,
    driver_arms: Sequence[str] = ARM_ORDER,
) -> WoundPlan:
    """The needle and the stitches of ``wound`` that the Raven II can execute (module doc).

    ``cell`` holds the arms (build one and reuse it: loading the model takes time);
    ``max_needles`` bounds the needle geometries tried on the robot; ``driver_arms`` the arms
    allowed to drive, in the order tried (the other arm receives). Invalid
    input raises InvalidInputError; a wound the robot cannot serve is an answer, not an error.
    """
    started = time.perf_counter()
    weights = weights or SutureWeights()
    constraints = constraints or PlanningConstraints()
    cell = cell or RobotCell()
    sites = stitch_layout(wound)
    if mode == "continuous":
        needles = _continuous_candidates(sites, weights, constraints, catalog)
    elif mode == "catalog":
        needles = load_catalog(catalog)
        if needle_names is not None and list(needle_names):
            needles = select_needles(needles, needle_names)
    else:
        raise InvalidInputError("mode", f"must be 'catalog' or 'continuous', got {mode!r}")
    if not driver_arms or any(a not in ARM_ORDER for a in driver_arms):
        raise InvalidInputError("driver_arms", f"must name arms of {ARM_ORDER}, got "
                                               f"{list(driver_arms)}")
    search = _Search(cell, trajectory_options or TrajectoryOptions(),
                     grasp_options(cell.options.rolls), arm_order=tuple(driver_arms))
    optima = _model_stitches(sites, needles, weights, constraints) if needles else {}
    ranked = _ranked_needles(optima)
    every = _robot_candidates(optima, ranked, max_needles)
    best: tuple[tuple[int, float], str, int] | None = None
    for name in every:
        for direction in directions:
            stitches = _try_needle(search, sites, optima[name], direction, stop_at_failure=True)
            served = sum(s.reachable for s in stitches)
            if served == len(sites):
                return _answer(wound, name, optima, stitches, direction, search, started)
            score = (served, -sum(m.cost for m in optima[name]))
            if best is None or score > best[0]:
                best = (score, name, direction)
    if best is None and ranked:
        best = ((0, 0.0), ranked[0], directions[0])
    if best is None:
        return WoundPlan(False, "no needle to plan with", None, (), math.inf, 1, wound.frame_id,
                         time.perf_counter() - started, search.checks)
    _, name, direction = best
    stitches = _try_needle(search, sites, optima[name], direction, stop_at_failure=False)
    return _answer(wound, name, optima, stitches, direction, search, started)


def _answer(wound: Wound, name: str, optima: dict[str, list[ModelStitch]],
            stitches: list[StitchPlan], direction: int, search: _Search,
            started: float) -> WoundPlan:
    needle = next((m.needle for m in optima[name] if m.needle is not None), None)
    cost = float(sum(s.model.cost for s in stitches))
    failed = [s for s in stitches if not s.reachable]
    travel = "along" if direction > 0 else "against"
    if failed:
        message = (f"{len(failed)} of {len(stitches)} stitches cannot be served with the best "
                   f"needle {name}: " + "; ".join(f"stitch {s.index}: {s.reason}" for s in failed))
    else:
        message = (f"{name}: {len(stitches)} stitches, all reachable, travelling {travel} the "
                   f"line; cost {cost:.4f}")
    return WoundPlan(not failed, message, needle, tuple(stitches), cost, direction,
                     wound.frame_id, time.perf_counter() - started, search.checks)


def serve_placements(wound: Wound, placements: Sequence[ModelStitch],
                     cell: RobotCell | None = None,
                     trajectory_options: TrajectoryOptions | None = None,
                     hint: WoundPlan | None = None) -> WoundPlan:
    """The robot check of given model placements (one per stitch, along the line, one needle):
    the first direction serving every stitch, else the one serving most, every stitch
    evaluated. ``hint``: a plan of a nearby placement (the nominal one) whose direction and
    first stitch's arms and grasps are tried first. Used by the robust choice."""
    started = time.perf_counter()
    cell = cell or RobotCell()
    sites = stitch_layout(wound)
    if len(placements) != len(sites):
        raise InvalidInputError("placements", f"must be one per stitch ({len(sites)}), got "
                                              f"{len(placements)}")
    search = _Search(cell, trajectory_options or TrajectoryOptions(),
                     grasp_options(cell.options.rolls))
    name = next((m.needle.name for m in placements if m.needle is not None), "")
    optima = {name: list(placements)}
    directions, start = [1, -1], {}
    if hint is not None and hint.stitches and hint.stitches[0].ok:
        directions.sort(key=lambda d: d != hint.direction)
        first = hint.stitches[0]
        receiver = next(a for a in ARM_ORDER if a != first.driver_arm)
        start = {"driver": first.driver_arm, f"driver:{first.driver_arm}": first.driver_grasp,
                 f"receiver:{receiver}": first.receiver_grasp}
    best: tuple[int, int] | None = None
    for direction in directions:
        stitches = _try_needle(search, sites, optima[name], direction, stop_at_failure=True,
                               start=start if direction == directions[0] else None)
        served = sum(s.reachable for s in stitches)
        if served == len(sites):
            return _answer(wound, name, optima, stitches, direction, search, started)
        if best is None or served > best[0]:
            best = (served, direction)
    stitches = _try_needle(search, sites, optima[name], best[1], stop_at_failure=False)
    return _answer(wound, name, optima, stitches, best[1], search, started)


def needle_placement(needle: NeedleSpec, tissue: TissueGeometry, weights: SutureWeights,
                     constraints: PlanningConstraints) -> ModelStitch:
    """One needle's model optimum at one tissue (a ModelStitch without a needle if none)."""
    return _needle_optima(tissue, (needle,), weights, constraints)[needle.name]


def serve_in_order(jobs: Sequence[tuple[StitchSite, np.ndarray, ModelStitch]], cell: RobotCell,
                   trajectory_options: TrajectoryOptions | None = None,
                   start: dict[str, object] | None = None) -> tuple[list[StitchPlan], int]:
    """The robot check of stitches given with their executed frames and placements, in that
    order; ``start``: the choices (arm, grasps) tried first. Returns them and the IK checks."""
    search = _Search(cell, trajectory_options or TrajectoryOptions(),
                     grasp_options(cell.options.rolls))
    search.preferred.update(start or {})
    stitches = [_serve_stitch(search, site.index, site, frame, model)
                for site, frame, model in jobs]
    return stitches, search.checks

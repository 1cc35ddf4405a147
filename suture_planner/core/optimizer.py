"""Optimal needle and path: normalisation, coarse grid search, constrained refinement, plan().

Search strategy (all numpy, no per-needle Python loops over candidates):

1. One coarse grid over the continuous domain (shapes x d_c x l0 x s0 >= 0). Because the tissue
   is symmetric, a candidate at ``-s0`` has the entry and exit errors swapped, so only
   ``s0 >= 0`` is evaluated and the mirrored costs come from swapped weights.
2. Normalisation (min/max of each |error| over the feasible continuous candidates) from that
   grid, with every extreme then refined by the same pattern search as the optimum.
3. Catalogue mode: a coarse (s0, l0) grid for every needle at once; continuous mode reuses the
   grid of step 1.
4. Refinement: a vectorised compass/pattern search on a (2m+1)^k stencil around the best coarse
   points of each side (s0 >= 0 and its mirror). Infeasible stencil points cost +inf, so the
   search slides along active constraints (the paper's optimum lies on l_g = l_ins); the step
   shrinks by m whenever the best point is inside the stencil and doubles while the best point
   is on the stencil's edge. It stops when every step is below :data:`STEP_TOLERANCE_MM`.
   Every start is searched twice in the same batch, in plain coordinates and in coordinates
   sheared along the switching boundary (closed-form ``l0`` on it), and the better is kept.
   The stencils of all starts of one iteration are one call of the lean model kernel
   :func:`~suture_planner.core.model.deviations_and_feasibility`; reported results come from
   :func:`~suture_planner.core.model.evaluate`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from suture_planner.core.catalog import (
    CatalogSource,
    NeedleSpec,
    load_catalog,
    nearest_needles,
    select_needles,
)
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    CONSTRAINT_NAMES,
    MIRRORED_CONSTRAINT,
    PARAMETER_NAMES,
    Evaluation,
    PlanningConstraints,
    SearchDomain,
    SutureParameters,
    SutureWeights,
    TissueGeometry,
    deviations_and_feasibility,
    entry_exit_points,
    evaluate,
)

if TYPE_CHECKING:  # the uncertainty modules import this one
    from suture_planner.core.prediction import Prediction
    from suture_planner.core.robust import RobustOutcome

#: Refinement stops when every search step is below this (mm); positions are then known to
#: a few thousandths of a millimetre, well inside the 0.01 mm requirement.
STEP_TOLERANCE_MM = 1e-3
#: The normalisation extremes need less: a shift of the minima only offsets the cost, and the
#: maxima enter as scales, so their values to ~1e-4 relative are plenty.
NORMALIZATION_TOLERANCE_MM = 2e-2
#: A constraint is reported active when its margin at the optimum is below this (mm or rad).
ACTIVE_TOLERANCE = 1e-2

# Coarse grid resolution: points per axis (s0 over [0, l_io/2], l0, d_c).
_GRID_S0 = 9
_GRID_L0 = 33
_GRID_DIAMETER = 24
# Pattern-search stencil half widths (points per axis = 2m + 1).
_STENCIL_2D = 4
_STENCIL_3D = 3
_MAX_ITERATIONS = 60
_STARTS_PER_GROUP = {"catalog": 3, "continuous": 2}  # refined coarse local minima per
# needle (catalogue) or shape (continuous) and side

_HALF_PI = 0.5 * math.pi
_MIRROR_ROWS = np.array([4, 5, 2, 3, 0, 1])  # parameter index of the mirrored candidate
_MODES = ("catalog", "continuous")


@dataclass(frozen=True)
class Normalization:
    """Min and max of each absolute error over the feasible continuous candidates."""

    minimum: np.ndarray
    maximum: np.ndarray

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {name: {"min": float(lo), "max": float(hi)}
                for name, lo, hi in zip(PARAMETER_NAMES, self.minimum, self.maximum, strict=True)}


@dataclass(frozen=True)
class Alternative:
    """A ranked runner-up: another needle with its own optimal position."""

    needle: NeedleSpec
    cost: float
    center_mm: np.ndarray
    parameters: SutureParameters


@dataclass(frozen=True)
class PlanStats:
    """Work done by one plan (model evaluations include normalisation and refinement)."""

    candidates_evaluated: int
    feasible_count: int
    grid_candidates: int
    elapsed_s: float


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`plan`; ``feasible=False`` means no candidate met the constraints.

    When infeasible, ``cost`` is ``inf``, ``needle`` is ``None`` and the positions/parameters
    are NaN; ``eliminated_by`` says how many coarse candidates each constraint removed.
    """

    needle: NeedleSpec | None
    center_mm: np.ndarray
    parameters: SutureParameters
    ideal: SutureParameters
    entry_point_mm: np.ndarray
    exit_point_mm: np.ndarray
    grasp_length_mm: float
    tissue: TissueGeometry
    weights: SutureWeights
    constraints: PlanningConstraints
    mode: str
    cost: float
    feasible: bool
    active_constraints: tuple[str, ...]
    eliminated_by: dict[str, int]
    alternatives: list[Alternative]
    stats: PlanStats
    message: str
    domain: SearchDomain = field(default_factory=SearchDomain)
    normalization: Normalization | None = None
    constraint_margins: dict[str, float] = field(default_factory=dict)
    nearest_needles: tuple[NeedleSpec, ...] = ()
    #: Predicted spread and P(success) under an error model (``plan(error_model=...)`` or
    #: ``robust=True``; :mod:`suture_planner.core.prediction`); ``None`` otherwise.
    prediction: Prediction | None = None
    #: What the robust choice found (``plan(robust=True)``, :mod:`suture_planner.core.robust`).
    robust: RobustOutcome | None = None


class _Problem:
    """One geometry + weights + limits: evaluates candidates and counts the work."""

    def __init__(self, tissue: TissueGeometry, weights: SutureWeights,
                 constraints: PlanningConstraints, domain: SearchDomain) -> None:
        self.tissue = tissue
        self.weights = weights
        self.constraints = constraints
        self.domain = domain
        self.lower, self.upper = domain.bounds(tissue)
        self.evaluations = 0
        self.normalization: Normalization | None = None

    def evaluate(self, s0, l0, d_c, a_n) -> Evaluation:
        """Full model outputs (margins per constraint), for grids and reported results."""
        self.evaluations += int(np.broadcast(s0, l0, d_c, a_n).size)
        return evaluate(self.tissue, self.constraints, s0, l0, d_c, a_n)

    def terms(self, s0, l0, d_c, a_n) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """Absolute errors and feasibility only: the search's inner loop."""
        self.evaluations += int(np.broadcast(s0, l0, d_c, a_n).size)
        return deviations_and_feasibility(self.tissue, self.constraints, s0, l0, d_c, a_n)

    def cost_scale(self) -> np.ndarray:
        """``lambda_i / (max_i - min_i)``; a zero-width error range contributes 0."""
        norm = self.normalization
        span = norm.maximum - norm.minimum
        return np.divide(self.weights.as_array(), span, out=np.zeros(6), where=span > 0.0)

    def cost_from(self, deviations: np.ndarray, feasible: np.ndarray,
                  weights: np.ndarray) -> np.ndarray:
        """Normalised cost; +inf where infeasible. A zero-width error range contributes 0."""
        norm = self.normalization
        span = norm.maximum - norm.minimum
        scale = np.divide(weights, span, out=np.zeros(6), where=span > 0.0)
        shifted = deviations - norm.minimum.reshape((6,) + (1,) * (deviations.ndim - 1))
        cost = np.tensordot(scale, shifted, axes=1)
        return np.where(feasible, cost, np.inf)

    def cost(self, x: np.ndarray) -> np.ndarray:
        """Cost of candidate rows ``x = (s0, l0, d_c, a_n)`` from the full model."""
        ev = self.evaluate(x[:, 0], x[:, 1], x[:, 2], x[:, 3])
        return self.cost_from(ev.deviations(self.tissue), ev.feasible, self.weights.as_array())


#: ``objective(columns, rows)``: values of candidates given as four broadcastable columns
#: ``(s0, l0, d_c, a_n)`` with one row per search start, ``rows`` naming those starts.
Objective = Callable[[tuple[np.ndarray, ...], np.ndarray], np.ndarray]


def _weighted_errors(problem: _Problem, weights: np.ndarray) -> Objective:
    """Objective ``sum_i w_i * Delta_i``, +inf where infeasible, with weights ``(6,)`` for
    every start or ``(starts, 6)`` per start.

    With ``w_i = lambda_i / (max_i - min_i)`` this is the cost less a constant; one-hot rows
    of either sign give the extremes of single errors (normalisation).
    """
    per_start = weights.ndim == 2
    used = np.flatnonzero(np.any(weights != 0.0, axis=0) if per_start else weights != 0.0)
    scalars = None if per_start else [float(weights[i]) for i in used]

    def objective(columns: tuple[np.ndarray, ...], rows: np.ndarray) -> np.ndarray:
        deviations, feasible = problem.terms(*columns)
        factors = scalars if scalars is not None else [weights[rows, i, None] for i in used]
        total = np.zeros(feasible.shape)
        for i, factor in zip(used, factors, strict=True):
            total += factor * deviations[i]
        return np.where(feasible, total, np.inf)

    return objective


@lru_cache(maxsize=8)
def _stencil(dimensions: int, half_width: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of the ``(2m+1)^k`` stencil, shape (k, points), and which lie on its edge."""
    axes = np.arange(-half_width, half_width + 1, dtype=float)
    offsets = np.stack(np.meshgrid(*([axes] * dimensions), indexing="ij"), -1)
    offsets = offsets.reshape(-1, dimensions)
    return np.ascontiguousarray(offsets.T), (np.abs(offsets) == half_width).any(axis=1)


def _pattern_search(objective: Objective, x: np.ndarray, step: np.ndarray,
                    free: tuple[int, ...], lower: np.ndarray, upper: np.ndarray,
                    half_width: int,
                    tolerance: float = STEP_TOLERANCE_MM) -> tuple[np.ndarray, np.ndarray]:
    """Minimise ``objective`` from every start row of ``x`` (see module docstring).

    ``step`` holds one initial step per start and free dimension. Each iteration evaluates
    the stencils of all unconverged starts in one call; returns the final (x, f).
    """
    x = x.copy()
    step = np.array(step, dtype=float)
    free_idx = list(free)
    offsets, on_edge = _stencil(len(free), half_width)
    low, high = lower[free_idx, None, None], upper[free_idx, None, None]
    f = objective(tuple(x[:, dim, None] for dim in range(4)), np.arange(len(x)))[:, 0]
    for _ in range(_MAX_ITERATIONS):
        # Run until a stencil with every step below ``tolerance`` has been evaluated.
        active = np.flatnonzero((step.max(axis=1) * half_width > tolerance) & np.isfinite(f))
        if active.size == 0:
            break
        base = x[active]
        moves = base[:, free_idx].T[:, :, None] + step[active].T[:, :, None] * offsets[:, None]
        moves = np.minimum(np.maximum(moves, low, out=moves), high, out=moves)
        columns = [base[:, dim, None] for dim in range(4)]
        for j, dim in enumerate(free):
            columns[dim] = moves[j]
        fc = objective(tuple(columns), active)
        best = np.argmin(fc, axis=1)
        fbest = fc[np.arange(active.size), best]
        better = fbest < f[active]
        x[active[better, None], free_idx] = moves[:, better, best[better]].T
        f[active[better]] = fbest[better]
        # Optimum inside the stencil: zoom in; beyond it: go faster.
        step[active] /= np.where(better & on_edge[best], 0.5, half_width)[:, None]
    return x, f


def _half_axes(problem: _Problem) -> tuple[np.ndarray, np.ndarray]:
    """Coarse s0 (>= 0 half) and l0 axes."""
    lo, hi = problem.lower, problem.upper
    return np.linspace(0.0, hi[0], _GRID_S0), np.linspace(lo[1], hi[1], _GRID_L0)


def _grid_steps(problem: _Problem, half_width: int) -> np.ndarray:
    """Initial pattern-search steps of ``(s0, l0, d_c)``: one coarse cell per stencil."""
    lo, hi = problem.lower, problem.upper
    cells = np.array([hi[0] / (_GRID_S0 - 1), (hi[1] - lo[1]) / (_GRID_L0 - 1),
                      (hi[2] - lo[2]) / (_GRID_DIAMETER - 1)])
    return cells / half_width


@dataclass
class _Grid:
    """A coarse half grid (s0 >= 0) given by broadcastable axes, with its evaluation."""

    axes: tuple[np.ndarray, ...]  # s0, l0, d_c, a_n, each shaped to broadcast
    shape: tuple[int, ...]
    deviations: np.ndarray  # (6, *shape)
    feasible: np.ndarray
    violations: dict[str, int]  # full-domain counts (mirrors included)
    logical_size: int  # candidates covered, mirrors included

    @classmethod
    def build(cls, problem: _Problem, s0, l0, d_c, a_n) -> _Grid:
        axes = tuple(np.asarray(v, dtype=float) for v in (s0, l0, d_c, a_n))
        ev = problem.evaluate(*axes)
        shape = ev.beta_in.shape
        off_axis = np.broadcast_to(axes[0] > 0.0, shape)  # points with a distinct mirror
        violated = {name: ~(m >= 0.0) for name, m in ev.margins.items()}  # NaN: violated
        counts = {name: int(np.count_nonzero(v)) for name, v in violated.items()}
        counts_off = {name: int(np.count_nonzero(v & off_axis)) for name, v in violated.items()}
        violations = {name: counts[name] + counts_off[MIRRORED_CONSTRAINT[name]]
                      for name in CONSTRAINT_NAMES}
        size = int(np.prod(shape))
        return cls(axes, shape, ev.deviations(problem.tissue), ev.feasible, violations,
                   size + int(np.count_nonzero(off_axis)))

    def points(self, flat_index: np.ndarray) -> np.ndarray:
        """Candidate rows ``(s0, l0, d_c, a_n)`` at flat grid indices."""
        index = np.unravel_index(flat_index, self.shape)
        return np.stack([np.broadcast_to(axis, self.shape)[index] for axis in self.axes],
                        axis=-1)

    def feasible_count(self) -> int:
        off_axis = np.broadcast_to(self.axes[0] > 0.0, self.shape)
        return int(np.count_nonzero(self.feasible) +
                   np.count_nonzero(self.feasible & off_axis))

    def costs(self, problem: _Problem) -> tuple[np.ndarray, np.ndarray]:
        """Costs at ``+s0`` and at the mirrored ``-s0`` of every grid point."""
        return (problem.cost_from(self.deviations, self.feasible, problem.weights.as_array()),
                problem.cost_from(self.deviations, self.feasible,
                                  problem.weights.mirrored().as_array()))


def _local_minima(cost: np.ndarray) -> np.ndarray:
    """Mask of grid points no worse than any axis neighbour (first axis = groups, skipped)."""
    mask = np.isfinite(cost)
    for axis in range(1, cost.ndim):
        if cost.shape[axis] < 2:
            continue
        padded = np.moveaxis(cost, axis, -1)
        before = np.concatenate([np.full((*padded.shape[:-1], 1), np.inf), padded[..., :-1]],
                                axis=-1)
        after = np.concatenate([padded[..., 1:], np.full((*padded.shape[:-1], 1), np.inf)],
                               axis=-1)
        mask &= np.moveaxis((padded <= before) & (padded <= after), -1, axis)
    return mask


def _best_starts(grid: _Grid, problem: _Problem, keep: int) -> tuple[np.ndarray, np.ndarray]:
    """The best ``keep`` coarse local minima of each side for every group
    (first grid axis), so that separate basins of the non-convex cost are all refined.

    Returns start rows (k, 4) and their group index; mirrored starts get ``-s0``. With
    entry/exit-symmetric weights both sides are mirror images, so only ``s0 >= 0`` is used
    (the refinement itself still crosses s0 = 0 freely).
    """
    cost_plus, cost_minus = grid.costs(problem)
    sides = ((1.0, cost_plus),) if problem.weights == problem.weights.mirrored() else \
        ((1.0, cost_plus), (-1.0, cost_minus))
    n_groups = grid.shape[0]
    per_group = int(np.prod(grid.shape[1:]))
    keep = min(keep, per_group)
    rows, groups = [], []
    for sign, cost in sides:
        candidates = np.where(_local_minima(cost), cost, np.inf).reshape(n_groups, per_group)
        order = np.argsort(candidates, axis=1, kind="stable")[:, :keep]
        chosen = np.isfinite(np.take_along_axis(candidates, order, axis=1))
        group_index = np.repeat(np.arange(n_groups), keep).reshape(n_groups, keep)[chosen]
        start = grid.points(group_index * per_group + order[chosen])
        start[:, 0] *= sign
        rows.append(start)
        groups.append(group_index)
    return np.concatenate(rows), np.concatenate(groups)


def _normalization(problem: _Problem, grid: _Grid) -> Normalization | None:
    """Min/max of each |error| over the feasible continuous domain (grid, then refined).

    The exit-side extremes equal the mirrored entry-side ones, so four quantities (beta, e,
    d_h, s_n) are refined, each for its min and its max, in one batched pattern search.
    """
    feasible = grid.feasible
    if not feasible.any():
        return None
    which, signs, starts = [], [], []
    for i in range(4):
        mirror = _MIRROR_ROWS[i]
        for sign in (1.0, -1.0):  # +1: minimise the error, -1: maximise it
            candidates = np.where(feasible, sign * grid.deviations[i], np.inf).ravel()
            mirrored = np.where(feasible, sign * grid.deviations[mirror], np.inf).ravel()
            k_own, k_mirror = int(np.argmin(candidates)), int(np.argmin(mirrored))
            if candidates[k_own] <= mirrored[k_mirror]:
                start = grid.points(np.array([k_own]))[0]
            else:  # the extreme of the exit-side error, seen from the mirrored candidate
                start = grid.points(np.array([k_mirror]))[0]
                start[0] = -start[0]
            which.append(i)
            signs.append(sign)
            starts.append(start)
    which_arr, sign_arr = np.array(which), np.array(signs)
    one_hot = np.zeros((len(starts), 6))
    one_hot[np.arange(len(starts)), which_arr] = sign_arr
    steps = np.tile(_grid_steps(problem, _STENCIL_3D), (len(starts), 1))
    _, f = _pattern_search(_weighted_errors(problem, one_hot), np.array(starts), steps,
                           (0, 1, 2), problem.lower, problem.upper, _STENCIL_3D,
                           NORMALIZATION_TOLERANCE_MM)
    extreme = sign_arr * f
    minimum, maximum = np.empty(6), np.empty(6)
    for i, sign, value in zip(which_arr, sign_arr, extreme, strict=True):
        target = minimum if sign > 0 else maximum
        target[i] = target[_MIRROR_ROWS[i]] = value
    return Normalization(minimum, maximum)


def _switching_l0(problem: _Problem, s0: np.ndarray, d_c: np.ndarray,
                  a_n: np.ndarray) -> np.ndarray:
    """``l0`` putting the needle on the switching boundary ``l_g = l_ins``; NaN if none.

    ``l_g = l_ins`` fixes ``alpha_in + alpha_out = K``, and ``s0`` fixes ``sin(alpha_in) -
    sin(alpha_out) = 2 s0 sin(phi) / r``, so the sum-to-product identity gives
    ``(alpha_in - alpha_out) / 2 = asin(s0 sin(phi) / (r cos(K/2)))`` in closed form (unique:
    ``l_g`` grows with ``l0``). The target is ``l_g = l_ins + 1e-7 mm`` so that rounding never
    lands just outside.
    """
    tissue = problem.tissue
    phi = tissue.phi
    r = 0.5 * d_c
    half_sum = (0.5 * (tissue.tissue_angle - 2.0 * math.pi * a_n)
                + (problem.constraints.min_grasp_length + 1e-7) / r)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = s0 * math.sin(phi) / (r * np.cos(half_sum))
    half_diff = np.arcsin(np.clip(ratio, -1.0, 1.0))
    alpha_in, alpha_out = half_sum + half_diff, half_sum - half_diff
    valid = ((np.abs(ratio) <= 1.0) & (np.abs(half_sum) < _HALF_PI)
             & (np.abs(alpha_in) <= _HALF_PI) & (np.abs(alpha_out) <= _HALF_PI))
    l0 = (r * np.sin(alpha_in) + (0.5 * tissue.entry_exit_distance - s0) * math.sin(phi)) \
        / math.cos(phi)
    return np.where(valid, l0, np.nan)


def _along_switching_boundary(problem: _Problem, objective: Objective,
                              first: int) -> Objective:
    """``objective`` where the starts from ``first`` on search in sheared coordinates: their
    ``l0`` column is the height above the switching boundary ``l_g = l_ins``, so moves in
    ``s0`` and ``d_c`` follow that boundary."""

    def sheared(columns: tuple[np.ndarray, ...], rows: np.ndarray) -> np.ndarray:
        s0, height, d_c, a_n = columns
        k = int(np.searchsorted(rows, first))
        if k < len(rows):
            tail = slice(k, None)
            l0 = height.copy()
            l0[tail] += _switching_l0(problem, s0[tail], d_c[tail], a_n[tail])
            columns = (s0, l0, d_c, a_n)
        return objective(columns, rows)

    return sheared


def _refine(problem: _Problem, starts: np.ndarray, free: tuple[int, ...],
            half_width: int) -> tuple[np.ndarray, np.ndarray]:
    """Constrained refinement of every start to :data:`STEP_TOLERANCE_MM`; returns the
    refined rows and their costs.

    Two searches run from each start, in one batch, and the better result is kept: one in
    ``(s0, l0, d_c)`` and one in coordinates sheared along the switching boundary
    ``l_g = l_ins``, starting on it (a compass search in the plain coordinates stalls on that
    curved, oblique boundary, where the paper's optimum lies).
    """
    n = len(starts)
    steps = np.tile(_grid_steps(problem, half_width)[list(free)], (2 * n, 1))
    objective = _along_switching_boundary(problem, _weighted_errors(problem,
                                                                    problem.cost_scale()), n)
    on_boundary = starts.copy()
    on_boundary[:, 1] = 0.0
    x, f = _pattern_search(objective, np.concatenate([starts, on_boundary]), steps, free,
                           problem.lower, problem.upper, half_width)
    sheared = x[n:]
    sheared[:, 1] += _switching_l0(problem, sheared[:, 0], sheared[:, 2], sheared[:, 3])
    x = np.where((f[n:] < f[:n])[:, None], sheared, x[:n])
    return x, problem.cost(x)


@dataclass(frozen=True)
class _Candidate:
    needle: NeedleSpec
    x: np.ndarray  # (s0, l0, d_c, a_n)
    cost: float


def _continuous_needle(shape: float, diameter: float) -> NeedleSpec:
    fraction = _shape_label(shape)
    arc = math.pi * shape * diameter
    return NeedleSpec(name=f"continuous {fraction} circle, d_c = {diameter:.2f} mm",
                      manufacturer="(continuous optimum)", shape=shape, arc_length_mm=arc,
                      source="continuous optimisation")


def _shape_label(shape: float) -> str:
    return str(Fraction(shape).limit_denominator(64))


def _solve_continuous(problem: _Problem, grid: _Grid) -> list[_Candidate]:
    """Best candidate of each shape, best first."""
    starts, groups = _best_starts(grid, problem, _STARTS_PER_GROUP["continuous"])
    if starts.size == 0:
        return []
    x, f = _refine(problem, starts, (0, 1, 2), _STENCIL_3D)
    best: dict[int, _Candidate] = {}
    for row, group, cost in zip(x, groups, f, strict=True):
        if np.isfinite(cost) and (group not in best or cost < best[group].cost):
            best[group] = _Candidate(_continuous_needle(row[3], row[2]), row, float(cost))
    return sorted(best.values(), key=lambda c: c.cost)


def _solve_catalog(problem: _Problem, needles: tuple[NeedleSpec, ...]
                   ) -> tuple[list[_Candidate], _Grid]:
    """Best position of every needle, ranked by cost then catalogue order (infeasible needles
    left out). Needles of identical geometry (shape, arc length) are solved once."""
    geometries = sorted({(n.shape, n.arc_length_mm) for n in needles})
    key = {geometry: i for i, geometry in enumerate(geometries)}
    s0_axis, l0_axis = _half_axes(problem)
    shapes = np.array([g[0] for g in geometries])
    diameters = np.array([g[1] for g in geometries]) / (math.pi * shapes)
    grid = _Grid.build(problem, s0_axis[None, None, :], l0_axis[None, :, None],
                       diameters[:, None, None], shapes[:, None, None])
    starts, groups = _best_starts(grid, problem, _STARTS_PER_GROUP["catalog"])
    if starts.size == 0:
        return [], grid
    x, f = _refine(problem, starts, (0, 1), _STENCIL_2D)
    best: dict[int, tuple[np.ndarray, float]] = {}
    for row, group, cost in zip(x, groups, f, strict=True):
        if np.isfinite(cost) and (group not in best or cost < best[group][1]):
            best[group] = (row, float(cost))
    ranked = sorted(
        (best[key[(n.shape, n.arc_length_mm)]][1], index, n)
        for index, n in enumerate(needles) if key[(n.shape, n.arc_length_mm)] in best
    )
    return [_Candidate(n, best[key[(n.shape, n.arc_length_mm)]][0], cost)
            for cost, _, n in ranked], grid


def _parameters_at(problem: _Problem, x: np.ndarray
                   ) -> tuple[Evaluation, list[SutureParameters]]:
    """Model outputs and suture parameters of candidate rows ``x``, in one evaluation."""
    ev = problem.evaluate(x[:, 0], x[:, 1], x[:, 2], x[:, 3])
    columns = (ev.beta_in, np.abs(ev.entry_offset), ev.d_h, ev.s_n, ev.beta_out,
               np.abs(ev.exit_offset))
    return ev, [SutureParameters(*(float(c[k]) for c in columns)) for k in range(len(x))]


@lru_cache(maxsize=4)
def _continuous_grid(tissue: TissueGeometry, constraints: PlanningConstraints,
                     domain: SearchDomain) -> tuple[_Grid, Normalization | None, int]:
    """Coarse continuous grid and normalisation of one geometry (cached: weights and the
    catalogue do not enter). Returns them with the number of model evaluations spent."""
    problem = _Problem(tissue, SutureWeights(), constraints, domain)
    s0_axis, l0_axis = _half_axes(problem)
    shapes = np.array(domain.shapes)
    diameters = np.linspace(domain.diameter_min, domain.diameter_max, _GRID_DIAMETER)
    grid = _Grid.build(problem, s0_axis[None, None, None, :], l0_axis[None, None, :, None],
                       diameters[None, :, None, None], shapes[:, None, None, None])
    return grid, _normalization(problem, grid), problem.evaluations


def clear_cache() -> None:
    """Forget cached per-geometry normalisations (benchmarks use it to time cold plans)."""
    _continuous_grid.cache_clear()


def _coerce(value, kind, name):
    if value is None:
        return kind()
    if isinstance(value, kind):
        return value
    if isinstance(value, dict):
        try:
            return kind(**value)
        except TypeError as exc:
            raise InvalidInputError(name, f"unknown or missing field: {exc}") from None
    raise InvalidInputError(name, f"must be a {kind.__name__} or a dict, got "
                                  f"{type(value).__name__}")


def plan(
    tissue: TissueGeometry,
    weights: SutureWeights | dict | None = None,
    constraints: PlanningConstraints | dict | None = None,
    mode: str = "catalog",
    catalog: CatalogSource = None,
    needle_names: Iterable[str] | None = None,
    domain: SearchDomain | dict | None = None,
    robust: bool = False,
    min_success: float = 0.95,
    error_model: ErrorModel | None = None,
) -> PlanResult:
    """Plan the optimal needle and fixed-centre path for ``tissue``.

    ``mode="catalog"`` picks the best real needle of ``catalog`` (built-in by default, or a
    file path, or a list of :class:`NeedleSpec`/dicts), optionally restricted to
    ``needle_names``; ``mode="continuous"`` optimises shape and diameter over ``domain`` and
    names the nearest catalogue needles. Invalid input raises
    :class:`~suture_planner.core.errors.InvalidInputError`; an infeasible geometry does not.

    With an ``error_model`` the result carries its ``prediction`` (P(success), spread); with
    ``robust=True`` (default error model unless given) it is the plan of least expected cost
    with P(success) >= ``min_success``, or the most probable one (:mod:`.robust`).
    """
    if robust or error_model is not None:
        from suture_planner.core.robust import with_uncertainty

        nominal = plan(tissue, weights, constraints, mode, catalog, needle_names, domain)
        return with_uncertainty(nominal, error_model, bool(robust), min_success)
    started = time.perf_counter()
    if not isinstance(tissue, TissueGeometry):
        raise InvalidInputError("tissue", f"must be a TissueGeometry, got {type(tissue).__name__}")
    weights = _coerce(weights, SutureWeights, "weights")
    constraints = _coerce(constraints, PlanningConstraints, "constraints")
    domain = _coerce(domain, SearchDomain, "domain")
    if mode not in _MODES:
        raise InvalidInputError("mode", f"must be one of {_MODES}, got {mode!r}")
    needles = load_catalog(catalog)
    if needle_names is not None:
        needles = select_needles(needles, needle_names)

    problem = _Problem(tissue, weights, constraints, domain)
    hits = _continuous_grid.cache_info().hits
    continuous_grid, problem.normalization, evaluations = _continuous_grid(tissue, constraints,
                                                                           domain)
    if _continuous_grid.cache_info().hits == hits:  # computed now, not served from the cache
        problem.evaluations += evaluations

    if mode == "continuous":
        search_grid = continuous_grid
        ranked = _solve_continuous(problem, continuous_grid) if problem.normalization else []
    elif problem.normalization is None:
        search_grid, ranked = continuous_grid, []
    else:
        ranked, search_grid = _solve_catalog(problem, needles)

    eliminated = dict(search_grid.violations)
    ideal = SutureParameters.ideal(tissue)
    common = dict(tissue=tissue, weights=weights, constraints=constraints, mode=mode,
                  domain=domain, ideal=ideal, eliminated_by=eliminated,
                  normalization=problem.normalization)
    if not ranked:
        worst = sorted(eliminated, key=lambda n: -eliminated[n])[:3]
        reason = ("the continuous domain has no feasible candidate, so the cost cannot be "
                  "normalised" if problem.normalization is None else
                  "no candidate of the chosen needles satisfies every constraint")
        nan_params = SutureParameters(*([math.nan] * 6))
        stats = PlanStats(problem.evaluations, search_grid.feasible_count(),
                          search_grid.logical_size, time.perf_counter() - started)
        return PlanResult(
            needle=None, center_mm=np.full(2, math.nan), parameters=nan_params,
            entry_point_mm=np.full(2, math.nan), exit_point_mm=np.full(2, math.nan),
            grasp_length_mm=math.nan, cost=math.inf, feasible=False, active_constraints=(),
            alternatives=[], stats=stats,
            message=f"infeasible: {reason}; most eliminating constraints: "
                    + ", ".join(f"{n} ({eliminated[n]})" for n in worst),
            **common)

    best = ranked[0]
    ev, params = _parameters_at(problem, np.array([c.x for c in ranked]))
    margins = {name: float(m[0]) for name, m in ev.margins.items()}
    active = tuple(name for name in CONSTRAINT_NAMES if margins[name] < ACTIVE_TOLERANCE)
    entry, exit_ = entry_exit_points(tissue, float(ev.entry_offset[0]),
                                     float(ev.exit_offset[0]))
    alternatives = [Alternative(c.needle, c.cost, c.x[:2].copy(), p)
                    for c, p in zip(ranked[1:], params[1:], strict=True)]
    nearest = ()
    if mode == "continuous":
        nearest = nearest_needles(needles, best.needle.shape, best.needle.diameter_mm)
    stats = PlanStats(problem.evaluations, search_grid.feasible_count(),
                      search_grid.logical_size, time.perf_counter() - started)
    message = (f"{best.needle.name}: cost {best.cost:.4f}"
               + (f"; active constraints: {', '.join(active)}" if active else ""))
    return PlanResult(
        needle=best.needle, center_mm=best.x[:2].copy(), parameters=params[0],
        entry_point_mm=entry, exit_point_mm=exit_, grasp_length_mm=float(ev.grasp_length[0]),
        cost=best.cost, feasible=True, active_constraints=active, alternatives=alternatives,
        stats=stats, message=message, constraint_margins=margins, nearest_needles=nearest,
        **common)

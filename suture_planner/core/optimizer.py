"""Optimal needle and path: normalisation, search along exact lines, refinement, plan().

Search strategy (all numpy, no per-needle Python loops over candidates; docs/planner.md):

1. Lines of constant ``s0 >= 0`` (and ``d_c`` in continuous mode) are cut at the closed-form
   roots of every constraint margin (:mod:`suture_planner.core.boundaries`) into ``l0``
   segments that are feasible or infeasible as a whole. Because the tissue is symmetric, a
   candidate at ``-s0`` has the entry and exit errors swapped, so only ``s0 >= 0`` is cut
   and the mirrored costs come from swapped weights.
2. Normalisation: min/max of each |error| over the ends of each line's first two feasible
   segments and the errors' kinks of the continuous lines, refined across lines (a free
   search and one along the root each extreme lies on).
3. Starts: the best of points sampled on each line's first feasible segment (plain), and
   the cheapest of those segment ends and kinks (on a curve: an active constraint or an
   error's kink).
4. Refinement: a vectorised pattern search on a stencil of ``2 m_j + 1`` points along each
   free coordinate j. Infeasible stencil points cost +inf; a start on a curve searches with
   ``l0`` put on that curve, so it slides along whichever constraint is active. Along each
   coordinate the step shrinks by ``m_j`` when the best point is inside the stencil and
   doubles when it is on that coordinate's edge, until every step is below
   :data:`STEP_TOLERANCE_MM`; the widths ``m_j`` are chosen per search so that every
   coordinate gets there in the same number of shrinks, as few as the cost of a model call
   allows (:func:`_half_widths`). The stencils of all starts of one iteration are one call
   of the lean model kernel :func:`~suture_planner.core.model.deviations_and_feasibility`;
   reported results come from :func:`~suture_planner.core.model.evaluate`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from suture_planner.core.boundaries import (
    CONSTRAINT_ROOTS,
    MIRRORED_ROOT,
    ROOT_KINDS,
    LineSegments,
    RowRoots,
    all_roots,
    family_order,
    line_segments,
)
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
from suture_planner.core.needle_reports import NeedleReport, needle_reports

if TYPE_CHECKING:  # the uncertainty modules import this one
    from suture_planner.core.prediction import Prediction
    from suture_planner.core.robust import RobustOutcome

#: Refinement stops when every search step is below this (mm); positions are then known to
#: a few thousandths of a millimetre, well inside the 0.01 mm requirement.
STEP_TOLERANCE_MM = 1e-3
#: The normalisation extremes need less: a shift of the minima only offsets the cost, and the
#: maxima enter as scales, so their values to ~1e-4 relative are plenty.
NORMALIZATION_TOLERANCE_MM = 4e-3
#: A constraint is reported active when its margin at the optimum is below this (mm or rad).
ACTIVE_TOLERANCE = 1e-2

# Coarse grid resolution: points per axis (s0 over [0, l_io/2], l0, d_c).
_GRID_S0 = 9
_GRID_L0 = 33
_GRID_DIAMETER = 20
# Lines of constant s0 per catalogue needle, over [0, l_io/2] (continuous mode: _GRID_S0).
_LINES_S0 = 33
_CATALOG_LINE_STRIDE = (_LINES_S0 - 1) // (_GRID_S0 - 1)  # its lines on the coarse grid
# The first feasible segments of a line whose ends are root candidates (the curve starts and
# the normalisation), and of them those with points spread over them (fractions of each) for
# the plain starts: one is enough (docs/planner.md, fourth round).
_CANDIDATE_SEGMENTS = 2
_SAMPLED_SEGMENTS = 1
_SAMPLE_FRACTIONS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
# Curves (active constraints, errors' kinks) searched along, per needle or shape and side.
_CURVES_PER_GROUP = 3
# Distance (mm) by which points at a root are moved into the segment they belong to.
_NUDGE_MM = 1e-7
# What a pattern-search call costs on the reference machine (s): a fixed part (the loop and
# the model's array calls) and a part per stencil point, larger where l0 follows a root (the
# roots are solved at every point). The stencil widths minimise calls x cost (speed only:
# every search reaches its tolerance whatever the widths).
_CALL_COST_S = 180e-6
_POINT_COST_S = 25e-9
_FOLLOWING_POINT_COST_S = 60e-9
_MAX_SHRINKS = 12
_MAX_ITERATIONS = 60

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
    ``needle_reports`` (catalogue mode) has one verdict per catalogue needle, in catalogue
    order: usable or not, cost, rank, feasible ``l0`` interval, what rules it out.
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
    needle_reports: tuple[NeedleReport, ...] = ()
    #: Predicted spread and P(success) under an error model (``plan(error_model=...)`` or
    #: ``robust=True``; :mod:`suture_planner.core.prediction`); ``None`` otherwise.
    prediction: Prediction | None = None
    #: What the robust choice found (``plan(robust=True)``, :mod:`suture_planner.core.robust`).
    robust: RobustOutcome | None = None

    @property
    def ok(self) -> bool:
        """The project's result convention (docs/architecture.md): True when a plan exists."""
        return self.feasible

    @property
    def reason(self) -> str:
        """Why there is no plan ("" when there is one)."""
        return "" if self.feasible else self.message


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
        deviations, feasible = deviations_and_feasibility(self.tissue, self.constraints, s0,
                                                          l0, d_c, a_n)
        self.evaluations += feasible.size  # feasibility has the candidates' shape
        return deviations, feasible

    def cost_scale(self) -> np.ndarray:
        """``lambda_i / (max_i - min_i)``; a zero-width error range contributes 0."""
        norm = self.normalization
        span = norm.maximum - norm.minimum
        return np.divide(self.weights.as_array(), span, out=np.zeros(6), where=span > 0.0)

    def cost_from(self, deviations: Sequence[np.ndarray], feasible: np.ndarray,
                  weights: np.ndarray) -> np.ndarray:
        """Normalised cost of the six errors ``deviations`` (arrays that broadcast to
        ``feasible``'s shape, or one ``(6, ...)`` array); +inf where infeasible. A zero-width
        error range contributes 0."""
        norm = self.normalization
        span = norm.maximum - norm.minimum
        scale = np.divide(weights, span, out=np.zeros(6), where=span > 0.0)
        cost = np.full(np.shape(feasible), -float(scale @ norm.minimum))
        for i in np.flatnonzero(scale).tolist():
            cost += scale[i] * deviations[i]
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
    # Errors of one weight (entry and exit, with symmetric weights) are added before one
    # product; per-start weights keep a product each.
    terms: dict[float | int, list[int]] = {}
    for i in used.tolist():
        terms.setdefault(i if per_start else float(weights[i]), []).append(i)

    def objective(columns: tuple[np.ndarray, ...], rows: np.ndarray) -> np.ndarray:
        deviations, feasible = problem.terms(*columns)
        per_row = (-1,) + (1,) * (feasible.ndim - 1)
        total = np.zeros(feasible.shape)
        for key, indices in terms.items():
            factor = weights[rows, key].reshape(per_row) if per_start else key
            part = deviations[indices[0]]
            for i in indices[1:]:
                part = part + deviations[i]
            total += factor * part
        return np.where(feasible, total, np.inf)

    return objective


@lru_cache(maxsize=64)
def _stencil(half_widths: tuple[int, ...]) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """A stencil of ``2 m_j + 1`` points along each free coordinate j, as orthogonal axes:
    the offsets along each axis, each point's index on every axis (shape (k, points), C
    order) and, per axis, which points lie on that axis's edge (shape (k, points))."""
    axes = [np.arange(-m, m + 1, dtype=float) for m in half_widths]
    index = np.indices(tuple(a.size for a in axes)).reshape(len(axes), -1)
    edge = np.stack([np.abs(a[i]) == m for a, i, m in zip(axes, index, half_widths,
                                                          strict=True)])
    return axes, index, edge


def _half_widths(spans: np.ndarray, tolerance: float, starts: int,
                 following: bool) -> tuple[int, ...]:
    """Stencil half widths ``m_j`` (at least 2: with 1 every move is an edge move) for
    initial half spans ``spans``, one per free coordinate: for each number of shrinks n,
    the least ``m_j`` with ``spans_j / m_j**n <= tolerance`` (every coordinate reaches the
    tolerance after n shrinks); the n of least estimated cost (n calls of ``starts``
    stencils)."""
    point_cost = _FOLLOWING_POINT_COST_S if following else _POINT_COST_S
    ratios = np.maximum(np.asarray(spans, dtype=float) / tolerance, 1.0)
    shrinks = np.arange(1, _MAX_SHRINKS + 1)
    widths = np.maximum(np.ceil(ratios ** (1.0 / shrinks[:, None]) * (1.0 - 1e-12)), 2.0)
    cost = shrinks * (_CALL_COST_S + starts * np.prod(2.0 * widths + 1.0, axis=1) * point_cost)
    return tuple(int(m) for m in widths[np.argmin(cost)])


def _pattern_search(objective: Objective, x: np.ndarray, step: np.ndarray,
                    free: tuple[int, ...], lower: np.ndarray, upper: np.ndarray,
                    half_widths: tuple[int, ...],
                    tolerance: float = STEP_TOLERANCE_MM) -> tuple[np.ndarray, np.ndarray]:
    """Minimise ``objective`` from every start row of ``x`` (see module docstring).

    ``step`` holds one initial step per start and free coordinate. Each iteration evaluates
    the stencils of all unconverged starts in one call, each free coordinate passed as its
    own axis (shape (starts, 2 m_j + 1) along axis 1 + j), so whatever depends on some
    coordinates only is computed on those; a start's own value is the centre of its first
    stencil, and an infeasible start stays where it is. Returns the final (x, f).
    """
    x, f = x.copy(), np.zeros(len(x))
    if len(x) == 0:
        return x, f
    axes, index, on_edge = _stencil(tuple(half_widths))
    widths = np.array(half_widths, dtype=float)
    grid = tuple(a.size for a in axes)
    # The unconverged starts, compact: their rows in x, positions, steps and values.
    rows, here, steps, values = np.arange(len(x)), x.copy(), np.array(step, dtype=float), None
    fixed = None  # the columns of the coordinates that do not move, for these starts
    for _ in range(_MAX_ITERATIONS):
        count = rows.size
        if count == 0:
            break
        if fixed is None:
            fixed = [here[:, dim].reshape((count,) + (1,) * len(free)) for dim in range(4)]
            each = np.arange(count)
        columns = list(fixed)
        moves = []
        for j, dim in enumerate(free):
            move = here[:, dim, None] + steps[:, j, None] * axes[j]
            moves.append(np.minimum(np.maximum(move, lower[dim], out=move), upper[dim],
                                    out=move))
            columns[dim] = move.reshape((count,) + (1,) * j + (grid[j],)
                                        + (1,) * (len(free) - j - 1))
        fc = objective(tuple(columns), rows)
        if fc.shape[1:] != grid:  # a value that does not depend on every free coordinate
            fc = np.broadcast_to(fc, (count, *grid))
        fc = fc.reshape(count, -1)
        if values is None:  # the first stencils: their centres are the starts
            values = fc[:, fc.shape[1] // 2].copy()
            current = np.where(np.isfinite(values), values, -np.inf)
        else:
            current = values
        best = np.argmin(fc, axis=1)
        fbest = fc[each, best]
        better = fbest < current
        for j, dim in enumerate(free):
            here[:, dim] = np.where(better, moves[j][each, index[j, best]], here[:, dim])
        values = np.where(better, fbest, values)
        # Per coordinate: the best point inside the stencil along it, zoom in; on its edge,
        # go faster.
        steps /= np.where(better & on_edge[:, best], 0.5, widths[:, None]).T
        # Run until a stencil with every step below ``tolerance`` has been evaluated.
        going = ((steps * widths).max(axis=1) > tolerance) & np.isfinite(values)
        if not going.all():
            x[rows], f[rows] = here, values
            rows, here, steps, values = rows[going], here[going], steps[going], values[going]
            fixed = None
    x[rows], f[rows] = here, values
    return x, f


def _half_axes(problem: _Problem) -> tuple[np.ndarray, np.ndarray]:
    """Coarse s0 (>= 0 half) and l0 axes."""
    lo, hi = problem.lower, problem.upper
    return np.linspace(0.0, hi[0], _GRID_S0), np.linspace(lo[1], hi[1], _GRID_L0)


@dataclass(frozen=True)
class _GridCounts:
    """The coarse grid (every ``stride``-th ``s0`` line x a coarse ``l0`` axis, mirrors
    included), read off the exact segments of the lines: how many candidates each
    constraint eliminates, how many are feasible, and how many there are."""

    violations: dict[str, int]
    feasible: int
    size: int

    @classmethod
    def from_lines(cls, lines: _Lines, l0_axis: np.ndarray, stride: int) -> _GridCounts:
        seg = lines.segments
        start = seg.start[:, ..., ::stride]
        # Grid points l0_j = l0_axis[0] + j * spacing in segment k: first_k <= j < first_k+1.
        spacing = l0_axis[1] - l0_axis[0]
        # Counts in float32 (whole numbers, exact far beyond these sizes): one BLAS product.
        first = np.ceil((start - l0_axis[0]) / spacing - 1e-9).astype(np.float32)
        first[0] = 0.0
        last = np.concatenate([first[1:], np.full((1, *first.shape[1:]), len(l0_axis),
                                                  dtype=np.float32)])
        points = np.maximum(last - first, 0.0)  # grid points per segment
        off_axis = np.broadcast_to(lines.s0, lines.shape)[..., ::stride] > 0.0
        mirrored = points * off_axis  # points with a distinct mirror

        # Rows: every constraint's violations, then feasibility; columns: the grid points
        # of each segment, and of its mirror.
        rows = [seg.violated[name] for name in CONSTRAINT_NAMES] + [seg.feasible]
        flags = np.stack([row[..., ::stride] for row in rows]).reshape(len(rows), -1)
        weights = np.stack([points.reshape(-1), mirrored.reshape(-1)], axis=1)
        direct, mirror = (flags.astype(np.float32) @ weights).T
        violations = {name: int(direct[i] + mirror[CONSTRAINT_NAMES.index(
                          MIRRORED_CONSTRAINT[name])]) for i, name in enumerate(CONSTRAINT_NAMES)}
        feasible = int(direct[-1] + mirror[-1])
        size = int(points.sum() + mirrored.sum())
        return cls(violations, feasible, size)


@dataclass(frozen=True)
class _Starts:
    """Search starts: rows ``(s0, l0, d_c, a_n)``, the root each follows (``-1``: none), the
    group (needle geometry or shape), the initial steps of ``(s0, l0, d_c)`` and the height
    of ``l0`` above the root followed (``l0`` itself for none), known where the start was
    found, so the search need not solve the roots at the starts again."""

    x: np.ndarray
    kind: np.ndarray
    group: np.ndarray
    step: np.ndarray
    height: np.ndarray

    @staticmethod
    def join(parts: list[_Starts]) -> _Starts:
        return _Starts(*(np.concatenate([getattr(p, f) for p in parts])
                         for f in ("x", "kind", "group", "step", "height")))

    def plain(self) -> _Starts:
        """The same starts following no root (their ``l0`` searched as it is)."""
        return _Starts(self.x, np.full(len(self.x), -1), self.group, self.step,
                       self.x[:, 1].copy())

    def subset(self, rows: np.ndarray) -> _Starts:
        return _Starts(self.x[rows], self.kind[rows], self.group[rows], self.step[rows],
                       self.height[rows])


def _following_roots(problem: _Problem, objective: Objective, roots: RowRoots) -> Objective:
    """``objective`` in coordinates where each start's ``l0`` column is the height above the
    root it follows (a constraint boundary or an error's kink; ``roots``), so moves in
    ``s0`` and ``d_c`` slide along that curve; plain ``l0`` for a start following none.
    Centres outside the ``l0`` domain cost +inf."""
    low, high = problem.lower[1], problem.upper[1]

    def shifted(columns: tuple[np.ndarray, ...], rows: np.ndarray) -> np.ndarray:
        s0, height, d_c, a_n = columns
        l0 = height + roots(rows, s0, d_c)
        value = objective((s0, l0, d_c, a_n), rows)
        return np.where((l0 >= low) & (l0 <= high), value, np.inf)

    return shifted


def _search(problem: _Problem, objective: Objective, starts: _Starts, free: tuple[int, ...],
            tolerance: float = STEP_TOLERANCE_MM,
            positions: bool = True) -> tuple[np.ndarray | None, np.ndarray]:
    """Pattern search of ``objective`` from ``starts``, each following its root; returns
    the final rows in plain coordinates (``None`` unless ``positions``: only the values
    are wanted) and their objective values (in the starts' order).

    The starts are searched in :func:`~suture_planner.core.boundaries.family_order`, so
    each iteration solves each closed form of the roots once, on consecutive rows."""
    order = family_order(starts.kind)
    kind = starts.kind[order]

    def in_start_order(columns: tuple[np.ndarray, ...], rows: np.ndarray) -> np.ndarray:
        return objective(columns, order[rows])

    following = bool((kind >= 0).any())
    spans = starts.step[:, list(free)].max(axis=0, initial=0.0)
    half_widths = _half_widths(spans, tolerance, len(kind), following)
    x = starts.x[order]
    x[:, 1] = starts.height[order]
    lower, upper = problem.lower.copy(), problem.upper.copy()
    objective_searched = in_start_order  # plain starts only: l0 kept in its domain by bounds
    roots = RowRoots(problem.tissue, problem.constraints, kind, x[:, 3])
    if following:  # a height above a root may be negative
        span = upper[1] - lower[1]
        lower[1], upper[1] = -span, span
        objective_searched = _following_roots(problem, in_start_order, roots)
    x, f = _pattern_search(objective_searched, x,
                           starts.step[order][:, list(free)] / np.array(half_widths), free,
                           lower, upper, half_widths, tolerance)
    found_f = np.empty_like(f)
    found_f[order] = f
    if not positions:
        return None, found_f
    x[:, 1] += roots(np.arange(len(x)), x[:, 0, None], x[:, 2, None])[:, 0]
    found_x = np.empty_like(x)
    found_x[order] = x
    return found_x, found_f


@dataclass(frozen=True)
class _Points:
    """Points on lines: ``l0`` and root kind, shape ``(points, *lines)``, with the six
    errors (arrays that broadcast to that shape) and feasibility."""

    l0: np.ndarray
    kind: np.ndarray
    height: np.ndarray  # l0 above the root of ``kind`` the point lies on (l0 if none)
    deviations: tuple[np.ndarray, ...]
    feasible: np.ndarray


@dataclass(frozen=True)
class _Lines:
    """Lines ``(s0, d_c, a_n)`` (first axis: group) cut into exact ``l0`` segments."""

    s0: np.ndarray  # broadcastable to the line shape
    d_c: np.ndarray
    a_n: np.ndarray
    segments: LineSegments
    steps: np.ndarray  # spacing of (s0, l0, d_c) around starts on these lines: the search span
    _evaluated: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def build(cls, problem: _Problem, s0, d_c, a_n, s0_count: int,
              d_c_spacing: float) -> _Lines:
        segments = line_segments(problem.tissue, problem.constraints, s0, d_c, a_n)
        problem.evaluations += segments.start.size
        s0_spacing = problem.upper[0] / (s0_count - 1)
        steps = np.array([s0_spacing, s0_spacing, d_c_spacing])
        return cls(s0, d_c, a_n, segments, steps)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.segments.start.shape[1:]

    def of_groups(self, groups: np.ndarray) -> _Lines:
        """These lines for the groups ``groups`` only (indices along the first line axis)."""
        def picked(values: np.ndarray) -> np.ndarray:
            return values[groups] if np.shape(values)[0] > 1 else values

        return _Lines(picked(self.s0), picked(self.d_c), picked(self.a_n),
                      self.segments.of_groups(groups), self.steps)

    def usable_groups(self) -> np.ndarray:
        """Per group (first line axis): whether a segment of one of its lines is feasible."""
        return self.segments.feasible.any(axis=0).reshape(self.shape[0], -1).any(axis=1)

    def first_feasible(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The first :data:`_CANDIDATE_SEGMENTS` feasible segments of each line (infeasible
        ones after them where a line has fewer): their indices, starts and ends; computed
        once (the extreme candidates take all of them, the samples the first
        :data:`_SAMPLED_SEGMENTS`)."""
        if "first_feasible" not in self._evaluated:
            seg = self.segments
            count = len(seg.feasible)
            order = np.arange(count).reshape((-1,) + (1,) * (seg.feasible.ndim - 1))
            rank = np.where(seg.feasible, order, order + count)  # feasible first, in order
            picked = []
            for _ in range(_CANDIDATE_SEGMENTS):
                picked.append(np.argmin(rank, axis=0)[None])
                np.put_along_axis(rank, picked[-1], 2 * count, axis=0)
            pick = np.concatenate(picked)
            self._evaluated["first_feasible"] = (pick, *(np.take_along_axis(v, pick, axis=0)
                                                         for v in (seg.start, seg.end)))
        return self._evaluated["first_feasible"]

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Points spread over the first :data:`_SAMPLED_SEGMENTS` feasible segments of each
        line, ends nudged inside: ``l0``, shape ``(points, *lines)``, and which are usable."""
        pick, start, end = (v[:_SAMPLED_SEGMENTS] for v in self.first_feasible())
        usable = np.take_along_axis(self.segments.feasible, pick, axis=0)
        width = end - start
        nudge = np.minimum(_NUDGE_MM, 0.5 * width)
        frac = _SAMPLE_FRACTIONS.reshape((-1,) + (1,) * width.ndim)
        l0 = start + np.clip(frac * width, nudge, width - nudge)
        shape = (-1, *self.shape)
        return l0.reshape(shape), np.broadcast_to(usable, l0.shape).reshape(shape)

    def evaluated(self, problem: _Problem, which: str) -> _Points:
        """The ``"samples"`` or the ``"candidates"`` (:func:`_extreme_candidates`) of these
        lines with their errors and feasibility; computed once (they do not depend on the
        weights)."""
        if which not in self._evaluated:
            if which == "samples":
                l0, usable = self.samples()
                kind, height = np.full(l0.shape, -1), l0
            else:
                l0, kind, height = _extreme_candidates(problem, self)
                usable = True
            deviations, feasible = problem.terms(self.s0, l0, self.d_c, self.a_n)
            self._evaluated[which] = _Points(l0, kind, height, deviations, feasible & usable)
        return self._evaluated[which]

    def point_rows(self, l0: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Rows ``(s0, l0, d_c, a_n)`` of points at flat ``index`` into ``l0`` (points, *lines)."""
        at = np.unravel_index(index, l0.shape)
        return np.stack([np.broadcast_to(v, l0.shape)[at]
                         for v in (self.s0, l0, self.d_c, self.a_n)], axis=-1)


def _sides(problem: _Problem) -> list[tuple[float, np.ndarray]]:
    """``(sign of s0, weights)`` of the sides to search: the lines lie at ``s0 >= 0``, and
    their mirror at ``-s0`` costs the same with mirrored weights (only needed when the
    weights are not entry/exit symmetric)."""
    sides = [(1.0, problem.weights.as_array())]
    if problem.weights != problem.weights.mirrored():
        sides.append((-1.0, problem.weights.mirrored().as_array()))
    return sides


def _line_starts(problem: _Problem, lines: _Lines) -> _Starts:
    """The best sampled point of each group and side: a plain start (kind -1)."""
    points = lines.evaluated(problem, "samples")
    l0, deviations, feasible = points.l0, points.deviations, points.feasible
    groups = lines.shape[0]
    parts = []
    for sign, weights in _sides(problem):
        cost = np.moveaxis(problem.cost_from(deviations, feasible, weights), 1, 0)
        flat = cost.reshape(groups, -1)
        best = np.argmin(flat, axis=1)
        found = np.flatnonzero(np.isfinite(flat[np.arange(groups), best]))
        per_group = flat.shape[1] // l0.shape[0]
        point, rest = np.divmod(best[found], per_group)
        rows = lines.point_rows(l0, point * (groups * per_group) + found * per_group + rest)
        rows[:, 0] *= sign
        parts.append(_Starts(rows, np.full(len(found), -1), found,
                             np.tile(lines.steps, (len(found), 1)), rows[:, 1].copy()))
    return _Starts.join(parts)


def _curve_starts(problem: _Problem, lines: _Lines) -> _Starts:
    """Starts on the curves where a constraint is active or an error has a kink: for each
    group and side, the :data:`_CURVES_PER_GROUP` root kinds whose best point on the lines
    costs least (ends of feasible segments, kinks), each to be searched along its curve."""
    found = lines.evaluated(problem, "candidates")
    l0, kind, deviations, feasible = found.l0, found.kind, found.deviations, found.feasible
    points, groups = l0.shape[0], l0.shape[1]
    per_line = l0[0].size // groups
    columns = [np.broadcast_to(v, lines.shape).reshape(groups, per_line)
               for v in (lines.s0, lines.d_c, lines.a_n)]
    kind = np.moveaxis(kind.reshape(points, groups, per_line), 0, 1).reshape(groups, -1)
    l0_flat, height = (np.moveaxis(v.reshape(points, groups, per_line), 0, 1).reshape(groups, -1)
                       for v in (l0, found.height))
    parts = []
    for sign, weights in _sides(problem):
        cost = problem.cost_from(deviations, feasible, weights).reshape(points, groups, -1)
        cost = np.moveaxis(cost, 0, 1).reshape(groups, -1)  # group, point x line
        group, top, at = _cheapest_kinds(cost, kind)
        line = at % per_line
        rows = np.stack([sign * columns[0][group, line], l0_flat[group, at],
                         columns[1][group, line], columns[2][group, line]], axis=-1)
        parts.append(_Starts(rows, MIRRORED_ROOT[top] if sign < 0 else top, group,
                             np.tile(lines.steps, (len(top), 1)), height[group, at]))
    return _Starts.join(parts)


def _cheapest_kinds(cost: np.ndarray, kind: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row (group) of ``cost`` (groups, points): the :data:`_CURVES_PER_GROUP` kinds whose
    cheapest finite point costs least (ties: lowest point index), as (group, kind, point
    index) in group order, cheapest first; all groups in a few array calls."""
    groups, points = cost.shape
    kinds = len(ROOT_KINDS)
    row, point = np.nonzero(np.isfinite(cost))
    values = cost[row, point]
    key = row * kinds + kind[row, point]  # one key per (group, kind)
    least = np.full(groups * kinds, np.inf)
    np.minimum.at(least, key, values)
    at = np.full(groups * kinds, points)  # the lowest index of each key's cheapest point
    cheapest = values == least[key]
    np.minimum.at(at, key[cheapest], point[cheapest])
    found = np.flatnonzero(at < points)
    found = found[np.lexsort((at[found], least[found], found // kinds))]
    group = found // kinds
    keep = found[np.arange(found.size) - np.searchsorted(group, group) < _CURVES_PER_GROUP]
    return keep // kinds, keep % kinds, at[keep]


def _best_per_group(x: np.ndarray, f: np.ndarray, groups: np.ndarray
                    ) -> dict[int, tuple[np.ndarray, float]]:
    best: dict[int, tuple[np.ndarray, float]] = {}
    for row, group, cost in zip(x, groups, f, strict=True):
        if np.isfinite(cost) and (group not in best or cost < best[group][1]):
            best[int(group)] = (row, float(cost))
    return best


def _refine(problem: _Problem, lines: _Lines, free: tuple[int, ...]
            ) -> dict[int, tuple[np.ndarray, float]]:
    """The best row and cost per group of the lines, to :data:`STEP_TOLERANCE_MM`.

    Plain starts search every free coordinate; starts on a curve (an active constraint or
    an error's kink) search along it, with ``l0`` following the curve. Between them they
    cover an optimum inside the feasible set, on a boundary, in a kink's valley, and at a
    corner where curves meet (a corner is a kink of the cost along either curve).
    """
    objective = _weighted_errors(problem, problem.cost_scale())
    plain = _line_starts(problem, lines)
    curves = _curve_starts(problem, lines)
    x_plain, _ = _search(problem, objective, plain, free)
    x_curve, _ = _search(problem, objective, curves, tuple(d for d in free if d != 1))
    x = np.concatenate([x_plain, x_curve])
    return _best_per_group(x, problem.cost(x), np.concatenate([plain.group, curves.group]))


def _extreme_candidates(problem: _Problem, lines: _Lines
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each error can be extreme on the lines: the ends of their feasible segments
    (nudged inside) and the errors' kinks and stationary points; ``l0``, root kind and the
    height above that root, shape ``(points, *lines)``. Between these points every error is
    monotone or convex in ``l0``."""
    seg = lines.segments
    pick, start, end = lines.first_feasible()
    nudge = np.minimum(_NUDGE_MM, 0.5 * (end - start))
    first_kink = len(CONSTRAINT_ROOTS)
    kinks = all_roots(problem.tissue, problem.constraints, lines.s0, lines.d_c, lines.a_n,
                      first=first_kink)
    kinks[(kinks < problem.lower[1]) | (kinks > problem.upper[1])] = np.nan  # off the domain
    kink_kinds = np.broadcast_to(
        np.arange(first_kink, len(ROOT_KINDS)).reshape((-1,) + (1,) * (kinks.ndim - 1)),
        kinks.shape)
    low, high = start + nudge, end - nudge
    l0 = np.concatenate([low, high, kinks])
    kind = np.concatenate([np.take_along_axis(seg.low_root, pick, axis=0),
                           np.take_along_axis(seg.high_root, pick, axis=0), kink_kinds])
    height = np.concatenate([low - start, high - end, np.zeros_like(kinks)])
    return l0, kind, height


def _extreme_starts(problem: _Problem, lines: _Lines
                    ) -> tuple[_Starts, np.ndarray, np.ndarray]:
    """For each of beta, e, d_h, s_n and each of min and max: the extreme root candidate of
    the lines (entry side, or the exit side seen from the mirror), as a start following
    its root; with the signs (+1 min, -1 max) and the signed values there."""
    found = lines.evaluated(problem, "candidates")
    l0, kind, deviations, feasible = found.l0, found.kind, found.deviations, found.feasible
    which = np.repeat(np.arange(4), 2)  # beta, e, d_h, s_n, each as min then max
    signs = np.tile([1.0, -1.0], 4)
    # Least +Delta_i and least -Delta_i (where Delta_i is largest) over the feasible candidates.
    # The errors of the feasible candidates only (flat indices ``usable``); with none, the
    # first candidate stands for them at +-inf (nothing to refine).
    usable = np.flatnonzero(feasible)
    if usable.size:
        at = np.unravel_index(usable, feasible.shape)
        lowest = highest = np.stack([np.broadcast_to(d, feasible.shape)[at] for d in deviations])
    else:
        usable, lowest, highest = np.zeros(1, dtype=int), np.full((6, 1), np.inf), np.full(
            (6, 1), -np.inf)
    every_error = np.arange(6)
    least_at = np.stack([np.argmin(lowest, axis=1), np.argmax(highest, axis=1)])  # (sign, error)
    least = np.stack([lowest[every_error, least_at[0]], -highest[every_error, least_at[1]]])
    least_at = usable[least_at]
    side = (signs < 0).astype(int)  # 0: a minimum, 1: a maximum
    mirrored = _MIRROR_ROWS[which]
    use_mirror = least[side, mirrored] < least[side, which]
    chosen = np.where(use_mirror, mirrored, which)
    index, values = least_at[side, chosen], least[side, chosen]
    rows = lines.point_rows(l0, index)
    kinds = kind.reshape(-1)[index]
    rows[use_mirror, 0] *= -1.0
    kinds = np.where(use_mirror, MIRRORED_ROOT[kinds], kinds)
    count = len(rows)
    starts = _Starts(rows, kinds, np.arange(count), np.tile(lines.steps, (count, 1)),
                     found.height.reshape(-1)[index])
    return starts, signs, values


def _extremes(problem: _Problem, lines: _Lines, free: tuple[int, ...]
              ) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of the six errors over the feasible part of the lines, refined off the
    lines from the root each extreme lies on, twice: with every coordinate free (plain
    coordinates, so a step may leave the root for the interior or for another boundary),
    and along that root (its height kept), so an extreme on a ridge between two boundaries
    is followed too."""
    starts, signs, values = _extreme_starts(problem, lines)
    which = np.repeat(np.arange(4), 2)
    # Nothing beats a minimum of 0 or the largest |s0| of the domain: no search for those.
    bound = np.where(signs > 0, 0.0, np.where(which == 3, -problem.upper[0], -np.inf))
    todo = np.flatnonzero(values > bound)
    f = values.copy()
    if todo.size:
        picked = starts.subset(todo)
        one_hot = np.zeros((todo.size, 6))
        one_hot[np.arange(todo.size), which[todo]] = signs[todo]
        objective = _weighted_errors(problem, one_hot)
        _, free_found = _search(problem, objective, picked.plain(), free,
                                NORMALIZATION_TOLERANCE_MM, positions=False)
        # Along the root: l0 is not free, so the stencil spans the other coordinates only.
        along = tuple(d for d in free if d != 1)
        _, along_found = _search(problem, objective, picked, along,
                                 NORMALIZATION_TOLERANCE_MM, positions=False)
        f[todo] = np.fmin(free_found, along_found)
    minimum, maximum = np.empty(6), np.empty(6)
    for i, sign, value in zip(which, signs, signs * f, strict=True):
        target = minimum if sign > 0 else maximum
        target[i] = target[_MIRROR_ROWS[i]] = value
    return minimum, maximum


def _widened(norm: Normalization, minimum: np.ndarray, maximum: np.ndarray) -> Normalization:
    return Normalization(np.fmin(norm.minimum, minimum), np.fmax(norm.maximum, maximum))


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


def _solve_continuous(problem: _Problem, lines: _Lines) -> list[_Candidate]:
    """Best candidate of each shape, best first."""
    best = _refine(problem, lines, (0, 1, 2))
    found = [_Candidate(_continuous_needle(row[3], row[2]), row, cost)
             for row, cost in best.values()]
    return sorted(found, key=lambda c: c.cost)


@dataclass(frozen=True)
class _CatalogSearch:
    """Outcome of the catalogue search: needles ranked (usable only), the coarse grid (for
    the elimination counts) and one report per needle."""

    ranked: list[_Candidate]
    grid: _GridCounts
    reports: tuple[NeedleReport, ...]


def _catalog_lines(problem: _Problem, geometries: list[tuple[float, float]]) -> _Lines:
    """Lines along ``s0 >= 0`` for every needle geometry ``(shape, arc length)``."""
    shapes = np.array([g[0] for g in geometries])
    diameters = np.array([g[1] for g in geometries]) / (math.pi * shapes)
    s0_axis = np.linspace(0.0, problem.upper[0], _LINES_S0)
    return _Lines.build(problem, s0_axis[None, :], diameters[:, None], shapes[:, None],
                        _LINES_S0, 0.0)


def _outside_domain(problem: _Problem, lines: _Lines) -> np.ndarray:
    """Groups of ``lines`` whose needle lies outside the continuous domain."""
    d_c, a_n = lines.d_c[:, 0], lines.a_n[:, 0]
    domain = problem.domain
    inside = ((d_c >= domain.diameter_min) & (d_c <= domain.diameter_max)
              & np.isin(a_n, domain.shapes))
    return np.flatnonzero(~inside & lines.usable_groups())


def _widen_for_outsiders(problem: _Problem, lines: _Lines) -> None:
    """Extend the normalisation with the errors of usable needles outside the continuous
    domain (their range is not in it, and a cost below zero must not happen)."""
    outside = _outside_domain(problem, lines)
    if outside.size:
        problem.normalization = _widened(problem.normalization,
                                         *_extremes(problem, lines.of_groups(outside), (0, 1)))


def _solve_catalog(problem: _Problem, needles: tuple[NeedleSpec, ...]) -> _CatalogSearch:
    """Best position of every needle, ranked by cost then catalogue order, with a report per
    needle. Needles of identical geometry (shape, arc length) are solved once."""
    geometries = sorted({(n.shape, n.arc_length_mm) for n in needles})
    group_of = {n: geometries.index((n.shape, n.arc_length_mm)) for n in needles}
    lines = _catalog_lines(problem, geometries)
    _widen_for_outsiders(problem, lines)
    grid = _GridCounts.from_lines(lines, _half_axes(problem)[1], _CATALOG_LINE_STRIDE)
    # Only needles with a feasible segment are searched (the others have no start).
    usable = np.flatnonzero(lines.usable_groups())
    best = {} if usable.size == 0 else {
        int(usable[group]): found
        for group, found in _refine(problem, lines.of_groups(usable), (0, 1)).items()}
    ranked = sorted((best[group_of[n]][1], index, n) for index, n in enumerate(needles)
                    if group_of[n] in best)
    reports = needle_reports(needles, group_of, lines.segments, lines.s0[0],
                             {g: cost for g, (_, cost) in best.items()})
    return _CatalogSearch([_Candidate(n, best[group_of[n]][0], cost) for cost, _, n in ranked],
                          grid, reports)


def _parameters_at(problem: _Problem, x: np.ndarray
                   ) -> tuple[Evaluation, list[SutureParameters]]:
    """Model outputs and suture parameters of candidate rows ``x``, in one evaluation."""
    ev = problem.evaluate(x[:, 0], x[:, 1], x[:, 2], x[:, 3])
    columns = (ev.beta_in, np.abs(ev.entry_offset), ev.d_h, ev.s_n, ev.beta_out,
               np.abs(ev.exit_offset))
    return ev, [SutureParameters(*(float(c[k]) for c in columns)) for k in range(len(x))]


@dataclass(frozen=True)
class _ContinuousSetup:
    """What one geometry needs whatever the weights and catalogue: the coarse grid (for the
    elimination counts), the continuous lines, the normalisation (``None``: nothing is
    feasible) and the model evaluations spent."""

    grid: _GridCounts
    lines: _Lines
    normalization: Normalization | None
    evaluations: int


@lru_cache(maxsize=4)
def _continuous_setup(tissue: TissueGeometry, constraints: PlanningConstraints,
                      domain: SearchDomain) -> _ContinuousSetup:
    """Coarse grid, lines and normalisation of one geometry (cached per geometry)."""
    problem = _Problem(tissue, SutureWeights(), constraints, domain)
    s0_axis, l0_axis = _half_axes(problem)
    shapes = np.array(domain.shapes)
    diameters = np.linspace(domain.diameter_min, domain.diameter_max, _GRID_DIAMETER)
    lines = _Lines.build(problem, s0_axis[None, None, :], diameters[None, :, None],
                         shapes[:, None, None], _GRID_S0, diameters[1] - diameters[0])
    grid = _GridCounts.from_lines(lines, l0_axis, 1)
    norm = None
    if lines.segments.feasible.any():
        norm = Normalization(*_extremes(problem, lines, (0, 1, 2)))
    return _ContinuousSetup(grid, lines, norm, problem.evaluations)


def clear_cache() -> None:
    """Forget cached per-geometry normalisations (benchmarks use it to time cold plans)."""
    _continuous_setup.cache_clear()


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


@dataclass(frozen=True)
class _Request:
    """Validated inputs of :func:`plan`."""

    tissue: TissueGeometry
    weights: SutureWeights
    constraints: PlanningConstraints
    domain: SearchDomain
    mode: str
    needles: tuple[NeedleSpec, ...]


def _validated_request(tissue, weights, constraints, mode, catalog, needle_names,
                       domain) -> _Request:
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
    return _Request(tissue, weights, constraints, domain, mode, needles)


@dataclass(frozen=True)
class _Search:
    """What the search found: candidates ranked best first (empty: none feasible), the grid
    behind the elimination counts, and the per-needle reports (catalogue mode)."""

    ranked: list[_Candidate]
    grid: _GridCounts
    reports: tuple[NeedleReport, ...] = ()


def _run_search(problem: _Problem, request: _Request, setup: _ContinuousSetup) -> _Search:
    if problem.normalization is None:
        return _Search([], setup.grid)
    if request.mode == "continuous":
        return _Search(_solve_continuous(problem, setup.lines), setup.grid)
    found = _solve_catalog(problem, request.needles)
    return _Search(found.ranked, found.grid, found.reports)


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
    request = _validated_request(tissue, weights, constraints, mode, catalog, needle_names,
                                 domain)
    problem = _Problem(request.tissue, request.weights, request.constraints, request.domain)
    hits = _continuous_setup.cache_info().hits
    setup = _continuous_setup(request.tissue, request.constraints, request.domain)
    if _continuous_setup.cache_info().hits == hits:  # computed now, not served from the cache
        problem.evaluations += setup.evaluations
    problem.normalization = setup.normalization
    search = _run_search(problem, request, setup)
    if not search.ranked:
        return _infeasible_result(problem, request, search, started)
    return _feasible_result(problem, request, search, started)


def _common_fields(problem: _Problem, request: _Request, search: _Search) -> dict:
    return dict(tissue=request.tissue, weights=request.weights,
                constraints=request.constraints, mode=request.mode, domain=request.domain,
                ideal=SutureParameters.ideal(request.tissue),
                eliminated_by=dict(search.grid.violations),
                normalization=problem.normalization, needle_reports=search.reports)


def _stats(problem: _Problem, search: _Search, started: float) -> PlanStats:
    return PlanStats(problem.evaluations, search.grid.feasible, search.grid.size,
                     time.perf_counter() - started)


def _infeasible_result(problem: _Problem, request: _Request, search: _Search,
                       started: float) -> PlanResult:
    eliminated = search.grid.violations
    worst = sorted(eliminated, key=lambda n: -eliminated[n])[:3]
    reason = ("the continuous domain has no feasible candidate, so the cost cannot be "
              "normalised" if problem.normalization is None else
              "no candidate of the chosen needles satisfies every constraint")
    nowhere = np.full(2, math.nan)
    return PlanResult(
        needle=None, center_mm=nowhere, parameters=SutureParameters(*([math.nan] * 6)),
        entry_point_mm=nowhere.copy(), exit_point_mm=nowhere.copy(), grasp_length_mm=math.nan,
        cost=math.inf, feasible=False, active_constraints=(), alternatives=[],
        stats=_stats(problem, search, started),
        message=f"infeasible: {reason}; most eliminating constraints: "
                + ", ".join(f"{n} ({eliminated[n]})" for n in worst),
        **_common_fields(problem, request, search))


def _feasible_result(problem: _Problem, request: _Request, search: _Search,
                     started: float) -> PlanResult:
    ranked = search.ranked
    best = ranked[0]
    ev, params = _parameters_at(problem, np.array([c.x for c in ranked]))
    margins = {name: float(m[0]) for name, m in ev.margins.items()}
    active = tuple(name for name in CONSTRAINT_NAMES if margins[name] < ACTIVE_TOLERANCE)
    entry, exit_ = entry_exit_points(request.tissue, float(ev.entry_offset[0]),
                                     float(ev.exit_offset[0]))
    alternatives = [Alternative(c.needle, c.cost, c.x[:2].copy(), p)
                    for c, p in zip(ranked[1:], params[1:], strict=True)]
    nearest = ()
    if request.mode == "continuous":
        nearest = nearest_needles(request.needles, best.needle.shape, best.needle.diameter_mm)
    message = (f"{best.needle.name}: cost {best.cost:.4f}"
               + (f"; active constraints: {', '.join(active)}" if active else ""))
    return PlanResult(
        needle=best.needle, center_mm=best.x[:2].copy(), parameters=params[0],
        entry_point_mm=entry, exit_point_mm=exit_, grasp_length_mm=float(ev.grasp_length[0]),
        cost=best.cost, feasible=True, active_constraints=active, alternatives=alternatives,
        stats=_stats(problem, search, started), message=message, constraint_margins=margins,
        nearest_needles=nearest, **_common_fields(problem, request, search))

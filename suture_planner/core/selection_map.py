"""Needle selection map: which catalogue needle the planner picks over a sweep of wounds.

The sweep runs the planner's model kernel
(:func:`~suture_planner.core.model.deviations_and_feasibility`, given arrays of tissues; the
depth target is the default ``l_io / 2``) and its rules for every geometry at once:

* the cost of a candidate is ``sum_i lambda_i (Delta_i - min_i) / (max_i - min_i)``, with the
  min and max of each error over the feasible *continuous* domain of that geometry; a geometry
  without a feasible continuous candidate has no cost, so no needle (as in ``plan()``);
* each needle takes its best feasible position; needles of one geometry are solved once;
  the winner has the lowest cost, ties going to the earlier catalogue row.

The search is a coarse grid and a compass search per needle (and per normalisation extreme),
as in the planner but with fewer points and plainer steps, so close races may go the other
way: those cells (and cells without a needle next to one with) are handed to ``plan()``
itself. docs/catalog.md gives the measured agreement with ``plan()``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from suture_planner.core.catalog import CatalogSource, NeedleSpec, load_catalog
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    PlanningConstraints,
    SearchDomain,
    SutureWeights,
    TissueGeometry,
    deviations_and_feasibility,
)
from suture_planner.core.optimizer import plan

#: Map cells with no winner: no needle fits, or the cost is undefined (no feasible
#: continuous candidate), or the geometry is invalid (wound at least as wide as l_io).
NO_NEEDLE, NO_COST, INVALID = -1, -2, -3

_MIRROR = np.array([4, 5, 2, 3, 0, 1])  # error index of the mirrored candidate (s0 -> -s0)
_GRID = {"s0": 7, "l0": 25, "diameter": 12, "needle_l0": 33}  # coarse points per axis
#: Two needles whose costs differ by less than this fraction are a close race, settled by
#: ``plan()`` itself (the sweep's coarser search could order them the other way).
CLOSE_RACE = 0.01
_COMPASS_ITERATIONS = 40
_STEP_TOLERANCE_MM = 1e-3  # needle positions, as in the planner
_NORMALIZATION_TOLERANCE_MM = 2e-2  # the extremes only scale the cost (as in the planner)


@dataclass(frozen=True, eq=False)
class _Tissues:
    """Tissues of a sweep as arrays (one value per geometry, shaped to broadcast); it reuses
    :class:`TissueGeometry`'s derived geometry, so the model reads it like one tissue. It
    hashes by identity (the model caches constants per tissue)."""

    tissue_angle: np.ndarray
    entry_exit_distance: np.ndarray
    wound_width: np.ndarray
    desired_depth: None = None

    phi = TissueGeometry.phi
    surface_length = TissueGeometry.surface_length
    edge_height = TissueGeometry.edge_height
    depth_target = TissueGeometry.depth_target

    def take(self, index: np.ndarray, ndim: int) -> _Tissues:
        """The tissues at ``index``, shaped ``(len(index), 1, ...)`` with ``ndim`` axes."""
        shape = (len(index),) + (1,) * (ndim - 1)
        return _Tissues(*(np.asarray(v)[index].reshape(shape) for v in
                          (self.tissue_angle, self.entry_exit_distance, self.wound_width)))


@dataclass(frozen=True)
class SelectionMap:
    """Winning needle per geometry of a sweep; arrays are ``(widths, angles, distances)``.

    ``winner`` holds the catalogue row index of the chosen needle, or :data:`NO_NEEDLE`,
    :data:`NO_COST`, :data:`INVALID`; ``costs`` holds every row's best cost (+inf: infeasible,
    NaN: no cost), with a last axis over ``needles``.
    """

    tissue_angles: np.ndarray  # rad
    entry_exit_distances: np.ndarray  # mm
    wound_widths: np.ndarray  # mm
    needles: tuple[NeedleSpec, ...]
    winner: np.ndarray
    costs: np.ndarray
    settled_by_planner: np.ndarray  # cells answered by plan() itself (close races, edges)
    weights: SutureWeights
    constraints: PlanningConstraints
    elapsed_s: float

    def winner_at(self, width: int, angle: int, distance: int) -> NeedleSpec | None:
        """The needle chosen at one cell, or None."""
        index = int(self.winner[width, angle, distance])
        return self.needles[index] if index >= 0 else None


def _compass(objective, x: np.ndarray, step: np.ndarray, lower: np.ndarray,
             upper: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Minimise ``objective(rows, trial)`` from every row of ``x`` (P, k) at once: try
    ``+-step`` along each axis and diagonal, move to the best improvement, else halve the
    step, until every step is below ``tolerance``. Bounds are (P, k). Returns (x, f)."""
    k = x.shape[1]
    offsets = np.stack(np.meshgrid(*([np.array([-1.0, 0.0, 1.0])] * k), indexing="ij"), -1)
    offsets = offsets.reshape(-1, k)
    offsets = offsets[np.any(offsets != 0.0, axis=1)]
    x, step = x.copy(), step.copy()
    rows = np.arange(len(x))
    f = objective(rows, x[:, None, :])[:, 0]
    for _ in range(_COMPASS_ITERATIONS):
        active = rows[np.isfinite(f) & (step.max(axis=1) > tolerance)]
        if active.size == 0:
            break
        trial = x[active, None, :] + step[active, None, :] * offsets[None]
        trial = np.clip(trial, lower[active, None, :], upper[active, None, :])
        values = objective(active, trial)
        best = np.argmin(values, axis=1)
        fbest = values[np.arange(active.size), best]
        better = fbest < f[active]
        moved = active[better]
        x[moved] = trial[better, best[better]]
        f[moved] = fbest[better]
        step[active[~better]] *= 0.5
    return x, f


def _model_terms(tissues: _Tissues, constraints: PlanningConstraints, s0, l0, d_c, a_n):
    """Errors ``(6, *shape)`` and feasibility from the planner's model (its lean kernel)."""
    deviations, feasible = deviations_and_feasibility(tissues, constraints, s0, l0, d_c, a_n)
    return np.stack(np.broadcast_arrays(*deviations, feasible)[:6]), feasible


def _feasible_points(tissues: _Tissues, constraints: PlanningConstraints, s0, l0, d_c, a_n
                     ) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Grid indices of the feasible points of a grid (first axis: the tissue) and the six
    errors there, ``(6, points)``; only the feasible points are gathered."""
    deviations, feasible = deviations_and_feasibility(tissues, constraints, s0, l0, d_c, a_n)
    index = np.nonzero(feasible)
    values = np.stack([np.broadcast_to(dev, feasible.shape)[index] for dev in deviations])
    return index, values


def _first_per_group(groups: np.ndarray, key: np.ndarray, count: int) -> np.ndarray:
    """Position in ``key`` of the lowest key of each of ``count`` groups, -1 for a group
    without points. ``groups`` must be ascending (as ``np.nonzero`` gives them)."""
    first = np.full(count, -1)
    if key.size == 0:
        return first
    bounds = np.flatnonzero(np.r_[True, groups[1:] != groups[:-1]])
    lowest = np.minimum.reduceat(key, bounds)
    hits = np.flatnonzero(key == np.repeat(lowest, np.diff(np.r_[bounds, key.size])))
    hit_groups = groups[hits]
    leading = np.r_[True, hit_groups[1:] != hit_groups[:-1]]
    first[hit_groups[leading]] = hits[leading]
    return first


def _extreme_starts(tissues: _Tissues, constraints: PlanningConstraints,
                    domain: SearchDomain) -> tuple[np.ndarray, np.ndarray]:
    """Grid points ``(s0, l0, d_c, a_n)`` of the min and max of each error over the feasible
    continuous grid, ``(8, G, 4)`` (rows: min, max of beta, e, d_h, s_n); and which
    geometries have a feasible point. The grid covers s0 >= 0; a mirrored error's extreme
    is taken at -s0."""
    half = 0.5 * tissues.entry_exit_distance  # (G, 1, 1, 1, 1)
    s0_axis = np.linspace(0.0, 1.0, _GRID["s0"])
    l0_axis = np.linspace(-1.0, 2.0, _GRID["l0"])
    d_axis = np.linspace(domain.diameter_min, domain.diameter_max, _GRID["diameter"])
    a_axis = np.array(domain.shapes)
    (g, a, d, li, k), values = _feasible_points(
        tissues, constraints, half * s0_axis, 2.0 * half * l0_axis[:, None],
        d_axis[:, None, None], a_axis[:, None, None, None])
    count = len(np.asarray(half).reshape(-1))
    scale = np.asarray(half).reshape(-1)[g]
    starts = np.zeros((8, count, 4))
    for i in range(4):
        for j, sign in enumerate((1.0, -1.0)):  # min, then max
            own, mirrored = sign * values[i], sign * values[_MIRROR[i]]
            use_mirror = mirrored < own
            best = _first_per_group(g, np.minimum(own, mirrored), count)
            found = best >= 0
            p = best[found]
            s0 = np.where(use_mirror[p], -1.0, 1.0) * scale[p] * s0_axis[k[p]]
            starts[2 * i + j, found] = np.stack([s0, 2.0 * scale[p] * l0_axis[li[p]],
                                                 d_axis[d[p]], a_axis[a[p]]], -1)
    any_feasible = np.zeros(count, dtype=bool)
    any_feasible[g] = True
    return starts, any_feasible


def _normalization(tissues: _Tissues, constraints: PlanningConstraints,
                   domain: SearchDomain) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of each error over the feasible continuous domain, ``(G, 6)`` each (NaN
    where no candidate is feasible): grid, then a compass search from each extreme."""
    grid_starts, any_feasible = _extreme_starts(tissues.take(_all(tissues), 5), constraints,
                                                domain)
    count = len(any_feasible)
    x = grid_starts.reshape(-1, 4)
    quantity = np.repeat(np.arange(4), 2 * count)
    sign = np.tile(np.repeat([1.0, -1.0], count), 4)
    owner = np.tile(np.arange(count), 8)
    l_io = tissues.entry_exit_distance[owner]
    lower = np.stack([-0.5 * l_io, -l_io, np.full_like(l_io, domain.diameter_min)], -1)
    upper = np.stack([0.5 * l_io, 2.0 * l_io, np.full_like(l_io, domain.diameter_max)], -1)
    cells = np.stack([0.5 * l_io / (_GRID["s0"] - 1), 3.0 * l_io / (_GRID["l0"] - 1),
                      np.full_like(l_io, (domain.diameter_max - domain.diameter_min)
                                   / (_GRID["diameter"] - 1))], -1)

    def objective(rows: np.ndarray, trial: np.ndarray) -> np.ndarray:
        dev, ok = _model_terms(tissues.take(owner[rows], 2), constraints, trial[..., 0],
                               trial[..., 1], trial[..., 2], x[rows, 3][:, None])
        value = np.take_along_axis(dev, quantity[rows][None, :, None], axis=0)[0]
        return np.where(ok, sign[rows][:, None] * value, np.inf)

    f = np.full(len(x), np.inf)
    searched = np.flatnonzero(any_feasible[owner])  # the others have no start point
    _, f[searched] = _compass(lambda rows, trial: objective(searched[rows], trial),
                              x[searched, :3], cells[searched], lower[searched],
                              upper[searched], _NORMALIZATION_TOLERANCE_MM)
    extreme = (sign * f).reshape(4, 2, count)
    minimum, maximum = np.full((count, 6), np.nan), np.full((count, 6), np.nan)
    for i in range(4):
        minimum[:, i] = minimum[:, _MIRROR[i]] = extreme[i, 0]
        maximum[:, i] = maximum[:, _MIRROR[i]] = extreme[i, 1]
    minimum[~any_feasible] = maximum[~any_feasible] = np.nan
    return minimum, maximum


def _all(tissues: _Tissues) -> np.ndarray:
    """Indices of every tissue of a flat sweep."""
    return np.arange(len(tissues.tissue_angle))


def _cost_scale(weights: SutureWeights, span: np.ndarray) -> np.ndarray:
    """``lambda_i / (max_i - min_i)`` per geometry; a zero-width range contributes 0."""
    return np.divide(weights.as_array(), span, out=np.zeros_like(span), where=span > 0.0)


def _needle_starts(tissues: _Tissues, constraints: PlanningConstraints, weights: SutureWeights,
                   minimum: np.ndarray, span: np.ndarray, geometries: np.ndarray):
    """The two best coarse (s0, l0) points of each needle geometry in every tissue: rows
    (s0, l0) with their tissue and needle index. Mirrored starts (-s0) come from the
    mirrored weights, as in the planner, unless the weights are symmetric."""
    sides = [(1.0, _cost_scale(weights, span))]
    if weights != weights.mirrored():
        sides.append((-1.0, _cost_scale(weights.mirrored(), span)))
    half = 0.5 * tissues.entry_exit_distance  # (G, 1, 1, 1)
    s0_axis = np.linspace(0.0, 1.0, _GRID["s0"])
    l0_axis = np.linspace(-1.0, 2.0, _GRID["needle_l0"])
    (g, j, li, k), values = _feasible_points(
        tissues, constraints, half * s0_axis, 2.0 * half * l0_axis[:, None],
        geometries[:, 1, None, None], geometries[:, 0, None, None])
    scale_g = np.asarray(half).reshape(-1)[g]
    groups = g * len(geometries) + j
    count = len(minimum) * len(geometries)
    starts = []
    for sign, side_scale in sides:
        cost = np.einsum("pi,ip->p", side_scale[g], values - minimum[g].T)
        taken = np.zeros(cost.size, dtype=bool)
        for _ in range(2):  # the best point, then the next best
            best = _first_per_group(groups, np.where(taken, np.inf, cost), count)
            p = best[best >= 0]
            p = p[~taken[p]]
            taken[p] = True
            starts.append((np.stack([sign * scale_g[p] * s0_axis[k[p]],
                                     2.0 * scale_g[p] * l0_axis[li[p]]], -1), g[p], j[p]))
    return tuple(np.concatenate(part) for part in zip(*starts, strict=True))


#: Heights (mm) above the grasp-switching boundary probed at s0 = 0: a needle that only just
#: fits may be feasible in an l0 band narrower than the coarse grid's step there.
_BOUNDARY_HEIGHTS_MM = np.array([1e-6, 0.01, 0.03, 0.1, 0.3, 1.0])


def _boundary_starts(tissues: _Tissues, constraints: PlanningConstraints,
                     minimum: np.ndarray, scale: np.ndarray, geometries: np.ndarray):
    """The best feasible point just above the grasp-switching boundary ``l_g = l_ins`` at
    ``s0 = 0`` of each needle geometry in every tissue (closed form: at s0 = 0 both crossing
    angles equal ``alpha = (gamma - arc) / 2 + l_ins / r``); rows (s0, l0), tissue, needle."""
    flat = [np.asarray(v).reshape(-1, 1, 1) for v in
            (tissues.tissue_angle, tissues.entry_exit_distance)]
    gamma, l_io = flat
    phi = 0.5 * (math.pi - gamma)
    r = 0.5 * geometries[:, 1, None]
    alpha = 0.5 * (gamma - 2.0 * math.pi * geometries[:, 0, None]) \
        + constraints.min_grasp_length / r
    with np.errstate(invalid="ignore"):
        l0 = (r * np.sin(alpha) + 0.5 * l_io * np.sin(phi)) / np.cos(phi) \
            + _BOUNDARY_HEIGHTS_MM
    l0 = np.where(np.abs(alpha) < 0.5 * math.pi, l0, np.nan)
    deviations, feasible = _model_terms(tissues.take(_all(tissues), 3), constraints,
                                        np.zeros(1), l0, geometries[:, 1, None],
                                        geometries[:, 0, None])
    shifted = deviations - minimum.T.reshape(6, -1, 1, 1)
    cost = np.where(feasible, np.einsum("gi,igjk->gjk", scale, shifted), np.inf)
    best = np.argmin(cost, axis=2)
    g, j = np.nonzero(np.isfinite(np.take_along_axis(cost, best[..., None], axis=2)[..., 0]))
    x = np.stack([np.zeros(g.size), l0[g, j, best[g, j]]], -1)
    return x, g, j


def _needle_costs(tissues: _Tissues, constraints: PlanningConstraints, weights: SutureWeights,
                  minimum: np.ndarray, maximum: np.ndarray,
                  geometries: np.ndarray) -> np.ndarray:
    """Best cost of each needle geometry ``(shape, diameter)`` in every tissue, ``(G, N)``
    (+inf: infeasible): coarse (s0, l0) grid, then a compass search from its best points."""
    scale = _cost_scale(weights, maximum - minimum)
    starts = (_needle_starts(tissues.take(_all(tissues), 4), constraints, weights, minimum,
                             maximum - minimum, geometries),
              _boundary_starts(tissues, constraints, minimum, scale, geometries))
    x, owner, needle = (np.concatenate(part) for part in zip(*starts, strict=True))
    best = np.full((len(minimum), len(geometries)), np.inf)
    if len(x) == 0:
        return best
    l_io = tissues.entry_exit_distance[owner]
    lower, upper = np.stack([-0.5 * l_io, -l_io], -1), np.stack([0.5 * l_io, 2.0 * l_io], -1)
    cells = np.stack([0.5 * l_io / (_GRID["s0"] - 1), 3.0 * l_io / (_GRID["needle_l0"] - 1)],
                     -1)

    def objective(rows: np.ndarray, trial: np.ndarray) -> np.ndarray:
        g = owner[rows]
        a_n, d_c = (geometries[needle[rows], k][:, None] for k in (0, 1))
        dev, ok = _model_terms(tissues.take(g, 2), constraints, trial[..., 0], trial[..., 1],
                               d_c, a_n)
        cost = np.einsum("ri,irk->rk", scale[g], dev - minimum[g].T[:, :, None])
        return np.where(ok, cost, np.inf)

    _, f = _compass(objective, x, cells, lower, upper, _STEP_TOLERANCE_MM)
    np.minimum.at(best, (owner, needle), f)
    return best


def _chunk_costs(tissues: _Tissues, constraints: PlanningConstraints, weights: SutureWeights,
                 domain: SearchDomain, geometries: np.ndarray) -> np.ndarray:
    """Best cost per needle geometry for a chunk of valid tissues (1-D arrays), ``(G, N)``;
    NaN rows where the cost is undefined."""
    minimum, maximum = _normalization(tissues, constraints, domain)
    costs = _needle_costs(tissues, constraints, weights, np.nan_to_num(minimum),
                          np.nan_to_num(maximum), geometries)
    costs[np.isnan(minimum).any(axis=1)] = np.nan
    return costs


def _sweep_costs(w: np.ndarray, a: np.ndarray, d: np.ndarray, valid: np.ndarray,
                 weights: SutureWeights, constraints: PlanningConstraints,
                 domain: SearchDomain, geometries: np.ndarray, chunk_size: int) -> np.ndarray:
    """Best cost of every needle geometry in every cell, ``(*cells, N)`` (NaN: no cost)."""
    costs = np.full((*w.shape, len(geometries)), np.nan)
    index = np.flatnonzero(valid)
    for part in np.array_split(index, max(1, math.ceil(index.size / chunk_size))):
        if part.size:
            chunk = _Tissues(a.flat[part], d.flat[part], w.flat[part])
            costs.reshape(-1, len(geometries))[part] = _chunk_costs(
                chunk, constraints, weights, domain, geometries)
    return costs


def _winners(row_costs: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Lowest-cost row per cell (ties: the first row), or a no-winner code."""
    finite = np.where(np.isnan(row_costs), np.inf, row_costs)
    winner = np.where(np.isfinite(finite).any(axis=-1), np.argmin(finite, axis=-1), NO_NEEDLE)
    winner = np.where(np.isnan(row_costs).all(axis=-1), NO_COST, winner)
    return np.where(valid, winner, INVALID)


def _close_races(costs: np.ndarray, winner: np.ndarray) -> np.ndarray:
    """Cells whose two best needle geometries are within :data:`CLOSE_RACE` of each other,
    and cells without a feasible needle next to one with (a thin feasible band there may
    escape the sweep's coarser search)."""
    ranked = np.sort(np.where(np.isnan(costs), np.inf, costs), axis=-1)
    best = ranked[..., 0]
    second = ranked[..., 1] if costs.shape[-1] > 1 else np.full_like(best, np.inf)
    with np.errstate(invalid="ignore"):
        close = second - best <= CLOSE_RACE * np.maximum(np.abs(best), 0.1)
    has_needle = np.pad(winner >= 0, ((0, 0), (1, 1), (1, 1)))
    next_to_needle = (has_needle[:, :-2, 1:-1] | has_needle[:, 2:, 1:-1]
                      | has_needle[:, 1:-1, :-2] | has_needle[:, 1:-1, 2:])
    return close | ((winner == NO_NEEDLE) & next_to_needle)


def _settle_with_planner(cells: np.ndarray, w, a, d, needles, weights, constraints, domain,
                         winner: np.ndarray, row_costs: np.ndarray) -> np.ndarray:
    """Replace the sweep's answer at ``cells`` (flat indices) by ``plan()``'s, in place;
    except where ``plan()`` finds no needle and the sweep found one (a feasible point of the
    model that the planner's grid stepped over). Returns the cells kept."""
    rows = {needle: i for i, needle in enumerate(needles)}
    flat_costs = row_costs.reshape(-1, len(needles))
    kept = []
    for cell in cells:
        result = plan(TissueGeometry(float(a.flat[cell]), float(d.flat[cell]),
                                     float(w.flat[cell])), weights=weights,
                      constraints=constraints, catalog=needles, domain=domain)
        if not result.feasible and result.normalization is not None and winner.flat[cell] >= 0:
            kept.append(cell)
            continue
        flat_costs[cell] = np.nan if result.normalization is None else np.inf
        if result.feasible:
            flat_costs[cell, rows[result.needle]] = result.cost
            for alternative in result.alternatives:
                flat_costs[cell, rows[alternative.needle]] = alternative.cost
            winner.flat[cell] = rows[result.needle]
        else:
            winner.flat[cell] = NO_COST if result.normalization is None else NO_NEEDLE
    return np.array(kept, dtype=int)


def _checked_axes(tissue_angles, entry_exit_distances, wound_widths):
    """The three sweep axes as float arrays; raises InvalidInputError naming a bad one."""
    axes = tuple(np.asarray(v, dtype=float).reshape(-1) for v in
                 (tissue_angles, entry_exit_distances, wound_widths))
    for name, values in zip(("tissue_angles", "entry_exit_distances", "wound_widths"), axes,
                            strict=True):
        if values.size == 0 or not np.all(np.isfinite(values)) or np.any(values <= 0.0):
            raise InvalidInputError(name, "must be a non-empty list of finite values > 0")
    if np.any(axes[0] > math.pi):
        raise InvalidInputError("tissue_angles", "must lie in (0, pi] rad")
    return axes


def selection_map(tissue_angles: Sequence[float], entry_exit_distances: Sequence[float],
                  wound_widths: Sequence[float] = (5.5,), catalog: CatalogSource = None,
                  weights: SutureWeights | None = None,
                  constraints: PlanningConstraints | None = None,
                  domain: SearchDomain | None = None, settle_close_races: bool = True,
                  chunk_size: int = 32) -> SelectionMap:
    """The winning needle of ``catalog`` (built-in by default) for every combination of
    tissue angle (rad), entry-exit distance and wound width (mm); default weights, limits
    and continuous domain as in ``plan()``. With ``settle_close_races``, the cells of close
    races and region edges are planned by ``plan()`` itself."""
    started = time.perf_counter()
    weights, constraints = weights or SutureWeights(), constraints or PlanningConstraints()
    domain = domain or SearchDomain()
    angles, distances, widths = _checked_axes(tissue_angles, entry_exit_distances,
                                              wound_widths)
    needles = load_catalog(catalog)
    unique = sorted({n.geometry for n in needles})
    row_geometry = np.array([unique.index(n.geometry) for n in needles])
    geometries = np.array([(a, length / (math.pi * a)) for a, length in unique])
    w, a, d = np.meshgrid(widths, angles, distances, indexing="ij")
    valid = w < d
    costs = _sweep_costs(w, a, d, valid, weights, constraints, domain, geometries, chunk_size)
    row_costs = costs[..., row_geometry]
    winner = _winners(row_costs, valid)
    settled = np.zeros(winner.shape, dtype=bool)
    if settle_close_races:
        settled = _close_races(costs, winner)
        kept = _settle_with_planner(np.flatnonzero(settled), w, a, d, needles, weights,
                                    constraints, domain, winner, row_costs)
        settled.flat[kept] = False
    return SelectionMap(angles, distances, widths, needles, winner, row_costs, settled,
                        weights, constraints, time.perf_counter() - started)

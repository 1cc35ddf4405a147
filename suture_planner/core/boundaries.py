"""Where each constraint margin and each error changes sign along ``l0``, in closed form.

For a needle ``(d_c, a_n)`` and a fixed ``s0``, the model depends on ``l0`` only through the
signed distances ``delta = l0 cos(phi) - run sin(phi)`` (``run = l_io/2 -+ s0``) of C from the
two surfaces, i.e. through ``alpha = asin(delta / r)``, which grows with ``l0``. Every
constraint margin then crosses zero at angles given in closed form:

* reach: ``delta = -+r``;
* on tissue: ``run - r cos(alpha + phi) = t cos(phi)``;
* clearance of the needle end: ``r (A sin(alpha) + B cos(alpha)) = c - run tan(phi)``;
* passes under the wound and grasp switching: ``alpha_in + alpha_out`` equals a constant, and
  ``sin(alpha_in) - sin(alpha_out) = 2 s0 sin(phi) / r``, solved by sum-to-product.

Between consecutive roots no margin changes sign, so the feasibility of a whole segment is
that of its midpoint: a line ``(s0, d_c, a_n)`` is split into segments that are exactly
feasible or infeasible, however thin they are. The errors' kinks (``alpha = 0``, an offset of
zero, ``d_h`` on target) and the offsets' stationary points (``alpha = -phi``) are given too:
between all these points every error is monotone or convex in ``l0``, so its extremes over a
feasible segment lie at the listed points. Units: mm and rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from suture_planner.core.model import (
    CANDIDATES_PER_CALL,
    PlanningConstraints,
    TissueGeometry,
    constraint_violations,
)

_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi

#: What each root of :func:`constraint_roots` is (the two domain ends first).
CONSTRAINT_ROOTS: tuple[str, ...] = (
    "domain_low", "domain_high",
    "entry_reach", "entry_reach", "exit_reach", "exit_reach",
    "entry_on_tissue", "entry_on_tissue", "exit_on_tissue", "exit_on_tissue",
    "bite_clearance", "bite_clearance", "extraction_clearance", "extraction_clearance",
    "passes_under_wound", "grasp_switching",
)
#: Kinks of the errors (zeros) and the offsets' stationary points, after the constraint roots.
ERROR_KINKS: tuple[str, ...] = (
    "beta_in", "beta_out", "e_in", "e_in", "e_out", "e_out", "e_in_stationary",
    "e_out_stationary", "d_h",
)


def _l0_of_angle(tissue: TissueGeometry, run: np.ndarray, r: np.ndarray,
                 sin_alpha: np.ndarray, cos_alpha: np.ndarray) -> np.ndarray:
    """``l0`` at which the angle ``alpha`` on the side of ``run`` has the sine and cosine
    given; NaN beyond +-pi/2 (``cos(alpha) < 0``). The closed forms pass both, so that no
    inverse or direct trigonometry of the full grid is needed."""
    phi = tissue.phi
    l0 = (r * sin_alpha + run * math.sin(phi)) / math.cos(phi)
    return np.where(cos_alpha >= 0.0, l0, np.nan)


def _sum_root(tissue: TissueGeometry, s0: np.ndarray, r: np.ndarray,
              angle_sum: np.ndarray) -> np.ndarray:
    """``l0`` where ``alpha_in + alpha_out = angle_sum`` (unique: the sum grows with l0).

    With ``alpha = half_sum +- half_diff`` and ``sin(half_diff) = s0 sin(phi) /
    (r cos(half_sum))``, by the angle-sum formulas."""
    phi = tissue.phi
    half_sum = 0.5 * angle_sum
    sin_sum, cos_sum = np.sin(half_sum), np.cos(half_sum)
    sin_diff = s0 * math.sin(phi) / (r * cos_sum)  # callers ignore invalid/divide
    cos_diff = np.sqrt(1.0 - sin_diff * sin_diff)
    cos_part, sin_part = cos_sum * cos_diff, sin_sum * sin_diff
    sin_in = sin_sum * cos_diff + cos_sum * sin_diff
    valid = (np.abs(half_sum) < _HALF_PI) & (cos_part + sin_part >= 0.0)  # |alpha_out| <= pi/2
    run_in = 0.5 * tissue.entry_exit_distance - s0
    return np.where(valid, _l0_of_angle(tissue, run_in, r, sin_in, cos_part - sin_part), np.nan)


# The roots come in families, each one closed form whose per-kind constants may be arrays
# (one value per row), so rows of different kinds of one family are solved in one call.
# Each form is in two steps: ``prepare`` takes what depends on the kind and the needle's
# shape only (once per search, which solves the same kinds again and again), ``solve`` the
# centre's position (``s0`` and the radius ``r``). ``side`` is -1 on the entry side and +1
# on the exit side.


def _run(tissue: TissueGeometry, side, s0: np.ndarray) -> np.ndarray:
    """Distance along x from C's foot to the desired point: side -1 entry, +1 exit."""
    return 0.5 * tissue.entry_exit_distance + side * s0


def _prepare_domain(tissue, constraints, a_n, high) -> tuple:
    return (high,)


def _solve_domain(tissue: TissueGeometry, s0, r, high) -> np.ndarray:
    l_io = tissue.entry_exit_distance
    return np.where(high, 2.0 * l_io, -l_io)  # one value per row: callers broadcast it


def _prepare_fixed_angle(tissue, constraints, a_n, side, base, phi_factor) -> tuple:
    angle = base + phi_factor * tissue.phi
    return (side, np.sin(angle), np.cos(angle))


def _solve_fixed_angle(tissue: TissueGeometry, s0, r, side, sin_angle,
                       cos_angle) -> np.ndarray:
    """``l0`` where the angle on one side is ``base + phi_factor phi``: reach (``+-pi/2``),
    the angle's kink and the offset's minimum."""
    return _l0_of_angle(tissue, _run(tissue, side, s0), r, sin_angle, cos_angle)


def _prepare_surface_angle(tissue, constraints, a_n, side, base, phi_factor, spread,
                           surface_factor) -> tuple:
    phi = tissue.phi
    angle = base + phi_factor * phi
    sin_angle, cos_angle = np.sin(angle), np.cos(angle)
    return (side, sin_angle, cos_angle, spread * sin_angle, spread * cos_angle,
            surface_factor * tissue.surface_length * math.cos(phi))


def _solve_surface_angle(tissue: TissueGeometry, s0, r, side, sin_angle, cos_angle,
                         spread_sin, spread_cos, surface_offset) -> np.ndarray:
    """``l0`` where the angle on one side is ``base + phi_factor phi`` plus
    ``spread * arccos(u)``, ``u = (run - surface_factor t cos(phi)) / r``: on tissue and an
    offset of zero (``spread`` is +-1; the arccos's sine is ``sqrt(1 - u**2)``)."""
    run = _run(tissue, side, s0)
    u = (run - surface_offset) / r
    root = np.sqrt(1.0 - u * u)  # NaN where |u| > 1, as the arccos
    return _l0_of_angle(tissue, run, r, sin_angle * u + spread_cos * root,
                        cos_angle * u - spread_sin * root)


def _prepare_end_clearance(tissue, constraints, a_n, side, second) -> tuple:
    # Needle end height = r (A sin(alpha) + B cos(alpha)) + run tan(phi)
    #                   = r R sin(alpha + psi) + run tan(phi).
    phi = tissue.phi
    lead = _HALF_PI - phi + _TWO_PI * a_n
    a_coef, b_coef = 1.0 / math.cos(phi) - np.sin(lead), -np.cos(lead)
    psi = np.arctan2(b_coef, a_coef)
    return (side, np.where(second, -1.0, 1.0), np.hypot(a_coef, b_coef), np.sin(psi),
            np.cos(psi), tissue.edge_height + constraints.tissue_clearance)


def _solve_end_clearance(tissue: TissueGeometry, s0, r, side, branch, amplitude, sin_psi,
                         cos_psi, clearance) -> np.ndarray:
    """``l0`` where the needle end (tail at bite, tip at extraction) is ``h_ti`` above the
    wound edge: ``r R sin(alpha + psi) = c - run tan(phi)``, either solution (``branch``
    +1: the one with ``cos(alpha + psi) >= 0``, -1: the other)."""
    run = _run(tissue, side, s0)
    sin_end = (clearance - run * math.tan(tissue.phi)) / (r * amplitude)  # sin(alpha + psi)
    cos_end = branch * np.sqrt(1.0 - sin_end * sin_end)
    return _l0_of_angle(tissue, run, r, sin_end * cos_psi - cos_end * sin_psi,
                        cos_end * cos_psi + sin_end * sin_psi)


def _prepare_angle_sum(tissue, constraints, a_n, grasp) -> tuple:
    return (grasp, tissue.tissue_angle - _TWO_PI * a_n, 2.0 * constraints.min_grasp_length)


def _solve_angle_sum(tissue: TissueGeometry, s0, r, grasp, arc_left,
                     twice_grasp) -> np.ndarray:
    """``l0`` where ``alpha_in + alpha_out`` is the tissue angle (passes under the wound) or,
    where ``grasp``, leaves the grasp length ``l_ins`` (grasp switching)."""
    grasp_sum = arc_left + twice_grasp / r
    return _sum_root(tissue, s0, r, np.where(grasp, grasp_sum, tissue.tissue_angle))


def _prepare_depth_on_target(tissue, constraints, a_n) -> tuple:
    return ()


def _solve_depth_on_target(tissue: TissueGeometry, s0, r) -> np.ndarray:
    return r + tissue.edge_height - tissue.depth_target


#: ``(prepare, solve)`` of each closed form.
_FAMILIES = ((_prepare_domain, _solve_domain), (_prepare_fixed_angle, _solve_fixed_angle),
             (_prepare_end_clearance, _solve_end_clearance),
             (_prepare_angle_sum, _solve_angle_sum),
             (_prepare_depth_on_target, _solve_depth_on_target),
             (_prepare_surface_angle, _solve_surface_angle))
_FAMILY_ARITY = (1, 3, 2, 1, 0, 5)  # constants each family takes after the line
_P2 = _HALF_PI
# Per root kind (index into ROOT_KINDS): its family and that family's constants.
_KIND_TABLE: tuple[tuple[int, tuple[float, ...]], ...] = (
    (0, (0.0,)), (0, (1.0,)),  # domain ends
    (1, (-1.0, -_P2, 0.0)), (1, (-1.0, _P2, 0.0)),  # entry reach
    (1, (1.0, -_P2, 0.0)), (1, (1.0, _P2, 0.0)),  # exit reach
    (5, (-1.0, 0.0, -1.0, -1.0, 1.0)), (5, (-1.0, 0.0, -1.0, 1.0, 1.0)),  # entry on tissue
    (5, (1.0, 0.0, -1.0, -1.0, 1.0)), (5, (1.0, 0.0, -1.0, 1.0, 1.0)),  # exit on tissue
    (2, (-1.0, 0.0)), (2, (-1.0, 1.0)), (2, (1.0, 0.0)), (2, (1.0, 1.0)),  # clearances
    (3, (0.0,)), (3, (1.0,)),  # passes under the wound, grasp switching
    (1, (-1.0, 0.0, 0.0)), (1, (1.0, 0.0, 0.0)),  # beta kinks
    (5, (-1.0, 0.0, -1.0, -1.0, 0.0)), (5, (-1.0, 0.0, -1.0, 1.0, 0.0)),  # e_in = 0
    (5, (1.0, 0.0, -1.0, -1.0, 0.0)), (5, (1.0, 0.0, -1.0, 1.0, 0.0)),  # e_out = 0
    (1, (-1.0, 0.0, -1.0)), (1, (1.0, 0.0, -1.0)),  # offsets' minima
    (4, ()),  # d_h on target
)
_KIND_FAMILY = np.array([family for family, _ in _KIND_TABLE])
# Family of a row's kind, indexed by the kind itself; the last entry (kind -1): no root.
_ROW_FAMILY = np.append(_KIND_FAMILY, -1)
# Constants of every kind padded to one table: row = kind, column = family argument.
_KIND_CONSTANTS = np.array([values + (0.0,) * (5 - len(values)) for _, values in _KIND_TABLE])


#: Every root kind: the constraint roots, then the error kinks.
ROOT_KINDS: tuple[str, ...] = CONSTRAINT_ROOTS + ERROR_KINKS
#: Kind of each root after mirroring the tissue (s0 -> -s0): entry and exit swap.
MIRRORED_ROOT = np.array([0, 1, 4, 5, 2, 3, 8, 9, 6, 7, 12, 13, 10, 11, 14, 15,
                          17, 16, 20, 21, 18, 19, 23, 22, 24])


def _solved(family: int, tissue: TissueGeometry, constraints: PlanningConstraints, s0, r,
            a_n, constants) -> np.ndarray:
    """Closed form ``family`` with its per-kind ``constants``, in both steps."""
    prepare, solve = _FAMILIES[family]
    return solve(tissue, s0, r, *prepare(tissue, constraints, a_n, *constants))


def family_order(kind: np.ndarray) -> np.ndarray:
    """Stable order of rows of root kinds ``kind`` (``-1``: none) that puts the kinds of one
    closed form next to each other, so :func:`roots_by_row` solves them in one call."""
    return np.lexsort((kind, _ROW_FAMILY[kind]))


def root_l0(tissue: TissueGeometry, constraints: PlanningConstraints, kind: int,
            s0: np.ndarray, d_c: np.ndarray, a_n: np.ndarray) -> np.ndarray:
    """``l0`` of the root of kind ``kind`` (index into :data:`ROOT_KINDS`); NaN if none."""
    s0, d_c, a_n = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (s0, d_c, a_n)))
    family, values = _KIND_TABLE[kind]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.broadcast_to(_solved(family, tissue, constraints, s0, 0.5 * d_c, a_n,
                                       values), s0.shape)


def _family_runs(kind: np.ndarray) -> list[tuple[int, int, int]]:
    """``(begin, end, family)`` of each run of consecutive rows whose kinds share a closed
    form (rows following no root left out)."""
    family = _ROW_FAMILY[kind]
    edges = (np.flatnonzero(family[1:] != family[:-1]) + 1).tolist()
    return [(begin, end, int(family[begin]))
            for begin, end in zip([0, *edges], [*edges, len(kind)], strict=True)
            if begin < end and family[begin] >= 0]


def roots_by_row(tissue: TissueGeometry, constraints: PlanningConstraints,
                 kind: np.ndarray, s0: np.ndarray, d_c: np.ndarray,
                 a_n: np.ndarray) -> np.ndarray:
    """``l0`` of the root of kind ``kind[i]`` for every element of row ``i`` (first axis) of
    the arrays ``s0``, ``d_c``, ``a_n``, which broadcast (a column of one value per row is
    enough); 0 in rows where ``kind < 0``.

    Consecutive rows whose kinds share a closed form are solved in one call, with that
    form's constants as one column per row (rows in :func:`family_order` need one call per
    family); each input keeps its own shape, so what depends on ``s0`` or on the needle
    only (a per-row ``d_c`` or ``a_n`` column) is computed on that shape.
    """
    shape = np.broadcast(s0, d_c, a_n).shape
    l0 = np.zeros(shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        for begin, end, family in _family_runs(kind):
            constants = _constant_columns(kind[begin:end], family, len(shape) - 1)
            l0[begin:end] = _solved(family, tissue, constraints, _rows(s0, begin, end),
                                    0.5 * _rows(d_c, begin, end), _rows(a_n, begin, end),
                                    constants)
    return l0


class RowRoots:
    """:func:`roots_by_row` for one root kind and one needle shape per row, solved again and
    again as ``s0`` and ``d_c`` move (a search along roots): the runs of closed forms and
    what depends on the kinds and shapes only are found once.

    ``kind`` should be in :func:`family_order`; ``a_n`` holds one shape per row.
    """

    def __init__(self, tissue: TissueGeometry, constraints: PlanningConstraints,
                 kind: np.ndarray, a_n: np.ndarray) -> None:
        self._tissue = tissue
        self._runs = []
        with np.errstate(invalid="ignore", divide="ignore"):
            for begin, end, family in _family_runs(kind):
                prepare, solve = _FAMILIES[family]
                constants = _constant_columns(kind[begin:end], family, 0)
                prepared = prepare(tissue, constraints, a_n[begin:end], *constants)
                self._runs.append((begin, end, solve, prepared))
        self._bounds = np.array([[begin, end] for begin, end, _, _ in self._runs],
                                dtype=int).reshape(-1, 2)
        self._shaped: dict[tuple, tuple] = {}

    def __call__(self, rows: np.ndarray, s0: np.ndarray, d_c: np.ndarray) -> np.ndarray:
        """``l0`` of the roots of rows ``rows`` (ascending) at ``s0`` and ``d_c``, arrays
        whose first axis runs over ``rows`` (or of length one)."""
        shape = np.broadcast_shapes(np.shape(s0), np.shape(d_c))
        l0 = np.zeros(shape)
        trailing = (1,) * (len(shape) - 1)
        cuts = np.searchsorted(rows, self._bounds).tolist()
        with np.errstate(invalid="ignore", divide="ignore"):
            for (begin, end, solve, prepared), (low, high) in zip(self._runs, cuts,
                                                                   strict=True):
                if low == high:
                    continue
                every = high - low == end - begin
                key = (begin, trailing) if every else None
                args = self._shaped.get(key) if every else None
                if args is None:
                    picked = None if every else rows[low:high] - begin
                    args = tuple(_picked(value, picked, trailing) for value in prepared)
                    if every:
                        self._shaped[key] = args
                l0[low:high] = solve(self._tissue, _rows(s0, low, high),
                                     0.5 * _rows(d_c, low, high), *args)
        return l0


def _picked(value, picked: np.ndarray | None, trailing: tuple[int, ...]):
    """A prepared per-row value of :class:`RowRoots` (an array, or one number for all rows)
    for the rows ``picked`` (all if ``None``), shaped to broadcast with ``trailing`` axes."""
    if np.ndim(value) == 0:
        return value
    value = value if picked is None else value[picked]
    return value.reshape((-1, *trailing))


def _constant_columns(kinds: np.ndarray, family: int, trailing: int) -> np.ndarray:
    """The constants of closed form ``family`` for ``kinds`` (all of that form), one array per
    argument of the form, each a column of one value per kind followed by ``trailing`` unit
    axes, so that it broadcasts against the rows or kinds of the lines."""
    return _KIND_CONSTANTS[kinds, :_FAMILY_ARITY[family]].T.reshape(
        (-1, kinds.size) + (1,) * trailing)


def _rows(values: np.ndarray, begin: int, end: int) -> np.ndarray:
    """Rows ``begin:end`` of an input of :func:`roots_by_row` (all of a broadcast row)."""
    return values[begin:end] if np.ndim(values) and np.shape(values)[0] > 1 else values


def all_roots(tissue: TissueGeometry, constraints: PlanningConstraints, s0: np.ndarray,
              d_c: np.ndarray, a_n: np.ndarray, first: int = 0,
              stop: int = len(ROOT_KINDS)) -> np.ndarray:
    """Roots ``first`` to ``stop - 1`` of :data:`ROOT_KINDS`, shape ``(count, *broadcast)``.

    The kinds of one closed form are solved in one call, their constants along a new
    leading axis (the same arithmetic per element as one call per kind)."""
    s0, d_c, a_n = (np.asarray(v, dtype=float) for v in (s0, d_c, a_n))
    shape = np.broadcast_shapes(s0.shape, d_c.shape, a_n.shape)
    kinds = np.arange(first, stop)
    roots = np.empty((kinds.size, *shape))
    with np.errstate(invalid="ignore", divide="ignore"):
        for family in np.unique(_KIND_FAMILY[kinds]).tolist():
            chosen = kinds[_KIND_FAMILY[kinds] == family]
            constants = _constant_columns(chosen, family, len(shape))
            roots[chosen - first] = _solved(family, tissue, constraints, s0[None],
                                            0.5 * d_c[None], a_n[None], constants)
    return roots


def constraint_roots(tissue: TissueGeometry, constraints: PlanningConstraints,
                     s0: np.ndarray, d_c: np.ndarray, a_n: np.ndarray) -> np.ndarray:
    """``l0`` of every zero of every constraint margin, shape ``(16, *broadcast)`` in the
    order of :data:`CONSTRAINT_ROOTS`; NaN where a root does not exist. The first two rows
    are the ends of the ``l0`` domain ``[-l_io, 2 l_io]``."""
    return all_roots(tissue, constraints, s0, d_c, a_n, stop=len(CONSTRAINT_ROOTS))


@dataclass(frozen=True)
class LineSegments:
    """The lines ``(s0, d_c, a_n)`` cut at every constraint root into segments of ``l0``.

    Arrays have shape ``(15, *lines)``: segment ``k`` runs from ``start[k]`` to ``end[k]``
    (sorted, within the ``l0`` domain; empty segments have ``start == end``). ``feasible``
    holds for the whole open segment; ``violated[name]`` says where each constraint fails
    (where the circle misses a surface, only that side's reach constraint fails).
    ``low_root``/``high_root`` index :data:`CONSTRAINT_ROOTS`: which root ends the segment.
    """

    start: np.ndarray
    end: np.ndarray
    feasible: np.ndarray
    violated: dict[str, np.ndarray]
    low_root: np.ndarray
    high_root: np.ndarray

    def of_groups(self, groups: np.ndarray) -> LineSegments:
        """The segments of the line groups ``groups`` (indices along the first line axis)."""
        return LineSegments(self.start[:, groups], self.end[:, groups],
                            self.feasible[:, groups],
                            {name: flags[:, groups] for name, flags in self.violated.items()},
                            self.low_root[:, groups], self.high_root[:, groups])

    def hull(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest start and highest end of the feasible segments of each line (NaN if none)."""
        low = np.where(self.feasible, self.start, np.inf).min(axis=0)
        high = np.where(self.feasible, self.end, -np.inf).max(axis=0)
        usable = np.isfinite(low)
        return np.where(usable, low, np.nan), np.where(usable, high, np.nan)


def line_segments(tissue: TissueGeometry, constraints: PlanningConstraints,
                  s0: np.ndarray, d_c: np.ndarray, a_n: np.ndarray) -> LineSegments:
    """Exact feasible and infeasible ``l0`` segments of lines ``(s0, d_c, a_n)``."""
    roots = constraint_roots(tissue, constraints, s0, d_c, a_n)
    low, high = roots[0], roots[1]
    inside = np.where(np.isnan(roots), low, np.clip(roots, low, high))
    # The root that really ends a segment: a missing or clipped root is a domain end.
    kinds = np.arange(len(roots)).reshape((-1,) + (1,) * (roots.ndim - 1))
    kinds = np.where(~(roots >= low), 0, np.where(roots > high, 1, kinds))
    order = np.argsort(inside, axis=0, kind="stable")
    cuts = np.take_along_axis(inside, order, axis=0)
    ends = np.take_along_axis(kinds, order, axis=0)
    start, end = cuts[:-1], cuts[1:]
    middle = 0.5 * (start + end)
    # The line columns keep their own shapes: what depends on them only is computed once.
    # A circle that misses a surface fails that side's reach constraint only.
    pieces = [constraint_violations(tissue, constraints, s0, part, d_c, a_n)
              for part in np.array_split(middle, math.ceil(middle.size / CANDIDATES_PER_CALL))]
    violated = {name: np.concatenate([piece[0][name] for piece in pieces])
                for name in pieces[0][0]}
    feasible = np.concatenate([piece[1] for piece in pieces])
    return LineSegments(start, end, feasible, violated, ends[:-1], ends[1:])

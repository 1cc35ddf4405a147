"""Per-needle verdicts of a catalogue plan: usable or not, why not, and where it fits.

Built from the exact ``l0`` segments of :mod:`suture_planner.core.boundaries`: a needle is
unusable only when no segment of any of its lines is feasible, and at every position one of
the constraints named then fails (a greedy cover, most segments first: one name, or a mirror
pair, when that alone rules the needle out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from suture_planner.core.boundaries import LineSegments
from suture_planner.core.catalog import NeedleSpec
from suture_planner.core.model import CONSTRAINT_NAMES, MIRRORED_CONSTRAINT


@dataclass(frozen=True)
class NeedleReport:
    """One catalogue needle in a plan.

    ``l0_interval_mm`` spans the feasible centre heights over all ``s0`` (exact along each
    of the planner's ``s0`` lines), ``s0_interval_mm`` the feasible ``s0`` lines (symmetric:
    the tissue is). Both are ``(nan, nan)`` for an unusable needle, whose ``ruled_out_by``
    names constraints of which one or more fail at every position; ``rank`` is 1 for the
    chosen needle; ``cost`` is ``inf`` when unusable.
    """

    needle: NeedleSpec
    feasible: bool
    cost: float
    rank: int | None
    l0_interval_mm: tuple[float, float]
    s0_interval_mm: tuple[float, float]
    ruled_out_by: tuple[str, ...]

    def as_dict(self) -> dict:
        def number(value: float) -> float | None:
            return float(value) if math.isfinite(value) else None

        return {"needle": self.needle.name, "shape": self.needle.shape,
                "arc_length_mm": self.needle.arc_length_mm, "feasible": self.feasible,
                "cost": number(self.cost), "rank": self.rank,
                "l0_interval_mm": [number(v) for v in self.l0_interval_mm],
                "s0_interval_mm": [number(v) for v in self.s0_interval_mm],
                "ruled_out_by": list(self.ruled_out_by)}


_REACH = ("entry_reach", "exit_reach")


def ruling_constraints(violated: np.ndarray, nonempty: np.ndarray) -> list[tuple[str, ...]]:
    """For each group of lines: constraints of which at least one fails at every position,
    given which constraint each segment violates (``violated``, shape (groups, names of
    :data:`CONSTRAINT_NAMES`, segments)) and which segments are not empty (groups,
    segments); with their mirror images (for ``s0 < 0``), in :data:`CONSTRAINT_NAMES` order.

    Where the circle meets both surfaces is looked at first: if it never does, the reach
    constraints are the reason; otherwise a greedy cover of those segments, the constraint
    failing on most first (one name, or a mirror pair, when that alone rules it out), for
    all groups at once.
    """
    reach = [CONSTRAINT_NAMES.index(name) for name in _REACH]
    spanning = nonempty & ~violated[:, reach[0]] & ~violated[:, reach[1]]
    rows = [i for i in range(len(CONSTRAINT_NAMES)) if i not in reach]
    to_cover = violated[:, rows] & spanning[:, None, :]  # a row per candidate constraint
    groups = np.arange(len(violated))
    uncovered = spanning.copy()
    chosen: list[list[str]] = [[] for _ in groups]
    while True:
        counts = np.count_nonzero(to_cover & uncovered[:, None, :], axis=2)
        best = np.argmax(counts, axis=1)
        going = counts[groups, best] > 0
        if not going.any():
            break
        for group in np.flatnonzero(going).tolist():
            chosen[group].append(CONSTRAINT_NAMES[rows[best[group]]])
        uncovered &= ~(to_cover[groups, best] & going[:, None])
    ruled = []
    for group, names in enumerate(chosen):
        named = set(names) | {MIRRORED_CONSTRAINT[name] for name in names}
        ruled.append(_REACH if not spanning[group].any() else
                     tuple(name for name in CONSTRAINT_NAMES if name in named))
    return ruled


def needle_reports(needles: tuple[NeedleSpec, ...], group_of: dict[NeedleSpec, int],
                   segments: LineSegments, s0_lines: np.ndarray,
                   costs: dict[int, float]) -> tuple[NeedleReport, ...]:
    """Reports of ``needles`` in catalogue order; ``group_of`` maps a needle to its line
    group (first axis of ``segments``, lines along ``s0_lines``) and ``costs`` a group to the
    cost of its optimum (absent when unusable). Each group's verdict is found once."""
    low, high = segments.hull()  # (groups, lines)
    usable = np.isfinite(low)
    l0_low = np.where(usable, low, np.inf).min(axis=1).tolist()
    l0_high = np.where(usable, high, -np.inf).max(axis=1).tolist()
    s0_max = np.where(usable, s0_lines, -np.inf).max(axis=1).tolist()
    fits = usable.any(axis=1).tolist()
    order = sorted(range(len(needles)), key=lambda i: (costs.get(group_of[needles[i]],
                                                                 math.inf), i))
    rank_of = {i: k + 1 for k, i in enumerate(order) if group_of[needles[i]] in costs}
    unusable = sorted({group for group in map(group_of.get, needles)
                       if not (group in costs and fits[group])})
    ruled = {}
    if unusable:
        violated = np.stack([segments.violated[name][:, unusable] for name in CONSTRAINT_NAMES])
        nonempty = segments.end[:, unusable] > segments.start[:, unusable]
        count = len(unusable)
        ruled = dict(zip(unusable, ruling_constraints(
            np.moveaxis(violated, 2, 0).reshape(count, len(CONSTRAINT_NAMES), -1),
            np.moveaxis(nonempty, 1, 0).reshape(count, -1)), strict=True))
    reports = []
    for i, needle in enumerate(needles):
        group = group_of[needle]
        if group in costs and fits[group]:
            reach = s0_max[group]
            reports.append(NeedleReport(needle, True, costs[group], rank_of[i],
                                        (l0_low[group], l0_high[group]), (-reach, reach), ()))
        else:
            reports.append(NeedleReport(needle, False, math.inf, None, (math.nan, math.nan),
                                        (math.nan, math.nan), ruled[group]))
    return tuple(reports)

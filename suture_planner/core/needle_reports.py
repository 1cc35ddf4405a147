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


def ruling_constraints(segments: LineSegments, group: int) -> tuple[str, ...]:
    """Constraints of which at least one fails at every position of the lines of ``group``
    (first line axis, ``s0 >= 0``), with their mirror images (for ``s0 < 0``), in
    :data:`CONSTRAINT_NAMES` order.

    Where the circle meets both surfaces is looked at first: if it never does, the reach
    constraints are the reason; otherwise a greedy cover of those segments, the constraint
    failing on most first (one name, or a mirror pair, when that alone rules it out).
    """
    reach = [segments.violated[name][:, group].ravel() for name in _REACH]
    nonempty = (segments.end[:, group] > segments.start[:, group]).ravel()
    spanning = nonempty & ~reach[0] & ~reach[1]
    if not spanning.any():
        return _REACH
    candidates = [name for name in CONSTRAINT_NAMES if name not in _REACH]
    # Only the segments to cover: one row per candidate constraint.
    violated = np.stack([segments.violated[name][:, group].ravel()[spanning]
                         for name in candidates])
    uncovered = np.ones(violated.shape[1], dtype=bool)
    chosen: list[str] = []
    while uncovered.any():
        counts = np.count_nonzero(violated & uncovered, axis=1)
        best = int(np.argmax(counts))
        if counts[best] == 0:
            break
        chosen.append(candidates[best])
        uncovered &= ~violated[best]
    named = set(chosen) | {MIRRORED_CONSTRAINT[name] for name in chosen}
    return tuple(name for name in CONSTRAINT_NAMES if name in named)


def needle_reports(needles: tuple[NeedleSpec, ...], group_of: dict[NeedleSpec, int],
                   segments: LineSegments, s0_lines: np.ndarray,
                   costs: dict[int, float]) -> tuple[NeedleReport, ...]:
    """Reports of ``needles`` in catalogue order; ``group_of`` maps a needle to its line
    group (first axis of ``segments``, lines along ``s0_lines``) and ``costs`` a group to the
    cost of its optimum (absent when unusable)."""
    low, high = segments.hull()  # (groups, lines)
    order = sorted(range(len(needles)), key=lambda i: (costs.get(group_of[needles[i]],
                                                                 math.inf), i))
    rank_of = {i: k + 1 for k, i in enumerate(order) if group_of[needles[i]] in costs}
    reports = []
    for i, needle in enumerate(needles):
        group = group_of[needle]
        usable = np.isfinite(low[group])
        if group in costs and usable.any():
            s0_max = float(s0_lines[usable].max())
            reports.append(NeedleReport(
                needle, True, costs[group], rank_of[i],
                (float(np.nanmin(low[group])), float(np.nanmax(high[group]))),
                (-s0_max, s0_max), ()))
        else:
            reports.append(NeedleReport(needle, False, math.inf, None, (math.nan, math.nan),
                                        (math.nan, math.nan),
                                        ruling_constraints(segments, group)))
    return tuple(reports)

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


def ruling_constraints(violated: np.ndarray, nonempty: np.ndarray) -> tuple[str, ...]:
    """Constraints of which at least one fails at every position of some lines, given which
    constraint each of their segments violates (``violated``, one row per name of
    :data:`CONSTRAINT_NAMES`) and which segments are not empty; with their mirror images
    (for ``s0 < 0``), in :data:`CONSTRAINT_NAMES` order.

    Where the circle meets both surfaces is looked at first: if it never does, the reach
    constraints are the reason; otherwise a greedy cover of those segments, the constraint
    failing on most first (one name, or a mirror pair, when that alone rules it out).
    """
    reach = [CONSTRAINT_NAMES.index(name) for name in _REACH]
    spanning = nonempty & ~violated[reach[0]] & ~violated[reach[1]]
    if not spanning.any():
        return _REACH
    rows = [i for i in range(len(CONSTRAINT_NAMES)) if i not in reach]
    to_cover = violated[rows][:, spanning]  # the segments to cover, a row per candidate
    uncovered = np.ones(to_cover.shape[1], dtype=bool)
    chosen: list[str] = []
    while uncovered.any():
        counts = np.count_nonzero(to_cover & uncovered, axis=1)
        best = int(np.argmax(counts))
        if counts[best] == 0:
            break
        chosen.append(CONSTRAINT_NAMES[rows[best]])
        uncovered &= ~to_cover[best]
    named = set(chosen) | {MIRRORED_CONSTRAINT[name] for name in chosen}
    return tuple(name for name in CONSTRAINT_NAMES if name in named)


def needle_reports(needles: tuple[NeedleSpec, ...], group_of: dict[NeedleSpec, int],
                   segments: LineSegments, s0_lines: np.ndarray,
                   costs: dict[int, float]) -> tuple[NeedleReport, ...]:
    """Reports of ``needles`` in catalogue order; ``group_of`` maps a needle to its line
    group (first axis of ``segments``, lines along ``s0_lines``) and ``costs`` a group to the
    cost of its optimum (absent when unusable). Each group's verdict is found once."""
    low, high = segments.hull()  # (groups, lines)
    usable = np.isfinite(low)
    l0_low = np.where(usable, low, np.inf).min(axis=1)
    l0_high = np.where(usable, high, -np.inf).max(axis=1)
    s0_max = np.where(usable, s0_lines, -np.inf).max(axis=1)
    order = sorted(range(len(needles)), key=lambda i: (costs.get(group_of[needles[i]],
                                                                 math.inf), i))
    rank_of = {i: k + 1 for k, i in enumerate(order) if group_of[needles[i]] in costs}
    violated = np.stack([segments.violated[name] for name in CONSTRAINT_NAMES])
    nonempty = segments.end > segments.start
    ruled: dict[int, tuple[str, ...]] = {}
    reports = []
    for i, needle in enumerate(needles):
        group = group_of[needle]
        if group in costs and usable[group].any():
            reach = float(s0_max[group])
            reports.append(NeedleReport(
                needle, True, costs[group], rank_of[i],
                (float(l0_low[group]), float(l0_high[group])), (-reach, reach), ()))
        else:
            if group not in ruled:
                ruled[group] = ruling_constraints(
                    violated[:, :, group].reshape(len(CONSTRAINT_NAMES), -1),
                    nonempty[:, group].ravel())
            reports.append(NeedleReport(needle, False, math.inf, None, (math.nan, math.nan),
                                        (math.nan, math.nan), ruled[group]))
    return tuple(reports)

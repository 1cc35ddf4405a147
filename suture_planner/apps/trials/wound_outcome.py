"""Whole-wound trials, predicted against measured: per-stitch success, the wound, the spacing.

Each wound trial's bag holds the wound (``/trial/wound_request``), its plan with the joint
prediction (``/trial/wound_response``: P(every stitch), per-stitch P(success), the predicted
spacing std), each stitch as a trial (wound_trial.py) and, with ``--replan``, the replans
(``/trial/wound_replan``). Per stitch, the measured success is that of the analysis (every
measured constraint met); the measured bite (mid-point of entry and exit, along the wound line)
comes from the measured joints through the forward kinematics
(:func:`~suture_planner.core.replan.measure_landing`). The spacing error of a pair of
neighbouring stitches is their measured bites' distance along the line less the wound's
spacing. Open-loop and replanned trials are summarised apart, so one report compares them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from suture_planner.apps.trials.analyze import (
    AnalysisError,
    analyze_trial,
    measured_needle,
    read_trials,
)
from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.core.measurement import MeasurementError
from suture_planner.core.replan import line_arc, measure_landing
from suture_planner.ros import contract, conversions


@dataclass(frozen=True)
class WoundTrial:
    """One recorded wound trial: what its plan predicted and what was measured (mm).

    ``stitches``: stitch indices in execution order; ``bites_mm``: each measured bite's arc
    position along the line (NaN: not measured); ``intended_spacing_mm``: per pair."""

    bag: str
    replanned: bool
    stitches: tuple[int, ...]
    predicted_success: float
    predicted_stitch_success: tuple[float, ...]
    predicted_spacing_std_mm: tuple[float, ...]
    intended_spacing_mm: tuple[float, ...]
    stitch_success: tuple[bool, ...]
    bites_mm: tuple[float, ...]

    @property
    def spacing_error_mm(self) -> np.ndarray:
        return np.diff(self.bites_mm) - np.asarray(self.intended_spacing_mm)


def read_wound_trial(bag: Path | str) -> WoundTrial | None:
    """The wound trial of ``bag`` (None if it holds no wound plan or not every stitch)."""
    topics = [contract.TRIAL_WOUND_REQUEST_TOPIC, contract.TRIAL_WOUND_RESPONSE_TOPIC,
              contract.TRIAL_WOUND_REPLAN_TOPIC]
    with BagReader(bag) as reader:
        found = {topic: [m.message for m in reader.messages([topic])] for topic in topics}
    requests, responses, replans = (found[t] for t in topics)
    if not requests or not responses:
        return None
    wound = conversions.wound_from_msg(requests[0].wound)
    plan = responses[0]
    records, _ = read_trials(bag)
    by_index = {int(r.label.rsplit("#", 1)[1]): r for r in records}
    order = tuple(int(s.index) for s in plan.stitches)
    if sorted(by_index) != sorted(order):
        return None
    success, bites = [], []
    for index in order:
        record = by_index[index]
        try:
            result = analyze_trial(record)
            ok = result.measurement is not None and not any(
                v < 0.0 for v in result.margins.values())
            bite = line_arc(wound, _measured_bite(record))
        except (AnalysisError, MeasurementError):
            ok, bite = False, math.nan
        success.append(bool(ok))
        bites.append(bite)
    arcs = [conversions.mm(s.arc_position) for s in plan.stitches]
    return WoundTrial(
        str(bag), bool(replans), order, float(plan.success_probability),
        tuple(float(s.success_probability) for s in plan.stitches),
        tuple(float(conversions.mm(v)) for v in plan.spacing_std),
        tuple(float(v) for v in np.diff(arcs)), tuple(success), tuple(bites))


def _measured_bite(record) -> np.ndarray:
    """The measured bite of one stitch record (mm, raven_base)."""
    needle = measured_needle(record)
    in_base = conversions.to_mm_transform(needle.poses)
    tips = in_base[:, :3, 3] + needle.planned.needle_radius_mm * in_base[:, :3, 0]
    frame = conversions.to_mm_transform(needle.planned.wound_pose)
    return measure_landing(0, frame, needle.tissue, tips).bite_mm


@dataclass(frozen=True)
class WoundComparison:
    """Predicted against measured over the wound trials of one kind (open loop, replanned)."""

    label: str
    trials: int
    stitches: tuple[int, ...]
    predicted_stitch_success: np.ndarray
    measured_stitch_success: np.ndarray
    predicted_success: float
    measured_success: float
    predicted_spacing_std_mm: np.ndarray
    measured_spacing_std_mm: np.ndarray

    def to_markdown(self) -> str:
        n = self.trials
        rows = [f"**{self.label}** ({n} wound trials): P(every stitch) predicted "
                f"{self.predicted_success:.3f}, measured {self.measured_success:.3f} "
                f"(binomial standard error {_se(self.predicted_success, n):.3f})", "",
                "| stitch | predicted P(success) | measured | standard error |",
                "|---|---|---|---|"]
        for k, index in enumerate(self.stitches):
            p = self.predicted_stitch_success[k]
            rows.append(f"| {index} | {p:.3f} | {self.measured_stitch_success[k]:.3f} | "
                        f"{_se(p, n):.3f} |")
        rows += ["", "| pair | predicted spacing std (mm) | measured (mm) | ratio |",
                 "|---|---|---|---|"]
        for k in range(len(self.stitches) - 1):
            predicted, measured = (self.predicted_spacing_std_mm[k],
                                   self.measured_spacing_std_mm[k])
            ratio = measured / predicted if predicted > 0 else math.nan
            rows.append(f"| {self.stitches[k]}-{self.stitches[k + 1]} | {predicted:.3f} | "
                        f"{measured:.3f} | {ratio:.2f} |")
        return "\n".join(rows) + "\n"


def _se(p: float, n: int) -> float:
    return math.sqrt(max(p * (1.0 - p), 0.0) / max(n, 1))


def compare(trials: Sequence[WoundTrial], label: str) -> WoundComparison | None:
    """One kind's comparison (None without trials, or if their stitches differ)."""
    if not trials or len({t.stitches for t in trials}) != 1:
        return None
    errors = np.array([t.spacing_error_mm for t in trials])
    measured_std = (np.nanstd(errors, axis=0, ddof=1) if len(trials) > 1
                    else np.full(errors.shape[1], math.nan))
    return WoundComparison(
        label, len(trials), trials[0].stitches,
        np.mean([t.predicted_stitch_success for t in trials], axis=0),
        np.mean([t.stitch_success for t in trials], axis=0),
        float(np.mean([t.predicted_success for t in trials])),
        float(np.mean([all(t.stitch_success) for t in trials])),
        np.sqrt(np.mean(np.square([t.predicted_spacing_std_mm for t in trials]), axis=0)),
        measured_std)


def wound_report(bags: Iterable[Path | str]) -> str:
    """Markdown: open loop and replanned wound trials, predicted against measured ("" if the
    bags hold no wound trial)."""
    trials = [t for t in (read_wound_trial(bag) for bag in bags) if t is not None]
    parts = [c.to_markdown() for c in (
        compare([t for t in trials if not t.replanned], "open loop"),
        compare([t for t in trials if t.replanned], "replanned")) if c is not None]
    if not parts:
        return ""
    return "### Predicted against measured, whole wounds\n\n" + "\n".join(parts)

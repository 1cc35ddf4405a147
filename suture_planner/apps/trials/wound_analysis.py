"""Table I per stitch of recorded wound trials, and over all their stitches.

A wound trial records each stitch as a trial of its own (wound_trial.py): its START marker's
``trial_index`` is the stitch's index and its plan is a PlanSuture request in the stitch's wound
frame. Records are grouped into stitches by that frame and tissue, and groups of one stitch
index are merged (a replanned stitch has a frame of its own in every trial); a bag of
single-stitch trials is one group, and :func:`analyze_records` then gives the plain Table I.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from suture_planner.apps.trials.analyze import (
    Analysis,
    Kinematics,
    TrialRecord,
    analyze,
)
from suture_planner.apps.trials.table import TableI


def _stitch_key(record: TrialRecord) -> tuple:
    """What makes a stitch: its wound frame (to 1 micrometre / 1e-6) and its tissue."""
    tissue = record.request.tissue
    pose = record.request.tissue.wound_frame.pose
    values = (pose.position.x, pose.position.y, pose.position.z, pose.orientation.x,
              pose.orientation.y, pose.orientation.z, pose.orientation.w,
              tissue.tissue_angle, tissue.entry_exit_distance, tissue.wound_width)
    return tuple(np.round(values, 6).tolist())


def stitch_index(record: TrialRecord) -> int:
    """The stitch's index: the START marker's trial_index, the label's ``#N``."""
    return int(record.label.rsplit("#", 1)[1])


def group_by_stitch(records: Iterable[TrialRecord]) -> dict[int, list[TrialRecord]]:
    """Records of the same stitch together, keyed by the first one's stitch index. Groups of
    one index are one stitch: a replanned stitch (``--replan``) has its own frame per trial."""
    groups: dict[tuple, list[TrialRecord]] = {}
    for record in records:
        groups.setdefault(_stitch_key(record), []).append(record)
    by_index: dict[int, list[TrialRecord]] = {}
    for group in groups.values():
        by_index.setdefault(stitch_index(group[0]), []).extend(group)
    return by_index


@dataclass(frozen=True)
class WoundAnalysis:
    """Table I of each stitch and, when the stitches share tissue and prediction, of all."""

    stitches: dict[int, Analysis]
    pooled: TableI | None
    skipped: tuple[str, ...]
    #: Whole wounds predicted against measured (wound_outcome.py; "" when not made).
    outcome: str = ""

    def to_markdown(self) -> str:
        parts = [f"### Stitch {index}\n\n{analysis.table.to_markdown()}"
                 for index, analysis in sorted(self.stitches.items())]
        if self.pooled is not None:
            parts.append(f"### All {len(self.stitches)} stitches\n\n"
                         f"{self.pooled.to_markdown()}")
        else:
            parts.append("(no table over all stitches: their tissue or prediction differ)\n")
        if self.outcome:
            parts.append(self.outcome)
        return "\n".join(parts)

    def write(self, directory: Path | str) -> dict[str, Path]:
        """``stitch_N/table1.*`` per stitch, ``table1.*`` over all and ``wound.md``."""
        directory = Path(directory)
        paths: dict[str, Path] = {}
        for index, analysis in sorted(self.stitches.items()):
            for kind, path in analysis.table.write(directory / f"stitch_{index}").items():
                paths[f"stitch_{index}_{kind}"] = path
        if self.pooled is not None:
            paths.update(self.pooled.write(directory))
        directory.mkdir(parents=True, exist_ok=True)
        paths["wound"] = directory / "wound.md"
        paths["wound"].write_text(self.to_markdown())
        return paths


def analyze_wound(records: Sequence[TrialRecord], skipped: Sequence[str] = (),
                  kinematics: Kinematics | None = None) -> WoundAnalysis:
    """Analyse every stitch on its own, then pool the measured stitches if they agree."""
    stitches = {index: analyze(group, (), kinematics)
                for index, group in group_by_stitch(records).items()}
    notes = [note for analysis in stitches.values() for note in analysis.skipped]
    first = next(iter(stitches.values()))
    reference = first.trials[0]
    alike = all(
        trial.tissue == reference.tissue and np.allclose(
            list(trial.simulation.as_dict().values()),
            list(reference.simulation.as_dict().values()), atol=1e-9)
        for analysis in stitches.values() for trial in analysis.trials)
    pooled = None
    if alike:
        measured = [(f"stitch {index}: {t.label}", t.measurement.parameters)
                    for index, analysis in sorted(stitches.items()) for t in analysis.trials
                    if t.measurement is not None]
        pooled = TableI.from_trials(reference.tissue, reference.simulation,
                                    [m for _, m in measured], [label for label, _ in measured])
    return WoundAnalysis(stitches, pooled, (*skipped, *notes))


def analyze_records(records: Sequence[TrialRecord], skipped: Sequence[str] = (),
                    kinematics: Kinematics | None = None) -> Analysis | WoundAnalysis:
    """Table I of one stitch's trials, or a WoundAnalysis when they hold several stitches."""
    if len(group_by_stitch(records)) > 1:
        return analyze_wound(records, skipped, kinematics)
    return analyze(records, skipped, kinematics)

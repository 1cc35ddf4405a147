"""Calibration of the prediction against recorded trials: measured spread and violations.

Per trial (arrays from the analysis; messages only through conversions): the constraints the
recorded motion lets one measure, as margins like the model's (mm, >= 0 when it holds):

* ``entry_on_tissue``/``exit_on_tissue``: the measured entry/exit point lies on the tissue
  (``t - offset``), violated when the tip path never enters or leaves through the tissue;
* ``grasp_switching``: at the hand-off (the last sample before the extraction), the needle
  length outside the tissue on the tail side (the arc from the tail to the measured entry
  point) minus ``l_ins``;
* ``bite_clearance``: the tail's height above the wound edges when the tip enters, minus h_ti;
* ``extraction_clearance``: the tip's height at the end of the extraction (the plan has the
  tail at the exit point then) above the wound edges, minus h_ti.

Over the trials: measured mean and std of each parameter beside the planned value and the
predicted std (averaged over the trials; a recorded response carries no Monte Carlo mean), and
the measured violation rate of each constraint beside the predicted one, as Markdown and JSON
with a figure. ``s_n`` is compared signed on both sides (:data:`S_N_QUANTITY`): the
prediction's std is that of the signed centre offset, and the folded ``|x|`` of a centre spread
about 0 has another mean and std.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from suture_planner.core.measurement import Measurement
from suture_planner.core.model import (
    CONSTRAINT_NAMES,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    PlanningConstraints,
    SutureParameters,
    TissueGeometry,
)
from suture_planner.ros import conversions

MEASURED_CONSTRAINTS = ("entry_on_tissue", "exit_on_tissue", "grasp_switching",
                        "bite_clearance", "extraction_clearance")
#: What the calibration's s_n row compares, predicted and measured alike.
S_N_QUANTITY = ("`s_n (signed)`: the x of the needle centre (mm, + toward the entry side), "
                "planned and measured; Table I's `s_n` is its magnitude.")


@dataclass(frozen=True)
class NeedlePath:
    """The measured needle in the suture plane (mm): centre, tip and tail per sample, and the
    planned phase (trajectory Phase value) each sample was matched to."""

    center: np.ndarray
    tip: np.ndarray
    tail: np.ndarray
    phase: np.ndarray


@dataclass(frozen=True)
class PredictedTrial:
    """What a trial's plan predicted (mm, rad): its parameters, their std, the probabilities."""

    parameters: SutureParameters
    std: SutureParameters
    success_probability: float
    constraint_probability: dict[str, float]


def needle_path(needle_in_wound_mm: np.ndarray, radius_mm: float, arc_angle: float,
                phase: np.ndarray) -> NeedlePath:
    """Centre, tip and tail in the suture plane from needle poses in the wound frame (mm)."""
    rotation, origin = needle_in_wound_mm[:, :3, :3], needle_in_wound_mm[:, :3, 3]
    tail_local = radius_mm * np.array([math.cos(-arc_angle), math.sin(-arc_angle), 0.0])
    tip = origin + radius_mm * rotation[:, :, 0]
    tail = origin + rotation @ tail_local
    return NeedlePath(origin[:, [0, 2]], tip[:, [0, 2]], tail[:, [0, 2]], np.asarray(phase))


def compared_parameters(measurement: Measurement) -> SutureParameters:
    """The measured parameters as the calibration compares them: ``s_n`` signed (the x of the
    needle centre the measurement took it from), the others as measured."""
    return replace(measurement.parameters, s_n=float(measurement.center[0]))


def planned_parameters(parameters: SutureParameters, center_x_mm: float) -> SutureParameters:
    """A plan's parameters as the calibration compares them: ``s_n`` the signed ``s0``."""
    return replace(parameters, s_n=float(center_x_mm))


def predicted_trial(response) -> PredictedTrial | None:
    """The prediction a PlanSuture response carries (mm, rad), or None if it carries none;
    ``s_n`` signed, as :func:`compared_parameters`."""
    names = list(response.constraint_names)
    if not names:
        return None
    parameters = planned_parameters(conversions.parameters_from_msg(response.predicted),
                                    conversions.mm(response.center.x))
    return PredictedTrial(parameters,
                          conversions.parameters_from_msg(response.predicted_std),
                          float(response.success_probability),
                          dict(zip(names, (float(p) for p in response.constraint_probabilities),
                                   strict=True)))


def _angle_between(u: np.ndarray, v: np.ndarray) -> float:
    return math.atan2(abs(float(u[0] * v[1] - u[1] * v[0])), float(u @ v))


def measured_margins(tissue: TissueGeometry, limits: PlanningConstraints, path: NeedlePath,
                     measurement: Measurement | None, failure: str = "") -> dict[str, float]:
    """Measured margins of :data:`MEASURED_CONSTRAINTS` (NaN: not measurable in this trial)."""
    margins = dict.fromkeys(MEASURED_CONSTRAINTS, math.nan)
    if measurement is None:
        if "never enters" in failure:
            margins["entry_on_tissue"] = -1.0
        elif "never leaves" in failure:
            margins["exit_on_tissue"] = -1.0
        return margins
    t = tissue.surface_length
    clearance = tissue.edge_height + limits.tissue_clearance
    margins["entry_on_tissue"] = t - measurement.entry_offset
    margins["exit_on_tissue"] = t - measurement.exit_offset
    # The needle stands still from the end of the drive (at the hand-off angle) through the
    # hand-off: its last sample before the extraction.
    handoff = np.flatnonzero((path.phase >= 2) & (path.phase <= 3))  # DRIVE, HANDOFF
    if handoff.size and np.any(path.phase >= 3):
        k = int(handoff[-1])
        radius = float(np.linalg.norm(path.tip[k] - path.center[k]))
        outside = radius * _angle_between(path.tail[k] - path.center[k],
                                          measurement.entry_point - path.center[k])
        margins["grasp_switching"] = outside - limits.min_grasp_length
    extraction = np.flatnonzero(path.phase == 4)  # Phase.EXTRACTION ends with the tail at Oa
    if extraction.size and np.any(path.phase == 5):  # ... and the recording went past it
        margins["extraction_clearance"] = float(path.tip[extraction[-1], 1]) - clearance
    margins["bite_clearance"] = float(path.tail[measurement.entry_index + 1, 1]) - clearance
    return margins


@dataclass(frozen=True)
class Calibration:
    """Predicted against measured, over the trials of one run (mm, rad)."""

    label: str
    trials: int
    planned_mean: np.ndarray  # (6,) the plans' own parameters, averaged over the trials
    predicted_std: np.ndarray
    measured_mean: np.ndarray
    measured_std: np.ndarray
    predicted_success: float
    measured_success: float
    predicted_violation: dict[str, float]
    measured_violation: dict[str, float]  # NaN: not measured in any trial
    mean_cost: float

    def as_dict(self) -> dict:
        def numbers(values):
            return {n: _number(v) for n, v in zip(PARAMETER_NAMES, values, strict=True)}

        return {"label": self.label, "trials": self.trials,
                "planned_mean": numbers(self.planned_mean),
                "predicted_std": numbers(self.predicted_std),
                "measured_mean": numbers(self.measured_mean),
                "measured_std": numbers(self.measured_std),
                "std_ratio": numbers(self.measured_std / self.predicted_std),
                "predicted_success": self.predicted_success,
                "measured_success": _number(self.measured_success),
                "predicted_violation": self.predicted_violation,
                "measured_violation": {k: _number(v) for k, v in
                                       self.measured_violation.items()},
                "mean_cost": _number(self.mean_cost)}

    def to_markdown(self) -> str:
        rows = [f"**{self.label}** ({self.trials} trials): predicted P(success) "
                f"{self.predicted_success:.3f}, measured {self.measured_success:.3f}", "",
                "| parameter | planned ± predicted std | measured mean ± std | std ratio |",
                "|---|---|---|---|"]
        for i, name in enumerate(PARAMETER_NAMES):
            unit = PARAMETER_UNITS[name]
            shown = "s_n (signed)" if name == "s_n" else name
            rows.append(f"| {shown} | {self.planned_mean[i]:.3f} ± {self.predicted_std[i]:.3f}"
                        f" {unit} | {self.measured_mean[i]:.3f} ± {self.measured_std[i]:.3f} "
                        f"{unit} | {self.measured_std[i] / self.predicted_std[i]:.2f} |")
        rows += ["", S_N_QUANTITY, "",
                 "| constraint | predicted violation rate | measured violation rate |",
                 "|---|---|---|"]
        for name in CONSTRAINT_NAMES:
            measured = self.measured_violation.get(name, math.nan)
            shown = "not measured" if math.isnan(measured) else f"{measured:.3f}"
            rows.append(f"| {name} | {self.predicted_violation[name]:.3f} | {shown} |")
        return "\n".join(rows) + "\n"


def _number(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)


def _as_array(parameters: SutureParameters) -> np.ndarray:
    return np.array([getattr(parameters, n) for n in PARAMETER_NAMES], dtype=float)


def calibrate(label: str, predicted: Sequence[PredictedTrial],
              measured: Sequence[SutureParameters | None],
              margins: Sequence[dict[str, float]], costs: Sequence[float] = ()) -> Calibration:
    """Predicted against measured over trials (``measured`` None: the trial was not measured;
    both sides with ``s_n`` signed, :func:`compared_parameters`). Measured std uses ddof = 1,
    as Table I."""
    values = np.array([_as_array(m) for m in measured if m is not None])
    violation = {}
    for name in MEASURED_CONSTRAINTS:
        known = np.array([m[name] for m in margins if not math.isnan(m[name])])
        violation[name] = float(np.mean(known < 0.0)) if known.size else math.nan
    known_all = [m for m in margins if not all(math.isnan(v) for v in m.values())]
    success = (float(np.mean([all(not v < 0.0 for v in m.values()) for m in known_all]))
               if known_all else math.nan)
    probability = {name: float(np.mean([1.0 - p.constraint_probability.get(name, 1.0)
                                        for p in predicted])) for name in CONSTRAINT_NAMES}
    return Calibration(
        label=label, trials=len(measured),
        planned_mean=np.mean([_as_array(p.parameters) for p in predicted], axis=0),
        predicted_std=np.mean([_as_array(p.std) for p in predicted], axis=0),
        measured_mean=values.mean(axis=0) if len(values) else np.full(6, math.nan),
        measured_std=values.std(axis=0, ddof=1) if len(values) > 1 else np.full(6, math.nan),
        predicted_success=float(np.mean([p.success_probability for p in predicted])),
        measured_success=success, predicted_violation=probability,
        measured_violation=violation,
        mean_cost=float(np.mean(costs)) if len(costs) else math.nan)


def write_calibration(calibrations: Sequence[Calibration], directory: Path | str,
                      stem: str = "calibration") -> dict[str, Path]:
    """``stem``.md, .json and a figure of predicted against measured spread."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = {"calibration_md": directory / f"{stem}.md",
             "calibration_json": directory / f"{stem}.json",
             "calibration_png": directory / f"{stem}.png"}
    paths["calibration_md"].write_text("\n".join(c.to_markdown() for c in calibrations))
    paths["calibration_json"].write_text(json.dumps([c.as_dict() for c in calibrations],
                                                    indent=2))
    plot_spread(calibrations, paths["calibration_png"])
    return paths


def plot_spread(calibrations: Sequence[Calibration], path: Path) -> Path:
    """Predicted against measured std of every parameter, one marker per run."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    markers = ("o", "s", "^", "D")
    for k, c in enumerate(calibrations):
        for ax, rows in zip(axes, ((0, 4), (1, 2, 3, 5)), strict=True):
            for i in rows:
                ax.plot(c.predicted_std[i], c.measured_std[i], markers[k % 4],
                        color=f"C{i}", label=f"{PARAMETER_NAMES[i]} ({c.label})", ms=7,
                        mfc="none" if k else None)
    for ax, unit in zip(axes, ("rad", "mm"), strict=True):
        top = max(max(ax.get_xlim()[1], ax.get_ylim()[1]), 1e-6)
        grid = np.array([0.0, top])
        ax.plot(grid, grid, "k-", lw=1, label="measured = predicted")
        ax.fill_between(grid, 0.7 * grid, 1.4 * grid, color="grey", alpha=0.15,
                        label="factor 0.7-1.4")
        ax.set_xlabel(f"predicted std ({unit})")
        ax.set_ylabel(f"measured std ({unit})")
        ax.legend(fontsize=6)
        ax.grid(alpha=0.3)
    fig.suptitle("Predicted against measured spread (filled: first run, open: second)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path

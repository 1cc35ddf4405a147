"""Wound files (YAML/JSON, SI) in, wound plans out: a JSON-ready dict and a text report."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from suture_planner.core.data_files import read_data_file
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import StitchPlan, WoundPlan
from suture_planner.core.wound_prediction import StitchPrediction
from suture_planner.ros.conversions import wound_from_mapping


def _number(value: float) -> float | None:
    """JSON-safe float: NaN and infinities become ``None``."""
    return float(value) if math.isfinite(value) else None


def load_wound_file(path: str | Path) -> Wound:
    """A wound description file (keys of docs/wound.md, SI units) as a Wound (mm)."""
    return wound_from_mapping(read_data_file(path, "wound"))


def _stitch_prediction(prediction: StitchPrediction | None) -> dict[str, Any]:
    """A stitch's predicted keys (mm, rad): ``success_probability``, ``predicted_std``
    {parameter: std}, ``constraint_probability`` {name: p}, ``along_line_std_mm``."""
    if prediction is None:
        return {"success_probability": None, "predicted_std": None,
                "constraint_probability": None, "along_line_std_mm": None}
    return {
        "success_probability": prediction.success_probability,
        "predicted_std": None if prediction.std is None else {
            k: _number(v) for k, v in prediction.std.as_dict().items()},
        "constraint_probability": dict(prediction.constraint_probability),
        "along_line_std_mm": _number(prediction.along_line_std),
    }


def _stitch_dict(stitch: StitchPlan, prediction: StitchPrediction | None) -> dict[str, Any]:
    frame = stitch.frame
    model = stitch.model
    return {
        "index": stitch.index,
        "arc_position_mm": stitch.site.arc_mm,
        "frame": {"origin_mm": frame[:3, 3].tolist(), "x_axis": frame[:3, 0].tolist(),
                  "y_axis": frame[:3, 1].tolist(), "z_axis": frame[:3, 2].tolist()},
        "feasible": stitch.feasible,
        "reachable": stitch.reachable,
        "reason": stitch.reason,
        "driver_arm": stitch.driver_arm or None,
        "driver_grasp": {"roll": stitch.driver_grasp.roll,
                         "flipped": stitch.driver_grasp.flipped},
        "receiver_grasp": {"roll": stitch.receiver_grasp.roll,
                           "flipped": stitch.receiver_grasp.flipped},
        "cost": _number(model.cost),
        "center_mm": {"s0": _number(model.center_mm[0]), "l0": _number(model.center_mm[1])},
        "parameters": None if model.parameters is None else {
            k: _number(v) for k, v in model.parameters.as_dict().items()},
        **_stitch_prediction(prediction),
    }


def _robust_dict(result: WoundPlan) -> dict[str, Any] | None:
    robust = result.robust
    if robust is None:
        return None
    return {"min_success": robust.min_success, "scope": robust.scope, "reached": robust.reached,
            "nominal_cost": _number(robust.nominal_cost),
            "nominal_success_probability": robust.nominal_success_probability,
            "nominal_min_stitch_probability": robust.nominal_min_stitch_probability,
            "expected_cost": _number(robust.expected_cost), "message": robust.message}


def wound_plan_to_dict(result: WoundPlan) -> dict[str, Any]:
    """The plan as plain JSON types (mm, rad); non-finite numbers become ``None``. With a
    prediction: the wound's ``success_probability`` (joint), ``spacing_std_mm`` per
    neighbouring pair, and each stitch's predicted keys; ``robust`` when robust."""
    needle = result.needle
    prediction = result.prediction
    stitch_predictions = ([None] * len(result.stitches) if prediction is None
                          else prediction.stitches)
    return {
        "success": result.success,
        "message": result.message,
        "frame_id": result.frame_id,
        "needle": None if needle is None else needle.as_dict(),
        "direction": result.direction,
        "stitches": [_stitch_dict(s, p) for s, p in zip(result.stitches, stitch_predictions,
                                                         strict=True)],
        "cost": _number(result.cost),
        "success_probability": None if prediction is None else prediction.success_probability,
        "independent_success_probability": None if prediction is None
        else prediction.independent_success_probability,
        "spacing_std_mm": None if prediction is None else list(prediction.spacing_std),
        "robust": _robust_dict(result),
        "elapsed_s": result.elapsed_s,
    }


def format_wound_report(result: WoundPlan) -> str:
    """A short human-readable report: the needle, then one line per stitch."""
    name = result.needle.name if result.needle is not None else "none"
    lines = [f"wound plan: {'executable' if result.success else 'NOT executable'}; needle "
             f"{name}; cost {result.cost:.4f}; travel "
             f"{'along' if result.direction > 0 else 'against'} the line "
             f"({result.elapsed_s * 1e3:.0f} ms)"]
    prediction = result.prediction
    if prediction is not None:
        spacing = ", ".join(f"{v:.3f}" for v in prediction.spacing_std) or "none"
        lines.append(f"P(every stitch succeeds) {prediction.success_probability:.3f} (product "
                     f"of the stitches' {prediction.independent_success_probability:.3f}); "
                     f"spacing error std {spacing} mm")
    if result.robust is not None:
        lines.append(result.robust.message)
    for number, stitch in enumerate(result.stitches):
        origin = ", ".join(f"{v:.1f}" for v in stitch.frame[:3, 3])
        status = (f"driver {stitch.driver_arm}, cost {stitch.model.cost:.4f}"
                  if stitch.reachable else stitch.reason)
        if prediction is not None and stitch.reachable:
            status += f", P(success) {prediction.stitches[number].success_probability:.3f}"
        roll = math.degrees(stitch.driver_grasp.roll)
        lines.append(f"  stitch {stitch.index} at {stitch.site.arc_mm:.1f} mm ({origin}) mm: "
                     f"{status}" + (f"; driver grasp roll {roll:.0f} deg"
                                    f"{', jaws swapped' if stitch.driver_grasp.flipped else ''}"
                                    if stitch.reachable else ""))
    return "\n".join(lines)

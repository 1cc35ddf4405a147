"""Human-readable report and JSON-ready dict of a :class:`~suture_planner.PlanResult`."""

from __future__ import annotations

import math
from typing import Any

from suture_planner.core.model import PARAMETER_NAMES, PARAMETER_UNITS
from suture_planner.core.optimizer import PlanResult
from suture_planner.core.paper import PAPER_TABLE_I


def _number(value: float) -> float | None:
    """JSON-safe float: NaN and infinities become ``None``."""
    return float(value) if math.isfinite(value) else None


def to_dict(result: PlanResult) -> dict[str, Any]:
    """The result as plain JSON types (mm, rad); non-finite numbers become ``None``."""
    needle = result.needle
    return {
        "feasible": result.feasible,
        "mode": result.mode,
        "cost": _number(result.cost),
        "message": result.message,
        "needle": None if needle is None else {
            "name": needle.name, "manufacturer": needle.manufacturer, "code": needle.code,
            "shape": needle.shape, "diameter_mm": needle.diameter_mm,
            "arc_length_mm": needle.arc_length_mm, "point_type": needle.point_type,
            "source": needle.source,
        },
        "center_mm": {"s0": _number(result.center_mm[0]), "l0": _number(result.center_mm[1])},
        "parameters": {k: _number(v) for k, v in result.parameters.as_dict().items()},
        "ideal": {k: _number(v) for k, v in result.ideal.as_dict().items()},
        "entry_point_mm": [_number(v) for v in result.entry_point_mm],
        "exit_point_mm": [_number(v) for v in result.exit_point_mm],
        "grasp_length_mm": _number(result.grasp_length_mm),
        "active_constraints": list(result.active_constraints),
        "constraint_margins": {k: _number(v) for k, v in result.constraint_margins.items()},
        "eliminated_by": dict(result.eliminated_by),
        "alternatives": [
            {"needle": a.needle.name, "shape": a.needle.shape,
             "diameter_mm": a.needle.diameter_mm, "cost": _number(a.cost),
             "center_mm": {"s0": _number(a.center_mm[0]), "l0": _number(a.center_mm[1])}}
            for a in result.alternatives
        ],
        "nearest_needles": [n.name for n in result.nearest_needles],
        "needles": [report.as_dict() for report in result.needle_reports],
        "tissue": {
            "tissue_angle": result.tissue.tissue_angle,
            "entry_exit_distance": result.tissue.entry_exit_distance,
            "wound_width": result.tissue.wound_width,
            "depth_target": result.tissue.depth_target,
        },
        "weights": vars(result.weights).copy(),
        "constraints": vars(result.constraints).copy(),
        "normalization": None if result.normalization is None
        else result.normalization.as_dict(),
        "stats": vars(result.stats).copy(),
        **uncertainty_dict(result),
    }


def uncertainty_dict(result: PlanResult) -> dict[str, Any]:
    """The prediction's keys: ``success_probability``, ``predicted_std`` {parameter: std},
    ``constraint_probability`` {name: p}, ``predicted_mean``, ``first_order``, ``robust``
    (``None`` where the plan carries no prediction)."""
    p = result.prediction
    if p is None:
        return {"success_probability": 0.0 if not result.feasible else None,
                "predicted_std": None, "constraint_probability": None, "predicted_mean": None,
                "first_order": None, "robust": None}
    robust = result.robust
    return {
        "success_probability": p.success_probability,
        "predicted_std": {k: _number(v) for k, v in p.std.as_dict().items()},
        "constraint_probability": dict(p.constraint_probability),
        "predicted_mean": {k: _number(v) for k, v in p.mean.as_dict().items()},
        "handoff_length_mm": {"mean": _number(p.handoff_length_mean),
                              "std": _number(p.handoff_length_std)},
        "first_order": {
            "success_probability": p.first_order.success_probability,
            "predicted_std": {k: _number(v) for k, v in p.first_order.std.as_dict().items()},
            "constraint_probability": dict(p.first_order.constraint_probability)},
        "prediction": {"samples": p.samples, "seed": p.seed, "note": p.note},
        "robust": None if robust is None else {
            "min_success": robust.min_success, "reached": robust.reached,
            "nominal_cost": _number(robust.nominal_cost),
            "nominal_success_probability": robust.nominal_success_probability,
            "nominal_expected_cost": _number(robust.nominal_expected_cost),
            "expected_cost": _number(robust.expected_cost), "message": robust.message},
    }


def format_prediction(result: PlanResult) -> list[str]:
    """Report lines of the prediction: P(success), spread per parameter, weak constraints."""
    p = result.prediction
    if p is None:
        return []
    lines = ["", f"Predicted under the error model ({p.samples} draws, seed {p.seed}): "
                 f"P(success) = {p.success_probability:.3f} (first order "
                 f"{p.first_order.success_probability:.3f})",
             f"{'parameter':<10}{'mean':>10}{'std':>10}{'std (1st)':>11}  unit"]
    for name in PARAMETER_NAMES:
        lines.append(f"{name:<10}{getattr(p.mean, name):>10.3f}{getattr(p.std, name):>10.3f}"
                     f"{getattr(p.first_order.std, name):>11.3f}  {PARAMETER_UNITS[name]}")
    lines.append("(s_n: the signed centre offset s0, + toward the entry side)")
    weak = {k: v for k, v in p.constraint_probability.items() if v < 1.0}
    lines.append("Constraint probabilities below 1: " + (", ".join(
        f"{k} {v:.3f}" for k, v in weak.items()) or "none"))
    lines.append(f"Hand-off length (tail side): {p.handoff_length_mean:.2f} +- "
                 f"{p.handoff_length_std:.2f} mm; {p.note}")
    if result.robust is not None:
        r = result.robust
        lines.append(f"Robust choice (min_success {r.min_success:g}): "
                     + ("reached" if r.reached else "NOT reached, most probable plan")
                     + f"; cost {result.cost:.4f} vs nominal {r.nominal_cost:.4f} "
                     f"(P {r.nominal_success_probability:.3f}); expected cost "
                     f"{r.expected_cost:.4f} vs {r.nominal_expected_cost:.4f}")
    return lines


def format_report(result: PlanResult, max_alternatives: int = 5) -> str:
    """Plain-text report: needle, parameters vs ideal, constraints, alternatives."""
    lines = [f"Suture plan ({result.mode} mode): "
             + ("feasible" if result.feasible else "INFEASIBLE"), result.message, ""]
    tissue = result.tissue
    lines.append(f"Tissue: gamma = {tissue.tissue_angle:.4f} rad, l_io = "
                 f"{tissue.entry_exit_distance:g} mm, w_w = {tissue.wound_width:g} mm, "
                 f"target depth = {tissue.depth_target:g} mm")
    if result.feasible and result.needle is not None:
        n = result.needle
        lines += [
            f"Needle: {n.name} ({n.manufacturer}) shape {n.shape:g}, arc {n.arc_length_mm:.2f}"
            f" mm, diameter {n.diameter_mm:.2f} mm",
            f"Centre: s0 = {result.center_mm[0]:.3f} mm, l0 = {result.center_mm[1]:.3f} mm; "
            f"grasp length l_g = {result.grasp_length_mm:.3f} mm; cost = {result.cost:.4f}",
            "",
            f"{'parameter':<10}{'planned':>12}{'ideal':>12}  unit",
        ]
        planned, ideal = result.parameters.as_dict(), result.ideal.as_dict()
        for name in PARAMETER_NAMES:
            lines.append(f"{name:<10}{planned[name]:>12.3f}{ideal[name]:>12.3f}  "
                         f"{PARAMETER_UNITS[name]}")
        lines += ["", "Active constraints: " + (", ".join(result.active_constraints) or "none")]
    lines.append("Candidates eliminated per constraint (coarse grid): " + ", ".join(
        f"{k}={v}" for k, v in result.eliminated_by.items()))
    if result.needle_reports:
        lines += ["", *_needle_lines(result)]
    elif result.alternatives:
        lines += ["", "Alternatives:"]
        for a in result.alternatives[:max_alternatives]:
            lines.append(f"  {a.needle.name:<40} cost {a.cost:.4f}  (s0 {a.center_mm[0]:.2f},"
                         f" l0 {a.center_mm[1]:.2f}) mm")
    if result.nearest_needles:
        lines.append("Nearest catalogue needles: "
                     + ", ".join(f"{n.name} ({n.diameter_mm:.1f} mm)"
                                 for n in result.nearest_needles))
    lines += format_prediction(result)
    stats = result.stats
    lines.append(f"\n{stats.candidates_evaluated} model evaluations, "
                 f"{stats.feasible_count} of {stats.grid_candidates} coarse candidates feasible,"
                 f" {stats.elapsed_s * 1e3:.1f} ms")
    return "\n".join(lines)


def _needle_lines(result: PlanResult) -> list[str]:
    """Every catalogue needle: the usable ones ranked with cost and feasible l0 interval,
    then each unusable one with the constraints that rule it out everywhere."""
    usable = sorted((r for r in result.needle_reports if r.feasible), key=lambda r: r.rank)
    unusable = [r for r in result.needle_reports if not r.feasible]
    lines = [f"Catalogue needles ({len(usable)} usable of {len(result.needle_reports)}):"]
    for r in usable:
        low, high = r.l0_interval_mm
        lines.append(f"  {r.rank:>3}. {r.needle.name:<36} cost {r.cost:.4f}  feasible l0 "
                     f"{low:.2f} .. {high:.2f} mm, |s0| <= {r.s0_interval_mm[1]:.2f} mm")
    for r in unusable:
        lines.append(f"   --  {r.needle.name:<36} unusable: at every position it fails "
                     + " or ".join(r.ruled_out_by))
    return lines


def paper_comparison(result: PlanResult) -> str:
    """Markdown table: Table I (desired, simulation) next to this planner's prediction."""
    rows = ["| parameter | desired (paper) | simulation (paper) | this planner | difference |",
            "|---|---|---|---|---|"]
    planned = result.parameters.as_dict()
    for name in PARAMETER_NAMES:
        desired = getattr(PAPER_TABLE_I.desired, name)
        simulated = getattr(PAPER_TABLE_I.simulation, name)
        unit = PARAMETER_UNITS[name]
        rows.append(f"| {name} | {desired:.2f} {unit} | {simulated:.2f} {unit} | "
                    f"{planned[name]:.2f} {unit} | {planned[name] - simulated:+.2f} {unit} |")
    return "\n".join(rows)

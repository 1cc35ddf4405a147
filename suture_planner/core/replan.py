"""The closed loop of a wound: measure each stitch, update the wound, replan the rest (no ROS).

After a stitch is executed, its achieved entry and exit points are measured from the tip path
(the forward kinematics of the measured joints, as the analysis measures a trial:
:func:`~suture_planner.core.measurement.measure` in the stitch's suture plane, plus the
tip's position along the wound line at the two crossings). :func:`replan_remaining` then

* places the next stitch ``spacing`` along the line from where the last stitch *landed*
  (its bite: the mid-point of the measured entry and exit), and each later one ``spacing``
  further, so the spacing holds from the measured stitch, not the planned one;
* estimates the bias seen so far: the mean of (landed bite - planned bite) over the executed
  stitches, along the line and across it, in each stitch's executed frame; the remaining
  stitches are aimed that much the other way (their executed frames shifted), so a systematic
  offset of the robot or of the registration does not repeat;
* replans the remaining stitches with the same needle and direction: the model placement at
  each new site's tissue, and the robot check (arms, grasps) as the wound planner does it.

Each replan carries its reason (the measured shift and the bias it corrects). See
docs/wound.md, "Closed loop".
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.measurement import Measurement, measure
from suture_planner.core.model import PlanningConstraints, SutureWeights, TissueGeometry
from suture_planner.core.reachability import RobotCell
from suture_planner.core.trajectory import TrajectoryOptions
from suture_planner.core.wound import StitchSite, Wound, stitch_frames, stitch_tissues
from suture_planner.core.wound_planner import (
    ModelStitch,
    StitchPlan,
    WoundPlan,
    needle_placement,
    serve_in_order,
)


@dataclass(frozen=True)
class StitchMeasurement:
    """Where an executed stitch landed: its entry and exit points in the wound's frame (mm),
    and the plane measurement they came from (None when given otherwise)."""

    index: int
    entry_mm: np.ndarray
    exit_mm: np.ndarray
    plane: Measurement | None = None

    @property
    def bite_mm(self) -> np.ndarray:
        """Mid-point of the measured entry and exit (mm, in the wound's frame)."""
        return 0.5 * (self.entry_mm + self.exit_mm)


def measure_stitch(stitch: StitchPlan, tip_path_mm: np.ndarray) -> StitchMeasurement:
    """Measure an executed stitch from its tip path (N, 3) in the wound's frame (mm)."""
    return measure_landing(stitch.index, stitch.frame, stitch.site.tissue, tip_path_mm)


def measure_landing(index: int, frame_mm: np.ndarray, tissue: TissueGeometry,
                    tip_path_mm: np.ndarray) -> StitchMeasurement:
    """Where a stitch planned in ``frame_mm`` (its executed wound frame, mm) landed, from its
    tip path (N, 3, mm, same parent frame): the plane measurement in that frame, and the tip's
    position along the line at the entry and exit crossings."""
    path = np.asarray(tip_path_mm, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3:
        raise InvalidInputError("tip_path", f"must be (N, 3) points, got shape {path.shape}")
    frame = np.asarray(frame_mm, dtype=float)
    local = (path - frame[:3, 3]) @ frame[:3, :3]  # in the executed frame
    plane = local[:, [0, 2]]
    measured = measure(tissue, plane)

    def crossing(k: int, point: np.ndarray) -> np.ndarray:
        step = plane[k + 1] - plane[k]
        fraction = float(np.clip(np.dot(point - plane[k], step) / max(
            float(np.dot(step, step)), 1e-12), 0.0, 1.0))
        along = local[k, 1] + fraction * (local[k + 1, 1] - local[k, 1])
        return frame[:3, :3] @ np.array([point[0], along, point[1]]) + frame[:3, 3]

    return StitchMeasurement(index, crossing(measured.entry_index, measured.entry_point),
                             crossing(measured.exit_index, measured.exit_point), measured)


def planned_bite_mm(stitch: StitchPlan) -> np.ndarray:
    """Where the plan puts a stitch's bite (mid-point of entry and exit), wound frame (mm)."""
    bite = 0.5 * (stitch.model.entry_point_mm + stitch.model.exit_point_mm)
    return stitch.frame[:3, :3] @ np.array([bite[0], 0.0, bite[1]]) + stitch.frame[:3, 3]


@dataclass(frozen=True)
class Replan:
    """The remaining stitches replanned after ``after`` (a stitch index) was measured.

    ``plan``: the remaining stitches (execution order), ``arcs_mm``: their new arc positions;
    ``bias_mm``: (across, along) mean landed-minus-planned bite of the stitches so far, in
    their executed frames, which the new frames correct; ``reason``: said in one line."""

    after: int
    plan: WoundPlan
    arcs_mm: np.ndarray
    bias_mm: np.ndarray
    reason: str

    @property
    def ok(self) -> bool:
        return self.plan.ok


def line_arc(wound: Wound, point: np.ndarray) -> float:
    """Arc position (mm) of the point of the wound line nearest ``point``."""
    starts, ends = wound.points_mm[:-1], wound.points_mm[1:]
    steps = ends - starts
    t = np.clip(np.einsum("ij,ij->i", point - starts, steps)
                / np.einsum("ij,ij->i", steps, steps), 0.0, 1.0)
    nearest = starts + t[:, None] * steps
    k = int(np.argmin(np.linalg.norm(nearest - point, axis=1)))
    return float(wound.arc_mm[k] + t[k] * np.linalg.norm(steps[k]))


def _bias(done: Sequence[StitchPlan], measured: Sequence[StitchMeasurement]) -> np.ndarray:
    """Mean (across, along) landed-minus-planned bite in the executed frames (mm)."""
    shifts = [stitch.frame[:3, :3].T @ (m.bite_mm - planned_bite_mm(stitch))
              for stitch, m in zip(done, measured, strict=True)]
    return np.mean(shifts, axis=0)[:2] if shifts else np.zeros(2)


def replan_remaining(wound: Wound, plan: WoundPlan, measured: Sequence[StitchMeasurement],
                     weights: SutureWeights | None = None,
                     constraints: PlanningConstraints | None = None,
                     cell: RobotCell | None = None,
                     trajectory_options: TrajectoryOptions | None = None) -> Replan:
    """The stitches of ``plan`` after the measured ones, replanned (module doc).

    ``measured``: the executed stitches' measurements, in execution order (the first ones of
    ``plan.stitches``). The spacing is the plan's (the wound's layout)."""
    started = time.perf_counter()
    count = len(measured)
    if not 1 <= count < len(plan.stitches):
        raise InvalidInputError("measured", f"must hold 1 to {len(plan.stitches) - 1} stitches "
                                            f"of the plan, got {count}")
    done = plan.stitches[:count]
    if [m.index for m in measured] != [s.index for s in done]:
        raise InvalidInputError("measured", "must be the plan's first stitches, in order")
    arcs = np.array([s.site.arc_mm for s in plan.stitches])
    step = arcs[count] - arcs[count - 1]  # signed: the direction of travel along the line
    landed = line_arc(wound, measured[-1].bite_mm)
    bias = _bias(done, measured)
    new_arcs = np.clip(landed + step * np.arange(1, len(plan.stitches) - count + 1), 0.0,
                       wound.length_mm)
    frames = stitch_frames(wound, new_arcs)
    tissues = stitch_tissues(wound, new_arcs)
    jobs = []
    for stitch, arc, frame, tissue in zip(plan.stitches[count:], new_arcs, frames, tissues,
                                          strict=True):
        site = StitchSite(stitch.site.index, float(arc), frame, tissue)
        turn = np.linalg.inv(stitch.site.frame) @ stitch.frame  # direction of travel ...
        turn[:3, 3] = 0.0  # ... without an earlier replan's aim
        executed = frame @ turn
        aimed = executed.copy()
        aimed[:3, 3] -= executed[:3, :3] @ np.array([bias[0], bias[1], 0.0])
        jobs.append((site, aimed, _placement(stitch.model, tissue, stitch.site.tissue,
                                             weights, constraints)))
    first = plan.stitches[count]
    stitches, checks = serve_in_order(jobs, cell or RobotCell(), trajectory_options,
                                      start=_start_from(plan.stitches[count - 1]))
    needle = plan.needle
    cost = float(sum(s.model.cost for s in stitches))
    failed = [s for s in stitches if not s.ok]
    reason = (f"after stitch {measured[-1].index}: it landed {landed - arcs[count - 1]:+.3f} mm "
              f"along the line from its plan; stitch {first.index} goes {abs(step):.3f} mm from "
              f"where it landed, aimed against the bias seen so far ({bias[0]:+.3f} mm across, "
              f"{bias[1]:+.3f} mm along)")
    message = reason + (f"; {len(failed)} stitch(es) cannot be served: " + "; ".join(
        f"stitch {s.index}: {s.reason}" for s in failed) if failed else "")
    result = WoundPlan(not failed, message, needle, tuple(stitches), cost, plan.direction,
                       plan.frame_id, time.perf_counter() - started, checks)
    return Replan(measured[-1].index, result, new_arcs, bias, reason)


def _placement(model: ModelStitch, tissue: TissueGeometry, planned: TissueGeometry,
               weights: SutureWeights | None, constraints: PlanningConstraints | None
               ) -> ModelStitch:
    """The planned placement where the tissue is unchanged; else the needle's optimum at the
    new site's tissue."""
    if tissue == planned or model.needle is None:
        return model
    return needle_placement(model.needle, tissue, weights or SutureWeights(),
                            constraints or model.constraints)


def _start_from(stitch: StitchPlan) -> dict[str, object]:
    """The last executed stitch's choices (arm and grasps), tried first for the next one."""
    if not stitch.ok:
        return {}
    receiver = "left" if stitch.driver_arm == "right" else "right"
    return {"driver": stitch.driver_arm, f"driver:{stitch.driver_arm}": stitch.driver_grasp,
            f"receiver:{receiver}": stitch.receiver_grasp}


def replace_remaining(plan: WoundPlan, replan: Replan) -> WoundPlan:
    """``plan`` with the stitches after ``replan.after`` replaced by the replanned ones."""
    kept = plan.stitches[:len(plan.stitches) - len(replan.plan.stitches)]
    stitches = (*kept, *replan.plan.stitches)
    cost = float(sum(s.model.cost for s in stitches))
    return replace(plan, stitches=stitches, cost=cost if math.isfinite(cost) else math.inf,
                   success=all(s.ok for s in stitches), prediction=None, robust=None,
                   message=replan.plan.message)

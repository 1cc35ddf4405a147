"""Benchmark: the prediction and robust plan of a whole wound, and one replan of its rest.

Prints figures; it is not a test. Median and p95 wall time (and CPU time) over N runs of, on
the 4-stitch straight wound (config/wound_straight.yaml) with the built-in catalogue:

* the nominal robot-aware wound plan (plan_wound) alone, for comparison;
* its joint prediction (10,000 draws per stitch, robot linearised at every stitch's driver);
* the robust wound plan, every stitch P(success) >= 0.9 (plan_wound_with_uncertainty);
* one replan of the 3 remaining stitches after the first was measured 1 mm off along the line
  (replan_remaining: new sites, the model placement and the robot check).

Targets (issue 28): robust plan <= 300 ms, one replan <= 50 ms (medians).

Usage: python bench/wound_robust_bench.py [--runs N]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from suture_planner.core.data_files import read_data_file
from suture_planner.core.paper import PAPER_CONSTRAINTS
from suture_planner.core.reachability import RobotCell
from suture_planner.core.replan import StitchMeasurement, replan_remaining
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import plan_wound
from suture_planner.core.wound_prediction import predict_wound
from suture_planner.core.wound_robust import plan_wound_with_uncertainty

WOUND_FILE = Path(__file__).resolve().parents[1] / "config" / "wound_straight.yaml"


def straight_wound() -> Wound:
    """config/wound_straight.yaml in mm (read without the ROS conversions)."""
    data = read_data_file(WOUND_FILE, "wound")
    return Wound(points_mm=np.array(data["points"]) * 1e3, normal=data["normal"],
                 tissue_angle=data["tissue_angle"],
                 entry_exit_distance_mm=data["entry_exit_distance"] * 1e3,
                 wound_width_mm=data["wound_width"] * 1e3, spacing_mm=data["spacing"] * 1e3,
                 end_margin_mm=data["end_margin"] * 1e3, frame_id=data["frame_id"])


def _times(run, runs: int) -> tuple[np.ndarray, np.ndarray]:
    wall, cpu = [], []
    for _ in range(runs):
        started, started_cpu = time.perf_counter(), time.process_time()
        run()
        wall.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    return 1e3 * np.array(wall), 1e3 * np.array(cpu)


def _row(label: str, times: tuple[np.ndarray, np.ndarray], target: float | None = None) -> str:
    wall, cpu = times
    verdict = ""
    if target is not None:
        verdict = f" (target <= {target:g} ms: {'met' if np.median(wall) <= target else 'MISSED'})"
    return (f"{label:<46} median {np.median(wall):8.1f} ms  p95 {np.percentile(wall, 95):8.1f} "
            f"ms  (CPU median {np.median(cpu):8.1f} ms)" + verdict)


def _one_mm_off(stitch) -> StitchMeasurement:
    """A measurement of ``stitch`` landed 1 mm along the line from its plan (the replan's
    input; the plane measurement is not used by the replan)."""
    origin = stitch.frame[:3, 3] + stitch.frame[:3, 1] * 1.0
    entry, exit_ = (stitch.frame[:3, :3] @ np.array([point[0], 0.0, point[1]]) + origin
                    for point in (stitch.model.entry_point_mm, stitch.model.exit_point_mm))
    return StitchMeasurement(stitch.index, entry, exit_, plane=None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()
    wound, cell = straight_wound(), RobotCell()
    common = dict(constraints=PAPER_CONSTRAINTS, cell=cell)
    nominal = plan_wound(wound, **common)  # warm: imports, Pinocchio model, caches
    robust = plan_wound_with_uncertainty(wound, robust=True, min_success=0.9, **common)
    measured = [_one_mm_off(nominal.stitches[0])]
    print(f"{time.strftime('%Y-%m-%d %H:%M')}, Python {platform.python_version()}, numpy "
          f"{np.__version__}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} "
          f"(shared machine: figures are under load)")
    print(_row("nominal wound plan (plan_wound)", _times(lambda: plan_wound(wound, **common),
                                                         args.runs)))
    print(_row("joint prediction, 10,000 draws per stitch",
               _times(lambda: predict_wound(nominal), args.runs)))
    print(_row("robust wound plan, every stitch P >= 0.9",
               _times(lambda: plan_wound_with_uncertainty(wound, robust=True, min_success=0.9,
                                                          **common), args.runs), 300.0))
    print(_row("one replan of the 3 remaining stitches",
               _times(lambda: replan_remaining(wound, nominal, measured, **common), args.runs),
               50.0))
    replanned = replan_remaining(wound, nominal, measured, **common)
    print(f"robust: {robust.robust.message}")
    print(f"replan: {replanned.reason}; {'served' if replanned.ok else replanned.plan.message}")
    prediction = robust.prediction
    print(f"robust plan's P(every stitch) {prediction.success_probability:.3f}, stitches "
          + ", ".join(f"{s.success_probability:.3f}" for s in prediction.stitches)
          + f"; spacing std {', '.join(f'{v:.3f}' for v in prediction.spacing_std)} mm")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

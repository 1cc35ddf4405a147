"""Benchmark: whole-wound prediction against the mock Raven II, open loop and replanned.

Prints figures; it is not a test. Runs ``--trials`` wound trials of the straight example
(config/wound_straight.yaml) on the mock driver open loop, then the same seeds with
``--replan``: every trial's driver gets its seeded constant joint offsets (a systematic error
per arm and trial) and sensor noise. The planner predicts with the robot part of the error
model only (the tissue and grasp terms set to 0), because wound trials inject no tissue or
grasp errors. Then, from the bags (wound_outcome.py): per stitch, predicted P(success)
against the measured rate and its binomial standard error; P(every stitch); the spacing
error std predicted against measured per neighbouring pair; open loop against replanned.

Targets (issue 28, with 32 trials): per-stitch success within two standard errors; spacing std
measured/predicted in [0.7, 1.4]; --replan at least halves the spacing error std and keeps the
per-stitch success.

Usage: python bench/wound_calibration_bench.py --out DIR [--trials N] [--seed S]
(a kind whose directory exists under DIR is analysed again from its bags, not run again)
"""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.run import TrialOptions
from suture_planner.apps.trials.wound_outcome import compare, read_wound_trial
from suture_planner.apps.trials.wound_trial import run_wound_trials
from suture_planner.apps.wound_report import load_wound_file
from suture_planner.core.error_model import ErrorModel

WOUND_FILE = Path(__file__).resolve().parents[1] / "config" / "wound_straight.yaml"
FAST = {"angular_speed": math.radians(60.0), "approach_speed": 0.02, "handoff_dwell": 0.5}


def robot_only() -> ErrorModel:
    return replace(ErrorModel.zero(), joint_offset_std=ErrorModel().joint_offset_std,
                   joint_noise_std=ErrorModel().joint_noise_std)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--trials", type=int, default=32)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    wound = load_wound_file(WOUND_FILE)
    base = TrialOptions(trials=args.trials, seed=args.seed, error_model=robot_only(), **FAST)
    started = time.strftime("%Y-%m-%d %H:%M")
    kinds = {}
    for label, replan in (("open loop", False), ("replanned", True)):
        out = args.out / label.replace(" ", "_")
        if out.exists():  # recorded by an earlier run of this bench: analysed again
            bags = sorted(out.glob("trial_*"))
            print(f"{label}: reusing the {len(bags)} bags in {out}")
        else:
            bags = run_wound_trials(replace(base, replan=replan), wound, out, Progress())
        trials = [t for t in (read_wound_trial(b) for b in bags) if t is not None]
        kinds[label] = compare(trials, label)
        print(f"{label}: {len(trials)} of {args.trials} wound trials completed and measured")
    print(f"{started}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    for comparison in kinds.values():
        if comparison is None:
            continue
        print(comparison.to_markdown())
        n = comparison.trials
        within = [abs(m - p) <= 2 * math.sqrt(max(p * (1 - p), 1e-12) / n) for p, m in zip(
            comparison.predicted_stitch_success, comparison.measured_stitch_success,
            strict=True)]
        ratio = comparison.measured_spacing_std_mm / comparison.predicted_spacing_std_mm
        print(f"{comparison.label}: per-stitch success within two standard errors for "
              f"{sum(within)} of {len(within)} stitches; spacing std measured/predicted "
              + ", ".join(f"{r:.2f}" for r in ratio))
    open_loop, replanned = kinds.get("open loop"), kinds.get("replanned")
    if open_loop is not None and replanned is not None:
        reduction = open_loop.measured_spacing_std_mm / replanned.measured_spacing_std_mm
        print("spacing error std, open loop / replanned per pair: "
              + ", ".join(f"{r:.2f}" for r in reduction)
              + f"; per-stitch success open loop {np.round(open_loop.measured_stitch_success, 3)}"
                f", replanned {np.round(replanned.measured_stitch_success, 3)}")


if __name__ == "__main__":
    main()

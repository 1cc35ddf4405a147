"""Benchmark: the prediction of one plan and the robust plan of the paper's case.

Prints figures; it is not a test. Median and p95 wall time over N runs of:

* the Monte Carlo prediction of the paper's nominal CTX plan (10,000 draws, default error model;
  the robot's linearisation is cached per plan, its first computation is timed separately);
* the first-order estimate alone;
* ``plan(..., robust=True)`` of the paper's case from a cold start (normalisation cache and
  robot linearisation cleared every run), and the nominal ``plan`` alone for comparison.

Targets (issue 15): prediction <= 50 ms, robust plan <= 250 ms.

Usage: python bench/robust_bench.py [--runs N]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from suture_planner import plan
from suture_planner.core import robot_error
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.optimizer import clear_cache
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.prediction import first_order, predict, stitch_of


def _times(run, runs: int, before=None) -> np.ndarray:
    times = []
    for _ in range(runs):
        if before is not None:
            before()
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return 1e3 * np.array(times)


def _row(label: str, ms: np.ndarray, target: float | None = None) -> str:
    verdict = ""
    if target is not None:
        verdict = f" (target <= {target:g} ms: {'met' if np.median(ms) <= target else 'MISSED'})"
    return (f"{label:<44} median {np.median(ms):7.2f} ms  p95 {np.percentile(ms, 95):7.2f} ms"
            + verdict)


def _cold() -> None:
    clear_cache()
    robot_error._CACHE.clear()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    args = parser.parse_args()
    model = ErrorModel()
    nominal = plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS)
    predict(nominal, model)  # warm: imports, Pinocchio model, caches
    stitch, _ = stitch_of(nominal, model)
    print(f"Python {platform.python_version()}, numpy {np.__version__}, "
          f"load average {os.getloadavg()[0]:.2f} (shared machine: figures are under load)")
    print(_row("robot linearisation (IK + FK, once per plan)",
               _times(lambda: stitch_of(nominal, model), args.runs, robot_error._CACHE.clear)))
    print(_row("prediction, 10,000 draws (Monte Carlo + 1st)",
               _times(lambda: predict(nominal, model), args.runs), 50.0))
    print(_row("first-order estimate alone", _times(lambda: first_order(stitch, model),
                                                    args.runs)))
    print(_row("nominal plan, cold", _times(lambda: plan(PAPER_TISSUE), args.runs, _cold)))
    robust = plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS, robust=True)
    print(_row("robust plan of the paper's case, cold",
               _times(lambda: plan(PAPER_TISSUE, constraints=PAPER_CONSTRAINTS, robust=True),
                      args.runs, _cold), 250.0))
    print(f"robust plan: {robust.message}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

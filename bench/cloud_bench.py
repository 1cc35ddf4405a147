"""Benchmark: the wound read from random phantom clouds against their truth (issue 27).

Prints figures; it is not a test. On N random phantoms (gamma in [100, 180] deg, w_w in [2, 8]
mm, straight lines and arcs of 30-100 mm radius, 15-30 mm long, noise 0.2 mm, 5 % outliers,
50,000 points, a camera tilted 0-30 deg from the normal at a random azimuth):

* gamma and w_w error per station along the line (median, p95);
* line: RMS distance of the estimated stitch origins (the wound file's points) from the true
  ones, and of the edges' midpoint line from the true one (median, p95 over phantoms);
* normal error per station (median, p95);
* the needle planned (catalogue mode) from the estimate's mean gamma and w_w equals the one
  planned from the truth (share of phantoms);
* time of one estimate of a 100,000-point cloud (median over runs), wall and CPU;
* calibration: the std of error / reported std, per station, for gamma and w_w.

Targets: gamma <= 1 deg median, <= 3 deg p95; w_w <= 0.15 mm median, <= 0.4 mm p95; line <=
0.3 mm RMS; normal <= 2 deg; same needle >= 95 %; 100k points <= 150 ms; calibration in
[0.7, 1.4]. ``--noise-plot FILE.png`` also sweeps the noise and draws error against noise.

Usage: python bench/cloud_bench.py [--quick] [--phantoms N] [--noise-plot FILE.png]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from datetime import date

import numpy as np
from scipy.spatial import cKDTree

from suture_planner import plan
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import TissueGeometry
from suture_planner.core.perception.phantom import PhantomSpec, make_phantom
from suture_planner.core.perception.wound_estimate import estimate_wound


def random_spec(rng: np.random.Generator, seed: int, noise: float = 0.2,
                points: int = 50_000) -> PhantomSpec:
    curved = rng.uniform() < 0.5
    radius = float(rng.uniform(30, 100) * rng.choice((-1, 1))) if curved else None
    return PhantomSpec(
        tissue_angle=math.radians(rng.uniform(100, 180)), wound_width_mm=rng.uniform(2, 8),
        length_mm=rng.uniform(15, 30), line_radius_mm=radius, noise_mm=noise,
        outlier_fraction=0.05, point_count=points, camera_tilt=math.radians(rng.uniform(0, 30)),
        camera_azimuth=rng.uniform(0, 2 * math.pi), seed=seed)


def _needle(gamma: float, width: float, l_io: float) -> str | None:
    try:
        result = plan(TissueGeometry(min(gamma, math.pi), l_io, width))
    except InvalidInputError:
        return "invalid"
    return result.needle.name if result.ok else None


def measure(spec: PhantomSpec, needles: bool = True) -> dict | None:
    phantom = make_phantom(spec)
    estimate = estimate_wound(phantom.points_mm, phantom.truth.frame_id,
                              spec.entry_exit_distance_mm)
    if not estimate.ok:
        return {"failed": estimate.reason}
    truth = phantom.truth
    line_distance, nearest = cKDTree(truth.line_mm).query(estimate.line_mm)
    points_error = np.linalg.norm(estimate.wound.points_mm - truth.points_mm[nearest], axis=1)
    cosine = np.clip(np.einsum("ij,ij->i", estimate.normal, truth.normal[nearest]), -1, 1)
    result = {
        "gamma": estimate.tissue_angle - truth.tissue_angle[nearest],
        "gamma_std": estimate.tissue_angle_std_k,
        "width": estimate.wound_width_mm - truth.wound_width_mm[nearest],
        "width_std": estimate.wound_width_std_k_mm,
        "points_rms": float(np.sqrt(np.mean(points_error ** 2))),
        "line_rms": float(np.sqrt(np.mean(line_distance ** 2))),
        "normal": np.degrees(np.arccos(cosine)),
    }
    if needles:
        l_io = spec.entry_exit_distance_mm
        result["same_needle"] = (
            _needle(float(np.mean(estimate.tissue_angle)),
                    float(np.mean(estimate.wound_width_mm)), l_io)
            == _needle(float(np.mean(truth.tissue_angle)),
                       float(np.mean(truth.wound_width_mm)), l_io))
    return result


def _stats(label: str, values: np.ndarray, unit: str, target: tuple[float, float] | None
           ) -> str:
    median, p95 = np.median(values), np.percentile(values, 95)
    verdict = ""
    if target is not None:
        met = median <= target[0] and p95 <= target[1]
        verdict = (f"  (targets <= {target[0]:g} / {target[1]:g}: "
                   f"{'met' if met else 'MISSED'})")
    return f"{label:<34} median {median:7.3f} {unit}  p95 {p95:7.3f} {unit}{verdict}"


def run_phantoms(count: int, seed: int, noise: float = 0.2, needles: bool = True) -> list:
    rng = np.random.default_rng(seed)
    return [measure(random_spec(rng, seed * 10_000 + k, noise), needles) for k in range(count)]


def report(results: list) -> None:
    failed = [r["failed"] for r in results if "failed" in r]
    good = [r for r in results if "failed" not in r]
    print(f"phantoms: {len(results)}, wound found in {len(good)}"
          + (f"; not found: {sorted(set(failed))}" if failed else ""))
    gamma = np.degrees(np.abs(np.concatenate([r["gamma"] for r in good])))
    width = np.abs(np.concatenate([r["width"] for r in good]))
    print(_stats("gamma error per station", gamma, "deg", (1.0, 3.0)))
    print(_stats("w_w error per station", width, "mm ", (0.15, 0.4)))
    print(_stats("stitch origins RMS per phantom", np.array([r["points_rms"] for r in good]),
                 "mm ", (0.3, 0.3)))
    print(_stats("edge midline RMS per phantom", np.array([r["line_rms"] for r in good]),
                 "mm ", None))
    print(_stats("normal error per station", np.concatenate([r["normal"] for r in good]),
                 "deg", (2.0, 2.0)))
    if good and "same_needle" in good[0]:
        same = np.mean([r["same_needle"] for r in good])
        print(f"{'same needle as from the truth':<34} {100 * same:6.1f} %  (target >= 95 %: "
              f"{'met' if same >= 0.95 else 'MISSED'})")
    for name, key in (("gamma", "gamma"), ("w_w", "width")):
        z = np.concatenate([r[key] / r[f"{key}_std"] for r in good])
        spread = float(np.std(z))
        print(f"{'calibration std(error/std) ' + name:<34} {spread:7.3f}  (target in [0.7, "
              f"1.4]: {'met' if 0.7 <= spread <= 1.4 else 'MISSED'}; mean {np.mean(z):+.2f})")


def time_estimate(runs: int) -> None:
    """Wall and CPU time of one estimate of 100,000 points (CPU time is what a loaded machine
    does not inflate: the estimator runs on one core)."""
    rng = np.random.default_rng(7)
    wall, cpu = [], []
    for k in range(runs):
        phantom = make_phantom(random_spec(rng, 900 + k, points=100_000))
        started, started_cpu = time.perf_counter(), time.process_time()
        estimate_wound(phantom.points_mm, "raven_base")
        wall.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    for label, times in (("wall", wall), ("CPU", cpu)):
        median = 1e3 * float(np.median(times))
        print(f"{'estimate of 100,000 points, ' + label:<34} median {median:7.1f} ms  p95 "
              f"{1e3 * np.percentile(times, 95):7.1f} ms  (target <= 150 ms: "
              f"{'met' if median <= 150 else 'MISSED'})")


def noise_plot(path: str, count: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = (0.05, 0.1, 0.2, 0.3, 0.5)
    rows = []
    for noise in levels:
        good = [r for r in run_phantoms(count, 3, noise, needles=False) if "failed" not in r]
        rows.append((np.median(np.degrees(np.abs(np.concatenate([r["gamma"] for r in good])))),
                     np.median(np.abs(np.concatenate([r["width"] for r in good]))),
                     np.median([r["points_rms"] for r in good])))
        print(f"noise {noise:.2f} mm: gamma {rows[-1][0]:.2f} deg, w_w {rows[-1][1]:.3f} mm, "
              f"line {rows[-1][2]:.3f} mm (median over {len(good)} of {count})")
    rows = np.array(rows)
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.5))
    left.plot(levels, rows[:, 0], "o-")
    left.set_xlabel("noise (mm, 1 sigma)")
    left.set_ylabel("gamma error, median (deg)")
    right.plot(levels, rows[:, 1], "o-", label="w_w")
    right.plot(levels, rows[:, 2], "s-", label="stitch line RMS")
    right.set_xlabel("noise (mm, 1 sigma)")
    right.set_ylabel("error, median (mm)")
    right.legend()
    figure.suptitle(f"{count} random phantoms per noise level, 5 % outliers, 50,000 points")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f"plot: {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phantoms", type=int, default=200)
    parser.add_argument("--quick", action="store_true", help="20 phantoms, 5 timing runs")
    parser.add_argument("--noise-plot", metavar="FILE.png")
    args = parser.parse_args()
    count = 20 if args.quick else args.phantoms
    print(f"cloud_bench: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"load {os.getloadavg()[0]:.1f}, {date.today()}")
    report(run_phantoms(count, 1))
    time_estimate(5 if args.quick else 20)
    if args.noise_plot:
        noise_plot(args.noise_plot, 10 if args.quick else 30)


if __name__ == "__main__":
    main()

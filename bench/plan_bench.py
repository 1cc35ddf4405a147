"""Benchmark: full plan (continuous + whole catalogue) vs a dense numpy brute force.

Prints figures; it is not a test. For each geometry: median and p95 wall and CPU
(``time.process_time``) time of a cold full plan (normalisation cache cleared each run) over N
runs, model evaluations per second, and a brute force of the same cost function (same model,
same normalisation) that reaches 0.01 mm:

* catalogue: every needle on a 0.01 mm (s0, l0) grid over the whole position domain;
* continuous: a global grid of ~1e8 candidates (chunked), then a 0.01 mm local grid around
  the best global point of each shape.

The catalogue is the built-in one; ``--grown`` adds needles of the size the built-in
catalogue is growing to (about 19 needles, 1/2 and 3/8 circle, arc lengths 6-85 mm; the shapes
are assigned for timing only, they are not catalogue data); ``--pad-to N`` adds synthetic
needles (the four shapes, diameters spread over 10-77 mm) up to N needles. ``--timing-only``
skips the brute force. The script runs unchanged on older versions of the planner, so two
versions can be timed back to back on the same machine state.

Usage: python bench/plan_bench.py [--quick] [--runs N] [--grown] [--pad-to N] [--timing-only]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np

from suture_planner import NeedleSpec, TissueGeometry, load_catalog, plan
from suture_planner.core.model import STANDARD_SHAPES, evaluate
from suture_planner.core.optimizer import clear_cache
from suture_planner.core.paper import PAPER_TISSUE

GEOMETRIES = {
    "paper (4pi/5, 16, 5.5)": PAPER_TISSUE,
    "flat (pi, 16, 5.5)": TissueGeometry(math.pi, 16.0, 5.5),
    "steep (pi/2, 12, 3)": TissueGeometry(math.pi / 2, 12.0, 3.0),
    "wide (0.9pi, 24, 8)": TissueGeometry(0.9 * math.pi, 24.0, 8.0),
    "small (0.7pi, 8, 2)": TissueGeometry(0.7 * math.pi, 8.0, 2.0),
    "shallow depth (0.8pi, 16, 5.5, d=5)": TissueGeometry(0.8 * math.pi, 16.0, 5.5, 5.0),
}


#: (shape, arc length mm) pairs of the size and spread of the grown catalogue (timing only).
GROWN_PAIRS = ((0.5, 17.0), (0.375, 6.0), (0.5, 25.9), (0.375, 21.8), (0.5, 18.5),
               (0.375, 36.4), (0.5, 39.9), (0.5, 85.0), (0.375, 22.0), (0.5, 26.0),
               (0.375, 37.0), (0.5, 48.0), (0.375, 39.0), (0.5, 19.0), (0.375, 38.0))


def padded_catalog(size: int, grown: bool = False) -> list[NeedleSpec]:
    """The built-in catalogue (plus the grown-size pairs) plus synthetic needles up to
    ``size`` needles."""
    needles = list(load_catalog())
    if grown:
        needles += [NeedleSpec(f"grown {shape} x {length} mm", "(bench)", shape, length)
                    for shape, length in GROWN_PAIRS]
    extra = max(0, size - len(needles))
    for k, d_c in enumerate(np.linspace(10.0, 77.0, extra)):
        shape = STANDARD_SHAPES[k % len(STANDARD_SHAPES)]
        needles.append(NeedleSpec(f"synthetic {k}", "(bench)", shape,
                                  round(math.pi * shape * float(d_c), 1)))
    return needles


def cost_of(result, s0, l0, d_c, a_n):
    """The planner's cost function, recomputed from the model (inf where infeasible)."""
    ev = evaluate(result.tissue, result.constraints, s0, l0, d_c, a_n)
    lo, hi = result.normalization.minimum, result.normalization.maximum
    w = result.weights.as_array()
    dev = ev.deviations(result.tissue)
    span = np.where(hi > lo, hi - lo, np.inf)
    cost = sum(w[i] * (dev[i] - lo[i]) / span[i] for i in range(6))
    return np.where(ev.feasible, cost, np.inf)


def brute_catalog(result, needles, step=0.01):
    l_io = result.tissue.entry_exit_distance
    s0 = np.arange(-l_io / 2, l_io / 2 + 1e-9, step)
    l0 = np.arange(-l_io, 2 * l_io + 1e-9, step)
    best, count = math.inf, 0
    for needle in needles:
        for chunk in np.array_split(l0, max(1, l0.size // 400)):
            c = cost_of(result, s0[None, :], chunk[:, None], needle.diameter_mm, needle.shape)
            count += c.size
            best = min(best, float(c.min()))
    return best, count


def brute_continuous(result, target, step=0.01):
    """Global grid of ~target candidates, then a 0.01 mm grid around each shape's best."""
    tissue, domain = result.tissue, result.domain
    l_io = tissue.entry_exit_distance
    n = round((target / len(domain.shapes) / 12.0) ** (1 / 3))
    s0 = np.linspace(-l_io / 2, l_io / 2, n)
    l0 = np.linspace(-l_io, 2 * l_io, 3 * n)
    d = np.linspace(domain.diameter_min, domain.diameter_max, 4 * n)
    count, best = 0, math.inf
    for a in domain.shapes:
        best_a, arg = math.inf, None
        for chunk in np.array_split(d, max(1, d.size // 8)):
            c = cost_of(result, s0[None, None, :], l0[None, :, None], chunk[:, None, None], a)
            count += c.size
            k = int(np.argmin(c))
            if c.flat[k] < best_a:
                i, j, m = np.unravel_index(k, c.shape)
                best_a, arg = float(c.flat[k]), (s0[m], l0[j], chunk[i])
        if arg is None:
            continue
        cells = (s0[1] - s0[0], l0[1] - l0[0], d[1] - d[0])
        lower, upper = domain.bounds(tissue)  # the local grid stays inside the domain
        axes = [np.clip(np.arange(v - h, v + h + 1e-12, step), lo, hi)
                for v, h, lo, hi in zip(arg, cells, lower, upper, strict=True)]
        for chunk in np.array_split(axes[2], max(1, axes[2].size // 20)):
            c = cost_of(result, axes[0][None, None, :], axes[1][None, :, None],
                        chunk[:, None, None], a)
            count += c.size
            best_a = min(best_a, float(c.min()))
        best = min(best, best_a)
    return best, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1e7 global brute force, 10 runs")
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--pad-to", type=int, default=0,
                        help="add synthetic needles up to this catalogue size")
    parser.add_argument("--grown", action="store_true",
                        help="add needles up to the grown catalogue's size (19)")
    parser.add_argument("--timing-only", action="store_true", help="skip the brute force")
    args = parser.parse_args()
    runs = args.runs or (10 if args.quick else 50)
    target = 1e7 if args.quick else 1e8
    builtin = len(load_catalog())
    needles = padded_catalog(args.pad_to, args.grown)
    print(f"machine: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, numpy {np.__version__}; {runs} runs, "
          f"{len(needles)} catalogue needles ({builtin} built-in, "
          f"{len(needles) - builtin} added), brute-force target {target:.0e}")
    medians, cpu_medians = [], []
    for label, tissue in GEOMETRIES.items():
        wall, cpu, evaluations = [], [], 0
        for _ in range(runs):
            clear_cache()
            t0, c0 = time.perf_counter(), time.process_time()
            cont = plan(tissue, mode="continuous", catalog=needles)
            cat = plan(tissue, mode="catalog", catalog=needles)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            evaluations = cont.stats.candidates_evaluated + cat.stats.candidates_evaluated
        median = np.median(wall)
        medians.append(median)
        cpu_medians.append(np.median(cpu))
        print(f"\n{label}: full plan wall median {median * 1e3:.1f} ms, p95 "
              f"{np.percentile(wall, 95) * 1e3:.1f} ms; CPU median {np.median(cpu) * 1e3:.1f} "
              f"ms, p95 {np.percentile(cpu, 95) * 1e3:.1f} ms; "
              f"{evaluations / median / 1e6:.2f} M evaluations/s")
        if args.timing_only:
            continue
        if not (cont.feasible and cat.feasible):
            print(f"  infeasible: {cont.message} | {cat.message}")
            continue
        t0 = time.perf_counter()
        bc, nc = brute_continuous(cont, target)
        bk, nk = brute_catalog(cat, needles)
        brute_time = time.perf_counter() - t0
        print(f"  continuous: planner {cont.cost:.6f} ({cont.needle.name}) vs brute {bc:.6f}"
              f"  {'OK' if cont.cost <= bc + 1e-9 else 'WORSE'}")
        print(f"  catalogue:  planner {cat.cost:.6f} ({cat.needle.name}) vs brute {bk:.6f}"
              f"  {'OK' if cat.cost <= bk + 1e-9 else 'WORSE'}")
        print(f"  brute force: {nc + nk:.3g} candidates in {brute_time:.1f} s -> planner "
              f"{brute_time / median:.0f}x faster")
    print(f"\nmedian of the geometries' medians: wall {np.median(medians) * 1e3:.1f} ms, CPU "
          f"{np.median(cpu_medians) * 1e3:.1f} ms (CPU time is the figure to compare on a "
          f"loaded machine)")


if __name__ == "__main__":
    main()

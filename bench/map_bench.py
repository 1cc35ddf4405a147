"""Benchmark: a 40 x 40 needle selection map of the built-in catalogue, and its agreement
with plan().

Prints figures; it is not a test. Times the default map of ``suture-map`` (tissue angle
60-180 deg x entry-exit distance 4-40 mm, wound width 5.5 mm), wall and CPU
(``time.process_time``), with and without the close races settled by ``plan()``; then, on a
coarser sweep, how often the sweep's own winner equals ``plan()``'s.

Usage: python bench/map_bench.py [--runs N] [--check N]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from suture_planner import TissueGeometry, plan
from suture_planner.core.selection_map import selection_map

ANGLES = np.radians(np.linspace(60.0, 180.0, 40))
DISTANCES = np.linspace(4.0, 40.0, 40)
WOUND_WIDTH = 5.5


def timed_map(settle: bool) -> tuple[float, float, int]:
    wall, cpu = time.perf_counter(), time.process_time()
    result = selection_map(ANGLES, DISTANCES, [WOUND_WIDTH], settle_close_races=settle)
    return (time.perf_counter() - wall, time.process_time() - cpu,
            int(result.settled_by_planner.sum()))


def agreement(size: int) -> tuple[int, int, int]:
    """Cells of a size x size sweep where the winner equals plan()'s: the sweep alone, with
    its close races settled by plan(), and the number of cells."""
    angles, distances = ANGLES[:: 40 // size][:size], DISTANCES[:: 40 // size][:size]
    maps = [selection_map(angles, distances, [WOUND_WIDTH], settle_close_races=settle)
            for settle in (False, True)]
    same, total = [0, 0], 0
    for i, angle in enumerate(angles):
        for j, distance in enumerate(distances):
            if distance <= WOUND_WIDTH:
                continue
            planned = plan(TissueGeometry(float(angle), float(distance), WOUND_WIDTH))
            choice = planned.needle if planned.feasible else None
            total += 1
            for k, result in enumerate(maps):
                same[k] += choice == result.winner_at(0, i, j)
    return same[0], same[1], total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--check", type=int, default=20, help="agreement sweep size (20)")
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}, numpy {np.__version__}; load average "
          f"{' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    for settle in (True, False):
        runs = [timed_map(settle) for _ in range(args.runs)]
        wall, cpu = np.median([r[0] for r in runs]), np.median([r[1] for r in runs])
        print(f"40 x 40 map, {'close races settled by plan()' if settle else 'sweep only'}: "
              f"wall median {wall:.2f} s (min {min(r[0] for r in runs):.2f}), CPU median "
              f"{cpu:.2f} s; {runs[0][2]} cells settled")
    alone, settled, total = agreement(args.check)
    print(f"winners equal to plan()'s on {args.check} x {args.check} ({total} wounds): sweep "
          f"alone {alone}, with close races settled {settled}")
    print(f"load average after: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()

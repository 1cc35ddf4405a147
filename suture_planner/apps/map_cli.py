"""``suture-map``: which catalogue needle wins over tissue angle x entry-exit distance (PNG).

Exit status: 0 drawn, 1 the catalogue file does not exist, 2 invalid input (one line on
stderr names the field).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import PlanningConstraints
from suture_planner.core.selection_map import SelectionMap, selection_map
from suture_planner.ros.command_line import (
    CommandLineError,
    OneLineArgumentParser,
    new_output_path,
    print_error,
)

PROG = "suture-map"


def _parser() -> argparse.ArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--angles-deg", nargs=3, type=float, default=(60.0, 180.0, 40),
                   metavar=("MIN", "MAX", "N"), help="tissue angle sweep (60 180 40)")
    p.add_argument("--distances", nargs=3, type=float, default=(4.0, 40.0, 40),
                   metavar=("MIN", "MAX", "N"), help="entry-exit distance sweep, mm (4 40 40)")
    p.add_argument("--wound-width", nargs="+", type=float, default=[5.5], metavar="MM",
                   help="wound width(s) in mm, one panel each (5.5)")
    p.add_argument("--catalog", help="needle catalogue file (CSV, YAML or JSON; default: "
                                     "the built-in one)")
    p.add_argument("--min-grasp-length", type=float, help="l_ins in mm (10)")
    p.add_argument("--tissue-clearance", type=float, help="h_ti in mm (8)")
    p.add_argument("--no-settle", action="store_true",
                   help="do not re-plan close races with the planner itself (faster)")
    p.add_argument("--out", default="needle_map.png", help="PNG to write (needle_map.png)")
    return p


def _sweep(minimum: float, maximum: float, count: float, name: str) -> np.ndarray:
    """``count`` evenly spaced values from ``minimum`` to ``maximum`` (flag ``name``)."""
    if not (count >= 1 and float(count).is_integer()):
        raise InvalidInputError(name, f"N must be a whole number >= 1, got {count:g}")
    if not (math.isfinite(minimum) and math.isfinite(maximum) and minimum <= maximum):
        raise InvalidInputError(name, f"needs finite MIN <= MAX, got {minimum:g} {maximum:g}")
    return np.linspace(minimum, maximum, int(count))


def summary(result: SelectionMap) -> str:
    """What the map found, in a few lines."""
    cells = result.winner.size
    lines = [f"{len(result.tissue_angles)} x {len(result.entry_exit_distances)} map x "
             f"{len(result.wound_widths)} wound width(s): {cells} cells in "
             f"{result.elapsed_s:.1f} s; {int(result.settled_by_planner.sum())} close races "
             "settled by the planner"]
    labels, counts = np.unique(result.winner, return_counts=True)
    names = {-1: "no needle fits", -2: "no cost (no feasible continuous candidate)",
             -3: "no wound (w_w >= l_io)"}
    for label, count in sorted(zip(labels, counts, strict=True), key=lambda lc: -lc[1]):
        needle = result.needles[label] if label >= 0 else None
        lines.append(f"  {count:5d} cells: " + (f"{needle.code or needle.name} ({needle.name})"
                                               if needle else names[int(label)]))
    return "\n".join(lines)


def run(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv``, sweep, draw, print; returns the exit status."""
    args = _parser().parse_args(argv)
    if args.catalog is not None and not Path(args.catalog).is_file():
        print(f"{PROG}: error: catalog: file not found: {args.catalog}", file=sys.stderr)
        return 1
    try:
        new_output_path(args.out, "--out", (".png", ".pdf", ".svg"), overwrite=True)
        angles = np.radians(_sweep(*args.angles_deg, "angles_deg"))
        distances = _sweep(*args.distances, "distances")
        limits = {k: v for k, v in (("min_grasp_length", args.min_grasp_length),
                                    ("tissue_clearance", args.tissue_clearance)) if v is not None}
        result = selection_map(angles, distances, args.wound_width, catalog=args.catalog,
                               constraints=PlanningConstraints(**limits),
                               settle_close_races=not args.no_settle)
    except (InvalidInputError, CommandLineError) as error:
        return print_error(PROG, error)
    from suture_planner.apps.map_plot import plot_selection_map

    plot_selection_map(result, args.out)
    print(summary(result))
    print(f"map written to {args.out}")
    return 0


def main() -> None:
    """Console-script entry point."""
    sys.exit(run())


if __name__ == "__main__":
    main()

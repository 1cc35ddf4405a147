"""``suture-catalog``: check a needle stock file and print what was understood, row by row.

Exit status: 0 the file is a valid catalogue, 1 the file does not exist, 2 it is invalid (one
line on stderr names the row and the column).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

from suture_planner.core.catalog import (
    NeedleSpec,
    load_catalog,
    read_catalog_records,
    unknown_columns,
)
from suture_planner.core.errors import CatalogError
from suture_planner.ros.command_line import OneLineArgumentParser

PROG = "suture-catalog"


def _parser() -> argparse.ArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    check = sub.add_parser("check", help="validate a catalogue and print each row as read")
    check.add_argument("file", nargs="?", help="CSV, YAML or JSON stock file (default: the "
                                               "built-in catalogue)")
    return p


def describe_needle(row: int, needle: NeedleSpec, first_of_geometry: int) -> list[str]:
    """The lines ``check`` prints for one row."""
    shape = Fraction(needle.shape).limit_denominator(64)
    origin = (f"shape and length decoded from code {needle.code!r}" if needle.decoded
              else "shape and length as stated")
    kind = ", ".join(part for part in (needle.point_type, needle.body_type and
                                       f"{needle.body_type} body") if part)
    lines = [f"row {row}: {needle.name}"
             + (f" [code {needle.code}]" if needle.code else "")
             + (f" ({needle.manufacturer})" if needle.manufacturer else ""),
             f"    {shape} circle, arc {needle.arc_length_mm:g} mm, diameter "
             f"{needle.diameter_mm:.2f} mm" + (f", {kind}" if kind else "") + f"; {origin}"]
    if needle.source:
        lines.append(f"    source: {needle.source}")
    if needle.note:
        lines.append(f"    note: {needle.note}")
    if first_of_geometry != row:
        lines.append(f"    same geometry as row {first_of_geometry}: a separate item, planned "
                     "once")
    return lines


def check_report(label: str, needles: Sequence[NeedleSpec], ignored: Sequence[str]) -> str:
    """Row-by-row account of a validated catalogue."""
    first_row: dict[tuple[float, float], int] = {}
    lines = []
    for row, needle in enumerate(needles, start=1):
        first = first_row.setdefault(needle.geometry, row)
        lines += describe_needle(row, needle, first)
    decoded = sum(n.decoded for n in needles)
    lines.append(f"{label}: {len(needles)} needles, {len(first_row)} geometries to plan, "
                 f"{decoded} decoded from their code")
    if ignored:
        lines.append("ignored columns (not read): " + ", ".join(ignored))
    return "\n".join(lines)


def run(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv``, check, print; returns the exit status."""
    args = _parser().parse_args(argv)
    if args.file is not None and not Path(args.file).is_file():
        print(f"{PROG}: error: catalog: file not found: {args.file}", file=sys.stderr)
        return 1
    try:
        if args.file is None:
            needles, ignored, label = load_catalog(), [], "built-in catalogue"
        else:
            ignored = unknown_columns(read_catalog_records(args.file))
            needles, label = load_catalog(args.file), args.file
    except CatalogError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    print(check_report(label, needles, ignored))
    return 0


def main() -> None:
    """Console-script entry point."""
    sys.exit(run())


if __name__ == "__main__":
    main()

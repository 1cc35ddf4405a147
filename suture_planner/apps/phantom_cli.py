"""``suture-phantom``: write a synthetic wound cloud (PLY, metres) and its truth (YAML, SI).

The phantom of docs/perception.md: two tissue surfaces at the tissue angle, a gap with walls,
one camera's view, noise and outliers. Exit status: 0 written, 2 invalid input.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.perception.phantom import PhantomSpec, make_phantom
from suture_planner.ros.command_line import CommandLineError, new_output_path, print_error
from suture_planner.ros.conversions import MM_PER_M
from suture_planner.ros.point_clouds import write_ply
from suture_planner.ros.ros_env import argument_parser


def _parser() -> argparse.ArgumentParser:
    p = argument_parser("suture-phantom", __doc__.splitlines()[0])
    p.add_argument("--out", required=True, metavar="FILE.ply", help="cloud to write")
    p.add_argument("--truth", metavar="FILE.yaml", help="truth (default: next to --out)")
    p.add_argument("--tissue-angle-deg", type=float, default=144.0)
    p.add_argument("--wound-width", type=float, default=0.0055, metavar="M")
    p.add_argument("--length", type=float, default=0.024, metavar="M")
    p.add_argument("--line-radius", type=float, metavar="M", help="arc radius (straight)")
    p.add_argument("--surface-radius", type=float, metavar="M", help="dome radius (flat)")
    p.add_argument("--points", type=int, default=50_000)
    p.add_argument("--noise", type=float, default=0.0002, metavar="M")
    p.add_argument("--outliers", type=float, default=0.05, help="fraction (0.05)")
    p.add_argument("--holes", type=int, default=0)
    p.add_argument("--density-variation", type=float, default=0.0)
    p.add_argument("--camera-tilt-deg", type=float, default=15.0)
    p.add_argument("--camera-azimuth-deg", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=0)
    return p


def run(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    mm = MM_PER_M
    try:
        out = new_output_path(args.out, "--out", (".ply",), overwrite=True)
        truth_path = Path(args.truth) if args.truth else Path(out).with_suffix(".truth.yaml")
        spec = PhantomSpec(
            tissue_angle=math.radians(args.tissue_angle_deg), wound_width_mm=args.wound_width * mm,
            length_mm=args.length * mm,
            line_radius_mm=None if args.line_radius is None else args.line_radius * mm,
            surface_radius_mm=None if args.surface_radius is None else args.surface_radius * mm,
            point_count=args.points, noise_mm=args.noise * mm, outlier_fraction=args.outliers,
            holes=args.holes, density_variation=args.density_variation,
            camera_tilt=math.radians(args.camera_tilt_deg),
            camera_azimuth=math.radians(args.camera_azimuth_deg), seed=args.seed)
    except (InvalidInputError, CommandLineError) as error:
        return print_error("suture-phantom", error)
    phantom = make_phantom(spec)
    write_ply(out, phantom.points_mm / mm)
    import yaml

    truth = phantom.truth.as_dict()
    truth["spacing"] = 0.006
    truth_path.write_text(yaml.safe_dump(truth, sort_keys=False, default_flow_style=None))
    print(f"suture-phantom: {len(phantom.points_mm)} points to {out}, truth to {truth_path} "
          f"(gamma {np.degrees(spec.tissue_angle):.1f} deg, w_w {spec.wound_width_mm:.2f} mm)")
    return 0


def main() -> None:
    sys.exit(run())


if __name__ == "__main__":
    main()

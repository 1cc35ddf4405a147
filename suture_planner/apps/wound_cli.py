"""``suture-wound``: read the wound from a point cloud (PLY, PCD, .npy; metres) and print it
with the wound file's keys (SI), the measured edges and the uncertainty (docs/perception.md).

Exit status: 0 a wound was found, 3 the cloud holds no wound (the reason is printed), 2
invalid input, 1 a missing file.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from suture_planner.core.errors import InvalidInputError
from suture_planner.core.perception.wound_estimate import WoundEstimate, estimate_wound
from suture_planner.core.workcell import ROBOT_FRAME
from suture_planner.ros import conversions
from suture_planner.ros.command_line import CommandLineError, new_output_path, print_error
from suture_planner.ros.point_clouds import read_cloud_file
from suture_planner.ros.ros_env import argument_parser

EXIT_NO_WOUND = 3
#: The planner's defaults for the surgeon's choices (m): the paper's l_io, 6 mm spacing.
DEFAULT_ENTRY_EXIT_DISTANCE_M = 0.016
DEFAULT_SPACING_M = 0.006


def add_cloud_arguments(p: argparse.ArgumentParser, distance: bool = True) -> None:
    """The cloud's flags, shared with ``suture-plan --cloud`` (which has its own
    ``--entry-exit-distance``, in mm, so ``distance`` False leaves it out)."""
    g = p.add_argument_group("wound from a point cloud (SI)")
    g.add_argument("--frame", default=ROBOT_FRAME, help=f"frame of the cloud ({ROBOT_FRAME})")
    if distance:
        g.add_argument("--entry-exit-distance", type=float, dest="cloud_l_io",
                       default=DEFAULT_ENTRY_EXIT_DISTANCE_M, metavar="M",
                       help="l_io in m, the surgeon's choice (0.016)")
    layout = g.add_mutually_exclusive_group()
    layout.add_argument("--spacing", type=float, metavar="M",
                        help="stitch spacing in m (0.006)")
    layout.add_argument("--count", type=int, help="number of stitches instead of a spacing")


def estimate_from_args(args: argparse.Namespace, l_io_mm: float | None = None
                       ) -> WoundEstimate:
    """Read the cloud file and estimate (l_io from the flags unless given in mm);
    InvalidInputError names what is wrong."""
    points = conversions.cloud_to_mm(read_cloud_file(args.cloud))
    spacing = None if args.count is not None else (args.spacing or DEFAULT_SPACING_M)
    if l_io_mm is None:
        l_io_mm = args.cloud_l_io * conversions.MM_PER_M
    return estimate_wound(points, args.frame, l_io_mm,
                          spacing_mm=None if spacing is None else spacing * conversions.MM_PER_M,
                          count=args.count)


def _write_error_model(estimate: WoundEstimate, path: str) -> None:
    """The default error model with the tissue terms measured (mm, rad), as
    config/error_model.yaml is written."""
    import yaml

    header = ("# Error model with its tissue-measurement terms (tissue_angle_std, "
              "wound_width_std,\n# wound_position_std) measured from a point cloud by "
              "suture-wound (docs/perception.md);\n# mm and rad, as config/error_model.yaml.\n")
    body = yaml.safe_dump({"error_model": estimate.error_model().as_dict()}, sort_keys=False)
    Path(path).write_text(header + body, encoding="utf-8")


def _parser() -> argparse.ArgumentParser:
    p = argument_parser("suture-wound", __doc__.splitlines()[0])
    p.add_argument("--cloud", required=True, metavar="FILE", help="PLY, PCD or .npy (m)")
    add_cloud_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (a wound file)")
    p.add_argument("--plot", metavar="FILE.png", help="draw the cloud and what was found")
    p.add_argument("--error-model-out", metavar="FILE.yaml",
                   help="write the error model (docs/uncertainty.md) with its tissue terms "
                        "measured here, for suture-plan --error-model")
    return p


def run(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.plot:
            new_output_path(args.plot, "--plot", (".png", ".pdf", ".svg"), overwrite=True)
        if args.error_model_out:
            new_output_path(args.error_model_out, "--error-model-out", (".yaml", ".yml"),
                            overwrite=True)
        estimate = estimate_from_args(args)
    except (InvalidInputError, CommandLineError, OSError) as error:
        return print_error("suture-wound", error)
    if not estimate.ok:
        print(f"suture-wound: no wound: {estimate.reason}", file=sys.stderr)
        return EXIT_NO_WOUND
    mapping = conversions.wound_estimate_to_mapping(estimate)
    if args.error_model_out:
        _write_error_model(estimate, args.error_model_out)
    if args.plot:
        from suture_planner.apps.wound_plot import plot_estimate

        plot_estimate(conversions.cloud_to_mm(read_cloud_file(args.cloud)), estimate, args.plot)
    if args.json:
        print(json.dumps(mapping))
    else:
        import yaml

        print(yaml.safe_dump(mapping, sort_keys=False, default_flow_style=None), end="")
    return 0


def main() -> None:
    sys.exit(run())


if __name__ == "__main__":
    main()

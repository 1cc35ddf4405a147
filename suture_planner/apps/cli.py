"""``suture-plan``: plan a suture from the command line (defaults: the paper's case).

Exit status: 0 planned (feasible or not, executable or not; see the report), 2 invalid input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from suture_planner.apps.report import format_report, paper_comparison, to_dict
from suture_planner.core import validation
from suture_planner.core.data_files import read_data_file
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    PlanningConstraints,
    SearchDomain,
    SutureWeights,
    TissueGeometry,
)
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.ros.command_line import CommandLineError, new_output_path, print_error
from suture_planner.ros.ros_env import argument_parser, ensure_localhost_discovery

DEFAULT_MIN_SUCCESS = 0.95
#: Flags (dests) a wound plan cannot honour: its tissue comes from the wound file.
WOUND_UNUSED = ("tissue_angle", "tissue_angle_deg", "entry_exit_distance", "wound_width",
                "depth", "diameter_min", "diameter_max", "plot", "plot_best", "compare_paper")
#: Figure formats of --plot (matplotlib writes each of them).
PLOT_SUFFIXES = (".png", ".pdf", ".svg")
_WEIGHT_FIELDS = tuple(SutureWeights.__dataclass_fields__)
#: Option (flag dest, config key) of each weight: ``--depth-weight`` -> ``depth_weight``.
WEIGHT_OPTIONS = {f"{name}_weight": name for name in _WEIGHT_FIELDS}
_CONFIG_KEYS = ({"tissue_angle", "tissue_angle_deg", "entry_exit_distance", "wound_width",
                 "depth", "min_grasp_length", "tissue_clearance", "mode", "catalog", "needle",
                 "diameter_min", "diameter_max"} | set(WEIGHT_OPTIONS))


def add_problem_arguments(p: argparse.ArgumentParser, search: bool = True) -> None:
    """The stitch's flags (mm, rad), shared with ``suture_console``; ``search`` adds the
    catalogue and search-domain flags that only a local plan can use."""
    g = p.add_argument_group("tissue (mm, rad; default: the paper's case)")
    angle = g.add_mutually_exclusive_group()
    angle.add_argument("--tissue-angle", type=float, help="gamma in rad, (0, pi] (4pi/5)")
    angle.add_argument("--tissue-angle-deg", type=float, help="gamma in degrees")
    g.add_argument("--entry-exit-distance", type=float, help="l_io in mm (16)")
    g.add_argument("--wound-width", type=float, help="w_w in mm (5.5)")
    g.add_argument("--depth", type=float, help="desired needle depth below the wound edges in "
                                               "mm, > 0 (default: l_io/2)")
    w = p.add_argument_group("weights of the cost terms (>= 0, default 1)")
    for option, name in WEIGHT_OPTIONS.items():
        w.add_argument(f"--{option.replace('_', '-')}", dest=option, type=float,
                       help=f"weight of {name.replace('_', ' ')}")
    c = p.add_argument_group("instrument limits")
    c.add_argument("--min-grasp-length", type=float, help="l_ins in mm (10)")
    c.add_argument("--tissue-clearance", type=float, help="h_ti in mm (8)")
    s = p.add_argument_group("search")
    s.add_argument("--mode", choices=("catalog", "continuous"))
    s.add_argument("--needle", action="append", help="restrict to this needle (repeatable)")
    if search:
        s.add_argument("--catalog", help="needle catalogue file (CSV, YAML or JSON)")
        s.add_argument("--diameter-min", type=float, help="continuous mode, mm (10)")
        s.add_argument("--diameter-max", type=float, help="continuous mode, mm (77)")
    p.add_argument("--config", help="YAML or JSON file with any of the options above "
                                    "(keys with underscores); flags override it")


def _parser() -> argparse.ArgumentParser:
    p = argument_parser("suture-plan", __doc__.splitlines()[0])
    add_problem_arguments(p)
    p.add_argument("--wound", metavar="FILE.yaml",
                   help="plan a whole wound on the Raven II instead of one stitch (docs/wound.md);"
                        " the tissue flags are then taken from the file")
    p.add_argument("--cloud", metavar="FILE",
                   help="read the wound from a point cloud (PLY, PCD, .npy; m; "
                        "docs/perception.md) and plan it as --wound does")
    from suture_planner.apps.wound_cli import add_cloud_arguments

    add_cloud_arguments(p, distance=False)
    u = p.add_argument_group("uncertainty (docs/uncertainty.md)")
    u.add_argument("--robust", action="store_true",
                   help="choose the plan of least expected cost with P(success) >= "
                        "--min-success (else the most probable one)")
    u.add_argument("--min-success", type=float, metavar="P",
                   help="probability of success a robust plan needs, in (0, 1] (0.95); with "
                        "--wound in (0, 1), for each stitch unless --whole-wound")
    u.add_argument("--whole-wound", action="store_true",
                   help="with --wound --robust: --min-success applies to the whole wound "
                        "(every stitch succeeding) instead of to each stitch")
    u.add_argument("--error-model", metavar="FILE",
                   help="error model YAML (default: config/error_model.yaml's defaults)")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--plot", metavar="FILE.png", help="draw the suture plane to FILE")
    o.add_argument("--plot-best", type=int, metavar="N",
                   help="with --plot: draw the best N needles side by side instead (e.g. 3)")
    o.add_argument("--compare-paper", action="store_true",
                   help="also print the Table I comparison (markdown)")
    return p


def _load_config(path: str) -> dict[str, Any]:
    data = read_data_file(path, "config")
    if not isinstance(data, dict):
        raise InvalidInputError("config", f"{path} must hold a mapping of options")
    data = {str(k).replace("-", "_"): v for k, v in data.items()}
    unknown = sorted(set(data) - _CONFIG_KEYS)
    if unknown:
        raise InvalidInputError("config", f"unknown option(s) {unknown} in {path}")
    return data


def _options(args: argparse.Namespace) -> dict[str, Any]:
    options = _load_config(args.config) if args.config else {}
    for key, value in vars(args).items():
        if value is not None and key in _CONFIG_KEYS:
            options[key] = value
    if "tissue_angle_deg" in options:
        if "tissue_angle" in options and args.tissue_angle_deg is None:
            options.pop("tissue_angle")
        degrees = options.pop("tissue_angle_deg")
        if isinstance(degrees, bool) or not isinstance(degrees, (int, float)):
            raise InvalidInputError("tissue_angle_deg", f"must be a number, got {degrees!r}")
        options["tissue_angle"] = math.radians(degrees)
    return options


@dataclass(frozen=True)
class Problem:
    """A stitch to plan, from flags and/or a config file (model units: mm, rad)."""

    tissue: TissueGeometry
    weights: SutureWeights
    constraints: PlanningConstraints
    domain: SearchDomain
    mode: str
    catalog: str | None
    needle_names: list[str] | None


def _desired_depth(depth: object) -> float | None:
    """The desired depth (mm) if one is given: it must be > 0 (leave it out for l_io / 2)."""
    if depth is None:
        return None
    try:
        return validation.positive("depth", depth, "mm")
    except InvalidInputError as error:
        raise InvalidInputError("depth", f"{error.reason}; leave it out for the default, "
                                          "l_io / 2") from None


def _wound_length(options: dict[str, Any], name: str) -> object:
    """l_io or w_w (mm) as given, checked for a value in metres by mistake; else the paper's."""
    if name not in options:
        return getattr(PAPER_TISSUE, name)
    value = options[name]
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
        return validation.length_in_millimetres(name, value)
    return value  # TissueGeometry names what is wrong with it


def problem_from_args(args: argparse.Namespace) -> Problem:
    """Validate the stitch's options; raises InvalidInputError naming the field."""
    o = _options(args)
    tissue = TissueGeometry(
        tissue_angle=o.get("tissue_angle", PAPER_TISSUE.tissue_angle),
        entry_exit_distance=_wound_length(o, "entry_exit_distance"),
        wound_width=_wound_length(o, "wound_width"),
        desired_depth=_desired_depth(o.get("depth")))
    weights = SutureWeights(**{name: o[option] for option, name in WEIGHT_OPTIONS.items()
                               if option in o})
    limits = PlanningConstraints(
        **{k: o[k] for k in ("min_grasp_length", "tissue_clearance") if k in o})
    domain = SearchDomain(**{k: o[k] for k in ("diameter_min", "diameter_max") if k in o})
    needles = o.get("needle")
    if isinstance(needles, str):
        needles = [needles]
    return Problem(tissue, weights, limits, domain, o.get("mode", "catalog"), o.get("catalog"),
                   needles)


def run(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv``, plan, print; returns the exit status."""
    ensure_localhost_discovery()
    args = _parser().parse_args(argv)
    if args.wound or args.cloud:
        return run_wound(args)
    if args.whole_wound:
        print("suture-plan: error: whole_wound: --whole-wound needs --wound and --robust",
              file=sys.stderr)
        return 2
    if args.min_success is None:
        args.min_success = DEFAULT_MIN_SUCCESS
    try:
        if args.plot:
            new_output_path(args.plot, "--plot", PLOT_SUFFIXES, overwrite=True)
        problem = problem_from_args(args)
        error_model = ErrorModel.load(args.error_model) if args.error_model else ErrorModel()
        result = plan(problem.tissue, weights=problem.weights, constraints=problem.constraints,
                      mode=problem.mode, catalog=problem.catalog,
                      needle_names=problem.needle_names, domain=problem.domain,
                      robust=args.robust, min_success=args.min_success,
                      error_model=error_model)
    except (InvalidInputError, CommandLineError, OSError) as error:
        return print_error("suture-plan", error)
    if args.plot_best is not None and not (args.plot and args.plot_best >= 1):
        print("suture-plan: error: plot_best: needs --plot and N >= 1", file=sys.stderr)
        return 2
    if args.plot:
        from suture_planner.apps.plot import plot_best_needles, plot_plan

        if args.plot_best:
            plot_best_needles(result, args.plot, args.plot_best)
        else:
            plot_plan(result, args.plot)
    if args.json:
        print(json.dumps(to_dict(result)))
    else:
        print(format_report(result))
        if args.compare_paper:
            print("\n" + paper_comparison(result))
    return 0


def _wound_refusal(args: argparse.Namespace) -> str:
    """Why ``--wound`` cannot honour the given flags ("" when it can)."""
    given = [f"--{key.replace('_', '-')}" for key in WOUND_UNUSED
             if getattr(args, key, None) not in (None, False)]
    if args.config:
        given += [f"{key} (in --config)" for key in _load_config(args.config)
                  if key in WOUND_UNUSED]
    if given:
        return (f"wound: {', '.join(given)} cannot be used with --wound (the tissue comes from "
                f"the wound file; no plot or paper comparison of a wound)")
    if not args.robust and (args.whole_wound or args.min_success is not None):
        return "robust: --min-success and --whole-wound need --robust"
    return ""


def _cloud_estimate(args: argparse.Namespace, problem: Problem):
    """``--cloud``: the wound read from the cloud (l_io from --entry-exit-distance, mm)."""
    from suture_planner.apps.wound_cli import estimate_from_args

    estimate = estimate_from_args(args, problem.tissue.entry_exit_distance)
    if not estimate.ok:
        raise InvalidInputError("cloud", f"no wound: {estimate.reason}")
    return estimate


def run_wound(args: argparse.Namespace) -> int:
    """``--wound`` / ``--cloud``: plan every stitch of the wound, robot-aware, with its
    prediction (and, with ``--robust``, the robust choice); print the plan. A wound read from a
    cloud brings its measured uncertainty into the prediction's tissue terms."""
    from suture_planner.apps.wound_report import (
        format_wound_report,
        load_wound_file,
        wound_plan_to_dict,
    )
    from suture_planner.core.wound_robust import plan_wound_with_uncertainty

    try:
        refusal = _wound_refusal(args)
        if refusal:
            raise CommandLineError(refusal)
        problem = problem_from_args(args)
        error_model = ErrorModel.load(args.error_model) if args.error_model else ErrorModel()
        estimate = _cloud_estimate(args, problem) if args.cloud else None
        wound = estimate.wound if estimate is not None else load_wound_file(args.wound)
        result = plan_wound_with_uncertainty(
            wound, weights=problem.weights,
            constraints=problem.constraints, mode=problem.mode, catalog=problem.catalog,
            needle_names=problem.needle_names, error_model=error_model, robust=args.robust,
            min_success=DEFAULT_MIN_SUCCESS if args.min_success is None else args.min_success,
            scope="wound" if args.whole_wound else "stitch",
            tissue=estimate.uncertainty() if estimate is not None else None)
    except (InvalidInputError, CommandLineError, OSError) as exc:
        return print_error("suture-plan", exc)
    print(json.dumps(wound_plan_to_dict(result)) if args.json else format_wound_report(result))
    return 0


def main() -> None:
    """Console-script entry point."""
    sys.exit(run())


if __name__ == "__main__":
    main()

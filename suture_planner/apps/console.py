"""suture_console: ask a running planner_node for a plan, from a surgical console.

Builds a PlanSuture request from flags or a YAML/JSON file (the same stitch options as
``suture-plan``, in mm and rad), waits for the answer with a timeout, prints the plan report and
optionally saves the whole response (SI, as the message carries it) as YAML or JSON.
Exit status: 0 planned, 1 the planner refused (the message says why), 2 invalid input,
3 no answer within the timeout.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import rclpy
import yaml
from geometry_msgs.msg import Pose
from rclpy.executors import SingleThreadedExecutor
from suture_msgs.srv import PlanSuture

from suture_planner.apps.cli import Problem, add_problem_arguments, problem_from_args
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import PARAMETER_NAMES, PARAMETER_UNITS, SutureParameters
from suture_planner.core.workcell import ROBOT_FRAME, default_wound_pose
from suture_planner.ros import conversions
from suture_planner.ros.command_line import (
    CommandLineError,
    new_output_path,
    number,
    print_error,
)
from suture_planner.ros.ros_env import (
    argument_parser,
    call_with_retries,
    ensure_localhost_discovery,
    parse_node_arguments,
    spin_until,
)

EXIT_REFUSED, EXIT_INVALID, EXIT_TIMEOUT = 1, 2, 3
SAVE_SUFFIXES = (".yaml", ".yml", ".json")


def _parser():
    parser = argument_parser("suture_console", __doc__.split("\n\n")[0])
    add_problem_arguments(parser, search=False)
    ros = parser.add_argument_group("planner service")
    ros.add_argument("--service", default="/plan_suture", help="service name (/plan_suture)")
    ros.add_argument("--timeout", type=number(above=0.0), default=30.0,
                     help="seconds to wait for the service and the answer (30)")
    ros.add_argument("--frame", default=ROBOT_FRAME, help=f"wound frame's parent ({ROBOT_FRAME})")
    ros.add_argument("--wound-pose", type=float, nargs=7, metavar=("X", "Y", "Z", "QX", "QY",
                     "QZ", "QW"), help="wound frame in --frame, m (default: the work cell's)")
    ros.add_argument("--use-node-defaults", action="store_true",
                     help="let the node use its configured weights and constraints")
    out = parser.add_argument_group("output")
    out.add_argument("--save", metavar="FILE", help="save the response as .yaml or .json")
    out.add_argument("--json", action="store_true", help="print the response as JSON")
    return parser


def build_request(problem: Problem, wound_pose_m: np.ndarray, frame: str,
                  use_node_defaults: bool) -> PlanSuture.Request:
    modes = {"catalog": PlanSuture.Request.MODE_CATALOG,
             "continuous": PlanSuture.Request.MODE_CONTINUOUS}
    return PlanSuture.Request(
        tissue=conversions.tissue_to_msg(problem.tissue, wound_pose_m, frame),
        weights=conversions.weights_to_msg(problem.weights),
        constraints=conversions.constraints_to_msg(problem.constraints),
        use_node_defaults=use_node_defaults,
        mode=modes[problem.mode],
        needle_names=problem.needle_names or [],
    )


def format_response(response: PlanSuture.Response, problem: Problem) -> str:
    """The plan report: needle, parameters against their ideals, constraints, alternatives."""
    if not response.success:
        return f"Planner refused: {response.message}"
    needle = response.needle
    planned = conversions.parameters_from_msg(response.predicted).as_dict()
    ideal = SutureParameters.ideal(problem.tissue).as_dict()
    lines = [
        response.message,
        f"Needle: {needle.name} ({needle.manufacturer}), {needle.shape:g} circle, arc "
        f"{conversions.mm(needle.arc_length):.1f} mm, "
        f"diameter {conversions.mm(needle.diameter):.2f} mm",
        f"Centre in the wound frame: s0 = {conversions.mm(response.center.x):.3f} mm, "
        f"l0 = {conversions.mm(response.center.z):.3f} mm; grasp length "
        f"{conversions.mm(response.predicted.grasp_length):.2f} mm; cost {response.cost:.4f}",
        "",
        f"{'parameter':<10}{'planned':>10}{'ideal':>10}{'error':>10}  unit",
    ]
    for name in PARAMETER_NAMES:
        lines.append(f"{name:<10}{planned[name]:>10.3f}{ideal[name]:>10.3f}"
                     f"{planned[name] - ideal[name]:>+10.3f}  {PARAMETER_UNITS[name]}")
    lines.append("")
    lines.append("Active constraints: " + (", ".join(response.active_constraints) or "none"))
    lines.append("Alternatives:")
    for alternative, cost in zip(response.alternatives[:5], response.alternative_costs[:5],
                                 strict=True):
        lines.append(f"  {alternative.name:<36} cost {cost:.4f}")
    lines.append(f"Trajectory: {len(response.trajectory.time_from_start)} samples in "
                 f"{response.trajectory.header.frame_id!r}")
    return "\n".join(lines)


def save_response(response: PlanSuture.Response, path: str) -> None:
    data = conversions.message_to_dict(response)
    target = Path(path)
    if target.suffix.lower() == ".json":
        target.write_text(json.dumps(data))
    else:
        target.write_text(yaml.safe_dump(data, sort_keys=False))


def wound_pose_from_args(values: list[float] | None) -> np.ndarray:
    if values is None:
        return default_wound_pose()
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = values[:3]
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = values[3:]
    return conversions.pose_to_matrix(pose, "wound_pose")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    ensure_localhost_discovery()
    args = parse_node_arguments(_parser(), argv)
    try:
        problem = problem_from_args(args)
        request = build_request(problem, wound_pose_from_args(args.wound_pose), args.frame,
                                args.use_node_defaults)
        if args.save:  # checked before the planner is asked: its answer must not be lost
            new_output_path(args.save, "--save", SAVE_SUFFIXES)
    except (InvalidInputError, CommandLineError) as error:
        return print_error("suture_console", error)
    rclpy.init(args=argv)
    node = rclpy.create_node("suture_console")
    try:
        client = node.create_client(PlanSuture, args.service)
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f"suture_console: no {args.service} service within {args.timeout:g} s "
                  f"(is planner_node running, on ROS_DOMAIN_ID and discovery range?)",
                  file=sys.stderr)
            return EXIT_TIMEOUT
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        response = call_with_retries(
            client, request, lambda done, seconds: spin_until(executor, done, seconds),
            args.timeout)
        if response is None:
            print(f"suture_console: no answer within {args.timeout:g} s", file=sys.stderr)
            return EXIT_TIMEOUT
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if args.save:
        save_response(response, args.save)
    if args.json:
        print(json.dumps(conversions.message_to_dict(response)))
    else:
        print(format_response(response, problem))
    return 0 if response.success else EXIT_REFUSED


if __name__ == "__main__":
    sys.exit(main())

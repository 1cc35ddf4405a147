"""suture_console: ask a running planner_node for a plan, from a surgical console.

Builds a PlanSuture request from flags or a YAML/JSON file (the same stitch options as
``suture-plan``, in mm and rad), waits for the answer with a timeout, prints the plan report and
optionally saves the whole response (SI, as the message carries it) as YAML or JSON.
Exit status: 0 planned, 1 the planner refused (the message says why), 2 invalid input,
3 no answer within the timeout.

A planner that goes away while the console waits (killed, restarted) is waited for, within the
same timeout: the console says that it is gone and that it is back, and asks again each time
no answer came for a while (planning is idempotent: the first answer is taken).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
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
from suture_planner.ros.ros_env import (
    argument_parser,
    ensure_localhost_discovery,
    parse_node_arguments,
    spin_until,
)

EXIT_REFUSED, EXIT_INVALID, EXIT_TIMEOUT = 1, 2, 3
FIRST_RETRY_S = 3.0  # ask again after this long without an answer, then twice as long, ...


def _say(text: str) -> None:
    print(f"suture_console: {text}", file=sys.stderr, flush=True)


@dataclass
class PlannerWait:
    """What the console knows of the service while it waits for an answer."""

    client: object
    say: Callable[[str], None]
    timeout: float
    available: bool = False
    seen: bool = False  # the service was there at some time
    missing_said: bool = False

    def __post_init__(self) -> None:
        self.started = time.monotonic()

    @property
    def left(self) -> float:
        return self.started + self.timeout - time.monotonic()

    def check(self) -> bool:
        """Whether the service is there now; says when that changes (a service not there yet
        after the first second)."""
        ready, name = self.client.service_is_ready(), self.client.srv_name
        if ready and self.missing_said:
            self.say(f"{name} is back; asking again" if self.seen else f"{name} is there")
            self.missing_said = False
        elif not ready and not self.missing_said and (
                self.seen or time.monotonic() - self.started > 1.0):
            self.say(f"{name} is gone; waiting for it (at most {self.left:.0f} s more)"
                     if self.seen else f"waiting for {name} (at most {self.left:.0f} s)")
            self.missing_said = True
        self.available, self.seen = ready, self.seen or ready
        return ready


def ask_planner(client, request: PlanSuture.Request, executor, timeout: float,
                say: Callable[[str], None] = _say) -> tuple[object | None, bool]:
    """Ask until an answer comes or ``timeout`` passes: (response or None, whether the service
    was ever there). A service that is missing, or goes away and comes back, is waited for
    and asked again; each change is said, and each request asked again."""
    wait = PlannerWait(client, say, timeout)
    futures: list = []
    retry_s, asked_at = FIRST_RETRY_S, None
    try:
        while wait.left > 0:
            was_available = wait.available
            if wait.check() and (not was_available or time.monotonic() - asked_at >= retry_s):
                if futures and was_available:
                    say(f"no answer from {client.srv_name} in {retry_s:g} s; asking again")
                    retry_s *= 2
                futures.append(client.call_async(request))
                asked_at = time.monotonic()
            if spin_until(executor, lambda: any(f.done() for f in futures), 0.1):
                return next(f for f in futures if f.done()).result(), True
        return None, wait.seen
    finally:
        for future in futures:
            if not future.done():
                client.remove_pending_request(future)


def _parser():
    parser = argument_parser("suture_console", __doc__.split("\n\n")[0])
    add_problem_arguments(parser, search=False)
    ros = parser.add_argument_group("planner service")
    ros.add_argument("--service", default="/plan_suture", help="service name (/plan_suture)")
    ros.add_argument("--timeout", type=float, default=30.0,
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
    except InvalidInputError as error:
        print(f"suture_console: error: {error}", file=sys.stderr)
        return EXIT_INVALID
    rclpy.init(args=argv)
    node = rclpy.create_node("suture_console")
    try:
        client = node.create_client(PlanSuture, args.service)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        response, seen = ask_planner(client, request, executor, args.timeout)
        if not seen:
            print(f"suture_console: no {args.service} service within {args.timeout:g} s "
                  f"(is planner_node running, on ROS_DOMAIN_ID and discovery range?)",
                  file=sys.stderr)
            return EXIT_TIMEOUT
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

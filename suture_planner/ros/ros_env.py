"""Safe DDS defaults and argument handling shared by every executable of the package.

A planner for a surgical robot joins a wider network only when someone asks it to: unless the
environment says otherwise, discovery stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST``). This must happen before rclpy creates its context, so every ``main`` calls
:func:`ensure_localhost_discovery` first.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import textwrap
import time
import traceback
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from typing import Any

DISCOVERY_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"

DISCOVERY_HELP = (
    "Networking: DDS discovery stays on this machine. When ROS_AUTOMATIC_DISCOVERY_RANGE is "
    "unset it is set to LOCALHOST before ROS starts. To reach a console on another machine, "
    "set ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, or keep LOCALHOST and name the peers in "
    "ROS_STATIC_PEERS (e.g. 192.168.1.20). ROS_DOMAIN_ID selects the domain as usual."
)


def ensure_localhost_discovery(environ: MutableMapping[str, str] | None = None) -> str:
    """Default the discovery range to LOCALHOST; return the range in force."""
    environ = os.environ if environ is None else environ
    if not environ.get(DISCOVERY_VARIABLE):
        environ[DISCOVERY_VARIABLE] = "LOCALHOST"
    return environ[DISCOVERY_VARIABLE]


def argument_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """An argparse parser whose --help ends with the networking note; its errors are one line
    (``command_line.OneLineArgumentParser``)."""
    from suture_planner.ros.command_line import OneLineArgumentParser

    return OneLineArgumentParser(
        prog=prog,
        description=description,
        epilog=textwrap.fill(DISCOVERY_HELP, 79),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def parse_node_arguments(
    parser: argparse.ArgumentParser, argv: Sequence[str] | None = None
) -> argparse.Namespace:
    """Parse our own flags, leaving ``--ros-args ...`` to rclpy."""
    from rclpy.utilities import remove_ros_args

    from suture_planner.ros.command_line import CommandLineError, print_error

    argv = list(sys.argv if argv is None else argv)
    try:
        own = remove_ros_args(checked_ros_arguments(argv))[1:]
    except CommandLineError as error:
        sys.exit(print_error(parser.prog, error))
    return parser.parse_args(own)


def checked_ros_arguments(argv: Sequence[str]) -> list[str]:
    """``argv``, once its --ros-args part parses: CommandLineError (status 1 for a missing
    --params-file, else 2) names what is wrong, instead of rcl's exception."""
    from rclpy._rclpy_pybind11 import RCLError, RCLInvalidROSArgsError, UnknownROSArgsError
    from rclpy.utilities import remove_ros_args

    from suture_planner.ros.command_line import CommandLineError, input_path

    args = list(argv)
    for flag, value in itertools.pairwise(args):
        if flag == "--params-file":
            input_path(value, "--params-file")
    try:
        remove_ros_args(args)
    except (RCLError, RCLInvalidROSArgsError, UnknownROSArgsError) as error:
        reason = str(error).split(", at ")[0]  # rcl appends its source locations
        raise CommandLineError(f"bad --ros-args: {reason}") from None
    return args


def run_node(prog: str, description: str, make_node: Callable[[], Any],
             argv: Sequence[str] | None = None) -> int:
    """The life of a node executable: safe discovery, --help, init, spin, clean shutdown.

    An invalid parameter (ValueError, InvalidInputError) or --ros-args ends it with status 2
    (1 for a missing file) and one line saying why.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from suture_planner.ros.command_line import (
        EXIT_MISSING_INPUT,
        EXIT_USAGE,
        CommandLineError,
        print_error,
    )

    argv = list(sys.argv if argv is None else argv)
    ensure_localhost_discovery()
    parse_node_arguments(argument_parser(prog, description), argv)
    rclpy.init(args=argv)
    try:
        node = make_node()
    except ValueError as error:
        rclpy.try_shutdown()
        return print_error(prog, CommandLineError(
            f"invalid parameter {error}",
            EXIT_MISSING_INPUT if "file not found" in str(error) else EXIT_USAGE))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def spin_until(executor: Any, done: Callable[[], bool], timeout: float, step: float = 0.05
               ) -> bool:
    """Spin ``executor`` until done() (True) or ``timeout`` seconds have passed (False).

    A plain spin_once loop: rclpy's ``spin_until_future_complete`` adds 3-5 ms to every service
    call here (its done callback runs as an executor task of its own).
    """
    deadline = time.monotonic() + timeout
    while not done():
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        executor.spin_once(timeout_sec=min(step, left))
    return True


def answer_safely(logger: Any, answer: Callable[[], Any], failure: Callable[[str], Any]) -> Any:
    """A service's answer, or, should computing it raise, ``failure(reason)`` with the error
    logged with its traceback: a bug met by one request must not end the node."""
    try:
        return answer()
    except Exception as error:  # whatever went wrong, the node keeps serving
        logger.error(f"request failed unexpectedly:\n{traceback.format_exc()}")
        return failure(f"internal error ({type(error).__name__}: {error}); see the node's log")


def call_with_retries(client: Any, request: Any, spin_until: Callable[[Callable[[], bool], float],
                      bool], timeout: float, attempts: int = 3) -> Any | None:
    """Call an idempotent service, asking again when no answer comes; None if none came.

    A service can see a new client's request before its own reply can reach that client (DDS
    discovery is not symmetric) and the reply is then dropped ("failed to send response"): a
    repeated request gets through. Every request stays open until ``timeout``, so a service
    slower than ``timeout / attempts`` is still heard; the first answer is taken.
    ``spin_until(done, seconds)`` spins the client's executor until done() (True) or the time is
    up (False).
    """
    futures: list[Any] = []
    try:
        for _ in range(attempts):
            futures.append(client.call_async(request))
            if spin_until(lambda: any(f.done() for f in futures), timeout / attempts):
                return next(f for f in futures if f.done()).result()
        return None
    finally:
        for future in futures:
            if not future.done():
                client.remove_pending_request(future)


def declare_validated_parameters(node: Any, defaults: Mapping[str, Any],
                                 build: Callable[[dict[str, Any]], Any],
                                 apply: Callable[[Any], None]) -> Any:
    """Declare ``defaults`` on ``node`` and return ``build`` of their values.

    Every later change is accepted only if ``build`` of the whole new configuration succeeds;
    it is then handed to ``apply``. A ValueError or TypeError refuses the change with its reason.
    """
    from rcl_interfaces.msg import SetParametersResult

    for name, default in defaults.items():
        node.declare_parameter(name, default)

    def values(changes: Sequence[Any] = ()) -> dict[str, Any]:
        current = {name: node.get_parameter(name).value for name in defaults}
        current.update({parameter.name: parameter.value for parameter in changes})
        return current

    def validate(changes: Sequence[Any]) -> SetParametersResult:
        try:
            apply(build(values(changes)))
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    configuration = build(values())
    node.add_on_set_parameters_callback(validate)
    return configuration

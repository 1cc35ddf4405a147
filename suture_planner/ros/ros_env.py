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
import signal
import sys
import textwrap
import time
import traceback
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from types import FrameType, TracebackType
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


def interrupt_on_sigterm() -> None:
    """Let SIGTERM raise KeyboardInterrupt, as SIGINT does (main thread only).

    ``ros2 launch`` sends SIGTERM when SIGINT has not ended a process in time, and so do
    systemd and docker: an executable then takes the same clean way out as on Ctrl-C (arms
    held, bag closed, exit 0) instead of dying on the signal. SIGINT is set too: a process
    started as a background job of a script inherits SIGINT ignored, and Python then leaves it
    ignored (rclpy's own handler, which we do not use, would take it over as well).
    """
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)


class StopSignals:
    """Turns SIGINT and SIGTERM into a stop request while active (a context manager).

    Where `interrupt_on_sigterm` makes both signals an exception (a node's spin ends), this
    suits a loop that must not be interrupted half-way, such as one writing a bag.

    A loop that writes a bag checks `requested` and then closes the bag, so no exception can hit
    it half-way through a write. Only the main thread can install signal handlers.
    """

    def __init__(self, signals: Sequence[signal.Signals] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.signals = tuple(signals)
        self.received: signal.Signals | None = None
        self._previous: dict[signal.Signals, Any] = {}

    @property
    def requested(self) -> bool:
        return self.received is not None

    def __enter__(self) -> StopSignals:
        for signum in self.signals:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        self.received = signal.Signals(signum)


#: Longest a node's spin waits in C before Python can see a signal [s].
SPIN_STEP_S = 0.1


def run_node(prog: str, description: str, make_node: Callable[[], Any],
             argv: Sequence[str] | None = None) -> int:
    """The life of a node executable: safe discovery, --help, init, spin, clean shutdown.

    SIGINT and SIGTERM end it with status 0, the node destroyed. An invalid parameter
    (ValueError, InvalidInputError) or --ros-args ends it with status 2 (1 for a missing file)
    and one line saying why.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from suture_planner.ros.command_line import (
        EXIT_MISSING_INPUT,
        EXIT_USAGE,
        CommandLineError,
        print_error,
    )

    argv = list(sys.argv if argv is None else argv)
    ensure_localhost_discovery()
    parse_node_arguments(argument_parser(prog, description), argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    interrupt_on_sigterm()
    node = None
    try:
        try:
            node = make_node()
        except ValueError as error:
            return print_error(prog, CommandLineError(
                f"invalid parameter {error}",
                EXIT_MISSING_INPUT if "file not found" in str(error) else EXIT_USAGE))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok():  # short turns, so that a signal gets through
            executor.spin_once(timeout_sec=SPIN_STEP_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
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


def parameter_descriptor(name: str, spec: Any) -> Any:
    """The rcl_interfaces ParameterDescriptor of a contract ParameterSpec: its description
    (with the unit), its range (integer or floating point) and whether it is read-only."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    descriptor = ParameterDescriptor(name=name, description=spec.description,
                                     read_only=spec.read_only)
    if spec.range is not None and isinstance(spec.default, int):
        descriptor.integer_range = [IntegerRange(from_value=int(spec.range[0]),
                                                 to_value=int(spec.range[1]), step=1)]
    elif spec.range is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(spec.range[0]), to_value=float(spec.range[1]), step=0.0)]
    return descriptor


def _is_double(default: Any) -> bool:
    """Whether a default makes a double or double-array parameter."""
    if isinstance(default, (list, tuple)):
        return bool(default) and all(isinstance(v, float) for v in default)
    return isinstance(default, float)


def _as_double(value: Any) -> Any:
    """An integer (or integer list) given for a double (array) parameter, as that double."""
    if isinstance(value, (list, tuple)):
        return [_as_double(v) for v in value]
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value


def integers_as_doubles(doubles: set[str]) -> Callable[[Sequence[Any]], list[Any]]:
    """A pre-set callback: an integer (array) set on one of the ``doubles`` parameters is stored
    as that double (array), so ``ros2 param set /node trajectory.handoff_dwell 3`` works."""
    from rclpy.parameter import Parameter

    widened = {Parameter.Type.INTEGER: Parameter.Type.DOUBLE,
               Parameter.Type.INTEGER_ARRAY: Parameter.Type.DOUBLE_ARRAY}

    def widen(parameters: Sequence[Any]) -> list[Any]:
        return [Parameter(p.name, widened[p.type_], _as_double(p.value))
                if p.name in doubles and p.type_ in widened else p for p in parameters]

    return widen


def _declare(node: Any, name: str, spec: Any) -> None:
    """Declare one parameter with its descriptor. A double parameter is declared with dynamic
    typing, so that an integer literal (``:=3``, ``0`` in YAML) is accepted at start as at run
    time; ``build`` then sees it as a double, and refuses a value that is no number."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import ParameterException

    described = hasattr(spec, "description")
    default = _default(spec)
    descriptor = parameter_descriptor(name, spec) if described else ParameterDescriptor()
    descriptor.dynamic_typing = _is_double(default)
    try:
        node.declare_parameter(name, default, descriptor)
    except ParameterException as error:
        meaning = f" ({spec.description})" if described else ""
        raise ValueError(f"{name}: {error}{meaning}") from error


def _default(spec: Any) -> Any:
    """The default of a contract ParameterSpec, or the plain default given instead."""
    return spec.default if hasattr(spec, "description") else spec


def declare_validated_parameters(node: Any, parameters: Mapping[str, Any],
                                 build: Callable[[dict[str, Any]], Any],
                                 apply: Callable[[Any], None]) -> Any:
    """Declare ``parameters`` on ``node`` and return ``build`` of their values.

    A parameter is a contract ParameterSpec (declared with its descriptor: description with the
    unit, range, read_only) or a plain default. An integer set at run time on a double parameter
    is taken as that double. Every later change is accepted only if ``build`` of the whole new
    configuration succeeds; it is then handed to ``apply``. A ValueError or TypeError refuses the
    change with its reason.
    """
    from rcl_interfaces.msg import SetParametersResult

    for name, spec in parameters.items():
        _declare(node, name, spec)
    doubles = {name for name, spec in parameters.items() if _is_double(_default(spec))}

    def values(changes: Sequence[Any] = ()) -> dict[str, Any]:
        current = {name: node.get_parameter(name).value for name in parameters}
        current.update({parameter.name: parameter.value for parameter in changes})
        return {name: _as_double(value) if name in doubles else value
                for name, value in current.items()}

    def validate(changes: Sequence[Any]) -> SetParametersResult:
        try:
            apply(build(values(changes)))
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    configuration = build(values())
    node.add_pre_set_parameters_callback(integers_as_doubles(doubles))
    node.add_on_set_parameters_callback(validate)
    return configuration


def declare_reported_parameters(node: Any, parameters: Mapping[str, Any],
                                values: Mapping[str, Any]) -> None:
    """Declare settings that come from elsewhere (command-line flags) as read-only parameters
    holding ``values``, so that ``ros2 param get/describe`` report what the node uses."""
    for name, spec in parameters.items():
        node.declare_parameter(name, values[name], parameter_descriptor(name, spec),
                               ignore_override=True)

"""The planner, IK and mock driver nodes as OS processes, started the way `ros2 run` would.

Each node is the installed executable of this package, run with the caller's environment (so
ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE carry over) and its output in a log file.

No orphans: every child runs in a process group of its own and gets SIGTERM from the kernel
(Linux ``PR_SET_PDEATHSIG``) when the thread that started it ends, however the launcher ends,
SIGKILL included; a child that outlives it anyway is ended by `NodeProcess.stop`. A driver that
outlived its launcher would answer the next run's goals beside the new one.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from suture_planner.ros.parent_death import parent_death_request

PACKAGE = "suture_planner"


def executable(name: str) -> Path:
    """Where `ros2 run suture_planner NAME` finds NAME."""
    return Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / name


def end_with_parent(parent_pid: int) -> Callable[[], None]:
    """A ``preexec_fn``: in the child, the parent-death request
    (:func:`~suture_planner.ros.parent_death.parent_death_request`), then SIGINT taken back
    from an inherited "ignore": a launcher started as a background job of a script (``cmd &``)
    ignores SIGINT, an ignored signal stays ignored across ``exec``, and its nodes would then
    ignore the SIGINT that stops them."""
    request_parent_death = parent_death_request(parent_pid)

    def request() -> None:
        request_parent_death()
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    return request


def spawn(arguments: Sequence[str], **popen_arguments) -> subprocess.Popen:
    """Start a child that ends with this process: a session (process group) of its own and
    the parent-death signal; the caller's environment."""
    return subprocess.Popen(list(arguments), env=os.environ.copy(), start_new_session=True,
                            preexec_fn=end_with_parent(os.getpid()), **popen_arguments)


def ros_parameter_arguments(parameters: Mapping[str, object]) -> list[str]:
    """``--ros-args -p name:=value ...`` for rclpy (YAML literals)."""
    arguments = ["--ros-args"]
    for name, value in parameters.items():
        if isinstance(value, bool):
            literal = "true" if value else "false"
        elif isinstance(value, (list, tuple)):
            literal = "[" + ", ".join(repr(float(v)) if not isinstance(v, str) else v
                                      for v in value) + "]"
        else:
            literal = str(value)
        arguments += ["-p", f"{name}:={literal}"]
    return arguments


@dataclass
class NodeProcess:
    """One running node executable and its log file (None: it writes to our terminal)."""

    name: str
    process: subprocess.Popen
    log_path: Path | None

    def running(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (a clean rclpy shutdown), then SIGKILL to its process group if it does not
        end in time."""
        return stop_all([self], timeout)[0]


def stop_all(nodes: Sequence[NodeProcess], timeout: float = 10.0) -> list[int]:
    """Stop nodes together: SIGINT to each at once, then SIGKILL to the process group of any
    not ended within ``timeout``, one deadline for all (on a loaded machine slow shutdowns
    overlap instead of adding up); their exit statuses, in order."""
    for node in nodes:
        if node.running():
            node.process.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    for node in nodes:
        try:
            node.process.wait(max(deadline - time.monotonic(), 0.0))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(node.process.pid, signal.SIGKILL)
            node.process.wait()
    return [node.process.returncode for node in nodes]


def start_node(name: str, log_dir: Path | None, parameters: Mapping[str, object] | None = None,
               extra_arguments: Sequence[str] = ()) -> NodeProcess:
    """Start an installed node executable that ends with this process (the caller stops it);
    its output goes to ``log_dir/NAME.log``, or to our terminal when ``log_dir`` is None."""
    arguments = [str(executable(name)), *extra_arguments]
    if parameters:
        arguments += ros_parameter_arguments(parameters)
    if log_dir is None:
        return NodeProcess(name, spawn(arguments), None)
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{name}.log"
    with open(log_path, "ab") as log:
        process = spawn(arguments, stdout=log, stderr=subprocess.STDOUT)
    return NodeProcess(name, process, log_path)

"""The planner, IK and mock driver nodes as OS processes, started the way `ros2 run` would.

Each node is the installed executable of this package, run with the caller's environment (so
ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE carry over) and its output in a log file.
"""

from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import get_package_prefix

PACKAGE = "suture_planner"


def executable(name: str) -> Path:
    """Where `ros2 run suture_planner NAME` finds NAME."""
    return Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / name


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
        """SIGINT (a clean rclpy shutdown), then SIGKILL if it does not end in time."""
        if self.running():
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode


def start_node(name: str, log_dir: Path | None, parameters: Mapping[str, object] | None = None,
               extra_arguments: Sequence[str] = ()) -> NodeProcess:
    """Start an installed node executable in a session of its own (the caller stops it);
    its output goes to ``log_dir/NAME.log``, or to our terminal when ``log_dir`` is None."""
    arguments = [str(executable(name)), *extra_arguments]
    if parameters:
        arguments += ros_parameter_arguments(parameters)
    if log_dir is None:
        process = subprocess.Popen(arguments, env=os.environ.copy(), start_new_session=True)
        return NodeProcess(name, process, None)
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{name}.log"
    with open(log_path, "ab") as log:
        process = subprocess.Popen(arguments, stdout=log, stderr=subprocess.STDOUT,
                                   env=os.environ.copy(), start_new_session=True)
    return NodeProcess(name, process, log_path)

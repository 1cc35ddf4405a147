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
import ctypes
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import get_package_prefix

PACKAGE = "suture_planner"


def executable(name: str) -> Path:
    """Where `ros2 run suture_planner NAME` finds NAME."""
    return Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / name


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PARENT_DEATH_SIGNAL = signal.SIGTERM


def end_with_parent(parent_pid: int) -> Callable[[], None]:
    """A ``preexec_fn``: in the child, ask for PARENT_DEATH_SIGNAL when the parent ends, and end
    at once if the parent ended before the request was made (the kernel would not send it).
    libc is looked up here, in the parent: the child only makes two system calls."""
    prctl = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None

    def request() -> None:
        if prctl is not None:
            prctl(PR_SET_PDEATHSIG, int(PARENT_DEATH_SIGNAL), 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(1)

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
        if self.running():
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        return self.process.returncode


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

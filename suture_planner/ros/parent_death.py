"""A child process that ends with its parent, however the parent ends (SIGKILL included).

Linux's ``PR_SET_PDEATHSIG`` has the kernel send the child a signal when its parent ends. The
request is made in the child; a parent that ended before it was made would never send it, so
the child then ends at once. Used by the launchers (:mod:`suture_planner.apps.trials.system`)
and by the mock driver's real-time process: beside a robot, a node that outlives its launcher
would answer the next run's commands.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Callable

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PARENT_DEATH_SIGNAL = signal.SIGTERM


def parent_death_request(parent_pid: int) -> Callable[[], None]:
    """A call for the child to make: ask for PARENT_DEATH_SIGNAL when ``parent_pid`` ends, and
    end at once if it already has. libc is looked up here, so the call itself only makes two
    system calls (safe in a ``preexec_fn``)."""
    prctl = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None

    def request() -> None:
        if prctl is not None:
            prctl(PR_SET_PDEATHSIG, int(PARENT_DEATH_SIGNAL), 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(1)

    return request

"""A child started with the parent-death request ends when its parent is SIGKILLed."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

PARENT = """
import os, subprocess, sys, time
from suture_planner.ros.parent_death import parent_death_request
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"],
                         preexec_fn=parent_death_request(os.getpid()))
print(child.pid, flush=True)
time.sleep(120)
"""


def ended(pid: int) -> bool:
    """Gone, or a zombie waiting for whoever adopted it."""
    stat = Path(f"/proc/{pid}/stat")
    try:
        return stat.read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def test_the_child_ends_when_its_parent_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    try:
        child_pid = int(parent.stdout.readline())
        assert not ended(child_pid)
        parent.kill()
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while not ended(child_pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert ended(child_pid)
    finally:
        parent.kill()
        parent.stdout.close()

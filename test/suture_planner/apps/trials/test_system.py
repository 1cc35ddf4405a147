"""Node processes stopped together: SIGINT to each at once, one deadline for all, then SIGKILL."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from suture_planner.apps.trials.system import NodeProcess, spawn, stop_all

SLOW_TO_STOP = """
import signal, sys, time
def stop(*_):
    open(sys.argv[1], "w").write(str(time.time()))
    time.sleep(float(sys.argv[2]))  # a slow clean shutdown
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
open(sys.argv[1] + ".ready", "w").close()
time.sleep(120)
"""


def slow_node(tmp_path: Path, name: str, shutdown_s: float) -> NodeProcess:
    marker = tmp_path / name
    process = spawn([sys.executable, "-c", SLOW_TO_STOP, str(marker), str(shutdown_s)])
    deadline = time.monotonic() + 60.0
    while not marker.with_suffix(".ready").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return NodeProcess(name, process, None)


def test_slow_shutdowns_overlap_and_end_cleanly(tmp_path):
    nodes = [slow_node(tmp_path, f"node{i}", 3.0) for i in range(3)]
    assert stop_all(nodes, timeout=30.0) == [0, 0, 0]
    got_sigint = sorted(float((tmp_path / node.name).read_text()) for node in nodes)
    assert got_sigint[-1] - got_sigint[0] < 2.0  # all signalled before the first ended


def test_a_node_that_outlasts_the_deadline_is_killed(tmp_path):
    quick, stuck = slow_node(tmp_path, "quick", 0.0), slow_node(tmp_path, "stuck", 60.0)
    assert stop_all([quick, stuck], timeout=3.0) == [0, -9]
    assert not stuck.running()


def test_a_child_takes_sigint_even_when_its_launcher_ignores_it(tmp_path):
    """A launcher run as a script's background job ignores SIGINT; its nodes must not."""
    handler = "import signal; print(signal.getsignal(signal.SIGINT))"
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ignoring = subprocess.run([sys.executable, "-c", handler], capture_output=True, text=True)
        spawned = spawn([sys.executable, "-c", handler], stdout=subprocess.PIPE, text=True)
        output, _ = spawned.communicate(timeout=60)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert ignoring.stdout.strip() == str(int(signal.SIG_IGN))  # what a plain child inherits
    assert output.strip() == str(signal.default_int_handler)

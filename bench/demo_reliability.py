"""Does the main job pass under load? Runs it N times beside K busy processes; prints each run.

Prints figures; it is not a test. Each run is ``tools/run_demo.sh`` (what ``make demo`` runs:
setup check, a locked ROS_DOMAIN_ID of its own, ``suture_trials --trials 8`` into a fresh
directory, Table I) while K processes spin on the CPUs (pure Python loops, ended with this
process: process group and parent-death signal). A run passes when the job exits 0 and its last
line says every trial completed; otherwise the reason is its last line (or the exit status).
Retries are counted apart: a run that needed them passes, and says so.

Usage: ``python bench/demo_reliability.py --runs N --load K [--trials T]`` (T: trials per run,
8 as the demo; fewer keep a shared machine free). The target on a 2-core machine: 10 of 10
with K = 2.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from suture_planner.apps.trials.system import spawn  # noqa: E402

BUSY_LOOP = "while True: pass"
LAST_LINE = re.compile(r"suture_trials: (\d+) of (\d+) trials completed, (\d+) retried, "
                       r"(\d+) failed")


@dataclass(frozen=True)
class RunResult:
    """One run of the main job: passed or not, why, retries, wall time."""

    passed: bool
    reason: str
    retried: int
    seconds: float


def run_demo(trials: int, out: Path) -> RunResult:
    """One run of tools/run_demo.sh with ``--trials`` overriding the demo's 8 if asked."""
    started = time.monotonic()
    env = {key: value for key, value in os.environ.items() if key != "ROS_DOMAIN_ID"}
    env["DEMO_OUT"] = str(out)
    extra = [] if trials == 8 else ["--trials", str(trials)]
    job = subprocess.run(["bash", "tools/run_demo.sh", *extra], cwd=ROOT, env=env,
                         capture_output=True, text=True)
    seconds = time.monotonic() - started
    lines = [line for line in (job.stdout + job.stderr).splitlines() if line.strip()]
    summary = next((line for line in reversed(lines) if LAST_LINE.search(line)), "")
    match = LAST_LINE.search(summary)
    if job.returncode == 0 and match and match.group(1) == match.group(2):
        return RunResult(True, summary, int(match.group(3)), seconds)
    reason = summary or (lines[-1] if lines else "no output")
    return RunResult(False, f"exit status {job.returncode}: {reason}",
                     int(match.group(3)) if match else 0, seconds)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10, help="runs of the main job (10)")
    parser.add_argument("--load", type=int, default=2, help="busy processes beside it (2)")
    parser.add_argument("--trials", type=int, default=8, help="trials per run (8, the demo)")
    args = parser.parse_args()
    if args.runs < 1 or args.load < 0 or args.trials < 1:
        parser.error("--runs and --trials must be at least 1, --load at least 0")
    load = [spawn([sys.executable, "-c", BUSY_LOOP]) for _ in range(args.load)]
    print(f"main job x {args.runs}, {args.trials} trials each, beside {args.load} busy "
          f"processes on {os.cpu_count()} CPUs", flush=True)
    passed = 0
    try:
        with tempfile.TemporaryDirectory(prefix="demo_reliability_") as scratch:
            for run in range(1, args.runs + 1):
                result = run_demo(args.trials, Path(scratch) / f"run_{run:02d}")
                passed += result.passed
                print(f"run {run:2d}: {'pass' if result.passed else 'FAIL'} "
                      f"({result.seconds:.0f} s, {result.retried} retried): {result.reason}",
                      flush=True)
    finally:
        for process in load:
            process.kill()
            process.wait()
    print(f"{passed} of {args.runs} runs passed with {args.load} busy processes")
    return 0 if passed == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())

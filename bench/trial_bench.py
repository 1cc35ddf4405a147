"""Wall time of full suturing trials and of their analysis; bag sizes; joint-state accounting.

Prints figures; it is not a test. Runs the real trial runner (``trials.run.run_trials``: the
installed planner_node and raven_ik_node once, a mock_raven_node per trial, the execution at real
time, one bag per trial) for ``--trials`` trials (8; ``--quick``: 2), with loopback DDS in a domain
of its own, and reports:

* each trial's wall time and its steps (from the runner's progress calls, the stitch's end from
  the bag's END marker), beside the stitch's planned duration;
* the wall time of ``trials.analyze.analyze_bags`` on eight trials (target <= 5 s): the recorded
  bags, repeated in turn up to eight when fewer were recorded;
* each bag's size and messages per topic;
* joint-state accounting per bag and arm, from the header stamps. The driver stamps both arms'
  measured_js of one 1 ms loop iteration with the same time and publishes them once per
  iteration (after a late wake-up it catches up the missed steps, then publishes once); every
  10th tick it also publishes setpoint_js with that same stamp, right after. So a setpoint_js
  stamp without its measured_js is a measured_js the driver sent and the bag lacks (an exact
  check on every 10th tick), while a gap > 1.5 ms whose state ticks are all there is the
  driver's own (compare its late count: ``loop: N iterations, M late`` in
  OUT/logs/mock_raven_node.log, one line per trial). Losses are counted up to the trial's END
  marker: the runner closes the bag once every driver stream is recorded past it (or says which
  lag after 20 s), and what the
  driver publishes while the bag closes (the tail) is shown apart. Also: messages, stamp span,
  expected at 1 kHz, stamps one arm has and the other lacks.

Usage: ``python bench/trial_bench.py [--trials K | --quick] [--out DIR]`` (DIR must not exist).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import numpy as np
from service_bench import isolate_dds, machine
from suture_msgs.msg import TrialMarker

from suture_planner.apps.trials.analyze import (
    ARMS,
    IK_TOPIC,
    JOINT_TOPICS,
    MARKER_TOPIC,
    analyze_bags,
)
from suture_planner.apps.trials.bag_reader import BagReader, BagSummary
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.recorder_node import subscription_qos
from suture_planner.apps.trials.run import TrialOptions, run_trials
from suture_planner.ros import conversions

ANALYSED_TRIALS = 8
TARGET_ANALYSIS_S = 5.0
PERIOD_NS = 1_000_000  # measured_js at 1 kHz
GAP_NS = 1_500_000  # a stamp gap above 1.5 periods
SETPOINT_TOPICS = {arm: f"/{arm}/setpoint_js" for arm in ARMS}
DRIVER_LOOP = re.compile(r"loop: (\d+) iterations, (\d+) late")
# Runner steps as the progress bar names them, and this bench's columns; "END" is the bag's END
# marker (the stitch done), after which the runner records the last joint states, closes the bag
# and stops the driver.
STEPS = {"start": "spawn + bag", "starting the driver": "driver up", "planning": "plan",
         "solving IK": "IK", "moving to the start": "to start", "suturing": "stitch",
         "END": "after END", "recording the last joint states": "after END"}

class StepClock(Progress):
    """The runner's progress bar, also noting the wall clock (ns) of each trial's steps."""

    def __init__(self) -> None:
        super().__init__()
        self.marks: dict[int, list[tuple[str, int]]] = {}

    def start_trial(self, trial: int, trials: int) -> None:
        self.marks[trial] = [("start", time.time_ns())]
        super().start_trial(trial, trials)

    def step(self, name: str) -> None:
        self.marks[self.trial].append((name, time.time_ns()))
        super().step(name)

    def note(self, text: str) -> None:
        """The runner's end-of-trial line, after the bag is closed and the driver stopped."""
        self.marks[self.trial].append(("done", time.time_ns()))
        super().note(text)


@dataclass
class BagFacts:
    """What this bench reads from one trial's bag; stamps in ns per topic."""

    end_ns: int | None = None
    planned_stitch_s: float | None = None
    stamps: dict[str, np.ndarray] = field(default_factory=dict)


def read_bag(bag: Path) -> BagFacts:
    """The END marker's time, the stitch's planned duration, measured/setpoint_js stamps."""
    facts = BagFacts()
    stamps: dict[str, list[int]] = {topic: [] for arm in ARMS
                                    for topic in (JOINT_TOPICS[arm], SETPOINT_TOPICS[arm])}
    with BagReader(bag) as reader:
        for item in reader.messages([MARKER_TOPIC, IK_TOPIC, *stamps]):
            if item.topic in stamps:
                stamp = item.message.header.stamp
                stamps[item.topic].append(stamp.sec * 1_000_000_000 + stamp.nanosec)
            elif item.topic == IK_TOPIC:
                facts.planned_stitch_s = conversions.seconds(
                    item.message.left.points[-1].time_from_start)
            elif item.message.event == TrialMarker.EVENT_END:
                facts.end_ns = item.timestamp_ns
    facts.stamps = {topic: np.array(values, dtype=np.int64) for topic, values in stamps.items()}
    return facts


def step_times(marks: list[tuple[str, int]], end_ns: int | None) -> dict[str, float]:
    """Seconds per column of STEPS (a step unknown to it under its own name), and the trial."""
    if end_ns is not None:
        marks = sorted([*marks, ("END", end_ns)], key=lambda mark: mark[1])
    times: dict[str, float] = {}
    for (name, earlier), (_, later) in pairwise(marks):
        label = STEPS.get(name, name)
        times[label] = times.get(label, 0.0) + (later - earlier) * 1e-9
    times["trial"] = (marks[-1][1] - marks[0][1]) * 1e-9
    return times


def bag_summary(bag: Path) -> BagSummary:
    with BagReader(bag) as reader:
        return reader.summary()


def bag_megabytes(bag: Path) -> float:
    return sum(f.stat().st_size for f in bag.rglob("*") if f.is_file()) / 1e6


def accounting(facts: BagFacts, arm: str, other: str) -> dict[str, float]:
    """One arm's measured_js stamps against 1 kHz, the other arm and its own setpoint_js."""
    stamps = facts.stamps[JOINT_TOPICS[arm]]
    other_stamps = facts.stamps[JOINT_TOPICS[other]]
    distinct = np.unique(stamps)
    gaps = np.diff(distinct)
    big = gaps[gaps > GAP_NS]
    first, last = max(stamps[0], other_stamps[0]), min(stamps[-1], other_stamps[-1])
    both = distinct[(distinct >= first) & (distinct <= last)]
    # setpoint_js before the first measured_js: only the subscriptions' start, not a loss
    ticks = facts.stamps[SETPOINT_TOPICS[arm]]
    ticks = ticks[ticks >= stamps[0]]
    missing = ticks[~np.isin(ticks, distinct)]
    # The runner closes the bag once every driver stream is recorded past the END marker; what
    # the driver publishes while the bag closes is the recording's tail, in it or not.
    end = facts.end_ns if facts.end_ns is not None else int(ticks[-1])
    return {
        "recorded": len(stamps),
        "distinct": len(distinct),
        "span_s": (stamps[-1] - stamps[0]) * 1e-9,
        "expected": round((stamps[-1] - stamps[0]) / PERIOD_NS) + 1,
        "gaps": len(big),
        "gap_ticks": int(np.sum(np.round(big / PERIOD_NS) - 1)),
        "max_gap_ms": float(gaps.max()) * 1e-6,
        "one_sided": int(np.setdiff1d(both, other_stamps).size),
        "ticks": len(ticks),
        "lost_inside": int(np.sum(missing <= stamps[-1])),
        "lost_after": int(np.sum((missing > stamps[-1]) & (missing <= end))),
        "tail_missing": int(np.sum(missing > max(end, int(stamps[-1])))),
        "tail_s": max(int(ticks[-1] - stamps[-1]), 0) * 1e-9,
        "before_end_s": max((facts.end_ns or 0) - int(stamps[-1]), 0) * 1e-9,
        "per_tick": len(distinct) / max(int(np.sum(ticks <= stamps[-1])), 1),
    }


def driver_loops(out: Path) -> list[tuple[int, int]]:
    """(iterations, late) of each mock_raven_node run, in trial order."""
    log = out / "logs" / "mock_raven_node.log"
    return [(int(n), int(m)) for n, m in DRIVER_LOOP.findall(log.read_text())]


def print_trial_times(total: float, marks: dict[int, list[tuple[str, int]]],
                      facts: list[BagFacts]) -> None:
    steps = [step_times(marks[i], fact.end_ns) for i, fact in enumerate(facts)]
    columns = list(dict.fromkeys(name for step in steps for name in step))
    print(f"\nrun_trials, {len(facts)} trial(s) at real time: {total:.1f} s, of which "
          f"{total - sum(step['trial'] for step in steps):.1f} s starting and stopping "
          "planner_node, raven_ik_node and the session")
    print("per trial, s: " + "  ".join(f"{name:>10}" for name in columns) + "  planned stitch")
    for i, (step, fact) in enumerate(zip(steps, facts, strict=True)):
        cells = "  ".join(f"{step.get(name, float('nan')):10.3f}" for name in columns)
        print(f"  trial_{i:02d}:   {cells}  {fact.planned_stitch_s:14.3f}")


def print_analysis(bags: list[Path]) -> None:
    analysed = [bags[i % len(bags)] for i in range(ANALYSED_TRIALS)]
    started, cpu = time.perf_counter(), time.process_time()
    analysis = analyze_bags(analysed)
    elapsed, cpu = time.perf_counter() - started, time.process_time() - cpu
    source = (f"{ANALYSED_TRIALS} recorded bags" if len(bags) >= ANALYSED_TRIALS else
              f"{len(bags)} recorded bag(s), repeated in turn to {ANALYSED_TRIALS}")
    verdict = "PASS" if elapsed <= TARGET_ANALYSIS_S else "FAIL"
    print(f"\nanalyze_bags on {ANALYSED_TRIALS} trials ({source}; bags fresh in the page cache): "
          f"{elapsed:.2f} s wall ({cpu:.2f} s CPU), {len(analysis.table.trials)} measured, "
          f"{len(analysis.skipped)} skipped (target <= {TARGET_ANALYSIS_S:g} s): {verdict}")
    for note in analysis.skipped:
        print(f"  skipped: {note}")


def print_bags(bags: list[Path], summaries: list[BagSummary]) -> None:
    counts = [summary.counts for summary in summaries]
    print("\nbag size, MB: " + "  ".join(f"{bag_megabytes(bag):.2f}" for bag in bags))
    print("messages per topic, per trial:")
    for topic in sorted(set().union(*counts)):
        print(f"  {topic:<26}" + "".join(f"{c.get(topic, 0):>8}" for c in counts))


def print_conclusion(lost: dict[str, int], estimate: float, tail: int, uncovered: float,
                     unexplained: int) -> None:
    """What the joint-state accounting of every trial shows, in words."""
    print("\nconclusion:")
    if not any(lost.values()):
        print("  no measured_js lost between driver and bag: every state tick's measured_js is in "
              "the bag, both arms hold the same stamps, no duplicates")
    else:
        print(f"  measured_js LOST between driver and bag (both arms, all trials): "
              f"{lost['lost_inside']} state ticks without their measured_js within the recorded "
              f"span and {lost['lost_after']} after the last recorded one and before the END "
              "marker (the driver kept publishing: its setpoint_js of those ticks is in the "
              "bag); about "
              f"{estimate:.0f} measured_js in all (lost state ticks x measured_js per state "
              f"tick); {lost['one_sided']} stamps on one arm only, {lost['duplicates']} "
              "duplicates")
    print(f"  tail after the END marker, published while the bag was closing: {tail} state "
          "ticks with their setpoint_js in the bag and not their measured_js (not counted lost)")
    if uncovered > 0.0:
        print(f"  the last recorded measured_js precedes the trial's END marker by up to "
              f"{uncovered:.2f} s: the analysis has no measured joints for the end of the stitch")
    print("  " + (
        "gaps > 1.5 ms: no trial has more than the driver's late iterations (counted over its "
        "whole run), so they can all be its own late wake-ups (steps caught up, published "
        "once); the state-tick check above is the exact test for losses"
        if unexplained == 0 else
        f"gaps > 1.5 ms: {unexplained} more than the driver's late iterations (a publish delayed "
        "after an on-time wake-up, e.g. waiting for the driver's lock, or a loss)"))


def print_joint_states(out: Path, facts: list[BagFacts], summaries: list[BagSummary]) -> None:
    loops = driver_loops(out)
    if len(loops) != len(facts):
        print(f"driver log: {len(loops)} 'loop:' lines for {len(facts)} trials; no late counts")
        loops = [(-1, -1)] * len(facts)
    offered = next(t.qos for t in summaries[0].topics if t.topic == JOINT_TOPICS["left"])
    taken = subscription_qos(offered)
    print(f"\njoint states: measured_js offered {offered[0].reliability.name}, recorder takes "
          f"{taken.reliability.name} {taken.history.name}; state ticks = setpoint_js stamps "
          "from the first measured_js on")
    print("  bag      arm   recorded distinct  span s expected  gaps ticks-in-gaps max-gap-ms "
          "one-sided | state ticks  js lost: in span  to END | tail after END: no js  s | "
          "END-last js s | "
          "driver: iterations   late")
    lost = {"lost_inside": 0, "lost_after": 0, "one_sided": 0, "duplicates": 0}
    estimate = uncovered = 0.0
    unexplained = 0
    for i, (fact, (iterations, late)) in enumerate(zip(facts, loops, strict=True)):
        gaps = 0
        for arm, other in zip(ARMS, reversed(ARMS), strict=True):
            r = accounting(fact, arm, other)
            print(f"  trial_{i:02d} {arm:<5} {r['recorded']:8d} {r['distinct']:8d} "
                  f"{r['span_s']:7.2f} {r['expected']:8d} {r['gaps']:5d} {r['gap_ticks']:13d} "
                  f"{r['max_gap_ms']:10.1f} {r['one_sided']:9d} | {r['ticks']:11d} "
                  f"{r['lost_inside']:16d} {r['lost_after']:6d} | {r['tail_missing']:20d} "
                  f"{r['tail_s']:4.2f} | {r['before_end_s']:13.2f} | "
                  f"{iterations:18d} {late:6d}")
            for key in ("lost_inside", "lost_after", "one_sided"):
                lost[key] += r[key]
            lost["duplicates"] += r["recorded"] - r["distinct"]
            estimate += (r["lost_inside"] + r["lost_after"]) * r["per_tick"]
            gaps = max(gaps, r["gaps"])
            uncovered = max(uncovered, r["before_end_s"])
        unexplained += max(gaps - late, 0) if late >= 0 else gaps
    tail = sum(accounting(fact, arm, other)["tail_missing"] for fact in facts
               for arm, other in zip(ARMS, reversed(ARMS), strict=True))
    print_conclusion(lost, estimate, tail, uncovered, unexplained)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--trials", type=int, default=8, help="trials to record (8)")
    group.add_argument("--quick", action="store_true", help="record 2 trials, analyse them x4")
    parser.add_argument("--out", type=Path, help="output directory (default: a new temp dir)")
    args = parser.parse_args()
    trials = 2 if args.quick else args.trials
    if trials < 1:
        parser.error("--trials must be at least 1")
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out} exists; the driver log must hold this run's lines only")
    out = args.out or Path(tempfile.mkdtemp(prefix="trial_bench_")) / "trials"
    dds = isolate_dds(200 + os.getpid() % 10)
    print(machine())
    print(f"DDS: {dds}; output {out}")

    progress = StepClock()
    started = time.perf_counter()
    bags = run_trials(TrialOptions(trials=trials), out, progress)
    total = time.perf_counter() - started
    progress.done()

    facts = [read_bag(bag) for bag in bags]
    summaries = [bag_summary(bag) for bag in bags]
    print_trial_times(total, progress.marks, facts)
    print_analysis(bags)
    print_bags(bags, summaries)
    print_joint_states(out, facts, summaries)
    print(f"\nload average after the run: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""suture_trials under faults, as OS processes: the runner SIGKILLed mid-stitch, with both
storages (its bag recovered, nothing lost that was received a second before the kill, its
children gone); an arm disabled mid-stitch and the driver SIGKILLed mid-stitch (those trials
failed, the run goes on); and a domain that already runs a planner_node (refused, or used
when asked)."""

from __future__ import annotations

import contextlib
import shutil
import sqlite3
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from suture_planner.apps.trials.bag_reader import BagReader
from test.conftest import installed_executable
from test.suture_planner.apps.test_bringup import alive

STORAGES = ["mcap", "sqlite3"]
WINDOW_MESSAGES = 500
"""The runner is killed once the test has received this many measured_js of the stitch a
second or more before: the bag must hold every one of them."""
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def children(parent: int) -> dict[int, str]:
    """Process id -> command line of the processes ``parent`` started."""
    listing = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(parent)],
                             capture_output=True, text=True).stdout
    return {int(line.split()[0]): line for line in listing.splitlines()}


class Runner:
    """suture_trials as its own process; its progress lines (stderr) are watched."""

    def __init__(self, out: Path, *args: str) -> None:
        self.process = subprocess.Popen(
            [str(installed_executable("suture_trials")), "--out", str(out),
             "--angular-speed-deg", "60", *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.stderr: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.process.stderr:
            self.stderr.append(line)

    def saw(self, text: str) -> bool:
        return self.count(text) > 0

    def count(self, text: str) -> int:
        return sum(text in line for line in self.stderr)

    def finish(self, timeout: float = 240.0) -> tuple[int, str, str]:
        stdout = self.process.stdout.read()
        self.process.wait(timeout)
        self._reader.join(5.0)
        return self.process.returncode, stdout, "".join(self.stderr)


def stamp_ns(message: JointState) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


def independent_counts(bag: Path, storage: str) -> Counter:
    """Messages per topic as read without our code: mcap's stream reader on the file as the
    kill left it (it ends inside the data), or plain sqlite3."""
    counts: Counter[str] = Counter()
    if storage == "mcap":
        topics = {}
        with next(bag.glob("*.mcap")).open("rb") as stream, contextlib.suppress(EndOfFile):
            for record in StreamReader(stream).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    counts[topics[record.channel_id]] += 1
    else:
        with contextlib.closing(sqlite3.connect(next(bag.glob("*.db3")))) as db:
            counts.update(dict(db.execute("SELECT t.name, COUNT(*) FROM messages m JOIN topics t "
                                          "ON m.topic_id = t.id GROUP BY t.name").fetchall()))
    return counts


@pytest.mark.parametrize("storage", STORAGES)
def test_sigkill_of_the_runner_mid_stitch_loses_nothing_received_a_second_before(
        tmp_path, ros, storage):
    seen: list[tuple[int, int]] = []  # a separate subscriber's (received, header stamp), ns
    ros.node.create_subscription(
        JointState, "/left/measured_js",
        lambda message: seen.append((time.time_ns(), stamp_ns(message))), KEEP_ALL)
    out = tmp_path / "run"
    runner = Runner(out, "--trials", "2", "--storage", storage)
    assert ros.spin_until(lambda: runner.saw("trial 2/2: suturing"), timeout=240.0), runner.stderr
    suturing_ns = time.time_ns()

    def into_the_stitch() -> bool:
        """More than WINDOW_MESSAGES received since the stitch began, a second ago or more."""
        cutoff = time.time_ns() - 10**9
        return sum(suturing_ns <= received <= cutoff for received, _ in seen) > WINDOW_MESSAGES

    assert ros.spin_until(into_the_stitch, timeout=60.0)
    if runner.saw("trial 01 failed"):  # a loaded machine: the retry's stitch, then
        assert ros.spin_until(lambda: runner.count("trial 2/2: suturing") == 2, timeout=240.0)
        suturing_ns = time.time_ns()
        assert ros.spin_until(into_the_stitch, timeout=60.0)
    nodes = children(runner.process.pid)
    assert len(nodes) == 3, nodes  # planner, IK and this trial's driver
    kill_ns = time.time_ns()
    runner.process.kill()
    runner.finish()
    ros.spin_until(lambda: not any(alive(pid) for pid in nodes), timeout=10.0)
    assert not any(alive(pid) for pid in nodes), "the runner's nodes outlived it"

    bag = out / "trial_01"
    theirs = independent_counts(bag, storage)
    if storage == "mcap":
        shutil.copy(next(bag.glob("*.mcap")), tmp_path / "as_killed.mcap")
    with BagReader(bag) as reader:
        assert reader.recovery is not None
        counts = reader.summary().counts
        recorded = [stamp_ns(deserialize_message(raw.data, JointState))
                    for raw in reader.raw_messages(["/left/measured_js"])]
    assert counts == dict(theirs)
    assert recorded, counts
    # what the separate subscriber had received a second before the kill (since the bag began)
    window = {stamp for received, stamp in seen
              if received <= kill_ns - 10**9 and stamp >= min(recorded)}
    assert len(window) > WINDOW_MESSAGES
    lost = sorted(window - set(recorded))
    assert not lost, (f"{len(lost)} lost, published {(kill_ns - lost[-1]) / 1e9:.2f} to "
                      f"{(kill_ns - lost[0]) / 1e9:.2f} s before the kill; the bag's last is "
                      f"{(kill_ns - max(recorded)) / 1e9:.2f} s before it")

    analysis = subprocess.run([str(installed_executable("suture_analyze")), str(out / "trial_00"),
                               str(bag), "--out", str(tmp_path / "analysis")],
                              capture_output=True, text=True, timeout=120)
    assert analysis.returncode == 0, analysis.stderr
    assert "trial_01#1: cut short" in analysis.stderr
    assert "(n = 1)" in analysis.stdout


def test_a_disabled_arm_and_a_killed_driver_fail_their_trials_and_the_run_goes_on(
        tmp_path, ros):
    """Trial 1: the right arm is disabled mid-stitch (--executor crtk stops on DISABLED); trial
    2: its driver is SIGKILLed mid-stitch; trial 3 runs as usual. (The bags of killed
    processes, in both storages, are the runner-kill test's.)"""
    from crtk_msgs.msg import StringStamped

    out = tmp_path / "run"
    runner = Runner(out, "--trials", "3", "--no-noise", "--executor", "crtk")
    disable = ros.node.create_publisher(StringStamped, "/right/state_command", 10)
    assert ros.spin_until(lambda: runner.saw("trial 1/3: suturing"), timeout=240.0), (
        runner.stderr)
    ros.spin_until(lambda: False, timeout=0.5)  # part-way into the stitch
    disable.publish(StringStamped(string="disable"))
    assert ros.spin_until(lambda: runner.saw("trial 2/3: suturing"), timeout=240.0), (
        runner.stderr)
    ros.spin_until(lambda: False, timeout=1.0)  # part-way into the stitch
    (driver,) = [pid for pid, line in children(runner.process.pid).items()
                 if "mock_raven_node" in line]
    subprocess.run(["kill", "-KILL", str(driver)], check=True)
    status, stdout, stderr = runner.finish(timeout=400.0)
    failures = [line.strip() for line in stderr.splitlines() if "failed" in line]
    assert status == 1, stderr
    assert "trial 00 failed: stitch: the right arm became DISABLED" in stderr, failures
    assert "trial 01 failed: mock_raven_node ended (signal 9) while stitch" in stderr, failures
    assert "(n = 1)" in stdout, stderr
    assert "trial_02#2" in (out / "table1.json").read_text()  # bag name # trial index
    assert stdout.rstrip().splitlines()[-1] == (
        "suture_trials: 1 of 3 trials completed, 0 retried, 2 failed")
    report = (out / "run_report.md").read_text()
    assert "trial 00: failed: stitch: the right arm became DISABLED" in report
    assert "trial 01: failed: mock_raven_node ended" in report


def test_a_second_planner_node_on_the_domain_is_refused_by_name_or_used(
        tmp_path, start_process, ros):
    from suture_msgs.srv import PlanSuture

    planner = start_process("planner_node")
    client = ros.node.create_client(PlanSuture, "/plan_suture")
    assert ros.spin_until(client.service_is_ready, timeout=60.0), planner.output()
    refused = subprocess.run([str(installed_executable("suture_trials")), "--trials", "1",
                              "--out", str(tmp_path / "refused")],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2
    assert "already has /planner_node" in refused.stderr
    assert not (tmp_path / "refused" / "trial_00").exists()

    used = Runner(tmp_path / "used", "--trials", "1", "--use-running-nodes", "--no-analysis")
    status, stdout, stderr = used.finish()
    assert status == 0, stderr
    assert stdout.rstrip().splitlines()[-1] == (
        "suture_trials: 1 of 1 trials completed, 0 retried, 0 failed")
    assert not (tmp_path / "used" / "logs" / "planner_node.log").exists()  # not started

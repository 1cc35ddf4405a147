"""CRTK conformance and figures of one arm: what holds and what does not (docs/crtk.md).

    python bench/crtk_conformance.py                      # starts a mock_raven_node, tries /left
    python bench/crtk_conformance.py --namespace /arm1 --no-mock   # an arm already running

Talks to the arm only through CRTK topics, the way CRTK's Python client does (reliable
keep-last-10, a latched state_command, busy-then-idle move waits), so it runs against any CRTK
arm: the mock, a Raven II through its CRTK topics, a dVRK PSM. It moves the arm: a 0.05 rad
move_jp of the first joint and back, and small servo_jp ramps. Prints one line per check
(PASS / FAIL / SKIP, with the figure), then the figures of the issue's targets:

* move_jp of 0.05 rad: busy seen, idle within 2 s, final error <= 1 mrad;
* servo_jp streamed at 200 Hz and 1 kHz: measured within 1 mrad of the last command 50 ms
  after it;
* a state command answered by operating_state within 50 ms (p95);
* measured_js at 1 kHz.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


class Report:
    def __init__(self) -> None:
        self.failed = 0

    def check(self, name: str, ok: bool | None, detail: str = "") -> None:
        verdict = "SKIP" if ok is None else "PASS" if ok else "FAIL"
        self.failed += ok is not None and not ok
        print(f"{verdict}  {name}" + (f": {detail}" if detail else ""), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--namespace", default="/left", help="the arm's namespace (/left)")
    parser.add_argument("--no-mock", action="store_true",
                        help="do not start a mock_raven_node: the arm already runs")
    parser.add_argument("--joint", type=int, default=0, help="joint moved by the checks (0)")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    driver = None
    if not args.no_mock:
        os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
        executable = ROOT / "install" / "suture_planner" / "lib" / "suture_planner" / \
            "mock_raven_node"
        driver = subprocess.Popen([str(executable), "--ros-args", "-p",
                                   "noise_std:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        return run(args.namespace, args.joint)
    finally:
        if driver is not None:
            driver.send_signal(2)
            driver.wait(15)


def run(namespace: str, joint: int) -> int:
    import rclpy
    from crtk_msgs.msg import OperatingState
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from suture_planner.ros.crtk_client import CRTK_QOS, CrtkArmClient
    from suture_planner.ros.ros_env import spin_until

    rclpy.init()
    node = rclpy.create_node("crtk_conformance")
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def wait(done, timeout: float) -> bool:
        return spin_until(executor, done, timeout, step=0.001)

    report = Report()
    arm = CrtkArmClient(node, namespace, wait)
    ns = arm.namespace
    states: list[tuple[int, OperatingState]] = []
    node.create_subscription(OperatingState, f"{ns}/operating_state",
                             lambda m: states.append((time.time_ns(), m)), CRTK_QOS)
    measured: list[tuple[int, JointState]] = []
    node.create_subscription(JointState, f"{ns}/measured_js",
                             lambda m: measured.append((time.time_ns(), m)), 1000)
    poses: dict[str, list] = {"measured_cp": [], "setpoint_cp": []}
    for topic, store in poses.items():
        node.create_subscription(PoseStamped, f"{ns}/{topic}", store.append, CRTK_QOS)

    report.check("operating_state and measured_js arrive", arm.connected(30.0))
    if arm.state is None or arm.measured is None:
        return 1
    wait(lambda: False, 0.5)
    for topic in ("operating_state", "measured_js", "setpoint_js", "measured_cp",
                  "setpoint_cp"):
        info = node.get_publishers_info_by_topic(f"{ns}/{topic}")
        report.check(f"{topic} published, reliable", bool(info) and all(
            i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in info),
            f"{len(info)} publisher(s)")
    latched = node.get_publishers_info_by_topic(f"{ns}/operating_state")
    report.check("operating_state latched (transient local)", bool(latched) and all(
        i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in latched))
    for topic in ("state_command", "servo_jp", "servo_jr", "move_jp", "move_jr", "servo_cp",
                  "move_cp", "hold", "free"):
        subscribers = node.get_subscriptions_info_by_topic(f"{ns}/{topic}")
        report.check(f"{topic} subscribed", any(s.node_name != node.get_name()
                                                 for s in subscribers))
    for topic, store in poses.items():
        frames = {p.header.frame_id for p in store}
        report.check(f"{topic} frame never empty", bool(store) and "" not in frames,
                     ", ".join(sorted(frames)))
    names = arm.joint_names
    report.check("measured_js names its joints", bool(names), ", ".join(names))

    # measured_js rate: the messages stamped within 2 s (counted 1 s later, so that a late
    # delivery to this process does not count against the arm)
    begin = time.time_ns()
    wait(lambda: False, 3.0)
    stamped = [m for _, m in measured
               if begin <= m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
               < begin + 2_000_000_000]
    rate = len(stamped) / 2.0
    report.check("measured_js at 1 kHz (>= 950 Hz, by stamp)", rate >= 950.0, f"{rate:.0f} Hz")

    # motion refused while disabled
    arm.send_state_command("disable")
    wait(lambda: arm.state.state == "DISABLED", 5.0)
    start = np.array(arm.measured.position)
    refused = arm.move_jp(names, start + _step(len(names), joint, 0.05), 2.0)
    moved = np.max(np.abs(np.array(arm.measured.position) - start))
    report.check("move_jp refused while DISABLED (no busy, no motion)",
                 not refused.ok and moved < 1e-3, f"moved {moved * 1e3:.3f} mrad")

    enabled = arm.enable(10.0)
    report.check("enable -> ENABLED", enabled.ok, enabled.reason)
    homed = arm.home(60.0)
    report.check("home -> homed, not busy", homed.ok, homed.reason)

    # move_jp of 0.05 rad
    wait(lambda: False, 0.2)
    start = np.array(arm.measured.position)
    goal = start + _step(len(names), joint, 0.05)
    sent = time.monotonic()
    moved = arm.move_jp(names, goal, 2.0)
    took = time.monotonic() - sent
    wait(lambda: False, 0.1)
    error = abs(arm.measured.position[joint] - goal[joint])
    report.check("move_jp 0.05 rad: busy seen, idle within 2 s", moved.ok,
                 f"{took:.3f} s {moved.reason}")
    report.check("move_jp 0.05 rad: final error <= 1 mrad", error <= 1e-3,
                 f"{error * 1e3:.3f} mrad")
    arm.move_jp(names, start, 2.0)

    # servo_jp streams
    for rate_hz in (200.0, 1000.0):
        wait(lambda: False, 0.3)
        base = np.array(arm.measured.position)
        period, steps = 1.0 / rate_hz, int(0.5 * rate_hz)
        next_time = time.monotonic()
        for k in range(1, steps + 1):
            arm.servo_jp(names, base + _step(len(names), joint, 0.02 * k / steps))
            next_time += period
            wait(lambda t=next_time: time.monotonic() >= t, period + 1.0)
        last = base + _step(len(names), joint, 0.02)
        wait(lambda: False, 0.05)
        error = abs(arm.measured.position[joint] - last[joint])
        report.check(f"servo_jp at {rate_hz:.0f} Hz: within 1 mrad 50 ms after the last",
                     error <= 1e-3, f"{error * 1e3:.3f} mrad")
        arm.move_jp(names, base, 2.0)

    # state command latency: pause / resume, 20 each
    latencies = []
    for word, wanted in [("pause", "PAUSED"), ("resume", "ENABLED")] * 20:
        sent_ns = time.time_ns()
        arm.send_state_command(word)
        if wait(lambda w=wanted, s=sent_ns: any(t >= s and m.state == w for t, m in states),
                2.0):
            arrived = min(t for t, m in states if t >= sent_ns and m.state == wanted)
            latencies.append((arrived - sent_ns) * 1e-9)
    p95 = float(np.percentile(latencies, 95)) if latencies else float("inf")
    report.check("state command answered within 50 ms (p95)",
                 len(latencies) == 40 and p95 <= 0.05,
                 f"p95 {p95 * 1e3:.1f} ms, median {np.median(latencies) * 1e3:.1f} ms, "
                 f"{len(latencies)}/40 answered")
    print(f"{report.failed} check(s) failed", flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    return 1 if report.failed else 0


def _step(count: int, joint: int, size: float) -> np.ndarray:
    step = np.zeros(count)
    step[joint] = size
    return step


if __name__ == "__main__":
    sys.exit(main())

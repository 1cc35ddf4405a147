"""Timing of mock_raven_node's measured_js stream against the 1 kHz target.

Starts the installed mock_raven_node as its own process (loopback DDS, a domain of its own),
subscribes to ``left/measured_js`` from this process for ``--seconds`` (default 60) after a
warm-up, and reports two views of the same messages:

* publisher timing, from the header stamps (taken by the node right before publishing): how
  regularly the driver's loop runs;
* delivery timing, from the receive times here: what a Python subscriber actually gets (it may
  be the bottleneck itself).

A period longer than ``--late`` periods (default 1.5) counts as missed. Target: 1 kHz, <= 1 %
missed. Usage:
``python bench/driver_bench.py [--seconds 10] [--domain-id 157] [-p name:=value ...]``.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

TARGET_RATE = 1000.0
MAX_MISSED = 1.0  # percent


def _summary(name: str, times_ns: np.ndarray, late: float) -> tuple[str, float]:
    periods = np.diff(times_ns) * 1e-6  # ms
    period = 1e3 / TARGET_RATE
    missed = 100.0 * np.mean(periods > late * period)
    p50, p99 = np.percentile(periods, [50, 99])
    rate = (len(times_ns) - 1) / ((times_ns[-1] - times_ns[0]) * 1e-9)
    line = (
        f"{name:<22} {rate:8.1f} Hz  p50 {p50:6.3f}  p99 {p99:6.3f}  max {periods.max():7.3f}  "
        f"std {periods.std():6.3f} ms  missed {missed:5.2f} %"
    )
    return line, missed


def main() -> int:
    from suture_planner.ros.ros_env import argument_parser

    parser = argument_parser("driver_bench", __doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measuring time (s)")
    parser.add_argument("--warmup", type=float, default=3.0, help="ignored start (s)")
    parser.add_argument("--domain-id", type=int, default=157, help="ROS_DOMAIN_ID for the run")
    parser.add_argument("--late", type=float, default=1.5, help="missed: period > late × 1 ms")
    parser.add_argument("--strict", action="store_true", help="exit 1 when the target is missed")
    args, node_args = parser.parse_known_args()  # the rest goes to the node: -p name:=value

    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    executable = os.path.join(
        get_package_prefix("suture_planner"), "lib", "suture_planner", "mock_raven_node"
    )
    log = tempfile.NamedTemporaryFile(  # noqa: SIM115 - kept open for the node's lifetime
        "w+", prefix="driver_bench_", suffix=".log", delete=False
    )
    node_process = subprocess.Popen(
        [executable, "--ros-args", *node_args], stdout=log, stderr=subprocess.STDOUT
    )
    capacity = int((args.seconds + args.warmup + 30.0) * TARGET_RATE * 1.2)
    stamps = np.zeros(capacity, dtype=np.int64)
    received = np.zeros(capacity, dtype=np.int64)
    count = 0

    def on_message(msg: JointState) -> None:
        nonlocal count
        if count < capacity:
            stamps[count] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            received[count] = time.time_ns()
            count += 1

    rclpy.init()
    node = rclpy.create_node("driver_bench")
    node.create_subscription(JointState, "left/measured_js", on_message, QoSProfile(depth=1000))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 30.0
        while count == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if count == 0:
            print(f"no measured_js within 30 s; node log {log.name}", file=sys.stderr)
            return 1
        end = time.monotonic() + args.warmup
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        first = count
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        last = count
    finally:
        node_process.send_signal(signal.SIGINT)
        node_process.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()

    sent, got = stamps[first:last], received[first:last]
    latency = (got - sent) * 1e-6
    publisher, missed = _summary("publisher (stamps)", sent, args.late)
    delivery, _ = _summary("delivery (receipts)", got, args.late)
    log.seek(0)
    loop = re.findall(r"loop: .*", log.read())
    print(f"mock_raven_node measured_js, {args.seconds:.0f} s, {last - first} messages, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    print(publisher)
    print(delivery)
    print(f"{'stamp -> receipt':<22} p50 {np.percentile(latency, 50):6.3f}  "
          f"p99 {np.percentile(latency, 99):6.3f}  max {latency.max():7.3f} ms")
    if loop:
        print(f"node {loop[-1]}")
    verdict = missed <= MAX_MISSED
    print(f"target {TARGET_RATE:.0f} Hz with <= {MAX_MISSED:.0f} % missed (publisher): "
          f"{'PASS' if verdict else 'FAIL'}")
    return 0 if verdict or not args.strict else 1


if __name__ == "__main__":
    sys.exit(main())

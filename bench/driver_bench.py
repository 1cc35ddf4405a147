"""Timing and memory of mock_raven_node: the measured_js stream, a big goal, the driver's RSS.

Starts the installed mock_raven_node as its own process (loopback DDS, a domain of its own),
subscribes to ``left/measured_js`` from this process for ``--seconds`` (default 60) after a
warm-up, and reports:

* publisher timing, from the header stamps (taken by the node right before publishing): how
  regularly the driver's loop runs; delivery timing, from the receive times here;
* with ``--goal-points N``: an ExecuteTrajectory goal of N points sent a third of the way in
  (``--goal-count`` times, 2 s apart)
  (the driver rejects it above ``max_goal_points``, pass ``-p max_goal_points:=200000`` to have
  it accepted), its response time and the largest measured_js gap (stamps) while it is handled;
* the driver's resident memory once a second: VmRSS (``/proc/<pid>/status``) summed over the
  node's process and its descendants (the real-time process, multiprocessing's resource
  tracker), and the real-time process's alone: first, last, peak, the least-squares slope and
  the growth it gives over the run, before and after the goal; with ``--stream`` while this
  process streams servo_jp at 1 kHz (holding the current position). ``--minutes 10`` gives
  the 10-minute flatness run.

A period longer than ``--late`` periods (default 1.5) counts as missed. Targets: 1 kHz with
<= 1 % missed; a gap <= 5 ms while a 100,000-point goal is handled; memory within 5 MB of the
baseline after a big goal and <= 2 MB growth over 10 minutes. Usage:
``python bench/driver_bench.py [--seconds 10 | --minutes 10] [--goal-points 100000] [--stream]
[-p name:=value]``.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

TARGET_RATE = 1000.0
MAX_MISSED = 1.0  # percent
MAX_GAP_MS = 5.0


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


def rss_kb(pid: int) -> int:
    """Resident set size of a process, kB (0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            return int(re.search(r"VmRSS:\s+(\d+)", status.read()).group(1))
    except (OSError, AttributeError):
        return 0


def descendants(pid: int) -> list[int]:
    """The process ids of ``pid``'s children, their children, and so on."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as children:
            direct = [int(child) for child in children.read().split()]
    except OSError:
        return []
    return direct + [grandchild for child in direct for grandchild in descendants(child)]


def driver_memory_kb(pid: int) -> tuple[int, int]:
    """(RSS of the node's process and all its descendants, RSS of the real-time process), kB.

    The real-time process is the descendant with the largest RSS (the resource tracker is a
    bare interpreter)."""
    children = [rss_kb(child) for child in descendants(pid)]
    return rss_kb(pid) + sum(children), max(children, default=0)


@dataclass
class Recording:
    """What the bench collects while it spins."""

    capacity: int
    stamps: np.ndarray = field(init=False)
    received: np.ndarray = field(init=False)
    count: int = 0
    memory: list[tuple[float, int, int]] = field(default_factory=list)
    """(monotonic s, total RSS kB, real-time process RSS kB) samples."""

    def __post_init__(self) -> None:
        self.stamps = np.zeros(self.capacity, dtype=np.int64)
        self.received = np.zeros(self.capacity, dtype=np.int64)

    def on_message(self, msg) -> None:
        if self.count < self.capacity:
            stamp = msg.header.stamp
            self.stamps[self.count] = stamp.sec * 1_000_000_000 + stamp.nanosec
            self.received[self.count] = time.time_ns()
            self.count += 1


def big_goal(points: int):
    """A goal of ``points`` points, 1 ms apart, holding the left arm at home."""
    from builtin_interfaces.msg import Duration
    from suture_msgs.action import ExecuteTrajectory
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from raven_bridge.robot import joints

    home = [float(v) for v in joints.HOME]
    trajectory = JointTrajectory(joint_names=list(joints.joint_names("left")))
    trajectory.points = [
        JointTrajectoryPoint(positions=home, time_from_start=Duration(
            sec=(k + 1) // 1000, nanosec=((k + 1) % 1000) * 1_000_000))
        for k in range(points)
    ]
    return ExecuteTrajectory.Goal(trajectory=trajectory)


def _memory_line(name: str, samples: list[tuple[float, int, int]], column: int = 1) -> str:
    if len(samples) < 2:
        return f"{name:<22} (too few samples)"
    array = np.array(samples, dtype=float)
    t, kb = array[:, 0], array[:, column]
    slope = np.polyfit(t - t[0], kb, 1)[0]
    growth = slope * (t[-1] - t[0]) / 1024
    return (f"{name:<22} first {kb[0] / 1024:7.1f}  last {kb[-1] / 1024:7.1f}  peak "
            f"{kb.max() / 1024:7.1f} MB  slope {slope:+7.2f} kB/s = {growth:+.2f} MB over "
            f"{t[-1] - t[0]:.0f} s (target <= 2 MB over 10 min)")


class Bench:
    """The bench's own node: the subscription, the optional goal and servo stream."""

    def __init__(self, args, pid: int) -> None:
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState
        from suture_msgs.action import ExecuteTrajectory

        rclpy.init()
        self.node = rclpy.create_node("driver_bench")
        self.pid, self.args = pid, args
        self.recording = Recording(int((args.seconds + args.warmup + 60.0) * TARGET_RATE * 1.2))
        # Deep enough for 30 s of messages: building and sending a big goal stalls this process,
        # and its missed samples must not look like gaps of the driver.
        self.node.create_subscription(JointState, "left/measured_js",
                                      self.recording.on_message, QoSProfile(depth=30000))
        self.action = ActionClient(self.node, ExecuteTrajectory, "left/execute_trajectory")
        self.servo = self.node.create_publisher(JointState, "left/servo_jp", 100)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.last_position = None
        if args.stream:
            self.node.create_timer(1e-3, self._stream)

    def _stream(self) -> None:
        from sensor_msgs.msg import JointState

        count = self.recording.count
        if count == 0 or self.last_position is None:
            return
        msg = JointState(position=self.last_position)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        self.servo.publish(msg)

    def spin_for(self, seconds: float, until=None) -> None:
        """Spin, sampling the driver's RSS once a second, for ``seconds`` or until until()."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            self.executor.spin_once(timeout_sec=0.02)
            now = time.monotonic()
            if not self.recording.memory or now - self.recording.memory[-1][0] >= 1.0:
                self.recording.memory.append((now, *driver_memory_kb(self.pid)))

    def send_big_goal(self) -> tuple[float, bool, int, int]:
        """(response s, accepted, stamp-window start ns, end ns) of one big goal."""
        goal = big_goal(self.args.goal_points)
        start_ns = time.time_ns()
        future = self.action.send_goal_async(goal)
        self.spin_for(120.0, until=future.done)
        end_ns = time.time_ns()
        handle = future.result()
        accepted = bool(handle and handle.accepted)
        if accepted:
            handle.cancel_goal_async()
        return (end_ns - start_ns) * 1e-9, accepted, start_ns, end_ns

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown()


def _measure(bench: Bench) -> dict:
    """Warm up, then measure; send the big goal a third of the way in."""
    args = bench.args
    bench.spin_for(60.0, until=lambda: bench.recording.count > 0)
    if bench.recording.count == 0:
        raise RuntimeError("no measured_js within 60 s")
    from raven_bridge.robot import joints

    bench.last_position = [float(v) for v in joints.HOME]
    bench.spin_for(args.warmup)
    first = bench.recording.count
    memory_start = len(bench.recording.memory)
    report = {}
    if args.goal_points:
        bench.spin_for(args.seconds / 3)
        bench.action.wait_for_server(timeout_sec=10.0)
        report["before_goal"] = len(bench.recording.memory)
        report["goal"] = bench.send_big_goal()
        for _ in range(args.goal_count - 1):  # the same again: is memory kept per goal?
            bench.spin_for(2.0)
            bench.send_big_goal()
        bench.spin_for(5.0)  # the goal ends (canceled) and its memory is released
        report["after_goal"] = len(bench.recording.memory)
        bench.spin_for(max(args.seconds * 2 / 3 - 5.0, 5.0))
    else:
        bench.spin_for(args.seconds)
    report["range"] = (first, bench.recording.count, memory_start)
    if "goal" in report:
        start = bench.recording.stamps[first]
        print(f"goal sent at {(report['goal'][2] - start) * 1e-9:.1f} s, answered at "
              f"{(report['goal'][3] - start) * 1e-9:.1f} s")
    return report


def _largest_gap(stamps: np.ndarray, inside: np.ndarray) -> tuple[float, float]:
    """(largest gap between consecutive stamps inside the mask, largest outside it), ms."""
    gaps = np.diff(stamps) * 1e-6
    inside = inside[1:] & inside[:-1]
    return (gaps[inside].max() if inside.any() else float("nan"),
            gaps[~inside].max() if (~inside).any() else float("nan"))


def _print_goal(recording: Recording, report: dict, points: int) -> None:
    seconds, accepted, start_ns, end_ns = report["goal"]
    first, last, _ = report["range"]
    stamps = recording.stamps[first:last]
    gap, elsewhere = _largest_gap(stamps, (stamps >= start_ns - 100_000_000)
                                  & (stamps <= end_ns + 1_000_000_000))
    print(f"goal of {points} points: {'accepted' if accepted else 'rejected'} after "
          f"{seconds:.3f} s; largest measured_js gap while handled {gap:.3f} ms "
          f"(target <= {MAX_GAP_MS:.0f} ms): {'PASS' if gap <= MAX_GAP_MS else 'FAIL'}; "
          f"largest gap in the rest of the run {elsewhere:.3f} ms")
    memory = recording.memory
    before, after = memory[report["before_goal"] - 1][1], memory[-1][1]
    peak = max(sample[1] for sample in memory)
    verdict = "PASS" if after - before <= 5 * 1024 else "FAIL"
    print(f"driver RSS (all processes) before the goal {before / 1024:.1f} MB, peak "
          f"{peak / 1024:.1f} MB, at the end {after / 1024:.1f} MB "
          f"({(after - before) / 1024:+.1f} MB; target within 5 MB): {verdict}")
    print(_memory_line("driver RSS after goal", memory[report["after_goal"]:]))


def _report(bench: Bench, report: dict, log_text: str) -> int:
    args, recording = bench.args, bench.recording
    first, last, memory_start = report["range"]
    sent, got = recording.stamps[first:last], recording.received[first:last]
    latency = (got - sent) * 1e-6
    publisher, missed = _summary("publisher (stamps)", sent, args.late)
    delivery, _ = _summary("delivery (receipts)", got, args.late)
    print(f"mock_raven_node measured_js, {args.seconds:.0f} s, {last - first} messages, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}"
          f"{', streaming servo_jp at 1 kHz' if args.stream else ''}")
    print(publisher)
    print(delivery)
    print(f"{'stamp -> receipt':<22} p50 {np.percentile(latency, 50):6.3f}  "
          f"p99 {np.percentile(latency, 99):6.3f}  max {latency.max():7.3f} ms")
    gaps = np.diff(sent) * 1e-6
    worst = np.argsort(gaps)[-3:][::-1]
    print("largest gaps (stamps)  " + ", ".join(
        f"{gaps[i]:.1f} ms at {(sent[i] - sent[0]) * 1e-9:.1f} s" for i in worst))
    print(_memory_line("driver RSS", recording.memory[memory_start:]))
    print(_memory_line("real-time process RSS", recording.memory[memory_start:], column=2))
    if "goal" in report:
        _print_goal(recording, report, args.goal_points)
    loop = re.findall(r"loop: .*", log_text)
    if loop:
        print(f"node {loop[-1]}")
    verdict = missed <= MAX_MISSED
    print(f"target {TARGET_RATE:.0f} Hz with <= {MAX_MISSED:.0f} % missed (publisher): "
          f"{'PASS' if verdict else 'FAIL'}")
    return 0 if verdict or not args.strict else 1


def _arguments():
    from suture_planner.ros.ros_env import argument_parser

    parser = argument_parser("driver_bench", __doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measuring time (s)")
    parser.add_argument("--minutes", type=float, default=0.0,
                        help="measuring time (min), instead of --seconds: the flatness run")
    parser.add_argument("--warmup", type=float, default=3.0, help="ignored start (s)")
    parser.add_argument("--domain-id", type=int, default=157, help="ROS_DOMAIN_ID for the run")
    parser.add_argument("--late", type=float, default=1.5, help="missed: period > late × 1 ms")
    parser.add_argument("--goal-points", type=int, default=0, help="send one goal this big")
    parser.add_argument("--goal-count", type=int, default=1, help="send the big goal this often")
    parser.add_argument("--stream", action="store_true", help="stream servo_jp at 1 kHz")
    parser.add_argument("--strict", action="store_true", help="exit 1 when the target is missed")
    return parser.parse_known_args()  # the rest goes to the node: -p name:=value


def main() -> int:
    args, node_args = _arguments()
    if args.minutes:
        args.seconds = 60.0 * args.minutes
    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from ament_index_python.packages import get_package_prefix

    executable = os.path.join(
        get_package_prefix("suture_planner"), "lib", "suture_planner", "mock_raven_node"
    )
    log = tempfile.NamedTemporaryFile(  # noqa: SIM115 - kept open for the node's lifetime
        "w+", prefix="driver_bench_", suffix=".log", delete=False
    )
    node_process = subprocess.Popen(
        [executable, "--ros-args", *node_args], stdout=log, stderr=subprocess.STDOUT
    )
    bench = Bench(args, node_process.pid)
    try:
        report = _measure(bench)
    except RuntimeError as error:
        print(f"{error}; node log {log.name}", file=sys.stderr)
        return 1
    finally:
        node_process.send_signal(signal.SIGINT)
        node_process.wait(timeout=10)
        bench.close()
    log.seek(0)
    return _report(bench, report, log.read())


if __name__ == "__main__":
    sys.exit(main())

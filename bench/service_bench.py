"""Round-trip latency of /plan_suture against the in-process plan time it wraps.

Prints figures; it is not a test. Starts the installed planner_node as its own OS process (as
``ros2 run`` would, default parameters, loopback DDS, a domain of its own), waits for
/plan_suture and times ``--calls`` PlanSuture calls of the paper's stitch
(``trials.run.plan_request``) from an rclpy client here: p50, p95, p99, max. In the same run,
in-process: ``planner_service.answer_plan_request`` with the node's default settings (exactly
what the node computes per request, trajectory included) and ``plan(PAPER_TISSUE)`` alone.
Both sides are timed with the planner's normalisation cache warm (``--warmup`` calls first).
Overhead = round-trip p50 − answer_plan_request p50; target <= 5 ms. Exits 0 unless
``--strict`` and FAIL. The client calls as ``suture_console`` does (``call_with_retries`` with a
plain spin_once loop, ``ros_env.spin_until``); the same calls with rclpy's
``spin_until_future_complete`` are timed beside for comparison (it adds 3-5 ms per call). The
overhead is broken down with in-process stand-ins of what the node and
the client add: the response converted to CDR (``serialize_message``, as rclpy does to send it)
and back to Python on the client (``deserialize_message``); the rest is DDS, executors and
logging. The node's RViz outputs are published after the response, outside the round trip.

Load: then ``--clients`` clients (16), each an rclpy context of its own in a thread of its
own, call /plan_suture back to back for ``--seconds`` (60) against the same node; prints the
calls, failures (no answer in 60 s, success=false or another needle than the single client
got), throughput and the latency p50, p99 and max under that load. Target: 0 failures. The
load clients call as suture_console does (up to 3 requests within the 60 s) and are answered
once before the clock starts.

Usage: ``python bench/service_bench.py [--calls 200] [--warmup 5] [--clients 16]
[--seconds 60] [--strict]`` (``--seconds 0`` skips the load).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.utilities import get_rmw_implementation_identifier
from suture_msgs.srv import PlanSuture

from suture_planner import plan
from suture_planner.apps.trials.run import TrialOptions, plan_request
from suture_planner.apps.trials.system import start_node
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.ros.planner_node import SERVICE_QOS
from suture_planner.ros.planner_service import (
    PARAMETER_DEFAULTS,
    answer_plan_request,
    settings_from_parameters,
)
from suture_planner.ros.ros_env import call_with_retries, ensure_localhost_discovery, spin_until

TARGET_OVERHEAD_MS = 5.0
SERVICE_TIMEOUT_S = 60.0
CONSOLE_ATTEMPTS = 3  # as suture_console asks


def machine() -> str:
    """nproc, CPU model and load average of this machine, one line."""
    cpu = re.search(r"^model name\s*:\s*(.+)$", Path("/proc/cpuinfo").read_text(), re.MULTILINE)
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    return (f"machine: nproc {len(os.sched_getaffinity(0))}, "
            f"{cpu.group(1) if cpu else 'unknown CPU'}, load average {load}")


def isolate_dds(default_domain: int) -> str:
    """Loopback discovery and a domain of this run's own (unless set); call before any ROS."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(default_domain))
    return (f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={ensure_localhost_discovery()}")


def percentiles_ms(times_s: list[float], points: tuple[float, ...]) -> list[float]:
    return [float(v) * 1e3 for v in np.percentile(times_s, points)]


def timed(call: Callable[[], object], count: int) -> list[float]:
    """Wall times (s) of ``count`` calls."""
    times = []
    for _ in range(count):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return times


@dataclass
class LoadResult:
    """What the concurrent clients saw: per-call latencies (s) and failure reasons."""

    latencies: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, latency: float, failure: str | None) -> None:
        with self.lock:
            self.latencies.append(latency)
            if failure:
                self.failures.append(failure)


def call_until(client: PlanClient, request: PlanSuture.Request, needle: str, deadline: float,
               result: LoadResult) -> None:
    """One client's share of the load: calls back to back until ``deadline``."""
    while time.monotonic() < deadline:
        started = time.perf_counter()
        try:
            response = client.call(request, attempts=CONSOLE_ATTEMPTS)
            failure = (None if response.needle.name == needle
                       else f"needle {response.needle.name!r}, expected {needle!r}")
        except RuntimeError as error:
            failure = str(error)
        result.add(time.perf_counter() - started, failure)


def run_load(request: PlanSuture.Request, needle: str, clients: int, seconds: float
             ) -> LoadResult:
    """``clients`` concurrent clients for ``seconds``.

    Each first waits for the service and is answered once, untimed, as a console starting up
    would be (a new client's first reply can be lost while discovery completes, see
    ``call_with_retries``), so the load measures a running system.
    """
    result = LoadResult()
    pool = [PlanClient(f"service_bench_load_{k}") for k in range(clients)]
    try:
        for client in pool:
            if not client.wait(30.0):
                result.failures.append("a load client did not see /plan_suture in 30 s")
                return result
            client.call(request, attempts=CONSOLE_ATTEMPTS)
        deadline = time.monotonic() + seconds
        threads = [threading.Thread(target=call_until, args=(c, request, needle, deadline,
                                                             result)) for c in pool]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        for client in pool:
            client.close()
    return result


def print_load(result: LoadResult, clients: int, seconds: float) -> bool:
    """Print the load figures; True when no call failed."""
    calls = len(result.latencies)
    print(f"load: {clients} concurrent clients for {seconds:g} s: {calls} calls "
          f"({calls / seconds:.1f}/s), {len(result.failures)} failures")
    if calls:
        p50, p99 = percentiles_ms(result.latencies, (50, 99))
        print(f"  latency under load: p50 {p50:.1f}  p99 {p99:.1f}  "
              f"max {max(result.latencies) * 1e3:.1f} ms")
    for reason in sorted(set(result.failures))[:5]:
        print(f"  failure: {reason}")
    return calls > 0 and not result.failures


class PlanClient:
    """An rclpy client of /plan_suture in a context of its own."""

    def __init__(self, name: str = "service_bench") -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.client = self.node.create_client(PlanSuture, "/plan_suture",
                                              qos_profile=SERVICE_QOS)

    def wait(self, timeout: float) -> bool:
        return self.client.wait_for_service(timeout_sec=timeout)

    def call(self, request: PlanSuture.Request, attempts: int = 1) -> PlanSuture.Response:
        """As suture_console calls (``attempts=3``): ``call_with_retries`` spinning with
        ``ros_env.spin_until``."""
        response = call_with_retries(
            self.client, request, lambda done, seconds: spin_until(self.executor, done, seconds),
            SERVICE_TIMEOUT_S, attempts=attempts)
        return self._checked(response)

    def call_with_future_spin(self, request: PlanSuture.Request) -> PlanSuture.Response:
        """With rclpy's ``spin_until_future_complete`` instead, for comparison."""
        future = self.client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=SERVICE_TIMEOUT_S)
        return self._checked(future.result())

    @staticmethod
    def _checked(response: PlanSuture.Response | None) -> PlanSuture.Response:
        if response is None or not response.success:
            raise RuntimeError(f"/plan_suture failed: {response and response.message}")
        return response

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@dataclass
class NodeFigures:
    """What the bench measured against the running planner_node."""

    log_path: Path
    response: PlanSuture.Response
    cold: float
    round_trip: list[float]
    future_spin: list[float]
    rmw: str
    load: object | None


def measure_node(args: argparse.Namespace, request: PlanSuture.Request) -> NodeFigures | None:
    """Round trips to a planner_node of its own, then the load of concurrent clients."""
    log_dir = Path(tempfile.mkdtemp(prefix="service_bench_"))
    node = start_node("planner_node", log_dir)
    client = PlanClient()
    try:
        if not client.wait(30.0):
            print(f"planner_node did not offer /plan_suture in 30 s; see {node.log_path}",
                  file=sys.stderr)
            return None
        started = time.perf_counter()
        response = client.call(request)
        cold = time.perf_counter() - started
        timed(lambda: client.call(request), args.warmup - 1)
        round_trip = timed(lambda: client.call(request), args.calls)
        future_spin = timed(lambda: client.call_with_future_spin(request), args.calls)
        load = (run_load(request, response.needle.name, args.clients, args.seconds)
                if args.seconds else None)
        return NodeFigures(node.log_path, response, cold, round_trip, future_spin,
                           get_rmw_implementation_identifier(), load)
    finally:
        client.close()
        node.stop()


def print_round_trips(args: argparse.Namespace, dds: str, request: PlanSuture.Request,
                      figures: NodeFigures) -> float:
    """The round-trip figures; returns their p50 (ms)."""
    response = figures.response
    print(f"DDS: {figures.rmw}, {dds}; planner_node log {figures.log_path}")
    print(f"request {len(serialize_message(request))} B, response "
          f"{len(serialize_message(response))} B ({response.needle.name}, "
          f"{len(response.trajectory.time_from_start)} trajectory samples)")
    print(f"normalisation cache: warm in every timed call ({args.warmup} untimed calls first, "
          f"in the node and in-process alike); first call to the node (cold) "
          f"{figures.cold * 1e3:.1f} ms")
    p50, p95, p99 = percentiles_ms(figures.round_trip, (50, 95, 99))
    print(f"round trip /plan_suture, {args.calls} calls: p50 {p50:.2f}  p95 {p95:.2f}  "
          f"p99 {p99:.2f}  max {max(figures.round_trip) * 1e3:.2f} ms")
    f50, f95 = percentiles_ms(figures.future_spin, (50, 95))
    print(f"  the same with rclpy's spin_until_future_complete in the client: p50 {f50:.2f}  "
          f"p95 {f95:.2f} ms (+{f50 - p50:.2f} ms of rclpy's own)")
    return p50


def print_in_process(args: argparse.Namespace, request: PlanSuture.Request,
                     response: PlanSuture.Response, p50: float) -> str:
    """The same answer computed in this process, the overhead and its parts; the verdict."""
    settings = settings_from_parameters(PARAMETER_DEFAULTS)
    stamp = Time()
    answer = timed(lambda: answer_plan_request(request, settings, stamp), args.warmup + args.calls)
    core = timed(lambda: plan(PAPER_TISSUE), args.warmup + args.calls)
    answer, core = answer[args.warmup:], core[args.warmup:]
    data = serialize_message(response)
    parts = {
        "node: response to CDR": lambda: serialize_message(response),
        "client: response from CDR": lambda: deserialize_message(data, PlanSuture.Response),
    }
    breakdown = {name: percentiles_ms(timed(part, args.calls), (50,))[0]
                 for name, part in parts.items()}
    a50, a95 = percentiles_ms(answer, (50, 95))
    print(f"in-process answer_plan_request (plan + trajectory): p50 {a50:.2f}  p95 {a95:.2f} ms")
    c50, c95 = percentiles_ms(core, (50, 95))
    print(f"in-process plan(PAPER_TISSUE):                      p50 {c50:.2f}  p95 {c95:.2f} ms")
    overhead = p50 - a50
    print("overhead breakdown (in-process stand-ins, p50):")
    for name, value in breakdown.items():
        print(f"  {name:<30} {value:6.2f} ms")
    print(f"  {'rest: DDS, executors, logging':<30} {overhead - sum(breakdown.values()):6.2f} ms")
    verdict = "PASS" if overhead <= TARGET_OVERHEAD_MS else "FAIL"
    print(f"p50 overhead (round trip - answer_plan_request): {overhead:.2f} ms "
          f"(target <= {TARGET_OVERHEAD_MS:g} ms): {verdict}")
    return verdict


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200, help="timed calls (200)")
    parser.add_argument("--warmup", type=int, default=5,
                        help="untimed calls first, at least 1 so the cache is warm (5)")
    parser.add_argument("--clients", type=int, default=16, help="concurrent load clients (16)")
    parser.add_argument("--seconds", type=float, default=60.0,
                        help="duration of the load, 0 to skip it (60)")
    parser.add_argument("--strict", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args()
    if args.calls < 1 or args.warmup < 1 or args.clients < 1 or args.seconds < 0:
        parser.error("--calls, --warmup and --clients must be at least 1, --seconds >= 0")
    dds = isolate_dds(190 + os.getpid() % 10)
    print(machine())
    request = plan_request(TrialOptions())
    figures = measure_node(args, request)
    if figures is None:
        return 1
    p50 = print_round_trips(args, dds, request, figures)
    verdict = print_in_process(args, request, figures.response, p50)
    load = figures.load
    load_passed = load is None or print_load(load, args.clients, args.seconds)
    if load is not None:
        print(f"load target 0 failures: {'PASS' if load_passed else 'FAIL'}")
    return 1 if args.strict and (verdict == "FAIL" or not load_passed) else 0


if __name__ == "__main__":
    sys.exit(main())

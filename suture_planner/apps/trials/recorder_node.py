"""Records topics of a live system (simulated or a real Raven II) into a rosbag2 bag.

Subscriptions are raw: the serialized bytes go into the bag untouched, stamped with the time the
DDS layer received them. Each topic is subscribed once a publisher is seen, with QoS matching the
publishers' offers (reliable only if all publishers are reliable; transient local, so latched
topics arrive, only if all publishers are transient local). SIGINT or SIGTERM stops the recording:
messages already received are taken and written, then the bag is closed and counts reported.

Throughput: one executor turn per message costs ~270 µs of CPU in rclpy (a wait set built each
turn), so 2,400 messages/s of the mock driver took two thirds of a core, and a loaded machine
left the recorder seconds behind its DDS queue. The recording thread therefore pauses
`TAKE_PERIOD_S` between turns, and each callback takes everything its topic has queued at once
(`take_pending`) and hands it to the writer as one batch: ~40 µs per message (measured on the
2-core machine with the mock driver, 2026-12-15).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Sequence
from datetime import datetime
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

from suture_planner.apps.trials.bag_types import BagError
from suture_planner.apps.trials.bag_writer import BagWriter
from suture_planner.apps.trials.types_qos import Storage, message_class
from suture_planner.ros import contract
from suture_planner.ros.command_line import (
    CommandLineError,
    new_output_path,
    number,
    print_error,
)
from suture_planner.ros.ros_env import (
    StopSignals,
    argument_parser,
    declare_reported_parameters,
    ensure_localhost_discovery,
    parse_node_arguments,
)

DRAIN_TIMEOUT_S = 2.0
TAKE_PERIOD_S = 0.005  # the recording thread's pause between turns, while messages gather
MAX_BATCH = 1000  # most messages of one topic taken in one callback (1 s of measured_js)


def subscription_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """QoS that matches every offering publisher and loses nothing it can keep."""
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class RecorderNode(Node):
    """Subscribes to the chosen topics as publishers appear and writes what arrives."""

    def __init__(
        self,
        writer: BagWriter,
        topics: Sequence[str],
        *,
        record_all: bool,
        discovery_period_s: float,
        context: Context | None = None,
        node_name: str = "suture_recorder",
    ) -> None:
        super().__init__(node_name, context=context)
        self.writer = writer
        self.record_all = record_all
        self.wanted = {self.resolve_topic_name(topic) for topic in topics}
        self._subscribed: set[str] = set()
        self._topic_subscriptions: dict[str, Subscription] = {}
        self.latest_source_ns: dict[str, int] = {}
        """Per topic, the newest publication time (source timestamp, ns) of the messages written."""
        self._skipped: set[str] = set()
        declare_reported_parameters(self, contract.RECORDER_PARAMETERS, {
            "discovery_period": float(discovery_period_s),
            "flush_interval": float(writer.flush_interval_s)})
        self.create_timer(discovery_period_s, self.discover)
        self.create_timer(writer.flush_interval_s, writer.flush)
        self.get_logger().info(f"recording into {writer.path} ({writer.storage.value})")
        self.discover()

    def discover(self) -> None:
        """Subscribe to wanted topics that have publishers and no subscription yet."""
        for topic, types in self.get_topic_names_and_types():
            wanted = self.record_all or topic in self.wanted
            if not wanted or topic in self._subscribed or topic in self._skipped:
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue
            if len(types) != 1:
                self._skip(topic, f"it has {len(types)} types: {', '.join(types)}")
                continue
            try:
                msg_class = message_class(types[0])
                self.writer.add_topic(topic, types[0], offered)
            except BagError as error:
                self._skip(topic, str(error))
                continue
            self._topic_subscriptions[topic] = self.create_subscription(
                msg_class, topic, self._receiver(topic), subscription_qos(offered), raw=True
            )
            self._subscribed.add(topic)
            self.get_logger().info(f"recording {topic} ({types[0]})")

    def subscribed_to(self, topics: Sequence[str]) -> bool:
        """True once every one of ``topics`` is being recorded."""
        return {self.resolve_topic_name(topic) for topic in topics} <= self._subscribed

    def _receiver(self, topic: str) -> Callable[[bytes, dict[str, int]], None]:
        """A raw-subscription callback writing to `topic` the message it is given and those
        queued behind it, each stamped with its DDS receive time."""

        def receive(data: bytes, info: dict[str, int]) -> None:
            taken = [(data, info), *take_pending(self._topic_subscriptions[topic], MAX_BATCH)]
            now_ns = self.get_clock().now().nanoseconds
            self.writer.write_batch(topic, [(raw, got.get("received_timestamp") or now_ns)
                                            for raw, got in taken])
            source_ns = max(got.get("source_timestamp", 0) for _, got in taken)
            if source_ns > self.latest_source_ns.get(topic, 0):
                self.latest_source_ns[topic] = source_ns

        return receive

    def behind(self, topics: Iterable[str], until_ns: int) -> dict[str, float]:
        """The subscribed ones of ``topics`` without a message published at or after
        ``until_ns`` written yet, with how far behind it their newest written one is (s). Empty:
        all that was published on them before ``until_ns`` is in the bag (reliable, in-order
        delivery per topic)."""
        lags = {}
        for topic in map(self.resolve_topic_name, topics):
            latest = self.latest_source_ns.get(topic, 0)
            if topic in self._subscribed and latest < until_ns:
                lags[topic] = (until_ns - latest) * 1e-9 if latest else float("inf")
        return lags

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped.add(topic)
        self.get_logger().warning(f"not recording {topic}: {reason}")


def take_pending(subscription: Subscription, limit: int) -> list[tuple[bytes, dict[str, int]]]:
    """Up to ``limit`` messages waiting in a raw subscription's queue, with their info, taken
    as rclpy's executor takes one per turn (the binding's ``take_message``; rclpy 7 has no
    public call for it). Without that binding, none: the executor then delivers each in turn."""
    taken: list[tuple[bytes, dict[str, int]]] = []
    take = getattr(subscription.handle, "take_message", None)
    if take is None:
        return taken
    try:
        with subscription.handle:
            while len(taken) < limit and (message := take(subscription.msg_type, True)):
                taken.append(message)
    except InvalidHandle:  # destroyed while the recording ends
        pass
    return taken


def spin_recording(executor: Executor, recording: Callable[[], bool]) -> None:
    """Spin a recorder's executor while ``recording()``, pausing between turns so that each
    callback finds a batch to take rather than one message."""
    while recording():
        executor.spin_once(timeout_sec=0.05)
        time.sleep(TAKE_PERIOD_S)


def drain(executor: Executor, writer: BagWriter) -> None:
    """Take and write the messages that arrived before the stop (until three idle turns)."""
    deadline = time.monotonic() + DRAIN_TIMEOUT_S
    idle_turns = 0
    while idle_turns < 3 and time.monotonic() < deadline:
        before = sum(writer.counts.values())
        executor.spin_once(timeout_sec=0.05)
        idle_turns = idle_turns + 1 if sum(writer.counts.values()) == before else 0


def main(argv: Sequence[str] | None = None) -> int:
    ensure_localhost_discovery()
    parser = argument_parser(
        "suture_recorder",
        "Record topics of a live system into a rosbag2 bag (MCAP or sqlite3) until SIGINT/SIGTERM.",
    )
    parser.add_argument("topics", nargs="*", help="topics to record")
    parser.add_argument("-a", "--all", action="store_true", help="record every topic seen")
    parser.add_argument("-o", "--output", type=Path,
                        help="bag directory to create (default: trial_<date>_<time>)")
    parser.add_argument("-s", "--storage", choices=[s.value for s in Storage],
                        default=Storage.MCAP.value, help="storage plugin (default: mcap)")
    parser.add_argument("--discovery-period", type=number(above=0.0), metavar="S",
                        default=contract.RECORDER_PARAMETERS["discovery_period"].default,
                        help="how often to look for new topics and publishers [s]")
    parser.add_argument("--flush-interval", type=number(above=0.0), metavar="S",
                        default=contract.RECORDER_PARAMETERS["flush_interval"].default,
                        help="how often to hand written data to the OS (hard-kill safety) [s]")
    args = parse_node_arguments(parser, sys.argv if argv is None else argv)
    if not args.topics and not args.all:
        parser.error("name topics to record, or --all")
    output = args.output or Path(datetime.now().strftime("trial_%Y%m%d_%H%M%S"))
    try:  # bags are never overwritten
        new_output_path(output, "-o/--output", create_parents=True)
    except CommandLineError as error:
        return print_error("suture_recorder", error)

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        with StopSignals() as stop, BagWriter(
            output, storage=Storage(args.storage), flush_interval_s=args.flush_interval
        ) as writer:
            node = RecorderNode(writer, args.topics, record_all=args.all,
                                discovery_period_s=args.discovery_period)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            spin_recording(executor, lambda: not stop.requested)
            drain(executor, writer)
            executor.shutdown()
            node.destroy_node()
        counts = writer.counts
        print(f"suture_recorder: {sum(counts.values())} messages in {output}", flush=True)
        for topic, count in sorted(counts.items()):
            print(f"  {topic}: {count}", flush=True)
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

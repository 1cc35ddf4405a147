"""Replays a recorded bag: re-publishes its messages with their recorded timing.

The stored CDR bytes are published as they are (rclpy publishes ``bytes`` as a serialized
message) on publishers of the recorded types and QoS, so RViz or any node sees the trial again.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions

from suture_planner.apps.trials.bag import (
    NS_PER_S,
    BagError,
    BagReader,
    BagSummary,
    StopSignals,
    message_class,
)
from suture_planner.ros.ros_env import (
    argument_parser,
    ensure_localhost_discovery,
    parse_node_arguments,
)

POLL_S = 0.05
# Publisher history depth: discovery does not carry the recorded publishers' depth, and a burst
# of messages must not overwrite itself before a reliable subscriber has it.
MIN_DEPTH = 100
# A publisher sees a subscription before that subscription has matched the publisher (discovery
# is not symmetric), and a volatile reader misses what was published before it matched: after
# the subscribers are seen, at least this long passes before the first message (0.2 s lost the
# first markers under load).
MATCH_SETTLE_S = 1.0


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay: speed factor, repetition, topic filter, and the wait before the start."""

    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] | None = None
    delay_s: float = 0.2
    wait_for_subscribers: bool = False


def replay_qos(recorded: Sequence[QoSProfile]) -> QoSProfile:
    """The recorded publishers' reliability and durability, with a history deep enough."""
    if not recorded:
        return QoSProfile(depth=MIN_DEPTH)
    first = recorded[0]
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(first.depth, MIN_DEPTH),
        reliability=first.reliability,
        durability=first.durability,
    )


def _sleep_until(deadline: float, stopped: Callable[[], bool]) -> bool:
    """Sleep until the monotonic deadline; False if a stop came first."""
    while not stopped():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return True
        time.sleep(min(remaining, POLL_S))
    return False


class BagPlayer:
    """Publishes the messages of one bag on publishers created on `node`."""

    def __init__(self, node: Node, bag: Path, options: ReplayOptions) -> None:
        if options.rate <= 0:
            raise ValueError(f"rate: must be > 0, not {options.rate}")
        self.bag = bag
        self.options = options
        with BagReader(bag) as reader:
            self.summary: BagSummary = reader.summary()
        self.publishers: dict[str, Publisher] = {}
        for topic in self.summary.topics:
            if options.topics is not None and topic.topic not in options.topics:
                continue
            self.publishers[topic.topic] = node.create_publisher(
                message_class(topic.msgtype), topic.topic, replay_qos(topic.qos)
            )

    def wait_until_ready(self, stopped: Callable[[], bool]) -> bool:
        """Wait for subscribers (if asked) and the start delay; False if stopped meanwhile."""
        delay_s = self.options.delay_s
        if self.options.wait_for_subscribers:
            while any(p.get_subscription_count() == 0 for p in self.publishers.values()):
                if not _sleep_until(time.monotonic() + POLL_S, stopped):
                    return False
            delay_s = max(delay_s, MATCH_SETTLE_S)
        return _sleep_until(time.monotonic() + delay_s, stopped)

    def play_once(self, stopped: Callable[[], bool]) -> int:
        """Publish every selected message at its recorded time over rate; the count published."""
        published = 0
        start_wall = time.monotonic()
        start_bag: int | None = None
        with BagReader(self.bag) as reader:
            for message in reader.raw_messages(self.publishers):
                if start_bag is None:  # the timeline starts with the first message, not the open
                    start_bag, start_wall = message.timestamp_ns, time.monotonic()
                offset_s = (message.timestamp_ns - start_bag) / NS_PER_S / self.options.rate
                if not _sleep_until(start_wall + offset_s, stopped):
                    break
                self.publishers[message.topic].publish(message.data)
                published += 1
        return published

    def play(self, stopped: Callable[[], bool], report: Callable[[str], None]) -> int:
        """Play once, or until stopped with --loop; the total count published."""
        total = 0
        if not self.wait_until_ready(stopped):
            return total
        while not stopped():
            count = self.play_once(stopped)
            total += count
            report(f"published {count} messages")
            if not self.options.loop or count == 0:
                break
        return total


def main(argv: Sequence[str] | None = None) -> int:
    ensure_localhost_discovery()
    parser = argument_parser(
        "suture_replay", "Re-publish the messages of a rosbag2 bag with their recorded timing."
    )
    parser.add_argument("bag", type=Path, help="bag directory (or its .mcap/.db3 file)")
    parser.add_argument("-r", "--rate", type=float, default=1.0,
                        help="speed factor: 2 plays twice as fast (default 1)")
    parser.add_argument("-l", "--loop", action="store_true", help="play again and again")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    parser.add_argument("--delay", type=float, default=0.2, metavar="S",
                        help="wait before the first message, for subscribers to connect [s]")
    parser.add_argument("--wait-for-subscribers", action="store_true",
                        help="start only once every replayed topic has a subscriber (and "
                        f"at least {MATCH_SETTLE_S:g} s later, for it to match)")
    args = parse_node_arguments(parser, sys.argv if argv is None else argv)
    if not args.bag.exists():
        parser.error(f"{args.bag} does not exist")
    if args.rate <= 0:
        parser.error("--rate must be > 0")
    options = ReplayOptions(
        rate=args.rate, loop=args.loop, topics=tuple(args.topics) if args.topics else None,
        delay_s=args.delay, wait_for_subscribers=args.wait_for_subscribers,
    )

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        with StopSignals() as stop:
            node = Node("suture_replay")
            try:
                player = BagPlayer(node, args.bag, options)
            except BagError as error:
                print(f"suture_replay: {error}", file=sys.stderr)
                return 1
            summary = player.summary
            selected = sum(t.count for t in summary.topics if t.topic in player.publishers)
            print(f"suture_replay: {args.bag}: {selected} messages on {len(player.publishers)} "
                  f"topics, {summary.duration_ns / NS_PER_S:.3f} s recorded, rate {args.rate:g}",
                  flush=True)
            total = player.play(lambda: stop.requested,
                                lambda line: print(f"suture_replay: {line}", flush=True))
            print(f"suture_replay: done, {total} messages published", flush=True)
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""suture_replay as its own OS process: recorded messages come back in order, at the rate asked."""

from __future__ import annotations

from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from suture_msgs.msg import TrialMarker

from suture_planner.apps.trials.bag_writer import BagWriter

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
START_NS = 1_700_000_000_000_000_000
# Irregular spacing, so that a player ignoring the timestamps cannot pass by chance.
OFFSETS_MS = [0, 100, 150, 350, 400, 600, 650, 700, 900, 1000]


def write_trial_bag(path) -> None:
    with BagWriter(path) as writer:
        for i, offset in enumerate(OFFSETS_MS):
            writer.write("/trial_marker", TrialMarker(trial_index=i), START_NS + offset * 10**6)
        writer.write("/raven/joint_states", JointState(name=["x"]), START_NS + 10**6)


def subscribe(ros, topic: str, msg_type, into: list) -> None:
    def receive(message, info) -> None:
        into.append((message, info["source_timestamp"]))

    ros.node.create_subscription(msg_type, topic, receive, RELIABLE)


def test_replay_keeps_order_and_timing_at_rate_2(start_process, ros, tmp_path):
    write_trial_bag(tmp_path / "bag")
    markers: list = []
    joints: list = []
    subscribe(ros, "/trial_marker", TrialMarker, markers)
    subscribe(ros, "/raven/joint_states", JointState, joints)
    # --delay 3: on a loaded machine our subscription can take over a second to match the
    # replay's publisher after the replay has seen it; a volatile reader misses what came before.
    replay = start_process("suture_replay", str(tmp_path / "bag"), "--rate", "2",
                           "--topics", "/trial_marker", "--wait-for-subscribers", "--delay", "3")
    assert ros.spin_until(lambda: len(markers) == len(OFFSETS_MS), timeout=30.0), replay.output()
    assert replay.process.wait(timeout=10.0) == 0
    ros.spin_until(lambda: False, timeout=0.2)

    assert [m.trial_index for m, _ in markers] == list(range(len(OFFSETS_MS)))
    assert joints == []  # filtered out by --topics
    first_ns = markers[0][1]
    for (message, stamp_ns), offset_ms in zip(markers, OFFSETS_MS, strict=True):
        played_ms = (stamp_ns - first_ns) / 1e6
        assert abs(played_ms - offset_ms / 2) < 20, (message.trial_index, played_ms, offset_ms)
    output = replay.output()
    assert "10 messages on 1 topics" in output and "done, 10 messages published" in output


def test_replay_loops_until_stopped(start_process, ros, tmp_path):
    write_trial_bag(tmp_path / "bag")
    markers: list = []
    subscribe(ros, "/trial_marker", TrialMarker, markers)
    replay = start_process("suture_replay", str(tmp_path / "bag"), "--rate", "10", "--loop",
                           "--topics", "/trial_marker", "--wait-for-subscribers")
    assert ros.spin_until(lambda: len(markers) >= 3 * len(OFFSETS_MS), timeout=20.0), (
        replay.output())
    assert replay.stop() == 0
    indices = [m.trial_index for m, _ in markers[: 3 * len(OFFSETS_MS)]]
    assert indices == 3 * list(range(len(OFFSETS_MS)))
    assert "published 10 messages" in replay.log_path.read_text()


def test_replay_names_a_malformed_bag(start_process, tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 5\n")
    replay = start_process("suture_replay", str(tmp_path / "bag"))
    assert replay.process.wait(timeout=30) == 2  # a bad input file (1: a missing one)
    assert "not a readable rosbag2 bag" in replay.output()

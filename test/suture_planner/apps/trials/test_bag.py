"""Bags written by BagWriter, read back by independent readers (mcap + mcap_ros2, sqlite3)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sqlite3
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from sensor_msgs.msg import JointState
from suture_msgs.action import ExecuteTrajectory
from suture_msgs.msg import Needle, TrialMarker
from suture_msgs.srv import PlanSuture

from suture_planner.apps.trials.bag import (
    BagError,
    BagReader,
    BagWriter,
    StopSignals,
    Storage,
    TypeRegistry,
    message_class,
    message_type_name,
)
from suture_planner.apps.trials.mcap_index import IndexedMcap

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


def plan_response(index: int) -> PlanSuture.Response:
    response = PlanSuture.Response(success=True, message=f"plan {index}", cost=0.5 + index)
    response.needle = Needle(name="CTX", shape=0.5, diameter=0.0306)
    response.alternatives = [Needle(name="SH"), Needle(name="CT-1")]
    response.alternative_costs = [1.0, 2.5]
    response.center.z = 0.004 * index
    response.trajectory.header.frame_id = "raven_base"
    response.trajectory.time_from_start = [1e-8, 1.0]
    response.trajectory.needle_poses = [0.01 * index, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] * 2
    response.trajectory.rotation_angle = [0.0, 3.14]
    response.trajectory.phase = [1, 2]
    response.trajectory.driver_grasping = [True, False]
    return response


def joint_state(index: int) -> JointState:
    state = JointState(name=["shoulder", "elbow", "insertion"])
    state.header.stamp.sec = index
    state.position = [0.1 * index, -0.2, 0.35]
    return state


def trial_marker(event: int, index: int) -> TrialMarker:
    return TrialMarker(event=event, trial_index=index, seed=2**40 + index, note=f"trial {index}")


# (topic, timestamp ns, message), in timestamp order
MESSAGES = [
    ("/trial_marker", 1_000, trial_marker(TrialMarker.EVENT_START, 7)),
    *[("/raven/joint_states", 2_000 + 10 * i, joint_state(i)) for i in range(20)],
    ("/plan_suture/response", 3_000, plan_response(0)),
    ("/plan_suture/response", 3_500, plan_response(1)),
    ("/trial_marker", 4_000, trial_marker(TrialMarker.EVENT_END, 7)),
]
EXPECTED_COUNTS = {"/trial_marker": 2, "/raven/joint_states": 20, "/plan_suture/response": 2}
TYPES = {
    "/trial_marker": "suture_msgs/msg/TrialMarker",
    "/raven/joint_states": "sensor_msgs/msg/JointState",
    "/plan_suture/response": "suture_msgs/srv/PlanSuture_Response",
}


def write_bag(path: Path, storage: Storage) -> Path:
    with BagWriter(path, storage=storage) as writer:
        writer.add_topic("/trial_marker", "suture_msgs/msg/TrialMarker", [LATCHED])
        for topic, stamp, message in MESSAGES:
            writer.write(topic, message, stamp)
        assert writer.counts == EXPECTED_COUNTS
    return path


def test_mcap_bag_decodes_with_the_mcap_library(tmp_path):
    bag = write_bag(tmp_path / "bag", Storage.MCAP)
    decoded = []
    with (bag / "bag.mcap").open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {schema.name: schema for schema in summary.schemas.values()}
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr"
            decoded.append((channel.topic, schema.name, message.log_time, ros_msg))

    assert summary.statistics.message_count == len(MESSAGES)
    assert [(t, s) for t, s, _ in MESSAGES] == [(t, s) for t, _, s, _ in decoded]
    assert {topic: msgtype for topic, msgtype, _, _ in decoded} == TYPES
    # The schemas carry the full definitions, dependencies included.
    response_schema = schemas["suture_msgs/srv/PlanSuture_Response"]
    assert response_schema.encoding == "ros2msg"
    text = response_schema.data.decode()
    for dependency in ("MSG: suture_msgs/Needle", "MSG: suture_msgs/NeedleTrajectory",
                       "MSG: geometry_msgs/Pose", "MSG: std_msgs/Header"):
        assert dependency in text
    for (_, _, expected), (_, _, _, got) in zip(MESSAGES, decoded, strict=True):
        if isinstance(expected, JointState):
            assert got.name == expected.name and list(got.position) == list(expected.position)
            assert got.header.stamp.sec == expected.header.stamp.sec
        elif isinstance(expected, TrialMarker):
            assert (got.event, got.trial_index, got.seed, got.note) == (
                expected.event, expected.trial_index, expected.seed, expected.note)
        else:
            assert got.message == expected.message and got.cost == expected.cost
            assert got.needle.name == "CTX" and [n.name for n in got.alternatives] == ["SH", "CT-1"]
            assert list(got.trajectory.time_from_start) == [1e-8, 1.0]
            assert list(got.trajectory.needle_poses) == list(expected.trajectory.needle_poses)
            assert list(got.trajectory.rotation_angle) == [0.0, 3.14]
            assert list(got.trajectory.driver_grasping) == [True, False]


def test_sqlite3_bag_reads_with_plain_sqlite(tmp_path):
    bag = write_bag(tmp_path / "bag", Storage.SQLITE3)
    with sqlite3.connect(bag / "bag.db3") as db:
        topics = {tid: (name, msgtype) for tid, name, msgtype in
                  db.execute("SELECT id, name, type FROM topics")}
        rows = db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp")
        got = [(topics[tid][0], stamp, deserialize_message(data, message_class(topics[tid][1])))
               for tid, stamp, data in rows]
        definitions = dict(db.execute(
            "SELECT topic_type, encoded_message_definition FROM message_definitions"))
    assert got == MESSAGES
    assert dict(topics.values()) == TYPES
    assert "MSG: suture_msgs/Needle" in definitions["suture_msgs/srv/PlanSuture_Response"]


@pytest.mark.parametrize("storage", list(Storage))
def test_metadata_and_own_reader_round_trip(tmp_path, storage):
    bag = write_bag(tmp_path / "bag", storage)
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["storage_identifier"] == storage.value
    assert metadata["message_count"] == len(MESSAGES)
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in metadata["topics_with_message_count"]} == EXPECTED_COUNTS

    with BagReader(bag) as reader:
        summary = reader.summary()
        got = [(m.topic, m.timestamp_ns, m.message) for m in reader.messages()]
        markers = list(reader.messages(["/trial_marker"]))
    assert got == MESSAGES
    assert [m.message.event for m in markers] == [TrialMarker.EVENT_START, TrialMarker.EVENT_END]
    assert summary.storage is storage
    assert summary.counts == EXPECTED_COUNTS
    assert (summary.start_ns, summary.end_ns, summary.message_count) == (1_000, 4_000, 24)
    (marker,) = [t for t in summary.topics if t.topic == "/trial_marker"]
    assert marker.msgtype == TYPES["/trial_marker"]
    assert [q.durability for q in marker.qos] == [DurabilityPolicy.TRANSIENT_LOCAL]


def batches_and_raw_messages(bag: Path, topics: list[str]) -> tuple[dict, dict]:
    """``BagReader.batches`` of a bag, and per topic what ``raw_messages`` gives."""
    with BagReader(bag) as reader:
        batches = reader.batches(topics)
        raw = {topic: [m for m in reader.raw_messages(topics) if m.topic == topic]
               for topic in topics}
    return batches, {topic: messages for topic, messages in raw.items() if messages}


@pytest.mark.parametrize("storage", list(Storage))
def test_batches_hold_the_messages_in_the_order_of_raw_messages(tmp_path, storage):
    """Timestamps that repeat within and across chunks, and go back (a latched message recorded
    late): batches keep rosbags' order, by timestamp, then by place in the file."""
    bag = tmp_path / "bag"
    with BagWriter(bag, storage=storage, flush_interval_s=3600) as writer:
        for k in range(60):
            writer.write("/raven/joint_states", joint_state(k), 1_000 + 10 * (k % 15))
            if k % 7 == 0:
                writer.write("/trial_marker", trial_marker(TrialMarker.EVENT_START, k), 5_000 - k)
            if k % 20 == 19:
                writer.flush()  # MCAP: a new chunk
    topics = ["/raven/joint_states", "/trial_marker", "/not/recorded"]
    batches, expected = batches_and_raw_messages(bag, topics)
    assert sorted(batches) == sorted(expected) == topics[:2]
    for topic, messages in expected.items():
        batch = batches[topic]
        assert batch.msgtype == TYPES.get(topic, "suture_msgs/msg/TrialMarker")
        assert list(batch.raw_messages()) == messages
        assert batch.timestamps_ns.tolist() == [m.timestamp_ns for m in messages]
    if storage is Storage.MCAP:  # read through the indexes, not rosbags
        indexed = IndexedMcap.open(bag / "bag.mcap")
        assert indexed is not None and len(indexed.summary.chunks) == 3
        assert {t: list(b.raw_messages()) for t, b in indexed.batches(topics).items()} == expected
        indexed.close()


def test_compressed_mcap_chunks_read_in_bulk(tmp_path):
    """zstd chunks (rosbags' storage compression, more than one) give what rosbags reads."""
    bag = tmp_path / "bag"
    writer = Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    msgtype = TYPES["/raven/joint_states"]
    msgdef, rihs01 = TypeRegistry().definition(msgtype)
    connection = writer.add_connection("/raven/joint_states", msgtype, msgdef=msgdef,
                                       rihs01=rihs01)
    for k in range(12_000):
        writer.write(connection, 1_000 + k, serialize_message(joint_state(k)))
    writer.close()
    indexed = IndexedMcap.open(bag / "bag.mcap")
    assert indexed is not None and len(indexed.summary.chunks) >= 2
    indexed.close()
    batches, expected = batches_and_raw_messages(bag, ["/raven/joint_states"])
    assert list(batches["/raven/joint_states"].raw_messages()) == expected["/raven/joint_states"]


@pytest.mark.parametrize("damage", range(12))
def test_a_damaged_mcap_file_is_a_bag_error(tmp_path, damage):
    """Bytes overwritten in the chunks or the summary (magic and footer intact): a BagError
    naming the file, whatever the parser meets, or the same messages if no index was hit."""
    bag = write_bag(tmp_path / "bag", Storage.MCAP)
    file = bag / "bag.mcap"
    data = bytearray(file.read_bytes())
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]
    rng = np.random.default_rng(damage)
    start = int(rng.integers(8, len(data) - 8 - 29)) if damage % 2 else int(
        rng.integers(summary_start, len(data) - 8 - 29))
    data[start:start + 8] = rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
    file.write_bytes(bytes(data))
    topics = list(TYPES)
    try:
        with BagReader(bag) as reader:
            batches = reader.batches(topics)
    except BagError as error:
        assert str(bag) in str(error)
    else:
        assert sum(len(b) for b in batches.values()) <= len(MESSAGES)


def test_type_hashes_match_the_installed_rosidl_hashes():
    """rosbags' RIHS01 of our types (also srv/action parts) equals what rosidl generated."""
    registry = TypeRegistry()
    share = Path(get_package_share_directory("suture_msgs"))
    checked = 0
    for path in share.glob("*/*.json"):
        for entry in json.loads(path.read_text())["type_hashes"]:
            name = entry["type_name"]
            if name in registry.typestore.fielddefs and name.startswith("suture_msgs/"):
                assert registry.typestore.hash_rihs01(name) == entry["hash_string"], name
                checked += 1
    names = set(registry.typestore.fielddefs)
    for part in ("srv/PlanSuture_Request", "srv/PlanSuture_Response",
                 "srv/SolveTrajectoryIK_Request", "action/ExecuteTrajectory_Goal",
                 "action/ExecuteTrajectory_Feedback"):
        assert f"suture_msgs/{part}" in names
    assert checked >= 15


def test_a_recorded_definition_matches_by_its_fields_not_its_text():
    registry = TypeRegistry()
    msgtype = "suture_msgs/srv/PlanSuture_Response"
    text, _ = registry.definition(msgtype)
    assert registry.matches(msgtype, text)
    assert registry.matches(msgtype, "# recorded elsewhere\n" + text.replace("\n", "\n\n", 3))
    assert not registry.matches(msgtype, text.replace("float64 cost", "float32 cost", 1))
    assert not registry.matches(msgtype, "this is not a message definition {")


def test_message_classes_resolve_from_type_names():
    assert message_class("suture_msgs/srv/PlanSuture_Response") is PlanSuture.Response
    assert message_class("suture_msgs/action/ExecuteTrajectory_Goal") is ExecuteTrajectory.Goal
    assert message_class("sensor_msgs/msg/JointState") is JointState
    assert message_type_name(PlanSuture.Response()) == "suture_msgs/srv/PlanSuture_Response"
    assert message_type_name(ExecuteTrajectory.Feedback) == (
        "suture_msgs/action/ExecuteTrajectory_Feedback")
    with pytest.raises(BagError):
        message_class("suture_msgs/msg/NoSuchType")
    with pytest.raises(BagError):
        message_class("JointState")


def test_writer_refuses_conflicts(tmp_path):
    with BagWriter(tmp_path / "bag") as writer:
        writer.write("/marker", TrialMarker(), 1)
        with pytest.raises(BagError, match="already recorded"):
            writer.write("/marker", JointState(), 2)
        with pytest.raises(BagError, match="not added"):
            writer.write_raw("/unknown", b"\x00\x01\x00\x00", 3)
    with pytest.raises(BagError, match="exists"):
        BagWriter(tmp_path / "bag", storage=Storage.SQLITE3)


@pytest.mark.parametrize("storage", list(Storage))
def test_bag_left_by_an_exception_is_complete(tmp_path, storage):
    with pytest.raises(KeyboardInterrupt), BagWriter(tmp_path / "bag", storage=storage) as writer:
        for i in range(5):
            writer.write("/marker", trial_marker(0, i), 10 + i)
        raise KeyboardInterrupt
    assert (tmp_path / "bag" / "metadata.yaml").exists()
    with BagReader(tmp_path / "bag") as reader:
        assert [m.message.trial_index for m in reader.messages()] == list(range(5))


@pytest.mark.parametrize("storage", list(Storage))
def test_flushed_messages_survive_a_hard_kill(tmp_path, storage):
    """Copy the bag as a killed process leaves it: no close, no metadata.yaml."""
    writer = BagWriter(tmp_path / "bag", storage=storage, flush_interval_s=3600)
    writer.open()
    for i in range(5):
        writer.write("/marker", trial_marker(0, i), 10 + i)
    writer.flush()
    writer.write("/marker", trial_marker(0, 99), 20)  # not flushed: may be lost
    killed = tmp_path / "killed"
    shutil.copytree(tmp_path / "bag", killed)
    writer.close()
    assert not (killed / "metadata.yaml").exists()
    if storage is Storage.SQLITE3:
        with BagReader(killed / "bag.db3") as reader:
            indices = [m.message.trial_index for m in reader.messages()]
    else:
        with (killed / "bag.mcap").open("rb") as stream:
            records = StreamReader(stream).records
            indices = []
            with pytest.raises(EndOfFile):  # no footer, no summary
                for record in records:
                    if isinstance(record, Message):
                        indices.append(deserialize_message(record.data, TrialMarker).trial_index)
    assert indices == list(range(5))


def test_stop_signals_turn_signals_into_a_request():
    previous = signal.getsignal(signal.SIGTERM)
    with StopSignals() as stop:
        assert not stop.requested
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested and stop.received is signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is previous


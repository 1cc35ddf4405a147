"""mcap_index: joint states read through the `mcap` package's indexes equal rosbags' own reading
(rosbags serializes, writes, reads and deserializes them: nothing of ours on that side)."""

import numpy as np
import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from raven_bridge.robot.joints import joint_names
from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.apps.trials.joint_states import JointStateDecoder
from suture_planner.apps.trials.mcap_index import IndexedMcap
from suture_planner.apps.trials.types_qos import TypeRegistry

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JointState = TYPESTORE.types["sensor_msgs/msg/JointState"]
Header = TYPESTORE.types["std_msgs/msg/Header"]
Time = TYPESTORE.types["builtin_interfaces/msg/Time"]
TOPICS = {"left": "/left/measured_js", "right": "/right/measured_js"}
COUNT = 9_000  # several chunks


def write_joint_states(path, compression: CompressionFormat | None) -> None:
    """Both arms' joint states as a driver sends them, serialized and written by rosbags."""
    writer = Writer(path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
    if compression is not None:
        writer.set_compression(CompressionMode.STORAGE, compression)
    writer.open()
    msgdef, rihs01 = TypeRegistry().definition("sensor_msgs/msg/JointState")
    connections = {arm: writer.add_connection(topic, "sensor_msgs/msg/JointState", msgdef=msgdef,
                                              rihs01=rihs01) for arm, topic in TOPICS.items()}
    rng = np.random.default_rng(3)
    for k in range(COUNT):
        for arm, connection in connections.items():
            stamp = Time(sec=100 + k // 1000, nanosec=(k % 1000) * 1_000_000)
            state = JointState(header=Header(stamp=stamp, frame_id=""),
                               name=list(joint_names(arm)), position=rng.normal(size=7),
                               velocity=np.zeros(0), effort=np.zeros(0))
            writer.write(connection, 10**9 + 997 * k + (arm == "right"),
                         TYPESTORE.serialize_cdr(state, "sensor_msgs/msg/JointState"))
    writer.close()


def rosbags_joint_states(path, topic: str, arm: str) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Stamps, arm-ordered positions and bag timestamps, each message deserialized by rosbags."""
    order = list(joint_names(arm))
    times, positions, stamps = [], [], []
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, timestamp, data in reader.messages(connections=connections):
            message = TYPESTORE.deserialize_cdr(data, connection.msgtype)
            times.append(message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec)
            index = [list(message.name).index(name) for name in order]
            positions.append(np.asarray(message.position)[index])
            stamps.append(timestamp)
    return np.array(times), np.array(positions), stamps


@pytest.mark.parametrize("compression", [None, CompressionFormat.ZSTD])
def test_indexed_joint_states_equal_rosbags_deserialization(tmp_path, compression):
    bag = tmp_path / "bag"
    write_joint_states(bag, compression)
    indexed = IndexedMcap.open(bag / "bag.mcap")
    assert indexed is not None and len(indexed.summary.chunk_indexes) >= 2
    indexed.close()
    with BagReader(bag) as reader:
        batches = reader.batches(TOPICS.values())
    for arm, topic in TOPICS.items():
        record = JointStateDecoder(arm, topic).decode(batches[topic])
        times, positions, stamps = rosbags_joint_states(bag, topic, arm)
        assert len(times) == COUNT and record.deserialized == 0
        np.testing.assert_array_equal(record.times, times)
        np.testing.assert_array_equal(record.positions, positions)
        assert batches[topic].timestamps_ns.tolist() == stamps

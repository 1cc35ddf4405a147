"""suture_recorder as its own OS process: records what the test publishes, and stops cleanly."""

from __future__ import annotations

import signal
import time

import pytest
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from suture_msgs.msg import TrialMarker

from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.apps.trials.bag_writer import BagWriter
from suture_planner.apps.trials.recorder_node import RecorderNode
from suture_planner.apps.trials.types_qos import Storage
from suture_planner.ros.ros_env import spin_until

N = 200
RELIABLE = QoSProfile(depth=N, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def wait_for_subscriber(ros, publisher, recorder) -> None:
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0, timeout=20.0), (
        recorder.output())


@pytest.mark.parametrize(("storage", "signum"), [(Storage.MCAP, signal.SIGINT),
                                                 (Storage.SQLITE3, signal.SIGTERM)])
def test_interrupted_recording_keeps_everything_received(start_process, ros, tmp_path, storage,
                                                         signum):
    # Published before the recorder starts: only a transient-local subscription gets it.
    latched = ros.node.create_publisher(TrialMarker, "/trial_marker", LATCHED)
    latched.publish(TrialMarker(event=TrialMarker.EVENT_START, trial_index=4, note="latched"))
    joints = ros.node.create_publisher(JointState, "/raven/joint_states", RELIABLE)
    bag = tmp_path / "bag"
    recorder = start_process("suture_recorder", "/trial_marker", "/raven/joint_states",
                             "-o", str(bag), "--storage", storage.value)
    wait_for_subscriber(ros, joints, recorder)
    wait_for_subscriber(ros, latched, recorder)

    before_ns = time.time_ns()
    for i in range(N):
        joints.publish(JointState(name=["shoulder"], position=[float(i)]))
    # Acknowledged by the recorder's DDS reader: received, though perhaps not yet written.
    assert joints.wait_for_all_acked(Duration(seconds=10.0))
    assert latched.wait_for_all_acked(Duration(seconds=10.0))
    after_ns = time.time_ns()
    recorder.process.send_signal(signum)
    assert recorder.process.wait(timeout=10.0) == 0, recorder.output()

    output = recorder.output()
    assert f"/raven/joint_states: {N}" in output, output
    assert "/trial_marker: 1" in output, output
    assert (bag / "metadata.yaml").exists()
    with BagReader(bag) as reader:
        summary = reader.summary()
        states = list(reader.messages(["/raven/joint_states"]))
        (marker,) = reader.messages(["/trial_marker"])
    assert summary.storage is storage
    assert summary.counts == {"/raven/joint_states": N, "/trial_marker": 1}
    assert [m.message.position[0] for m in states] == [float(i) for i in range(N)]
    assert all(before_ns <= m.timestamp_ns <= after_ns for m in states)
    assert marker.message.note == "latched" and marker.message.trial_index == 4
    (marker_topic,) = [t for t in summary.topics if t.topic == "/trial_marker"]
    assert marker_topic.qos[0].durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_record_all_picks_up_topics_appearing_later(start_process, ros, tmp_path):
    bag = tmp_path / "bag"
    recorder = start_process("suture_recorder", "--all", "-o", str(bag),
                             "--discovery-period", "0.2")
    # The topic appears only once the recorder runs (and has looked at the graph once).
    assert ros.spin_until(lambda: "suture_recorder" in ros.node.get_node_names(), timeout=20.0)
    late = ros.node.create_publisher(TrialMarker, "/late_topic", RELIABLE)
    wait_for_subscriber(ros, late, recorder)
    for i in range(3):
        late.publish(TrialMarker(trial_index=i))
    assert late.wait_for_all_acked(Duration(seconds=10.0))
    assert recorder.stop() == 0
    with BagReader(bag) as reader:
        assert [m.message.trial_index for m in reader.messages(["/late_topic"])] == [0, 1, 2]
        assert reader.summary().counts["/late_topic"] == 3


def test_recorder_refuses_an_existing_output(start_process, tmp_path):
    recorder = start_process("suture_recorder", "/x", "-o", str(tmp_path))
    assert recorder.process.wait(timeout=20.0) == 2
    assert "exists already" in recorder.output()


def test_behind_names_every_stream_not_recorded_past_a_time(ros, tmp_path):
    """The trial runner closes a bag only when each stream is recorded past the cut time."""
    fast = ros.node.create_publisher(JointState, "/fast_js", RELIABLE)
    slow = ros.node.create_publisher(JointState, "/slow_js", RELIABLE)
    with BagWriter(tmp_path / "bag") as writer:
        recorder = RecorderNode(writer, ["/fast_js", "/slow_js"], record_all=False,
                                discovery_period_s=0.1, context=ros.context)
        ros.executor.add_node(recorder)
        try:
            assert ros.spin_until(lambda: recorder.subscribed_to(["/fast_js", "/slow_js"]))
            slow.publish(JointState(name=["a"]))
            cut_ns = time.time_ns()
            fast.publish(JointState(name=["a"]))
            assert ros.spin_until(lambda: writer.counts.get("/fast_js") == 1)
            assert ros.spin_until(lambda: writer.counts.get("/slow_js") == 1)
            (lag,) = recorder.behind(["/fast_js", "/slow_js"], cut_ns).values()
            assert 0.0 < lag < 5.0 and "/slow_js" in recorder.behind(["/slow_js"], cut_ns)
            assert recorder.behind(["/fast_js"], cut_ns) == {}
            slow.publish(JointState(name=["a"]))
            assert ros.spin_until(lambda: not recorder.behind(["/fast_js", "/slow_js"], cut_ns))
            assert recorder.behind(["/fast_js", "/slow_js", "/never_subscribed"], cut_ns) == {}
        finally:
            ros.executor.remove_node(recorder)
            recorder.destroy_node()


def test_a_queued_burst_is_taken_in_one_callback_in_order(ros, tmp_path):
    """Messages waiting in the DDS queue are taken and written at one go, not one per turn."""
    joints = ros.node.create_publisher(JointState, "/burst_js", RELIABLE)
    with BagWriter(tmp_path / "bag") as writer:
        recorder = RecorderNode(writer, ["/burst_js"], record_all=False, discovery_period_s=0.1,
                                context=ros.context)
        executor = SingleThreadedExecutor(context=ros.context)
        executor.add_node(recorder)
        try:
            assert spin_until(executor, lambda: recorder.subscribed_to(["/burst_js"]), 20.0)
            assert ros.spin_until(lambda: joints.get_subscription_count() > 0, timeout=20.0)
            for i in range(N):
                joints.publish(JointState(name=["a"], position=[float(i)]))
            assert joints.wait_for_all_acked(Duration(seconds=10.0))  # all in the queue
            assert spin_until(executor, lambda: writer.counts["/burst_js"] > 0, 10.0)
            assert writer.counts["/burst_js"] == N  # the first callback took the whole queue
        finally:
            executor.shutdown()
            recorder.destroy_node()
    with BagReader(tmp_path / "bag") as reader:
        burst = list(reader.messages(["/burst_js"]))
    assert [m.message.position[0] for m in burst] == [float(i) for i in range(N)]
    stamps = [m.timestamp_ns for m in burst]
    assert stamps == sorted(stamps) and len(set(stamps)) > 1  # each its own receive time

"""joint_states: one arm's JointStates read in place give what full deserialization gives."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from raven_bridge.robot.joints import joint_names
from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.apps.trials.bag_writer import BagWriter
from suture_planner.apps.trials.joint_states import JointStateDecoder, JointStateError


def joint_state(arm: str, q: np.ndarray, stamp_ns: int) -> JointState:
    """As a driver could send it: the joints in reverse arm order (the decoder maps names)."""
    state = JointState(name=list(joint_names(arm))[::-1], position=q[::-1].tolist())
    state.header.stamp = Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return state


def deserialized_joints(payloads, arm: str) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (s) and positions in arm joint order, each message deserialized in full."""
    times, positions = [], []
    for data in payloads:
        message = deserialize_message(data, JointState)
        times.append(message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec)
        order = [list(message.name).index(name) for name in joint_names(arm)]
        positions.append(np.asarray(message.position)[order])
    return np.array(times), np.array(positions)


def other_layouts(q: np.ndarray, stamp_ns: int) -> dict[str, JointState]:
    """JointStates of the left arm that another driver could send: another frame, the joints in
    arm order, one joint more, velocities (a longer message, positions where they were)."""
    framed = joint_state("left", q, stamp_ns)
    framed.header.frame_id = "raven_base"
    in_order = JointState(name=list(joint_names("left")), position=q.tolist())
    in_order.header.stamp = joint_state("left", q, stamp_ns).header.stamp
    more = joint_state("left", q, stamp_ns)
    more.name = ["left_extra", *more.name]
    more.position = [9.0, *more.position]
    moving = joint_state("left", q, stamp_ns)
    moving.velocity = [0.5] * 7
    return {"framed": framed, "in_order": in_order, "more": more, "moving": moving}


@pytest.mark.parametrize(("first", "deserialized"), [("common", 3), ("framed", 118)])
def test_joint_states_of_other_layouts_decode_as_deserialized(tmp_path, first, deserialized):
    """The layout of the first message is read in place, every other one deserialized: the same
    stamps and positions, bit for bit. Velocities make a message longer, not another layout."""
    rng = np.random.default_rng(4)
    q = rng.uniform(-2.0, 2.0, (120, 7)) * 10.0 ** rng.integers(-12, 3, (120, 7))
    stamps = 1_700_000_000 * 10**9 + np.cumsum(rng.integers(1, 2 * 10**9, 120))
    states = [joint_state("left", q[k], int(stamps[k])) for k in range(120)]
    odd = {37: "framed", 38: "in_order", 90: "more", 91: "moving"}
    if first != "common":
        odd[0] = first
    for k, layout in odd.items():
        states[k] = other_layouts(q[k], int(stamps[k]))[layout]
    with BagWriter(tmp_path / "bag") as writer:
        for state, stamp in zip(states, stamps, strict=True):
            writer.write("/left/measured_js", state, int(stamp))
    with BagReader(tmp_path / "bag") as reader:
        (batch,) = reader.batches(["/left/measured_js"]).values()
    record = JointStateDecoder("left", "test").decode(batch)
    times, positions = deserialized_joints([batch.payload(i) for i in range(len(batch))], "left")
    assert record.times.tobytes() == times.tobytes()
    assert record.positions.tobytes() == positions.tobytes()
    assert record.deserialized == deserialized


@pytest.mark.parametrize(("odd", "reason"), [
    (JointState(name=["left_shoulder"], position=[0.0]), r"test: joints \['left_elbow'"),
    (JointState(name=list(joint_names("left")), position=[0.0] * 6),
     "test: position has 6 values for 7 joint names"),
])
def test_a_message_without_the_arm_s_joints_is_reported(tmp_path, odd, reason):
    states = [joint_state("left", np.zeros(7), 10**9 + k) for k in range(5)]
    states[3] = odd
    with BagWriter(tmp_path / "bag") as writer:
        for k, state in enumerate(states):
            writer.write("/left/measured_js", state, 10**9 + k)
    with BagReader(tmp_path / "bag") as reader:
        (batch,) = reader.batches(["/left/measured_js"]).values()
    with pytest.raises(JointStateError, match=reason):
        JointStateDecoder("left", "test").decode(batch)

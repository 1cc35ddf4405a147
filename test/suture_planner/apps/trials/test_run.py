"""suture_trials end to end: real planner, IK and mock driver processes, recorded bags.

One noise-free trial must come back as the plan (the measured suture parameters within 0.05 mm
and 0.005 rad of the prediction, the arms ending on the commanded poses); with the driver's
errors on, the spread grows with them; the bags read back with an independent MCAP reader; and
SIGINT leaves a readable bag with the trial marked as cut short.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sqlite3
import time
from collections import Counter

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from suture_msgs.msg import TrialMarker

from raven_bridge.robot.kinematics import RavenArm
from suture_planner.apps.trials.analyze import JOINT_TOPICS, analyze_bags
from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.apps.trials.joint_states import JointStateDecoder
from suture_planner.apps.trials.outcome import TransientTrialError
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.run import (
    IK_RESPONSE,
    MARKER,
    PLAN_RESPONSE,
    SETTLE_S,
    TrialOptions,
    TrialSession,
    run_trials,
)
from suture_planner.apps.trials.system import start_node
from suture_planner.apps.trials.types_qos import Storage, TypeRegistry
from suture_planner.core.model import PARAMETER_NAMES
from suture_planner.ros.ros_env import StopSignals
from test.suture_planner.apps.trials.test_faults import Runner

FAST = {"angular_speed": math.radians(60.0), "approach_speed": 0.02, "handoff_dwell": 0.5}
LENGTHS = ("e_in", "d_h", "s_n", "e_out")


STORAGES = list(Storage)


@pytest.fixture(scope="module", params=STORAGES, ids=[s.value for s in STORAGES])
def ideal_trial(tmp_path_factory, request):
    out = tmp_path_factory.mktemp(f"ideal_{request.param.value}")
    bags = run_trials(TrialOptions(trials=1, noise=False, storage=request.param, **FAST), out,
                      Progress())
    return bags[0]


def test_noise_free_trial_measures_the_planned_stitch(ideal_trial):
    analysis = analyze_bags([ideal_trial])
    (trial,) = analysis.trials
    assert trial.measurement is not None, trial.error
    measured = trial.measurement.parameters.as_dict()
    predicted = trial.simulation.as_dict()
    for name in PARAMETER_NAMES:
        tolerance = 0.005 if name.startswith("beta") else 0.05
        assert measured[name] == pytest.approx(predicted[name], abs=tolerance), name


def recorded(bag, topic: str) -> list:
    with BagReader(bag) as reader:
        return [m.message for m in reader.messages([topic])]


def bag_counts(bag) -> dict[str, int]:
    with BagReader(bag) as reader:
        return reader.summary().counts


def stamp_ns(message) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


def test_arms_end_on_the_commanded_poses(ideal_trial):
    """The bag holds each arm at rest on its commanded pose SETTLE_S after the END (the driver
    succeeds within goal_tolerance, and the arm closes the last micrometres after that)."""
    (ik,) = recorded(ideal_trial, IK_RESPONSE)
    (end,) = [m for m in recorded(ideal_trial, MARKER) if m.event == TrialMarker.EVENT_END]
    settled_ns = stamp_ns(end) + round(SETTLE_S * 1e9)
    for arm_name, commanded in (("left", ik.left), ("right", ik.right)):
        arm = RavenArm(arm_name)
        states = recorded(ideal_trial, f"/{arm_name}/measured_js")
        after = [m for m in states if stamp_ns(m) >= settled_ns]
        assert after, f"no {arm_name} joint state published {SETTLE_S} s after the END"
        wanted = arm.fk_base(np.array(commanded.points[-1].positions))[:3, 3]
        for state in (after[0], states[-1]):
            order = [list(state.name).index(name) for name in arm.joint_names]
            reached = arm.fk_base(np.array(state.position)[order])[:3, 3]
            assert np.linalg.norm(reached - wanted) < 1e-5  # 10 µm, noise off


def test_trial_bag_reads_back_with_an_independent_reader(ideal_trial):
    """mcap + mcap_ros2 for an MCAP bag; plain sqlite3 (the rosbag2 schema) and rosbags'
    own reader and deserializer for a sqlite3 bag."""
    ours = bag_counts(ideal_trial)
    if not list(ideal_trial.glob("*.mcap")):
        return check_sqlite3_bag(ideal_trial, ours)
    (mcap_file,) = ideal_trial.glob("*.mcap")
    counts: Counter[str] = Counter()
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == PLAN_RESPONSE:
                plan_response = decoded
    assert dict(counts) == ours
    assert ours["/left/measured_js"] > 1000 and ours["/right/measured_js"] > 1000
    (ours_response,) = recorded(ideal_trial, PLAN_RESPONSE)
    assert plan_response.needle.name == ours_response.needle.name
    assert plan_response.cost == ours_response.cost
    theirs, ours_poses = plan_response.trajectory, ours_response.trajectory
    assert list(theirs.needle_poses) == list(ours_poses.needle_poses)


def check_sqlite3_bag(bag, ours: dict[str, int]) -> None:
    (db3,) = bag.glob("*.db3")
    with contextlib.closing(sqlite3.connect(db3)) as db:
        counts = dict(db.execute("SELECT t.name, COUNT(*) FROM messages m JOIN topics t "
                                 "ON m.topic_id = t.id GROUP BY t.name").fetchall())
        (data,) = db.execute("SELECT m.data FROM messages m JOIN topics t ON m.topic_id = t.id "
                             "WHERE t.name = ?", (PLAN_RESPONSE,)).fetchone()
    assert counts == ours
    assert ours["/left/measured_js"] > 1000 and ours["/right/measured_js"] > 1000
    with Reader(bag) as reader:  # rosbags' reader, and its CDR decoder instead of rclpy's
        assert {topic: info.msgcount for topic, info in reader.topics.items()} == ours
    theirs = TypeRegistry().typestore.deserialize_cdr(data, "suture_msgs/srv/PlanSuture_Response")
    (ours_response,) = recorded(bag, PLAN_RESPONSE)
    assert theirs.needle.name == ours_response.needle.name
    assert theirs.cost == ours_response.cost
    assert list(theirs.trajectory.needle_poses) == list(ours_response.trajectory.needle_poses)


def test_recorded_joint_states_read_in_place_as_deserialized(ideal_trial):
    """The driver's measured_js, read in bulk from the bag's indexes and decoded in place, are bit
    for bit what rosbags' reader and full deserialization give."""
    with BagReader(ideal_trial) as reader:
        batches = reader.batches(JOINT_TOPICS.values())
        raw = {topic: list(reader.raw_messages([topic])) for topic in JOINT_TOPICS.values()}
    for arm, topic in JOINT_TOPICS.items():
        batch = batches[topic]
        assert list(batch.raw_messages()) == raw[topic]
        record = JointStateDecoder(arm, topic).decode(batch)
        assert record.deserialized == 0  # all of the driver's layout
        messages = [deserialize_message(m.data, JointState) for m in raw[topic]]
        times = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in messages])
        order = [list(messages[0].name).index(name) for name in RavenArm(arm).joint_names]
        positions = np.array([np.asarray(m.position)[order] for m in messages])
        assert len(messages) > 1000
        assert record.times.tobytes() == times.tobytes()
        assert record.positions.tobytes() == positions.tobytes()


def spread(bags) -> float:
    """RMS deviation of the measured lengths from the plan's prediction, over trials."""
    deviations = []
    for trial in analyze_bags(bags).trials:
        assert trial.measurement is not None, trial.error
        measured, predicted = trial.measurement.parameters.as_dict(), trial.simulation.as_dict()
        deviations += [measured[name] - predicted[name] for name in LENGTHS]
    return float(np.sqrt(np.mean(np.square(deviations))))


def test_spread_grows_with_the_drivers_errors(tmp_path):
    """Small errors recorded in one storage, large ones in the other: the spread is the
    analysis's, whichever storage the bags are in."""
    base = np.array(TrialOptions.joint_offset_std)
    small_storage, large_storage = STORAGES
    small = run_trials(TrialOptions(trials=2, seed=5, joint_offset_std=tuple(0.3 * base),
                                    storage=small_storage, **FAST), tmp_path / "small",
                       Progress())
    large = run_trials(TrialOptions(trials=2, seed=5, joint_offset_std=tuple(3.0 * base),
                                    storage=large_storage, **FAST), tmp_path / "large",
                       Progress())
    assert spread(large) > 3.0 * spread(small)


@pytest.mark.parametrize("storage", STORAGES, ids=[s.value for s in STORAGES])
def test_sigint_leaves_a_readable_bag_and_names_the_trial_cut_short(tmp_path, storage):
    out = tmp_path / "interrupted"
    runner = Runner(out, "--trials", "3", "--storage", storage.value)
    bag = out / "trial_00"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not runner.saw("trial 1/3: moving to the start"):
        time.sleep(0.1)
    time.sleep(2.0)  # well into the first trial
    runner.process.send_signal(signal.SIGINT)
    status, stdout, stderr = runner.finish(timeout=60)
    assert status == 0, stderr  # a requested stop is a clean end
    assert "trial 0" in stderr and "cut short by SIGINT" in stderr
    counts = bag_counts(bag)
    assert counts["/trial/marker"] == 2  # START, then ABORTED
    assert [m.event for m in recorded(bag, "/trial/marker")] == [0, 2]
    assert counts["/left/measured_js"] > 100
    assert not (out / "trial_01").exists()
    assert stdout.rstrip().splitlines()[-1] == (
        "suture_trials: 0 of 1 trials completed, 0 retried, 0 failed, 1 interrupted")


def test_no_goal_before_the_drivers_joint_states_arrive(tmp_path):
    """The runner waits for this trial's driver to publish (its loop refuses goals until it
    runs): with no driver the wait ends in a transient failure naming what it waited for;
    with a real mock driver it returns once both arms' measured_js published since its start
    are in the recorder."""
    session = TrialSession(StopSignals())
    try:
        session.begin_recording(tmp_path / "bag", Storage.MCAP)
        with pytest.raises(TransientTrialError, match="the driver's joint states"):
            session.wait_for_joint_states(["left", "right"], session.now_ns(), timeout=1.0)
        started = session.now_ns()
        driver = start_node("mock_raven_node", tmp_path)
        try:
            session.wait_for_joint_states(["left", "right"], started)
            latest = session.recorder.latest_source_ns
            assert min(latest["/left/measured_js"], latest["/right/measured_js"]) >= started
        finally:
            driver.stop()
    finally:
        session.close()

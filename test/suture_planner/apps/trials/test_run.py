"""suture_trials end to end: real planner, IK and mock driver processes, recorded bags.

One noise-free trial must come back as the plan (the measured suture parameters within 0.05 mm
and 0.005 rad of the prediction, the arms ending on the commanded poses); with the driver's
errors on, the spread grows with them; the bags read back with an independent MCAP reader; and
SIGINT leaves a readable bag with the trial marked as cut short.
"""

from __future__ import annotations

import math
import signal
import subprocess
import time
from collections import Counter

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from raven_bridge.robot.kinematics import RavenArm
from suture_planner.apps.trials.analyze import JOINT_TOPICS, analyze_bags
from suture_planner.apps.trials.bag import BagReader
from suture_planner.apps.trials.joint_states import JointStateDecoder
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.run import IK_RESPONSE, PLAN_RESPONSE, TrialOptions, run_trials
from suture_planner.core.model import PARAMETER_NAMES
from test.conftest import installed_executable

FAST = {"angular_speed": math.radians(60.0), "approach_speed": 0.02, "handoff_dwell": 0.5}
LENGTHS = ("e_in", "d_h", "s_n", "e_out")


@pytest.fixture(scope="module")
def ideal_trial(tmp_path_factory):
    out = tmp_path_factory.mktemp("ideal")
    bags = run_trials(TrialOptions(trials=1, noise=False, **FAST), out, Progress())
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


def test_arms_end_on_the_commanded_poses(ideal_trial):
    (ik,) = recorded(ideal_trial, IK_RESPONSE)
    for arm_name, commanded in (("left", ik.left), ("right", ik.right)):
        arm = RavenArm(arm_name)
        last = recorded(ideal_trial, f"/{arm_name}/measured_js")[-1]
        order = [list(last.name).index(name) for name in arm.joint_names]
        measured_q = np.array(last.position)[order]
        commanded_q = np.array(commanded.points[-1].positions)
        reached, wanted = arm.fk_base(measured_q), arm.fk_base(commanded_q)
        assert np.linalg.norm(reached[:3, 3] - wanted[:3, 3]) < 1e-5  # 10 µm, noise off


def test_trial_bag_reads_back_with_an_independent_mcap_reader(ideal_trial):
    ours = bag_counts(ideal_trial)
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
    base = np.array(TrialOptions.joint_offset_std)
    small = run_trials(TrialOptions(trials=2, seed=5, joint_offset_std=tuple(0.3 * base),
                                    **FAST), tmp_path / "small", Progress())
    large = run_trials(TrialOptions(trials=2, seed=5, joint_offset_std=tuple(3.0 * base),
                                    **FAST), tmp_path / "large", Progress())
    assert spread(large) > 3.0 * spread(small)


def test_sigint_leaves_a_readable_bag_and_names_the_trial_cut_short(tmp_path):
    out = tmp_path / "interrupted"
    runner = subprocess.Popen([str(installed_executable("suture_trials")), "--trials", "3",
                               "--out", str(out), "--angular-speed-deg", "60"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    bag = out / "trial_00"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and not list(bag.glob("*.mcap")):
        time.sleep(0.2)
    time.sleep(6.0)  # well into the first trial
    runner.send_signal(signal.SIGINT)
    _, stderr = runner.communicate(timeout=60)
    assert runner.returncode == 130, stderr
    assert "trial 0" in stderr and "cut short by SIGINT" in stderr
    counts = bag_counts(bag)
    assert counts["/trial/marker"] == 2  # START, then ABORTED
    assert [m.event for m in recorded(bag, "/trial/marker")] == [0, 2]
    assert counts["/left/measured_js"] > 100
    assert not (out / "trial_01").exists()

"""suture_analyze: grasp poses -> needle tip in the wound frame -> measurement -> Table I.

The geometry is checked on arrays (the plan's own poses as if measured must give the plan's
parameters back); the bag layer on a synthetic bag written with the project's BagWriter, with
a stand-in forward kinematics whose "joints" encode the grasp pose (position, rotation vector).
"""

import json
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from suture_msgs.msg import TrialMarker
from suture_msgs.srv import PlanSuture, SolveTrajectoryIK
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from raven_bridge.robot.joints import joint_names
from suture_planner.apps.trials import analyze as analyze_module
from suture_planner.apps.trials.analyze import (
    AnalysisError,
    PlannedMotion,
    analyze,
    match_samples,
    measured_tip_path,
    read_trials,
    tip_and_center,
)
from suture_planner.apps.trials.bag_writer import BagWriter
from suture_planner.apps.trials.types_qos import Storage, TypeRegistry
from suture_planner.core.measurement import measure
from suture_planner.core.model import PARAMETER_NAMES, PlanningConstraints, evaluate
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.trajectory import TrajectoryOptions, generate_needle_trajectory
from suture_planner.ros import conversions
from suture_planner.ros.planner_service import (
    PARAMETER_DEFAULTS,
    answer_plan_request,
    settings_from_parameters,
)

PAPER = PAPER_TISSUE
# Wound frame in the robot base frame (m): turned and tilted, 5-10 cm from the origin.
WOUND_POSE_M = np.eye(4)
WOUND_POSE_M[:3, :3] = Rotation.from_euler("zyx", [0.7, -0.3, 0.2]).as_matrix()
WOUND_POSE_M[:3, 3] = [0.05, -0.02, -0.1]


def values(parameters) -> np.ndarray:
    return np.array([getattr(parameters, name) for name in PARAMETER_NAMES])


def planned_motion_of(result, angle_step: float) -> PlannedMotion:
    """The plan's trajectory in the base frame (m), as the analysis reads it from a bag."""
    trajectory = generate_needle_trajectory(result, TrajectoryOptions(angle_step=angle_step))
    msg = conversions.trajectory_to_msg(trajectory, WOUND_POSE_M, Header(frame_id="raven_base"))
    return PlannedMotion(conversions.trajectory_from_msg(msg), result.needle.radius_mm)


@pytest.fixture(scope="module")
def paper_plan():
    return plan(PAPER)


@pytest.fixture(scope="module")
def fine_motion(paper_plan):
    return planned_motion_of(paper_plan, math.radians(0.01))


def measured(motion: PlannedMotion, driver=None, receiver=None):
    driver = motion.trajectory.driver_grasp_poses if driver is None else driver
    receiver = motion.trajectory.receiver_grasp_poses if receiver is None else receiver
    tip, centre = measured_tip_path(motion, driver, receiver, np.arange(len(driver)))
    return measure(PAPER, tip, centre)


def test_planned_poses_as_measured_give_the_plan(paper_plan, fine_motion):
    m = measured(fine_motion)
    np.testing.assert_allclose(values(m.parameters), values(paper_plan.parameters), atol=1e-6)
    np.testing.assert_allclose(m.entry_point, paper_plan.entry_point_mm, atol=1e-9)


def test_a_shift_across_the_wound_is_measured_in_mm(paper_plan, fine_motion):
    shift = np.eye(4)
    shift[:3, 3] = WOUND_POSE_M[:3, :3] @ [0.001, 0.0, 0.0]  # 1 mm along x_W, in metres
    m = measured(fine_motion, shift @ fine_motion.trajectory.driver_grasp_poses,
                 shift @ fine_motion.trajectory.receiver_grasp_poses)
    s0, l0 = paper_plan.center_mm
    ev = evaluate(PAPER, PlanningConstraints(), s0 + 1.0, l0, paper_plan.needle.diameter_mm,
                  paper_plan.needle.shape)
    assert m.parameters.s_n == pytest.approx(1.0, abs=1e-6)
    assert m.entry_offset == pytest.approx(float(ev.entry_offset), abs=1e-6)
    assert m.exit_offset == pytest.approx(float(ev.exit_offset), abs=1e-6)
    assert m.parameters.beta_in == pytest.approx(float(ev.beta_in), abs=1e-6)


def test_the_needle_follows_the_instrument_that_holds_it(paper_plan, fine_motion):
    away = np.eye(4)
    away[:3, 3] = [0.05, 0.05, 0.05]  # 5 cm off: an arm that does not hold the needle
    by_driver = fine_motion.trajectory.driver_grasping[:, None, None]
    driver = np.where(by_driver, fine_motion.trajectory.driver_grasp_poses,
                      away @ fine_motion.trajectory.driver_grasp_poses)
    receiver = np.where(by_driver, away @ fine_motion.trajectory.receiver_grasp_poses,
                        fine_motion.trajectory.receiver_grasp_poses)
    samples = np.arange(len(driver))
    tip, centre = measured_tip_path(fine_motion, driver, receiver, samples)
    planned_tip, planned_centre = tip_and_center(
        fine_motion.trajectory.needle_poses, fine_motion.trajectory.wound_pose,
        paper_plan.needle.radius_mm)
    np.testing.assert_allclose(tip, planned_tip, atol=1e-9)  # drive and extraction alike
    np.testing.assert_allclose(centre, planned_centre, atol=1e-9)
    m = measure(PAPER, tip, centre)
    np.testing.assert_allclose(values(m.parameters), values(paper_plan.parameters), atol=1e-6)


def test_samples_are_matched_in_joint_space_and_never_go_back():
    rng = np.random.default_rng(2)
    planned = np.cumsum(rng.normal(0.0, 0.1, (200, 14)), axis=0)
    truth = np.sort(rng.integers(0, 200, 500))
    measured_q = planned[truth] + rng.normal(0.0, 1e-3, (500, 14))
    np.testing.assert_array_equal(match_samples(measured_q, planned, np.ones(14)), truth)
    back = match_samples(planned[[5, 6, 3, 7]], planned, np.ones(14))
    np.testing.assert_array_equal(back, [5, 6, 6, 7])


# --- the bag layer ---------------------------------------------------------------------------

def pose_as_joints(poses_m: np.ndarray) -> np.ndarray:
    """Stand-in 'joints': position (m) and rotation vector of a grasp pose, and a 0."""
    rotvec = Rotation.from_matrix(poses_m[:, :3, :3]).as_rotvec()
    return np.column_stack([poses_m[:, :3, 3], rotvec, np.zeros(len(poses_m))])


def joints_as_pose(arm: str, q: np.ndarray) -> np.ndarray:
    poses = np.tile(np.eye(4), (len(q), 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(q[:, 3:6]).as_matrix()
    poses[:, :3, 3] = q[:, :3]
    return poses


def plan_request() -> PlanSuture.Request:
    request = PlanSuture.Request()
    request.tissue.tissue_angle = PAPER.tissue_angle
    request.tissue.entry_exit_distance = float(conversions.metres(PAPER.entry_exit_distance))
    request.tissue.wound_width = float(conversions.metres(PAPER.wound_width))
    request.tissue.wound_frame.header.frame_id = "raven_base"
    request.tissue.wound_frame.pose = conversions.poses_from_matrices(WOUND_POSE_M)[0]
    request.use_node_defaults = True
    return request


def joint_trajectory(arm: str, q: np.ndarray) -> JointTrajectory:
    return JointTrajectory(joint_names=list(joint_names(arm)),
                           points=[JointTrajectoryPoint(positions=row.tolist()) for row in q])


def joint_state(arm: str, q: np.ndarray, stamp_ns: int) -> JointState:
    """A driver's JointState, stamped when measured (the analysis files samples by stamp)."""
    names = list(joint_names(arm))[::-1]  # any order: the analysis maps names
    message = JointState(name=names, position=q[::-1].tolist())
    message.header.stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    return message


def write_trial(writer, index, start_s, request, response, driver_q, receiver_q, shift_m,
                end_event=TrialMarker.EVENT_END, note="driver_arm=right"):
    """One trial: markers, plan, IK (right arm drives) and joint states at every sample."""
    ns = 1_000_000_000

    def stamp(t):
        return round((start_s + t) * ns)

    writer.write("/trial/marker", TrialMarker(event=TrialMarker.EVENT_START, trial_index=index,
                                              seed=index, note=note), stamp(0.0))
    writer.write("/trial/plan_request", request, stamp(0.01))
    writer.write("/trial/plan_response", response, stamp(0.02))
    ik = SolveTrajectoryIK.Response(success=True, failed_index=-1,
                                    right=joint_trajectory("right", driver_q),
                                    left=joint_trajectory("left", receiver_q))
    writer.write("/trial/ik", ik, stamp(0.03))
    moved_driver, moved_receiver = driver_q.copy(), receiver_q.copy()
    moved_driver[:, :3] += shift_m
    moved_receiver[:, :3] += shift_m
    for k in range(len(driver_q)):
        t = 1.0 + 0.05 * k
        writer.write("/right/measured_js", joint_state("right", moved_driver[k], stamp(t)),
                     stamp(t))
        writer.write("/left/measured_js", joint_state("left", moved_receiver[k], stamp(t)),
                     stamp(t))
        if k + 1 < len(driver_q):  # the receiver arm reports twice as often
            midpoint = 0.5 * (moved_receiver[k] + moved_receiver[k + 1])
            writer.write("/left/measured_js", joint_state("left", midpoint, stamp(t + 0.025)),
                         stamp(t + 0.025))
    end = 1.0 + 0.05 * len(driver_q)
    writer.write("/trial/marker", TrialMarker(event=end_event, trial_index=index, seed=index),
                 stamp(end))
    return start_s + end + 1.0


def write_three_trials(path, response, storage=Storage.MCAP) -> None:
    """Three trials (right arm drives): exact, aborted, shifted 0.5 mm along x_W."""
    request = plan_request()
    motion = analyze_module.planned_motion(response)
    driver_q = pose_as_joints(motion.trajectory.driver_grasp_poses)
    receiver_q = pose_as_joints(motion.trajectory.receiver_grasp_poses)
    shift = WOUND_POSE_M[:3, :3] @ [0.0005, 0.0, 0.0]
    with BagWriter(path, storage=storage) as writer:
        t = 100.0
        t = write_trial(writer, 0, t, request, response, driver_q, receiver_q, 0.0)
        t = write_trial(writer, 1, t, request, response, driver_q, receiver_q, 0.0,
                        end_event=TrialMarker.EVENT_ABORTED)
        write_trial(writer, 2, t, request, response, driver_q, receiver_q, shift)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A bag of three trials (see `write_three_trials`), and the plan they executed."""
    response, _ = answer_plan_request(plan_request(),
                                      settings_from_parameters(PARAMETER_DEFAULTS), Time())
    assert response.success, response.message
    path = tmp_path_factory.mktemp("bags") / "trials"
    write_three_trials(path, response)
    return path, response


def test_bag_trials_give_table_one(recorded):
    path, response = recorded
    trials, skipped = read_trials(path)
    assert [t.label for t in trials] == ["trials#0", "trials#2"]
    assert [t.driver_arm for t in trials] == ["right", "right"]
    assert len(skipped) == 1 and "trials#1: aborted" in skipped[0]
    result = analyze(trials, skipped, kinematics=joints_as_pose)
    predicted = values(conversions.parameters_from_msg(response.predicted))
    # One joint state per planned sample: the needle, carried by the matched holder, retraces
    # the planned tip path through drive, hand-off and extraction.
    np.testing.assert_allclose(result.trials[0].tip_path, result.trials[0].planned_tip_path,
                               atol=1e-6)
    exact, shifted = (values(t.measurement.parameters) for t in result.trials)
    tolerance = np.array([0.005, 0.05, 0.05, 0.05, 0.005, 0.05])  # 1 deg samples
    np.testing.assert_array_less(np.abs(exact - predicted), tolerance)
    assert shifted[3] == pytest.approx(0.5, abs=1e-6)  # s_n, mm
    assert shifted[1] != pytest.approx(exact[1], abs=0.1)  # e_in moves with the needle
    table = result.table
    np.testing.assert_allclose(values(table.simulation), predicted)
    np.testing.assert_allclose(values(table.experiment_mean), 0.5 * (exact + shifted))
    np.testing.assert_allclose(values(table.experiment_std), np.abs(exact - shifted) / math.sqrt(2))


def test_a_sqlite3_bag_gives_the_trials_of_the_mcap_bag(recorded, tmp_path):
    path, response = recorded
    write_three_trials(tmp_path / "trials", response, Storage.SQLITE3)
    (mcap_trials, mcap_skipped), (sqlite_trials, sqlite_skipped) = (
        read_trials(bag) for bag in (path, tmp_path / "trials"))
    assert sqlite_skipped == mcap_skipped
    assert [t.label for t in sqlite_trials] == [t.label for t in mcap_trials] == [
        "trials#0", "trials#2"]
    for ours, theirs in zip(sqlite_trials, mcap_trials, strict=True):
        assert ours.response == theirs.response and ours.ik == theirs.ik
        for arm in ("left", "right"):
            for got, expected in zip(ours.joints[arm], theirs.joints[arm], strict=True):
                assert got.tobytes() == expected.tobytes() and len(got) > 100


def test_suture_analyze_writes_the_table_and_figures(recorded, tmp_path, monkeypatch, capsys):
    path, _ = recorded
    monkeypatch.setattr(analyze_module, "raven_kinematics", joints_as_pose)
    assert analyze_module.main([str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr()
    assert "| beta_in | rad |" in out.out and "skipped trials#1: aborted" in out.err
    document = json.loads((tmp_path / "out" / "table1.json").read_text())
    assert document["experiment"]["trials"] == 2
    for name in ("table1.md", "table1.csv", "table1_distributions.png", "tip_paths.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0


def test_missing_bag_and_missing_driver_are_reported(recorded, tmp_path, capsys):
    assert analyze_module.main([str(tmp_path / "nothing"), "--out", str(tmp_path)]) == 1
    assert "suture_analyze:" in capsys.readouterr().err
    _, response = recorded
    request = plan_request()
    q = pose_as_joints(analyze_module.planned_motion(response).trajectory.driver_grasp_poses)
    with BagWriter(tmp_path / "nodriver") as writer:
        write_trial(writer, 0, 1.0, request, response, q, q, 0.0, note="")
    with pytest.raises(AnalysisError, match="driver_arm"):
        read_trials(tmp_path / "nodriver")


@pytest.mark.parametrize("bag", ["garbage.mcap", "no_files", "bad_yaml"])
def test_a_malformed_bag_is_named_not_a_traceback(tmp_path, capsys, bag):
    (tmp_path / "garbage.mcap").write_bytes(b"\x00not an mcap file at all" * 4)
    (tmp_path / "no_files").mkdir()
    (tmp_path / "no_files" / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n")
    (tmp_path / "bad_yaml").mkdir()
    (tmp_path / "bad_yaml" / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    assert analyze_module.main([str(tmp_path / bag), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert f"suture_analyze: {tmp_path / bag}: not a readable rosbag2 bag" in error, error


class OlderInterfaces(TypeRegistry):
    """The interfaces as another version of the package could have had them: a field differs."""

    def definition(self, msgtype: str) -> tuple[str, str]:
        text, rihs01 = super().definition(msgtype)
        if msgtype == "suture_msgs/srv/PlanSuture_Response":
            text = text.replace("float64 cost", "float32 cost", 1)
        return text, rihs01


def test_a_bag_of_other_interfaces_is_refused_by_name(recorded, tmp_path):
    _, response = recorded
    q = pose_as_joints(analyze_module.planned_motion(response).trajectory.driver_grasp_poses)
    with BagWriter(tmp_path / "older", registry=OlderInterfaces()) as writer:
        write_trial(writer, 0, 1.0, plan_request(), response, q, q, 0.0)
    with pytest.raises(AnalysisError, match=r"/trial/plan_response: the bag's definition of "
                                            r"suture_msgs/srv/PlanSuture_Response is not the "
                                            r"installed one"):
        read_trials(tmp_path / "older")


def test_a_trial_with_injected_errors_is_measured_on_the_truth(recorded, tmp_path):
    """The recorded truth (needle turned in the jaw) moves the measurement as the prediction
    says, and the analysis writes the calibration beside Table I."""
    from suture_msgs.msg import TrialTruth

    from suture_planner.apps.trials.analyze import write_outputs
    from suture_planner.apps.trials.calibration import compared_parameters
    from suture_planner.core.error_model import ErrorModel
    from suture_planner.core.prediction import outcome, stitch_of

    _, response = recorded
    request = plan_request()
    motion = analyze_module.planned_motion(response)
    driver_q = pose_as_joints(motion.trajectory.driver_grasp_poses)
    receiver_q = pose_as_joints(motion.trajectory.receiver_grasp_poses)
    truth = TrialTruth(trial_index=0, tissue=request.tissue, grasp_slide=0.0, grasp_angle=0.04)
    bag = tmp_path / "truth"
    with BagWriter(bag) as writer:
        writer.write("/trial/truth", truth, round(100.005e9))
        write_trial(writer, 0, 100.0, request, response, driver_q, receiver_q, 0.0)
    trials, _ = read_trials(bag)
    assert trials[0].truth is not None
    result = analyze(trials, kinematics=joints_as_pose)
    measured = values(compared_parameters(result.trials[0].measurement))  # s_n signed
    planned = plan(PAPER, constraints=PlanningConstraints())
    stitch, _ = stitch_of(planned, ErrorModel.zero())
    errors = np.zeros(15)
    errors[7] = 0.04
    predicted = outcome(stitch, errors).parameters
    np.testing.assert_allclose(measured, predicted, atol=0.05)
    assert abs(measured[1] - planned.parameters.e_in) > 0.2  # the turn moved the entry
    margins = result.trials[0].margins
    assert margins["grasp_switching"] == pytest.approx(
        float(outcome(stitch, errors).margins["grasp_switching"]), abs=0.1)
    paths = write_outputs(result, tmp_path / "out")
    assert "grasp_switching" in paths["calibration_md"].read_text()

"""``suture_analyze BAG... --out DIR``: Table I from recorded suturing trials.

For every trial of every bag: forward kinematics of the measured joints gives each instrument's
grasp frame; the instrument holding the needle carries it with the grasp→needle transform of the
plan; the needle tip, in the wound frame and in mm, is measured (:mod:`suture_planner.
measurement`); the trials make Table I (:mod:`suture_planner.apps.trials.table`).

What a bag must hold (topic: type):

* ``/trial/marker``: suture_msgs/msg/TrialMarker. A trial runs from an EVENT_START to the next
  EVENT_END; ABORTED trials and trials cut short (no END: the recording stopped, e.g. its
  writer was killed; such a bag is recovered on reading) are skipped and listed. The START
  note names the driving arm as ``driver_arm=left`` or ``driver_arm=right`` (the other arm
  receives the needle).
* ``/trial/plan_request`` and ``/trial/plan_response``: suture_msgs/srv/PlanSuture_Request and
  _Response; the trial uses the last of each recorded before its END. The response's trajectory
  has its poses in the robot base frame (``raven_base``, the frame of ``RavenArm.fk_base``).
* ``/trial/ik``: suture_msgs/srv/SolveTrajectoryIK_Response, one joint-trajectory point per
  needle-trajectory sample for each arm (last one before the END).
* ``/left/measured_js``, ``/right/measured_js``: sensor_msgs/JointState with the arms' joint
  names (``left_shoulder`` … ``left_jaw2``); the messages between START and END are used.

Which planned sample a measurement belongs to (hence which instrument holds the needle) is found
by matching the measured joints of both arms to the IK trajectory's points (nearest in joint
space, scaled by the joint ranges, never going back in time): the bag records neither when the
execution started nor how the joint trajectory was retimed, so the plan's time_from_start cannot
be lined up with the bag clock.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message
from scipy.spatial import cKDTree
from suture_msgs.msg import TrialMarker

from raven_bridge.robot import joints
from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.apps.trials.bag_types import BagError
from suture_planner.apps.trials.calibration import (
    Calibration,
    PredictedTrial,
    calibrate,
    compared_parameters,
    measured_margins,
    needle_path,
    predicted_trial,
    write_calibration,
)
from suture_planner.apps.trials.injected_errors import TRUTH_TOPIC, needle_seat
from suture_planner.apps.trials.joint_states import (
    JointStateDecoder,
    JointStateError,
    joint_order,
)
from suture_planner.apps.trials.table import TableI, TipPath, plot_distributions, plot_tip_paths
from suture_planner.apps.trials.types_qos import TypeRegistry, message_class
from suture_planner.core.errors import InvalidInputError, SuturePlannerError
from suture_planner.core.measurement import Measurement, MeasurementError, measure, suture_plane
from suture_planner.core.model import SutureParameters, TissueGeometry
from suture_planner.ros import contract, conversions
from suture_planner.ros.command_line import (
    EXIT_USAGE,
    CommandLineError,
    input_path,
    new_output_path,
    print_error,
)
from suture_planner.ros.ros_env import argument_parser, ensure_localhost_discovery

ARMS = contract.ARMS
MARKER_TOPIC = contract.TRIAL_MARKER_TOPIC
PLAN_REQUEST_TOPIC = contract.TRIAL_PLAN_REQUEST_TOPIC
PLAN_RESPONSE_TOPIC = contract.TRIAL_PLAN_RESPONSE_TOPIC
IK_TOPIC = contract.TRIAL_IK_TOPIC
JOINT_TOPICS = contract.MEASURED_JS_TOPICS
#: RavenArm frame whose pose the planned grasp poses prescribe.
GRASP_FRAME = "needle_grasp"
_DRIVER_NOTE = re.compile(r"\bdriver_arm\s*=\s*(left|right)\b")

#: Forward kinematics: (arm, joints (M, 7)) -> grasp-frame poses (M, 4, 4) in the base frame, m.
Kinematics = Callable[[str, np.ndarray], np.ndarray]


class AnalysisError(SuturePlannerError):
    """A bag or trial cannot be analysed; the message names the bag, trial or topic."""


# --- geometry (no ROS) -------------------------------------------------------------------------

@dataclass(frozen=True)
class PlannedMotion:
    """A recorded plan: its needle trajectory (robot base frame, m) and the needle's radius.

    ``seat`` (4x4, m): the needle frame as it really sat in the jaws, in the planned needle
    frame (injected errors, :mod:`.injected_errors`); ``true_wound_pose``: the wound frame the
    stitch is measured in when it differs from the planned one.
    """

    trajectory: conversions.NeedleTrajectoryArrays
    needle_radius_mm: float
    seat: np.ndarray | None = None
    true_wound_pose: np.ndarray | None = None
    needle_arc_angle: float = math.nan

    @property
    def wound_pose(self) -> np.ndarray:
        """The wound frame the measured stitch is expressed in (base frame, m)."""
        return self.trajectory.wound_pose if self.true_wound_pose is None \
            else self.true_wound_pose

    def grasp_to_needle(self, driver: bool) -> np.ndarray:
        """Pose of the needle in an instrument's grasp frame, constant while it grasps."""
        t = self.trajectory
        grasping = t.driver_grasping if driver else t.receiver_grasping
        poses = t.driver_grasp_poses if driver else t.receiver_grasp_poses
        held = np.flatnonzero(grasping)
        if held.size == 0:
            raise AnalysisError(f"the plan's {'driver' if driver else 'receiver'} never grasps "
                                "the needle")
        k = held[0]
        planned = np.linalg.inv(poses[k]) @ t.needle_poses[k]
        return planned if self.seat is None else planned @ self.seat


def tip_and_center(needle_poses_m: np.ndarray, wound_pose_m: np.ndarray, radius_mm: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Needle tip and centre paths (N, 2) in the suture plane, mm, from needle poses (base, m).

    The tip lies ``radius`` along the needle frame's x axis (docs/trajectory.md).
    """
    in_wound = conversions.to_mm_transform(np.linalg.inv(wound_pose_m) @ needle_poses_m)
    center = in_wound[:, :3, 3]
    return suture_plane(center + radius_mm * in_wound[:, :3, 0]), suture_plane(center)


def measured_tip_path(planned: PlannedMotion, driver_grasp_m: np.ndarray,
                      receiver_grasp_m: np.ndarray, sample_index: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Tip and centre paths (M, 2, mm) from measured grasp poses (M, 4, 4, base frame, m).

    ``sample_index`` (M,) is the planned sample of each measurement: the driver carries the
    needle where the plan has it grasping, the receiver elsewhere.
    """
    needle = measured_needle_poses(planned, driver_grasp_m, receiver_grasp_m, sample_index)
    return tip_and_center(needle, planned.wound_pose, planned.needle_radius_mm)


def measured_needle_poses(planned: PlannedMotion, driver_grasp_m: np.ndarray,
                          receiver_grasp_m: np.ndarray, sample_index: np.ndarray) -> np.ndarray:
    """Needle poses (M, 4, 4, base frame, m) carried by the instrument the plan has holding it."""
    by_driver = planned.trajectory.driver_grasping[np.asarray(sample_index)]
    return np.where(by_driver[:, None, None],
                    driver_grasp_m @ planned.grasp_to_needle(driver=True),
                    receiver_grasp_m @ planned.grasp_to_needle(driver=False))


def match_samples(measured_q: np.ndarray, planned_q: np.ndarray, scale: np.ndarray
                  ) -> np.ndarray:
    """Planned sample (M,) nearest each measured joint vector (M, n), never going back."""
    tree = cKDTree(np.asarray(planned_q) / scale)
    _, nearest = tree.query(np.asarray(measured_q) / scale)
    return np.maximum.accumulate(nearest)


def resample(times: np.ndarray, sample_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Values (M, n) sampled at ``sample_times`` linearly interpolated at ``times``."""
    return np.column_stack([np.interp(times, sample_times, column) for column in values.T])


@cache
def _arm(arm: str):
    from raven_bridge.robot.kinematics import RavenArm

    return RavenArm(arm)


def raven_kinematics(arm: str, q: np.ndarray) -> np.ndarray:
    """Grasp-frame poses of the Raven II arm in ``raven_base`` (m) for joints (M, 7)."""
    return _arm(arm).fk_base(np.asarray(q, dtype=float), GRASP_FRAME)


# --- trials of a bag ---------------------------------------------------------------------------

@dataclass(frozen=True)
class TrialRecord:
    """What one recorded trial holds, as decoded messages and arrays."""

    label: str
    request: object  # suture_msgs/srv/PlanSuture_Request
    response: object  # suture_msgs/srv/PlanSuture_Response
    ik: object  # suture_msgs/srv/SolveTrajectoryIK_Response
    driver_arm: str
    joints: dict[str, tuple[np.ndarray, np.ndarray]]  # arm -> (times, positions)
    truth: object | None = None  # suture_msgs/msg/TrialTruth, if the trial injected errors


def _last_before(stamped: list[tuple[float, object]], end: float, what: str, label: str):
    earlier = [message for time, message in stamped if time <= end]
    if not earlier:
        raise AnalysisError(f"{label}: no {what} recorded before the trial's end")
    return earlier[-1]


@cache
def _installed_types() -> TypeRegistry:
    return TypeRegistry()


@cache
def _recorded_as_installed(msgtype: str, definition: str) -> bool:
    """Whether a bag's definition of a type is the installed one (each text checked once): the
    messages are read with the installed classes."""
    return _installed_types().matches(msgtype, definition)


def read_trials(path: Path | str) -> tuple[list[TrialRecord], list[str]]:
    """The complete trials of a bag, and a note for every trial that was skipped.

    Whatever cannot be read raises AnalysisError naming the bag (and the topic or trial)."""
    path = Path(path)
    try:
        return _read_trials(path)
    except (BagError, JointStateError) as error:
        text = str(error)
        raise AnalysisError(text if text.startswith(str(path)) else f"{path}: {text}") from error


def _read_trials(path: Path) -> tuple[list[TrialRecord], list[str]]:
    stamped_topics = (MARKER_TOPIC, PLAN_REQUEST_TOPIC, PLAN_RESPONSE_TOPIC, IK_TOPIC,
                      TRUTH_TOPIC)
    with BagReader(path) as reader:
        batches = reader.batches([*stamped_topics, *JOINT_TOPICS.values()])
    for topic in stamped_topics:
        batch = batches.get(topic)
        if batch is not None and batch.definition and not _recorded_as_installed(
                batch.msgtype, batch.definition):
            raise AnalysisError(
                f"{path}: {topic}: the bag's definition of {batch.msgtype} is not the installed "
                "one (recorded with another version of the package): analyse it with that version")
    records = {arm: JointStateDecoder(arm, f"{path}: {topic}").decode(batches.get(topic))
               for arm, topic in JOINT_TOPICS.items()}
    markers, requests, responses, iks, truths = (
        [(raw.timestamp_ns * 1e-9, deserialize_message(raw.data, message_class(raw.msgtype)))
         for raw in (batches[topic].raw_messages() if topic in batches else ())]
        for topic in stamped_topics)

    trials, skipped = [], []
    open_start: tuple[float, object] | None = None
    for time, marker in markers:
        label = f"{path.name}#{marker.trial_index}"
        if marker.event == TrialMarker.EVENT_START:
            if open_start is not None:
                skipped.append(_cut_short(path, open_start[1]))
            open_start = (time, marker)
        elif open_start is None or open_start[1].trial_index != marker.trial_index:
            skipped.append(f"{label}: END/ABORTED marker without its START")
        elif marker.event == TrialMarker.EVENT_ABORTED:
            skipped.append(f"{label}: aborted ({marker.note or 'no note'})")
            open_start = None
        else:
            start, start_marker = open_start
            open_start = None
            driver = _DRIVER_NOTE.search(start_marker.note)
            if driver is None:
                raise AnalysisError(f"{label}: the START marker's note {start_marker.note!r} "
                                    "does not name the driver (driver_arm=left|right)")
            trials.append(TrialRecord(
                label=label,
                request=_last_before(requests, time, PLAN_REQUEST_TOPIC, label),
                response=_last_before(responses, time, PLAN_RESPONSE_TOPIC, label),
                ik=_last_before(iks, time, IK_TOPIC, label),
                driver_arm=driver.group(1),
                joints={arm: records[arm].between(start, time) for arm in ARMS},
                truth=next((m for t, m in reversed(truths) if start <= t <= time), None),
            ))
    if open_start is not None:
        skipped.append(_cut_short(path, open_start[1]))
    return trials, skipped


def _cut_short(path: Path, start_marker) -> str:
    """The note for a trial whose recording stopped before its END (e.g. the runner killed)."""
    return (f"{path.name}#{start_marker.trial_index}: cut short (no END marker: the recording "
            "stopped during the trial)")


# --- one trial ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class TrialResult:
    """One analysed trial: tissue, plan prediction, planned and measured tip paths (mm)."""

    label: str
    tissue: TissueGeometry
    simulation: SutureParameters
    planned_tip_path: np.ndarray
    tip_path: np.ndarray
    measurement: Measurement | None
    error: str = ""
    planned_phase: np.ndarray | None = None
    predicted: PredictedTrial | None = None  # the plan's prediction, if it carries one
    margins: dict[str, float] | None = None  # measured constraint margins (calibration)


def planned_motion(response, label: str = "plan response") -> PlannedMotion:
    """The planned trajectory of a PlanSuture response as arrays (robot base frame, m)."""
    try:
        trajectory = conversions.trajectory_from_msg(response.trajectory)
    except InvalidInputError as error:
        raise AnalysisError(f"{label}: {error}") from error
    radius = 0.5 * conversions.mm(response.needle.diameter)
    return PlannedMotion(trajectory, radius,
                         needle_arc_angle=conversions.mm(response.needle.arc_length) / radius)


def with_truth(truth, planned: PlannedMotion) -> tuple[TissueGeometry, PlannedMotion]:
    """The true tissue of a trial with injected errors, and its plan with the needle as it
    really sat and the true wound frame."""
    tissue, wound_pose = conversions.tissue_from_msg(truth.tissue)
    seat = needle_seat(planned.grasp_to_needle(driver=True), planned.needle_radius_mm,
                       conversions.mm(truth.grasp_slide), truth.grasp_angle)
    return tissue, replace(planned, seat=seat, true_wound_pose=wound_pose)


def _ik_positions(trajectory, arm: str, samples: int, label: str) -> np.ndarray:
    if not trajectory.points:
        raise AnalysisError(f"{label}: the IK response has no {arm} trajectory")
    if len(trajectory.points) != samples:
        raise AnalysisError(f"{label}: the {arm} IK trajectory has {len(trajectory.points)} "
                            f"points for {samples} needle samples")
    try:
        order = joint_order(trajectory.joint_names, arm, f"{label}: {arm} IK trajectory")
    except JointStateError as error:
        raise AnalysisError(str(error)) from error
    return np.array([np.asarray(point.positions, dtype=float)[order]
                     for point in trajectory.points])


@dataclass(frozen=True)
class MeasuredNeedle:
    """A trial's needle as its measured joints carry it: poses (M, 4, 4, base frame, m), the
    planned sample of each, the plan they follow and the tissue it is measured on."""

    tissue: TissueGeometry
    planned: PlannedMotion
    poses: np.ndarray
    index: np.ndarray


def measured_needle(record: TrialRecord, kinematics: Kinematics | None = None
                    ) -> MeasuredNeedle:
    """The needle's measured poses of one trial, from its joint states through the forward
    kinematics (``kinematics`` defaults to :func:`raven_kinematics`)."""
    kinematics = kinematics or raven_kinematics
    label = record.label
    if not record.response.success:
        raise AnalysisError(f"{label}: the recorded plan failed: {record.response.message}")
    tissue, _ = conversions.tissue_from_msg(record.request.tissue)
    planned = planned_motion(record.response, label)
    if record.truth is not None:
        tissue, planned = with_truth(record.truth, planned)
    samples = len(planned.trajectory)
    receiver_arm = next(arm for arm in ARMS if arm != record.driver_arm)
    roles = (record.driver_arm, receiver_arm)
    planned_q = np.hstack([_ik_positions(getattr(record.ik, arm), arm, samples, label)
                           for arm in roles])
    times, driver_q = record.joints[record.driver_arm]
    receiver_times, receiver_q = record.joints[receiver_arm]
    if len(times) < 3 or len(receiver_times) < 2:
        raise AnalysisError(f"{label}: too few joint states ({len(times)} {record.driver_arm}, "
                            f"{len(receiver_times)} {receiver_arm})")
    receiver_q = resample(times, receiver_times, receiver_q)
    scale = np.tile(joints.UPPER - joints.LOWER, 2)
    index = match_samples(np.hstack([driver_q, receiver_q]), planned_q, scale)
    needle = measured_needle_poses(planned, kinematics(record.driver_arm, driver_q),
                                   kinematics(receiver_arm, receiver_q), index)
    return MeasuredNeedle(tissue, planned, needle, index)


def analyze_trial(record: TrialRecord, kinematics: Kinematics | None = None) -> TrialResult:
    """Tip path and measured parameters of one trial (``measurement`` None if it failed).

    ``kinematics`` defaults to :func:`raven_kinematics`.
    """
    label = record.label
    measured = measured_needle(record, kinematics)
    tissue, planned, needle, index = (measured.tissue, measured.planned, measured.poses,
                                      measured.index)
    tip, center = tip_and_center(needle, planned.wound_pose, planned.needle_radius_mm)
    planned_tip, _ = tip_and_center(planned.trajectory.needle_poses,
                                    planned.trajectory.wound_pose, planned.needle_radius_mm)
    common = dict(label=label, tissue=tissue,
                  simulation=conversions.parameters_from_msg(record.response.predicted),
                  planned_tip_path=planned_tip, tip_path=tip,
                  planned_phase=planned.trajectory.phase,
                  predicted=predicted_trial(record.response))
    try:
        measurement, failure = measure(tissue, tip, center), ""
    except MeasurementError as error:
        measurement, failure = None, str(error)
    in_wound = conversions.to_mm_transform(np.linalg.inv(planned.wound_pose) @ needle)
    path = needle_path(in_wound, planned.needle_radius_mm, planned.needle_arc_angle,
                       planned.trajectory.phase[index])
    limits = conversions.constraints_from_msg(record.request.constraints)
    return TrialResult(measurement=measurement, error=failure, **common,
                       margins=measured_margins(tissue, limits, path, measurement, failure))


# --- all trials --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Analysis:
    """Every analysed trial, the trials skipped, and Table I of the measured ones."""

    trials: tuple[TrialResult, ...]
    skipped: tuple[str, ...]
    table: TableI


def _same_stitch(results: Sequence[TrialResult], planned_apart: bool = False) -> None:
    """One tissue and one prediction (unless ``planned_apart``: each trial planned on its own
    measurement of the true tissue, which must then be the same)."""
    first = results[0]
    reference = np.array(list(first.simulation.as_dict().values()))
    for result in results[1:]:
        predicted = np.array(list(result.simulation.as_dict().values()))
        if result.tissue != first.tissue or not (
                planned_apart or np.allclose(predicted, reference, atol=1e-9)):
            raise AnalysisError(f"{result.label} plans another stitch than {first.label} "
                                "(tissue or prediction differ); analyse them separately")


def analyze(trials: Iterable[TrialRecord], skipped: Sequence[str] = (),
            kinematics: Kinematics | None = None) -> Analysis:
    """Analyse trials of one stitch into Table I; failed measurements are listed as skipped."""
    trials = list(trials)
    results = tuple(analyze_trial(record, kinematics) for record in trials)
    if not results:
        raise AnalysisError("no complete trial found" + (
            f" (skipped: {'; '.join(skipped)})" if skipped else ""))
    _same_stitch(results, planned_apart=any(r.truth is not None for r in trials))
    measured = [r for r in results if r.measurement is not None]
    skipped = (*skipped, *(f"{r.label}: {r.error}" for r in results if r.measurement is None))
    if not measured:
        raise AnalysisError("no trial could be measured: " + "; ".join(skipped))
    table = TableI.from_trials(results[0].tissue, results[0].simulation,
                               [r.measurement.parameters for r in measured],
                               [r.label for r in measured])
    return Analysis(results, tuple(skipped), table)


def read_records(bags: Iterable[Path | str]) -> tuple[list[TrialRecord], list[str]]:
    """Every complete trial (or stitch) of every bag, and the notes of those skipped."""
    records: list[TrialRecord] = []
    skipped: list[str] = []
    for bag in bags:
        bag_records, bag_skipped = read_trials(bag)
        records += bag_records
        skipped += bag_skipped
    return records, skipped


def analyze_bags(bags: Iterable[Path | str], kinematics: Kinematics | None = None) -> Analysis:
    """Read every trial of every bag and analyse them into Table I."""
    return analyze(*read_records(bags), kinematics)


def write_outputs(analysis: Analysis, directory: Path | str) -> dict[str, Path]:
    """Table I files and the two figures in ``directory``."""
    directory = Path(directory)
    paths = analysis.table.write(directory)
    first = analysis.trials[0]
    paths["distributions"] = plot_distributions(analysis.table,
                                                directory / "table1_distributions.png")
    paths["tip_paths"] = plot_tip_paths(
        first.tissue, first.planned_tip_path,
        [TipPath(r.label, r.tip_path, r.measurement) for r in analysis.trials],
        directory / "tip_paths.png", planned_phase=first.planned_phase)
    calibration = calibration_of(analysis)
    if calibration is not None:
        paths.update(write_calibration([calibration], directory))
    return paths


def calibration_of(analysis: Analysis, label: str = "trials") -> Calibration | None:
    """Predicted against measured over the analysed trials (None: no plan carried a
    prediction)."""
    trials = [r for r in analysis.trials if r.predicted is not None]
    if not trials:
        return None
    return calibrate(label, [r.predicted for r in trials],
                     [compared_parameters(r.measurement) if r.measurement else None
                      for r in trials],
                     [r.margins for r in trials])


def main(argv: Sequence[str] | None = None) -> int:
    ensure_localhost_discovery()
    parser = argument_parser("suture_analyze", "Table I (desired, simulation, experiment) "
                             "from recorded suturing trials.")
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                        help="rosbag2 bag of trials (directory, .mcap or .db3)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="output directory: table1.md/.csv/.json and figures")
    args = parser.parse_args(argv)
    # A wound's bags hold several stitches: Table I per stitch and over all of them.
    from suture_planner.apps.trials.wound_analysis import WoundAnalysis, analyze_records
    try:
        for bag in args.bags:
            input_path(bag, "bag")
        if not args.out.is_dir():
            new_output_path(args.out, "--out", create_parents=True)
    except CommandLineError as error:
        return print_error("suture_analyze", error)
    try:
        analysis = analyze_records(*read_records(args.bags))
        if isinstance(analysis, WoundAnalysis):
            from suture_planner.apps.trials.wound_outcome import wound_report

            analysis = replace(analysis, outcome=wound_report(args.bags))
            paths = analysis.write(args.out)
        else:
            paths = write_outputs(analysis, args.out)
    except (SuturePlannerError, OSError) as error:
        unreadable = isinstance(error.__cause__, BagError)  # a malformed bag: bad input, 2
        print(f"suture_analyze: {error}", file=sys.stderr)
        return EXIT_USAGE if unreadable else 1
    for note in analysis.skipped:
        print(f"skipped {note}", file=sys.stderr)
    if isinstance(analysis, WoundAnalysis):
        print(analysis.to_markdown(), end="")
    else:
        print(analysis.table.to_markdown(), end="")
        calibration = calibration_of(analysis)
        if calibration is not None:
            print("\n" + calibration.to_markdown(), end="")
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

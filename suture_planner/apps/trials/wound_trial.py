"""``suture_trials --wound FILE.yaml``: every stitch of a wound in order, one bag per trial.

For each trial: a fresh mock driver, one plan of the whole wound from ``/plan_wound``, then
stitch after stitch: joint trajectories from ``/solve_trajectory_ik`` (with the stitch's
driving arm), a move of both arms from where they are to the stitch's start, the stitch on both
arms in step (one hand-off). Each stitch is recorded as the analysis reads a trial: START and
END markers (``trial_index`` = the stitch's index, the note naming the driver and the stitch),
its plan as a PlanSuture request and response in the stitch's wound frame, and its IK answer;
the whole wound's request and answer go on ``/trial/wound_request`` and
``/trial/wound_response``. ``suture_analyze`` then reports Table I per stitch and over all.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from std_msgs.msg import Header
from suture_msgs.msg import TrialMarker
from suture_msgs.srv import PlanSuture, PlanWound, SolveTrajectoryIK
from trajectory_msgs.msg import JointTrajectory

from raven_bridge.robot.joints import ARMS, HOME
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.timing import PLANNING_FRACTION, time_parameterize
from suture_planner.apps.trials.analyze import AnalysisError
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.run import (
    IK_RESPONSE,
    MARKER,
    PLAN_REQUEST,
    PLAN_RESPONSE,
    RunReport,
    TrialFailedError,
    TrialInterruptedError,
    TrialOptions,
    TrialSession,
    _stamped,
    recorded_attempt,
    run_trials,
    start_driver,
)
from suture_planner.apps.trials.wound_replan import (
    REPLAN_TOPIC,
    JointBuffer,
    in_process_planner,
    measure_executed,
    replan_response,
)
from suture_planner.core.measurement import MeasurementError
from suture_planner.core.model import TissueGeometry
from suture_planner.core.paper import PAPER_CONSTRAINTS
from suture_planner.core.replan import replace_remaining, replan_remaining
from suture_planner.core.workcell import ROBOT_FRAME
from suture_planner.core.wound import Wound, stitch_layout
from suture_planner.core.wound_planner import WoundPlan
from suture_planner.ros import contract, conversions
from suture_planner.ros.planner_service import request_weights_and_limits
from suture_planner.ros.wound_service import WoundPlanner, answer_wound_request

WOUND_REQUEST = contract.TRIAL_WOUND_REQUEST_TOPIC
WOUND_RESPONSE = contract.TRIAL_WOUND_RESPONSE_TOPIC
#: After each stitch, how long the recorder may take to write its joint states (s); it goes on
#: as soon as it has. Under heavy load (load average 18 on 2 cores) it was 80 s behind.
STITCH_CATCH_UP_TIMEOUT_S = 120.0


def wound_request(wound: Wound, robust: bool = False, min_success: float = 0.0
                  ) -> PlanWound.Request:
    """The wound with the paper's instrument limits, catalogue mode (robust if asked)."""
    return PlanWound.Request(wound=conversions.wound_to_msg(wound),
                             constraints=conversions.constraints_to_msg(PAPER_CONSTRAINTS),
                             mode=PlanWound.Request.MODE_CATALOG, robust=robust,
                             min_success=min_success if robust else 0.0)


Record = tuple[PlanSuture.Request, PlanSuture.Response, str]


def stitch_record(tissue: TissueGeometry, stitch, request: PlanWound.Request, needle) -> Record:
    """One planned stitch (a StitchPlan message) as the PlanSuture request and response the
    analysis reads, with its driving arm."""
    single = PlanSuture.Request(
        tissue=conversions.tissue_to_msg(tissue, conversions.pose_to_matrix(stitch.frame),
                                         ROBOT_FRAME),
        constraints=request.constraints, mode=request.mode)
    answer = PlanSuture.Response(
        success=stitch.feasible and stitch.reachable, message=stitch.reason, needle=needle,
        center=stitch.center, predicted=stitch.predicted, cost=stitch.cost,
        trajectory=stitch.trajectory, success_probability=stitch.success_probability,
        predicted_std=stitch.predicted_std, constraint_names=stitch.constraint_names,
        constraint_probabilities=stitch.constraint_probabilities)
    return single, answer, stitch.driver_arm


def stitch_records(wound: Wound, request: PlanWound.Request, response: PlanWound.Response,
                   ) -> list[Record]:
    """Each planned stitch, in execution order, as :func:`stitch_record` gives it."""
    sites = {site.index: site for site in stitch_layout(wound)}
    return [stitch_record(sites[stitch.index].tissue, stitch, request, response.needle)
            for stitch in response.stitches]


def move_between(names, start: np.ndarray, goal: np.ndarray, arm: RavenArm) -> JointTrajectory:
    """A straight joint-space move from ``start`` to ``goal`` within the limits' timing."""
    path = np.linspace(start, goal, 20)
    times = time_parameterize(path, PLANNING_FRACTION * arm.velocity_limit,
                              PLANNING_FRACTION * arm.acceleration_limit)
    return conversions.joint_trajectory_msg(Header(frame_id=ROBOT_FRAME), names, times, path)


@dataclass
class _ClosedLoop:
    """A replanning trial's state: the planner, its current plan, the stitches measured."""

    planner: WoundPlanner
    wound: Wound
    request: PlanWound.Request
    plan: WoundPlan
    buffer: JointBuffer
    measured: list = field(default_factory=list)


def run_wound_trial(session: TrialSession, options: TrialOptions, trial: int, bag: Path,
                    log_dir: Path, progress: Progress, wound: Wound, retry_of: str = "",
                    planner: WoundPlanner | None = None) -> None:
    """One trial of the whole wound, recorded into ``bag``; the driver lives for this trial.
    ``retry_of``: why the previous attempt failed (kept in the markers' notes). ``planner``:
    the in-process planner of a replanning trial (``options.replan``; wound_replan.py)."""
    driver = start_driver(options, trial, log_dir, session)
    marker = TrialMarker(seed=int(options.driver_parameters(trial)["seed"]))
    retry_note = f"; retry after: {retry_of}" if retry_of else ""
    with recorded_attempt(session, bag, options, marker, driver, progress):
        progress.step("planning the wound")
        request = wound_request(wound, options.robust, options.min_success)
        session.record(WOUND_REQUEST, request)
        loop = None
        if planner is None:
            client = session.node.create_client(PlanWound, contract.PLAN_WOUND_SERVICE)
            planned = session.call(client, request, contract.PLAN_WOUND_SERVICE)
        else:
            planned, answer = answer_wound_request(request, planner,
                                                   session.node.get_clock().now().to_msg())
            if answer is not None:
                loop = _ClosedLoop(planner, wound, request, answer.plan,
                                   JointBuffer(session.node))
        session.record(WOUND_RESPONSE, planned)
        if not planned.success:
            raise TrialFailedError(f"wound not executable: {planned.message}")
        try:
            _run_stitches(session, planned, loop, stitch_records(wound, request, planned),
                          marker, f"; wound_trial={trial}{retry_note}", progress)
        finally:
            if loop is not None:
                loop.buffer.close()


def _run_stitches(session: TrialSession, planned: PlanWound.Response, loop: _ClosedLoop | None,
                  records: list[Record], marker: TrialMarker, note: str,
                  progress: Progress) -> None:
    """Every stitch in order; with a closed loop, the rest replanned after each one."""
    position = {arm: np.array(HOME) for arm in ARMS}
    for number in range(len(records)):
        single, answer, driver_arm = records[number]
        index = (planned.stitches[number].index if loop is None
                 else loop.plan.stitches[number].index)
        marker.trial_index, marker.event = index, TrialMarker.EVENT_START
        marker.note = f"driver_arm={driver_arm}; stitch={index}{note}"
        what = f"stitch {number + 1}/{len(records)}"
        if loop is not None:
            loop.buffer.start()
        solved, started, ended = _run_stitch(session, single, answer, driver_arm, marker,
                                             position, progress, what)
        if loop is not None and number + 1 < len(records):
            records[number + 1:] = _replan(session, loop, number, records[number], solved,
                                           started, ended, progress, what)


def _replan(session: TrialSession, loop: _ClosedLoop, number: int, record: Record, solved,
            started: float, ended: float, progress: Progress, what: str) -> list[Record]:
    """Measure the stitch just made, replan the rest, record why; the remaining records."""
    progress.step(f"{what}: measuring it and replanning the rest")
    session.spin_until(lambda: loop.buffer.latest() >= ended, 30.0,
                       f"{what}: the measured joint states up to its end")
    single, answer, driver_arm = record
    try:
        measured = measure_executed(loop.plan.stitches[number], single, answer, solved,
                                    driver_arm, loop.buffer.joints(started, ended))
    except (MeasurementError, AnalysisError) as error:
        raise TrialFailedError(f"{what}: cannot measure it to replan: {error}") from error
    loop.measured.append(measured)
    settings = loop.planner.settings
    weights, constraints = request_weights_and_limits(loop.request, settings)
    replan = replan_remaining(loop.wound, loop.plan, loop.measured, weights, constraints,
                              loop.planner.cell, settings.trajectory)
    session.record(REPLAN_TOPIC, replan_response(replan, session.node.get_clock().now().to_msg()))
    progress.note(f"replan {replan.reason}")
    if not replan.ok:
        raise TrialFailedError(f"{what}: the replanned stitches cannot be served: "
                               f"{replan.plan.message}")
    loop.plan = replace_remaining(loop.plan, replan)
    header = Header(frame_id=loop.plan.frame_id)
    needle = conversions.needle_to_msg(loop.plan.needle)
    return [stitch_record(s.site.tissue, conversions.stitch_plan_to_msg(s, header),
                          loop.request, needle) for s in loop.plan.stitches[number + 1:]]


def _run_stitch(session: TrialSession, single: PlanSuture.Request, answer: PlanSuture.Response,
                driver_arm: str, marker: TrialMarker, position: dict[str, np.ndarray],
                progress: Progress, what: str) -> tuple[object, float, float]:
    """Solve, move to the start and execute one stitch between its START and END markers;
    returns the IK answer and the START and END times (s)."""
    progress.step(f"{what}: solving IK")
    solved = session.call(session.ik_client, SolveTrajectoryIK.Request(
        trajectory=answer.trajectory, driver_arm=driver_arm), "/solve_trajectory_ik")
    if not solved.success:
        raise TrialFailedError(f"{what}: IK failed: {solved.message}")
    stitch = {"left": solved.left, "right": solved.right}
    progress.step(f"{what}: moving to its start")
    session.execute({arm: move_between(t.joint_names, position[arm],
                                       np.array(t.points[0].positions), session.arms[arm])
                     for arm, t in stitch.items()}, f"{what}: move to start", lambda a, f: None,
                    together=False)
    started = session.now_ns() * 1e-9
    session.record(MARKER, _stamped(marker, session))
    session.record(PLAN_REQUEST, single)
    session.record(PLAN_RESPONSE, answer)
    session.record(IK_RESPONSE, solved)
    total = conversions.seconds(stitch["left"].points[-1].time_from_start)

    def on_feedback(arm: str, feedback) -> None:
        session.record(f"/trial/{arm}/feedback", feedback)
        progress.fraction(conversions.seconds(feedback.desired.time_from_start) / total)

    progress.step(f"{what}: suturing")
    session.execute(stitch, what, on_feedback)
    marker.event = TrialMarker.EVENT_END
    session.record(MARKER, _stamped(marker, session))
    ended = session.now_ns() * 1e-9
    # The next stitch waits until this one's joint states are recorded: on a loaded machine
    # the recorder's queues fall behind, and a wound takes many stitches' time.
    progress.step(f"{what}: recording its joint states")
    behind = session.catch_up(timeout=STITCH_CATCH_UP_TIMEOUT_S)
    if behind:
        progress.note(f"{what}: the recording is behind its END on " + ", ".join(
            f"{topic} by {lag:.2f} s" for topic, lag in sorted(behind.items())))
    for arm, trajectory in stitch.items():
        position[arm] = np.array(trajectory.points[-1].positions)
    return solved, started, ended


def run_wound_trials(options: TrialOptions, wound: Wound, out: Path, progress: Progress,
                     report: RunReport | None = None) -> list[Path]:
    """All trials of the wound (planner, IK node and a driver per trial); their bags. With
    ``options.replan`` the wound is planned and replanned in-process (wound_replan.py)."""
    planner = in_process_planner(options.planner_parameters()) if options.replan else None

    def one(session, trial_options, trial, bag, log_dir, trial_progress, retry_of="") -> None:
        run_wound_trial(session, trial_options, trial, bag, log_dir, trial_progress, wound,
                        retry_of, planner)

    return run_trials(options, out, progress, report, run_one=one)


def main_for_wound(args, options: TrialOptions, progress: Progress) -> int:
    """``suture_trials --wound``: run, then Table I per stitch and over all stitches."""
    from suture_planner.apps.trials.analyze import AnalysisError, read_records, write_outputs
    from suture_planner.apps.trials.wound_analysis import WoundAnalysis, analyze_records
    from suture_planner.apps.wound_report import load_wound_file
    from suture_planner.core.errors import InvalidInputError

    report = RunReport()
    try:
        wound = load_wound_file(args.wound)
        bags = run_wound_trials(options, wound, args.out, progress, report)
    except InvalidInputError as error:
        print(f"suture_trials: {error}", file=sys.stderr)
        return 2
    except TrialInterruptedError as error:
        progress.done()
        print(f"suture_trials: interrupted: {error}", file=sys.stderr)
        print(report.summary_line())
        return 0  # a requested stop is a clean end
    except TrialFailedError as error:
        progress.done()
        print(f"suture_trials: {error}", file=sys.stderr)
        return 1
    progress.done()
    print(report.summary_line())
    if args.no_analysis or not bags:
        return report.exit_status
    try:
        analysis = analyze_records(*read_records(bags))
    except AnalysisError as error:
        print(f"suture_trials: analysis: {error}", file=sys.stderr)
        return 1
    if isinstance(analysis, WoundAnalysis):
        from suture_planner.apps.trials.wound_outcome import wound_report

        analysis = replace(analysis, outcome=wound_report(bags))
        paths = analysis.write(args.out)
        print(analysis.to_markdown(), end="")
    else:  # a wound of one stitch
        paths = write_outputs(analysis, args.out)
        print(analysis.table.to_markdown(), end="")
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0

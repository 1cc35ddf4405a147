"""``suture_trials``: the main job. Plan, solve IK, execute on the mock Raven II and record.

For each trial: a fresh mock driver (the robot re-homed, its noise and constant joint error
seeded per trial), a plan from planner_node, joint trajectories from raven_ik_node, a move from
home to the start, the stitch on both arms in step, everything recorded into one rosbag2 bag per
trial (``OUT/trial_NN``). Then the recorded trials are analysed into Table I (``OUT/table1.*``).
SIGINT or SIGTERM ends the run between two messages: the bag of the trial cut short is closed
with everything received and an ABORTED marker, and the run says which trial it was.

Reliability: the runner refuses a domain that already runs this package's nodes (unless told to
use them); no goal is sent before the driver's joint states arrive (its loop runs); the
stitch's common start stamp is taken once both drivers are ready, with a lead
that adapts to the measured goal latency (:mod:`.start_timing`); a trial that fails for a
transient reason is run once more; a driver that dies fails its trial at once and the run goes
on. The run always ends with Table I of the trials that completed, ``OUT/run_report.md`` and a
last line saying how many completed, were retried and failed (:mod:`.outcome`; exit status 0
all completed, 1 some failed, 3 none completed, 2 refused to start; a run ended by SIGINT or
SIGTERM exits 0, as every executable of the package does, and its last line says so).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.logging import LoggingSeverity, set_logger_level
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header
from suture_msgs.action import ExecuteTrajectory
from suture_msgs.msg import TrialMarker
from suture_msgs.srv import PlanSuture, SolveTrajectoryIK
from trajectory_msgs.msg import JointTrajectory

from raven_bridge.robot.joint_errors import (
    JOINT_NOISE_STD,
    JOINT_OFFSET_STD,
    trial_joint_offsets,
)
from raven_bridge.robot.joints import ARMS, HOME
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.servo_safety import DEFAULT_STEP_LIMIT
from raven_bridge.robot.timing import PLANNING_FRACTION, time_parameterize
from suture_planner.apps.trials import crtk_executor
from suture_planner.apps.trials.analyze import analyze_bags, write_outputs
from suture_planner.apps.trials.bag_thread import ThreadBoundBagWriter
from suture_planner.apps.trials.bag_writer import BagWriter
from suture_planner.apps.trials.injected_errors import (
    TRUTH_TOPIC,
    TrialErrors,
    draw_trial_errors,
    truth_msg,
)
from suture_planner.apps.trials.outcome import (
    RunReport,
    Status,
    TransientTrialError,
    TrialFailedError,
    TrialOutcome,
)
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.recorder_node import RecorderNode, drain, spin_recording
from suture_planner.apps.trials.start_timing import StartLead
from suture_planner.apps.trials.system import NodeProcess, start_node, stop_all
from suture_planner.apps.trials.types_qos import Storage, TypeRegistry
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import SuturePlannerError
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.workcell import ROBOT_FRAME, default_wound_pose
from suture_planner.ros import contract, conversions
from suture_planner.ros.command_line import (
    CommandLineError,
    new_output_path,
    number,
    print_error,
)
from suture_planner.ros.crtk_client import CrtkArmClient
from suture_planner.ros.graph import nodes_seen
from suture_planner.ros.ros_env import (
    StopSignals,
    argument_parser,
    call_with_retries,
    ensure_localhost_discovery,
    spin_until,
)

#: What the driver publishes without pause while it runs.
DRIVER_STREAMS = (*(contract.arm_topic(arm, topic) for arm in ARMS
                    for topic in contract.ARM_STATE_TOPICS), contract.JOINT_STATES_TOPIC)
RECORDED_TOPICS = (*DRIVER_STREAMS, contract.TIP_PATH_TOPIC, contract.PLAN_MARKERS_TOPIC)
MARKER, PLAN_REQUEST, PLAN_RESPONSE, IK_RESPONSE = (
    contract.TRIAL_MARKER_TOPIC, contract.TRIAL_PLAN_REQUEST_TOPIC,
    contract.TRIAL_PLAN_RESPONSE_TOPIC, contract.TRIAL_IK_TOPIC)
CATCH_UP_TIMEOUT_S = 20.0  # after the END, for the recorder to write what was published before
SETTLE_S = 0.25  # recorded after the END: the driver succeeds within goal_tolerance (0.01 rad),
# and the arm closes the last micrometres after that (the mock: time constant 5 ms, 50 of them)
FLUSH_INTERVAL_S = 0.25  # a SIGKILLed runner's bag holds all received up to this long before
DRIVER_GONE_TIMEOUT_S = 60.0  # a killed driver's DDS lease (Fast DDS: 20 s by default)
SERVER_NODES = ("planner_node", "raven_ik_node", "mock_raven_node")
STREAM_SERVO_TIMEOUT_S = 0.5  # the trial driver's servo_timeout
STREAM_STEP_SCALE = 3.0  # the trial driver's servo_step_limit, in default step limits
#: --executor crtk: the commands run at most this share of the driver's step limit ahead of
#: its reported setpoint, so that none is refused as too far a step (crtk_executor).
STREAM_LEAD_FRACTION = 0.8
ARM_READY_TIMEOUT_S = 30.0  # for each arm to answer, enable and home
#: With --use-running-nodes, how long the runner looks for them before starting its own.
USE_RUNNING_WAIT_S = 15.0


class TrialInterruptedError(Exception):
    """SIGINT or SIGTERM arrived during a trial."""


class DomainBusyError(SuturePlannerError):
    """The domain already holds nodes that would answer beside the run's own."""


@dataclass(frozen=True)
class TrialOptions:
    """What the trials do (SI units, as the nodes take them)."""

    trials: int = 8
    seed: int = 1
    storage: Storage = Storage.MCAP
    driver_arm: str = "right"
    noise: bool = True
    noise_std: tuple[float, ...] = JOINT_NOISE_STD
    joint_offset_std: tuple[float, ...] = JOINT_OFFSET_STD
    time_constant: float = 0.005
    angular_speed: float = math.radians(30.0)
    approach_speed: float = 0.010
    handoff_dwell: float = 1.0
    wound_pose: np.ndarray = field(default_factory=default_wound_pose)
    inject_errors: bool = False  # plan on a perturbed tissue, seat the needle off its plan
    robust: bool = False
    min_success: float = 0.0  # 0: the planner's default
    error_model: ErrorModel = field(default_factory=ErrorModel)
    replan: bool = False  # wound trials: replan the remaining stitches after each one
    #: Constant joint errors of each arm (rad, ins m) instead of the seeded draws: a systematic
    #: offset injected on purpose (the closed loop's tests and benches).
    joint_offsets: dict[str, tuple[float, ...]] | None = None
    executor: str = "crtk"  # crtk: move_jp and servo_jp on CRTK topics; action: ExecuteTrajectory

    def trial_errors(self, trial: int) -> TrialErrors | None:
        """The tissue and grasp errors of one trial (None unless ``inject_errors``)."""
        if not self.inject_errors:
            return None
        return draw_trial_errors(self.error_model, PAPER_TISSUE, self.wound_pose, self.seed,
                                 trial)

    def driver_parameters(self, trial: int) -> dict[str, object]:
        """The mock driver's parameters for one trial: its seed and constant joint errors."""
        scale = 1.0 if self.noise else 0.0
        parameters: dict[str, object] = {
            "seed": self.seed * 1000 + trial,
            "time_constant": self.time_constant,
            # --executor crtk streams servo_jp across processes on a shared machine, where
            # commands arrive late and in bursts: ones up to this old, and up to this many step
            # limits from the setpoint, still count (the driver's defaults are for a quiet host;
            # the IK still bounds every solved step by one step limit).
            "servo_timeout": STREAM_SERVO_TIMEOUT_S,
            "servo_step_limit": [STREAM_STEP_SCALE * s for s in DEFAULT_STEP_LIMIT],
            "noise_std": [scale * s for s in self.noise_std],
        }
        offsets = ({arm: np.asarray(offset, float) for arm, offset in self.joint_offsets.items()}
                   if self.joint_offsets is not None else
                   {arm: scale * offset for arm, offset in
                    trial_joint_offsets(self.seed, trial, self.joint_offset_std).items()})
        for arm, offset in offsets.items():
            parameters[f"{arm}.joint_offset"] = list(offset)
        # The driver checks tracking on the measured joints, which carry the constant error:
        # its tolerances allow for the error this trial was given.
        largest = np.max(np.abs(list(offsets.values())), axis=0)
        for name in ("path_tolerance", "goal_tolerance"):
            default = contract.MOCK_RAVEN_PARAMETERS[name].default
            parameters[name] = list(np.asarray(default) + largest)
        return parameters

    def planner_parameters(self) -> dict[str, object]:
        return {"trajectory.angular_speed": self.angular_speed,
                "trajectory.approach_speed": self.approach_speed,
                "trajectory.handoff_dwell": self.handoff_dwell,
                **conversions.error_model_to_parameters(self.error_model)}


def plan_request(options: TrialOptions, errors: TrialErrors | None = None
                 ) -> PlanSuture.Request:
    """The paper's stitch at the work cell's wound pose, or as measured with ``errors``."""
    tissue, pose = ((PAPER_TISSUE, options.wound_pose) if errors is None
                    else (errors.measured_tissue, errors.measured_wound_pose))
    return PlanSuture.Request(
        tissue=conversions.tissue_to_msg(tissue, pose, ROBOT_FRAME),
        constraints=conversions.constraints_to_msg(PAPER_CONSTRAINTS),
        mode=PlanSuture.Request.MODE_CATALOG, robust=options.robust,
        min_success=options.min_success,
    )


def move_to_start(names: Sequence[str], start: np.ndarray, arm: RavenArm) -> JointTrajectory:
    """A straight joint-space move from home to ``start`` within the joint limits' timing."""
    path = np.linspace(HOME, start, 20)
    times = time_parameterize(path, PLANNING_FRACTION * arm.velocity_limit,
                              PLANNING_FRACTION * arm.acceleration_limit)
    return conversions.joint_trajectory_msg(Header(frame_id=ROBOT_FRAME), names, times, path)


class TrialSession:
    """The ROS side of the runner: clients, the recorder of the current trial, waiting."""

    def __init__(self, signals: StopSignals, execution: str = "action") -> None:
        """``execution``: how trajectories run, "crtk" (:mod:`.crtk_executor`) or "action"."""
        self.signals = signals
        self.execution = execution
        self.tracking_bound = {arm: np.asarray(
            contract.MOCK_RAVEN_PARAMETERS["path_tolerance"].default) for arm in ARMS}
        """--executor crtk: the tracking error that stops a trial, per arm and joint."""
        self.stream_lead = {arm: STREAM_LEAD_FRACTION * np.asarray(DEFAULT_STEP_LIMIT)
                            for arm in ARMS}
        """--executor crtk: how far the commands may run ahead of an arm's setpoint."""
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("suture_trials", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.plan_client = self.node.create_client(PlanSuture, contract.PLAN_SUTURE_SERVICE)
        self.ik_client = self.node.create_client(SolveTrajectoryIK, contract.SOLVE_IK_SERVICE)
        self.actions = {arm: ActionClient(self.node, ExecuteTrajectory,
                                          contract.execute_trajectory_action(arm)) for arm in ARMS}
        self.registry = TypeRegistry()
        self.arms = {arm: RavenArm(arm) for arm in ARMS}  # joint limits for the moves
        self.crtk = {arm: CrtkArmClient(self.node, arm, lambda done, seconds, a=arm:
                                        self.spin_while_waiting(done, seconds, f"the {a} arm"))
                     for arm in ARMS}
        self.writer: ThreadBoundBagWriter | None = None
        self.recorder: RecorderNode | None = None
        self.watched: list[NodeProcess] = []  # a trial fails at once when one of them ends
        self.reused_driver = False  # True: the domain's running driver serves every trial
        self.driver_started_ns = 0  # when this trial's driver was started (0: reused)
        self.lead = StartLead()

    def now_ns(self) -> int:
        return time.time_ns()

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        if not self.spin_while_waiting(done, timeout, what):
            raise TransientTrialError(f"{what}: no answer within {timeout:g} s")

    def spin_while_waiting(self, done: Callable[[], bool], timeout: float, what: str) -> bool:
        """Spin until done() (True) or the timeout (False); a stop signal raises, and so does
        the end of a watched node (the driver of the trial)."""

        def done_unless_stopped() -> bool:
            if done():
                return True
            if self.signals.requested:
                raise TrialInterruptedError(what)
            self._check_watched(what)
            return False

        return spin_until(self.executor, done_unless_stopped, timeout, step=0.02)

    def wait_for_joint_states(self, arms: Sequence[str], since_ns: int,
                              timeout: float = 30.0) -> None:
        """Wait until the recorder has a ``measured_js`` of each of ``arms`` published since
        ``since_ns``: the driver's control loop runs (it refuses goals until then: a goal
        sent earlier costs a retried trial), and the driver and this runner have found each
        other on the domain."""
        recorder = self.recorder
        topics = [contract.arm_topic(arm, "measured_js") for arm in arms]

        def streaming() -> bool:
            return recorder.subscribed_to(topics) and not recorder.behind(topics, since_ns)

        self.spin_until(streaming, timeout, "the driver's joint states")

    def prepare_arms(self, timeout: float = ARM_READY_TIMEOUT_S) -> None:
        """Enable and home every arm, as a CRTK user does (the driver starts DISABLED)."""
        for arm, client in self.crtk.items():
            if not client.connected(timeout):
                raise TransientTrialError(f"the {arm} arm: no operating_state or measured_js "
                                          f"within {timeout:g} s")
            for step in (client.enable, client.home):
                result = step(timeout)
                if not result.ok:
                    raise TrialFailedError(result.reason)

    def wait_for_no_driver(self, timeout: float = DRIVER_GONE_TIMEOUT_S) -> None:
        """Wait until the domain holds no mock_raven_node: one that died leaves its action
        server in the graph until its DDS lease ends, and goals sent to it are lost."""
        def gone() -> bool:
            return "mock_raven_node" not in self.node.get_node_names()

        self.spin_until(gone, timeout, "the previous driver to leave the domain")

    def _check_watched(self, what: str) -> None:
        for node in self.watched:
            if not node.running():
                code = node.process.returncode
                how = f"signal {-code}" if code < 0 else f"exit status {code}"
                raise TrialFailedError(f"{node.name} ended ({how}) while {what}")

    def call(self, client, request, what: str, timeout: float = 60.0, attempts: int = 4):
        """Call a service, asking again if the answer does not come (the services are
        idempotent; see :func:`ros_env.call_with_retries`)."""
        self.spin_until(lambda: client.service_is_ready(), timeout, f"waiting for {what}")
        response = call_with_retries(
            client, request, lambda done, seconds: self.spin_while_waiting(done, seconds, what),
            timeout, attempts)
        if response is None:
            raise TransientTrialError(
                f"{what}: no answer to {attempts} requests in {timeout:g} s")
        return response

    def begin_recording(self, bag: Path, storage: Storage) -> None:
        """Open the trial's bag; its recorder spins in a thread of its own, so that 2 kHz of
        joint states never wait behind the actions and services of the main thread."""
        self.writer = ThreadBoundBagWriter(lambda: BagWriter(
            bag, storage=storage, registry=self.registry, flush_interval_s=FLUSH_INTERVAL_S))
        self.writer.open()
        name = f"suture_trials_recorder_{bag.name}"  # one node name per trial's recorder
        set_logger_level(name, LoggingSeverity.WARN)  # the progress bar tells what it does
        self.recorder = RecorderNode(self.writer, RECORDED_TOPICS, record_all=False,
                                     discovery_period_s=0.2, context=self.context,
                                     node_name=name)
        self.recorder_executor = SingleThreadedExecutor(context=self.context)
        self.recorder_executor.add_node(self.recorder)
        self._recording = threading.Event()
        self._recording.set()
        self._recorder_thread = threading.Thread(target=self._spin_recorder, daemon=True,
                                                 name="trial_recorder")
        self._recorder_thread.start()

    def _spin_recorder(self) -> None:
        spin_recording(self.recorder_executor, self._recording.is_set)

    def end_recording(self) -> dict[str, int]:
        """Write what has arrived, close the bag; returns the message count per topic."""
        counts: dict[str, int] = {}
        if self.recorder is not None:
            self._recording.clear()
            self._recorder_thread.join()
            drain(self.recorder_executor, self.writer)
            self.recorder_executor.shutdown()
            self.recorder.destroy_node()
            self.recorder = None
        if self.writer is not None:
            counts = self.writer.counts
            self.writer.close()
            self.writer = None
        return counts

    def catch_up(self, timeout: float = CATCH_UP_TIMEOUT_S) -> dict[str, float]:
        """After an END: wait until the recorder has written all the driver publishes up to
        SETTLE_S from now, on every stream (at 1 kHz one topic's queue can lag another's by a
        second under load); returns the streams still behind after ``timeout`` and by how much
        (s), if any."""
        until_ns = self.now_ns() + round(SETTLE_S * 1e9)
        self.spin_while_waiting(lambda: not self.recorder.behind(DRIVER_STREAMS, until_ns),
                                timeout, "recording the joint states published up to the end")
        return self.recorder.behind(DRIVER_STREAMS, until_ns)

    def record(self, topic: str, message) -> None:
        """Write into the trial's bag; late feedback of a trial already closed is dropped."""
        if self.writer is not None:
            self.writer.write(topic, message, self.now_ns())

    def execute(self, trajectories: dict[str, JointTrajectory], what: str,
                on_feedback: Callable[[str, object], None], together: bool = True) -> None:
        """Run one trajectory per arm, started together at one stamp taken once both drivers
        are ready (else each on acceptance); raise unless all succeed. With the crtk
        execution, a move (``together`` False) is a move_jp to each trajectory's last point,
        and a stitch is streamed with servo_jp (:mod:`.crtk_executor`)."""
        if self.execution == "crtk":
            self._execute_crtk(trajectories, what, together)
            return
        for arm in trajectories:
            self.spin_until(lambda a=arm: self.actions[a].server_is_ready(), 30.0,
                            f"{arm} driver")
        self.wait_for_joint_states(list(trajectories), self.driver_started_ns)
        goals = self._send_goals(trajectories, on_feedback, together)
        self.spin_until(lambda: all(g.done() for g in goals.values()), 30.0, f"{what} goals")
        for arm, goal in goals.items():
            if not goal.result().accepted:
                raise TransientTrialError(f"{what}: the {arm} driver rejected the goal")
        results = {arm: goal.result().get_result_async() for arm, goal in goals.items()}
        duration = max(conversions.seconds(t.points[-1].time_from_start)
                       for t in trajectories.values())
        self.spin_until(lambda: all(r.done() for r in results.values()), duration + 30.0, what)
        for arm, result in results.items():
            outcome = result.result().result
            self.record(f"/trial/{arm}/result", outcome)
            _check_result(outcome, f"{what}: {arm} arm")

    def _execute_crtk(self, trajectories: dict[str, JointTrajectory], what: str,
                      together: bool) -> None:
        self.wait_for_joint_states(list(trajectories), self.driver_started_ns)
        clients = {arm: self.crtk[arm] for arm in trajectories}
        if not together:
            crtk_executor.move_arms(clients, trajectories, what)
            return
        held = crtk_executor.stream_arms(
            clients, trajectories, what, self.tracking_bound,
            lambda done, seconds: self.spin_while_waiting(done, seconds, what),
            lead=self.stream_lead)
        if held > 0.0:
            self.node.get_logger().info(f"{what}: the stream waited {held:.2f} s for the arms' "
                                        "setpoints")

    def _send_goals(self, trajectories: dict[str, JointTrajectory],
                    on_feedback: Callable[[str, object], None], together: bool) -> dict:
        """Send the goals, stamped ahead by the adaptive lead (or zero), and time acceptance."""
        start_ns = self.lead.start_ns(self.now_ns()) if together else 0
        sent = time.monotonic()
        goals = {}
        for arm, trajectory in trajectories.items():
            trajectory.header.stamp = Time(sec=start_ns // 10**9, nanosec=start_ns % 10**9)
            goals[arm] = self.actions[arm].send_goal_async(
                ExecuteTrajectory.Goal(trajectory=trajectory),
                feedback_callback=lambda msg, a=arm: on_feedback(a, msg.feedback))
            goals[arm].add_done_callback(
                lambda _future: self.lead.observe(time.monotonic() - sent))
        return goals

    def close(self) -> None:
        self.end_recording()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _check_result(outcome, what: str) -> None:
    """Raise unless a goal succeeded; a stamp gone stale on the way is worth a second try."""
    if outcome.error_code == ExecuteTrajectory.Goal.SUCCESSFUL:
        return
    failure = (TransientTrialError
               if outcome.error_code == ExecuteTrajectory.Goal.OLD_HEADER_TIMESTAMP
               else TrialFailedError)
    raise failure(f"{what}: {outcome.error_string} (error code {outcome.error_code})")


def start_driver(options: TrialOptions, trial: int, log_dir: Path,
                 session: TrialSession) -> NodeProcess | None:
    """This trial's own mock driver, watched while the trial runs (None: use the running one)."""
    if session.reused_driver:
        return None
    session.wait_for_no_driver()
    session.driver_started_ns = session.now_ns()
    parameters = options.driver_parameters(trial)
    session.tracking_bound = {arm: np.asarray(parameters["path_tolerance"]) for arm in ARMS}
    session.stream_lead = {arm: STREAM_LEAD_FRACTION * np.asarray(parameters["servo_step_limit"])
                           for arm in ARMS}
    driver = start_node("mock_raven_node", log_dir, parameters)
    session.watched = [driver]
    return driver


def run_trial(session: TrialSession, options: TrialOptions, trial: int, bag: Path,
              log_dir: Path, progress: Progress, retry_of: str = "") -> None:
    """One trial, recorded into ``bag``; the driver lives only for this trial. ``retry_of``:
    why the previous attempt failed (kept in the START marker's note)."""
    driver = start_driver(options, trial, log_dir, session)
    marker = _trial_marker(options, trial, retry_of)
    with recorded_attempt(session, bag, options, marker, driver, progress):
        marker.event = TrialMarker.EVENT_START
        session.record(MARKER, _stamped(marker, session))
        stitch = _plan_and_solve(session, options, trial, progress)
        progress.step("moving to the start")
        session.execute({arm: move_to_start(t.joint_names, np.array(t.points[0].positions),
                                            session.arms[arm]) for arm, t in stitch.items()},
                        "move to start", lambda arm, fb: None, together=False)
        total = conversions.seconds(stitch["left"].points[-1].time_from_start)

        def on_feedback(arm: str, feedback) -> None:
            session.record(f"/trial/{arm}/feedback", feedback)
            progress.fraction(conversions.seconds(feedback.desired.time_from_start) / total)

        progress.step("suturing")
        session.execute(stitch, "stitch", on_feedback)
        marker.event = TrialMarker.EVENT_END
        session.record(MARKER, _stamped(marker, session))
        progress.step("recording the last joint states")
        behind = session.catch_up()
        if behind:  # an overloaded machine: the bag keeps what arrived, and says so
            progress.note(f"{bag.name}: closed with the recording behind the END on " + ", ".join(
                f"{topic} by {lag:.2f} s" for topic, lag in sorted(behind.items())))


@contextmanager
def recorded_attempt(session: TrialSession, bag: Path, options: TrialOptions,
                     marker: TrialMarker, driver: NodeProcess | None,
                     progress: Progress) -> Iterator[None]:
    """One attempt's bag, open while the attempt runs and closed whatever happens: a failure
    or a signal is marked ABORTED in it with its reason, and the attempt's driver is stopped."""
    try:
        session.begin_recording(bag, options.storage)
        progress.step("starting the driver")
        session.spin_until(lambda: _recording(session.recorder), 30.0, "driver topics")
        progress.step("enabling and homing the arms")
        session.prepare_arms()
        yield
    except (TrialInterruptedError, TrialFailedError) as error:
        if session.writer is not None:
            marker.event = TrialMarker.EVENT_ABORTED
            marker.note += f"; {error}"
            session.record(MARKER, _stamped(marker, session))
        raise
    finally:
        counts = session.end_recording()
        session.watched = []
        if driver is not None:
            driver.stop()
        joint_states = sum(counts.get(topic, 0) for topic in contract.MEASURED_JS_TOPICS.values())
        progress.note(f"{bag.name}: {sum(counts.values())} messages, {joint_states} joint states")


def _plan_and_solve(session: TrialSession, options: TrialOptions, trial: int,
                    progress: Progress) -> dict[str, JointTrajectory]:
    """Ask the planner and the IK node for the trial's stitch, recording each request and
    answer; returns each arm's joint trajectory. A refusal fails the trial."""
    progress.step("planning")
    errors = options.trial_errors(trial)
    if errors is not None:
        session.record(TRUTH_TOPIC, truth_msg(errors, trial, ROBOT_FRAME))
    request = plan_request(options, errors)
    session.record(PLAN_REQUEST, request)
    planned = session.call(session.plan_client, request, "/plan_suture")
    session.record(PLAN_RESPONSE, planned)
    if not planned.success:
        raise TrialFailedError(f"plan refused: {planned.message}")
    progress.step("solving IK")
    solved = session.call(session.ik_client, SolveTrajectoryIK.Request(
        trajectory=planned.trajectory, driver_arm=options.driver_arm), "/solve_trajectory_ik")
    session.record(IK_RESPONSE, solved)
    if not solved.success:
        raise TrialFailedError(f"IK failed: {solved.message}")
    return {"left": solved.left, "right": solved.right}


def _trial_marker(options: TrialOptions, trial: int, retry_of: str) -> TrialMarker:
    note = f"driver_arm={options.driver_arm}" + (f"; retry after: {retry_of}" if retry_of else "")
    return TrialMarker(trial_index=trial, seed=int(options.driver_parameters(trial)["seed"]),
                       note=note)


def _recording(recorder: RecorderNode | None) -> bool:
    return recorder is not None and recorder.subscribed_to(("/left/measured_js",
                                                            "/right/measured_js"))


def _stamped(marker: TrialMarker, session: TrialSession) -> TrialMarker:
    marker.header.stamp = session.node.get_clock().now().to_msg()
    marker.header.frame_id = ROBOT_FRAME
    return marker


def _has_planner_and_ik(names: set[str]) -> bool:
    return {"planner_node", "raven_ik_node"} <= {name.rsplit("/", 1)[-1] for name in names}


def check_domain(session: TrialSession, use_running: bool) -> set[str]:
    """The server nodes already on the domain that this run uses (with ``use_running``);
    raises DomainBusyError naming them otherwise, or when another runner is there."""
    if use_running:  # they are expected: look longer, until the planner and IK are seen
        seen = nodes_seen(session.node, USE_RUNNING_WAIT_S, enough=_has_planner_and_ik)
    else:
        seen = nodes_seen(session.node)
    found = [name for name in seen
             if name.rsplit("/", 1)[-1] in SERVER_NODES
             or name.rsplit("/", 1)[-1].startswith("suture_trials")]
    bases = {name.rsplit("/", 1)[-1] for name in found}
    if not found or (use_running and bases <= set(SERVER_NODES)):
        return bases
    raise DomainBusyError(
        f"ROS_DOMAIN_ID {session.context.get_domain_id()} already has {', '.join(found)}: "
        "two sets of nodes would both answer. Stop them, choose another ROS_DOMAIN_ID, or "
        "pass --use-running-nodes to use the running planner, IK and driver nodes")


def start_servers(options: TrialOptions, log_dir: Path, running: set[str]) -> list[NodeProcess]:
    """planner_node and raven_ik_node, unless the domain already runs them."""
    wanted = {"planner_node": options.planner_parameters(),
              "raven_ik_node": {"driver_arm": options.driver_arm}}
    return [start_node(name, log_dir, parameters) for name, parameters in wanted.items()
            if name not in running]


def run_with_retry(session: TrialSession, options: TrialOptions, outcome: TrialOutcome,
                   log_dir: Path, progress: Progress,
                   run_one: Callable[..., None] = run_trial) -> None:
    """Run a trial; after a transient failure once more, the failed attempt's bag set aside
    (``OUT/retried/trial_NN_attempt1``). The outcome says how it ended and why."""
    for attempt in (1, 2):
        try:
            run_one(session, options, outcome.trial, outcome.bag, log_dir, progress,
                    retry_of=outcome.reasons[-1] if outcome.reasons else "")
            outcome.status = Status.COMPLETED
            return
        except TrialFailedError as error:
            outcome.reasons.append(str(error))
            retry = error.transient and attempt == 1
            progress.note(f"trial {outcome.trial:02d} failed: {error}"
                          + ("; retrying it" if retry else ""))
            outcome.status = Status.FAILED
            if not retry:
                return
            if outcome.bag.exists():  # (a failure before the recording has no bag)
                set_aside = outcome.bag.parent / "retried" / f"{outcome.bag.name}_attempt{attempt}"
                set_aside.parent.mkdir(exist_ok=True)
                outcome.bag.rename(set_aside)


def run_trials(options: TrialOptions, out: Path, progress: Progress,
               report: RunReport | None = None, use_running: bool = False,
               run_one: Callable[..., None] = run_trial) -> list[Path]:
    """All trials; returns the completed trials' bags, and fills ``report`` with every trial's
    outcome. Raises TrialInterruptedError on a signal, DomainBusyError before starting nodes.
    ``run_one`` runs one trial (``run_trial``: the paper's stitch; wound_trial.py: a wound)."""
    out.mkdir(parents=True, exist_ok=True)
    log_dir = out / "logs"
    report = RunReport() if report is None else report
    nodes: list[NodeProcess] = []
    with StopSignals() as signals:
        session = TrialSession(signals, options.executor)
        try:
            running = check_domain(session, use_running)
            session.reused_driver = "mock_raven_node" in running
            nodes += start_servers(options, log_dir, running)
            for trial in range(options.trials):
                outcome = TrialOutcome(trial, out / f"trial_{trial:02d}")
                report.outcomes.append(outcome)
                progress.start_trial(trial, options.trials)
                try:
                    run_with_retry(session, options, outcome, log_dir, progress, run_one)
                except TrialInterruptedError as error:
                    outcome.status = Status.INTERRUPTED
                    raise TrialInterruptedError(
                        f"trial {trial} ({outcome.bag}) was cut short by "
                        f"{signals.received.name} while {error}; its bag holds everything "
                        "received until then") from None
        finally:
            session.close()
            stop_all(nodes)
    return report.completed_bags


def analyze_completed(report: RunReport, out: Path) -> None:
    """Table I of the trials that completed (if any), and the run report beside the bags."""
    bags = report.completed_bags
    if bags:
        try:
            analysis = analyze_bags(bags)
            paths = write_outputs(analysis, out)
        except (SuturePlannerError, OSError) as error:
            print(f"suture_trials: analysis: {error}", file=sys.stderr)
        else:
            print(analysis.table.to_markdown(), end="")
            print(f"wrote {', '.join(str(p) for p in paths.values())}")
    for outcome in report.outcomes:
        if outcome.status is not Status.COMPLETED or outcome.retried:
            print(outcome.describe())
    print(f"wrote {report.write(out)}")


def _parser():
    parser = argument_parser("suture_trials", __doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=number(int, minimum=1), default=8,
                        help="number of trials (8, as the paper)")
    parser.add_argument("--out", type=Path, default=Path("trials"),
                        help="output directory, must not exist (trials)")
    parser.add_argument("--seed", type=number(int, minimum=0), default=1,
                        help="seed of the driver's errors (1)")
    parser.add_argument("--storage", choices=[s.value for s in Storage], default="mcap")
    parser.add_argument("--driver-arm", choices=ARMS,
                        help="arm driving the paper's stitch (right)")
    parser.add_argument("--no-noise", action="store_true",
                        help="ideal robot: no sensor noise and no constant joint errors")
    parser.add_argument("--offset-scale", type=number(minimum=0.0), default=1.0,
                        help="scale of the per-trial constant joint errors (1)")
    parser.add_argument("--angular-speed-deg", type=number(above=0.0), default=30.0,
                        help="nominal needle rotation speed, deg/s (30)")
    parser.add_argument("--no-analysis", action="store_true", help="record only")
    parser.add_argument("--wound", type=Path, metavar="FILE.yaml",
                        help="execute every stitch of this wound in order (docs/wound.md)")
    parser.add_argument("--inject-errors", action="store_true",
                        help="plan on a perturbed measurement of the tissue and seat the needle "
                             "off its planned grasp, as the error model assumes")
    parser.add_argument("--robust", action="store_true",
                        help="ask for robust plans (P(success) >= --min-success)")
    parser.add_argument("--min-success", type=float, default=0.0,
                        help="probability of success robust plans need (0: the planner's 0.95)")
    parser.add_argument("--replan", action="store_true",
                        help="with --wound: measure each stitch from the measured joints and "
                             "replan the remaining stitches before the next (closed loop)")
    parser.add_argument("--executor", choices=("crtk", "action"), default="crtk",
                        help="how the arms are driven: crtk (move_jp to the start, the stitch "
                        "streamed with servo_jp, works with any CRTK arm; default) or action "
                        "(the mock driver's ExecuteTrajectory goals)")
    parser.add_argument("--use-running-nodes", action="store_true",
                        help="use planner_node, raven_ik_node and mock_raven_node already running "
                        "on the domain instead of refusing to start beside them (a running "
                        "driver is used for every trial, without the per-trial seeds)")
    return parser


def _refusal(args) -> str:
    """Why the flags cannot be honoured together ("" when they can)."""
    if args.replan and not args.wound:
        return "replan: --replan needs --wound (it replans a wound's remaining stitches)"
    if args.wound and args.inject_errors:
        return ("inject_errors: --inject-errors is not available with --wound (the injected "
                "tissue and grasp errors are drawn for the paper's single stitch)")
    if args.wound and args.driver_arm:
        return "driver_arm: --driver-arm cannot be used with --wound (the planner picks the " \
               "driving arm of every stitch)"
    if args.min_success and not args.robust:
        return "min_success: --min-success needs --robust"
    return ""


def main(argv: Sequence[str] | None = None) -> int:
    ensure_localhost_discovery()
    args = _parser().parse_args(argv)
    try:  # bags are never overwritten, and a run must not fail for want of a place to write
        new_output_path(args.out, "--out", create_parents=True)
    except CommandLineError as error:
        return print_error("suture_trials", error)
    refusal = _refusal(args)
    if refusal:
        return print_error("suture_trials", CommandLineError(refusal))
    options = TrialOptions(
        trials=args.trials, seed=args.seed, storage=Storage(args.storage),
        driver_arm=args.driver_arm or "right", noise=not args.no_noise,
        joint_offset_std=tuple(args.offset_scale * s for s in TrialOptions.joint_offset_std),
        angular_speed=math.radians(args.angular_speed_deg), inject_errors=args.inject_errors,
        robust=args.robust, min_success=args.min_success, replan=args.replan,
        executor=args.executor)
    progress, report = Progress(), RunReport()
    if args.wound:
        from suture_planner.apps.trials.wound_trial import main_for_wound
        return main_for_wound(args, options, progress)
    interrupted = False
    try:
        run_trials(options, args.out, progress, report, args.use_running_nodes)
    except DomainBusyError as error:
        print(f"suture_trials: {error}", file=sys.stderr)
        return 2
    except TrialInterruptedError as error:
        print(f"suture_trials: interrupted: {error}", file=sys.stderr)
        interrupted = True
    finally:
        progress.done()
    if args.no_analysis:
        print(f"wrote {report.write(args.out)}")
    else:
        analyze_completed(report, args.out)
    print(report.summary_line())
    return 0 if interrupted else report.exit_status


if __name__ == "__main__":
    sys.exit(main())

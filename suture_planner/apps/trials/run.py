"""``suture_trials``: the main job. Plan, solve IK, execute on the mock Raven II and record.

For each trial: a fresh mock driver (the robot re-homed, its noise and constant joint error
seeded per trial), a plan from planner_node, joint trajectories from raven_ik_node, a move from
home to the start, the stitch on both arms in step, everything recorded into one rosbag2 bag per
trial (``OUT/trial_NN``). Then the recorded trials are analysed into Table I (``OUT/table1.*``).
SIGINT or SIGTERM ends the run between two messages: the bag of the trial cut short is closed
with everything received and an ABORTED marker, and the run says which trial it was.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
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

from raven_bridge.robot.joints import ARMS, HOME
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.timing import PLANNING_FRACTION, time_parameterize
from suture_planner.apps.trials.analyze import analyze_bags, write_outputs
from suture_planner.apps.trials.bag import BagWriter, StopSignals, Storage, TypeRegistry
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.recorder_node import RecorderNode, drain
from suture_planner.apps.trials.system import NodeProcess, start_node
from suture_planner.core.errors import SuturePlannerError
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.workcell import ROBOT_FRAME, default_wound_pose
from suture_planner.ros import contract, conversions
from suture_planner.ros.ros_env import (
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
START_DELAY_S = 0.5  # both arms' goals start at the same stamp, this far ahead


class TrialInterruptedError(Exception):
    """SIGINT or SIGTERM arrived during a trial."""


class TrialFailedError(SuturePlannerError):
    """A step of a trial did not succeed (the message says which and why)."""


@dataclass(frozen=True)
class TrialOptions:
    """What the trials do (SI units, as the nodes take them)."""

    trials: int = 8
    seed: int = 1
    storage: Storage = Storage.MCAP
    driver_arm: str = "right"
    noise: bool = True
    noise_std: tuple[float, ...] = (2e-4, 2e-4, 2e-5, 2e-4, 2e-4, 2e-4, 2e-4)
    joint_offset_std: tuple[float, ...] = (3e-3, 3e-3, 3e-4, 3e-3, 3e-3, 0.0, 0.0)
    time_constant: float = 0.005
    angular_speed: float = math.radians(30.0)
    approach_speed: float = 0.010
    handoff_dwell: float = 1.0
    wound_pose: np.ndarray = field(default_factory=default_wound_pose)

    def driver_parameters(self, trial: int) -> dict[str, object]:
        """The mock driver's parameters for one trial: its seed and constant joint errors."""
        rng = np.random.default_rng([self.seed, trial])
        scale = 1.0 if self.noise else 0.0
        parameters: dict[str, object] = {
            "seed": self.seed * 1000 + trial,
            "time_constant": self.time_constant,
            "noise_std": [scale * s for s in self.noise_std],
        }
        offsets = {arm: scale * rng.normal(0.0, self.joint_offset_std) for arm in ARMS}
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
                "trajectory.handoff_dwell": self.handoff_dwell}


def plan_request(options: TrialOptions) -> PlanSuture.Request:
    """The paper's stitch at the work cell's wound pose."""
    return PlanSuture.Request(
        tissue=conversions.tissue_to_msg(PAPER_TISSUE, options.wound_pose, ROBOT_FRAME),
        constraints=conversions.constraints_to_msg(PAPER_CONSTRAINTS),
        mode=PlanSuture.Request.MODE_CATALOG,
    )


def move_to_start(names: Sequence[str], start: np.ndarray, arm: RavenArm) -> JointTrajectory:
    """A straight joint-space move from home to ``start`` within the joint limits' timing."""
    path = np.linspace(HOME, start, 20)
    times = time_parameterize(path, PLANNING_FRACTION * arm.velocity_limit,
                              PLANNING_FRACTION * arm.acceleration_limit)
    return conversions.joint_trajectory_msg(Header(frame_id=ROBOT_FRAME), names, times, path)


class SharedBagWriter:
    """A BagWriter shared by the recorder thread and the main thread, one write at a time."""

    def __init__(self, writer: BagWriter) -> None:
        self._writer = writer
        self._lock = threading.Lock()
        self.path, self.storage = writer.path, writer.storage
        self.flush_interval_s = writer.flush_interval_s

    @property
    def counts(self) -> dict[str, int]:
        with self._lock:
            return self._writer.counts

    def open(self) -> None:
        self._writer.open()

    def add_topic(self, topic: str, msgtype: str, qos=()) -> None:
        with self._lock:
            self._writer.add_topic(topic, msgtype, qos)

    def write(self, topic: str, message, timestamp_ns: int) -> None:
        with self._lock:
            self._writer.write(topic, message, timestamp_ns)

    def write_raw(self, topic: str, data: bytes, timestamp_ns: int) -> None:
        with self._lock:
            self._writer.write_raw(topic, data, timestamp_ns)

    def flush(self) -> None:
        with self._lock:
            self._writer.flush()

    def close(self) -> None:
        with self._lock:
            self._writer.close()


class TrialSession:
    """The ROS side of the runner: clients, the recorder of the current trial, waiting."""

    def __init__(self, signals: StopSignals) -> None:
        self.signals = signals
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
        self.writer: SharedBagWriter | None = None
        self.recorder: RecorderNode | None = None

    def now_ns(self) -> int:
        return time.time_ns()

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        if not self.spin_while_waiting(done, timeout, what):
            raise TrialFailedError(f"{what}: no answer within {timeout:g} s")

    def spin_while_waiting(self, done: Callable[[], bool], timeout: float, what: str) -> bool:
        """Spin until done() (True) or the timeout (False); a stop signal raises."""

        def done_unless_stopped() -> bool:
            if done():
                return True
            if self.signals.requested:
                raise TrialInterruptedError(what)
            return False

        return spin_until(self.executor, done_unless_stopped, timeout, step=0.02)

    def call(self, client, request, what: str, timeout: float = 60.0, attempts: int = 4):
        """Call a service, asking again if the answer does not come (the services are
        idempotent; see :func:`ros_env.call_with_retries`)."""
        self.spin_until(lambda: client.service_is_ready(), timeout, f"waiting for {what}")
        response = call_with_retries(
            client, request, lambda done, seconds: self.spin_while_waiting(done, seconds, what),
            timeout, attempts)
        if response is None:
            raise TrialFailedError(f"{what}: no answer to {attempts} requests in {timeout:g} s")
        return response

    def begin_recording(self, bag: Path, storage: Storage) -> None:
        """Open the trial's bag; its recorder spins in a thread of its own, so that 2 kHz of
        joint states never wait behind the actions and services of the main thread."""
        self.writer = SharedBagWriter(BagWriter(bag, storage=storage, registry=self.registry))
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
        while self._recording.is_set():
            self.recorder_executor.spin_once(timeout_sec=0.05)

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

    def catch_up(self, until_ns: int, timeout: float = CATCH_UP_TIMEOUT_S) -> dict[str, float]:
        """Wait until the recorder has written all the driver published up to ``until_ns``, on
        every stream (at 1 kHz one topic's queue can lag another's by a second under load);
        returns the streams still behind after ``timeout`` and by how much (s), if any."""
        self.spin_while_waiting(lambda: not self.recorder.behind(DRIVER_STREAMS, until_ns),
                                timeout, "recording the joint states published up to the end")
        return self.recorder.behind(DRIVER_STREAMS, until_ns)

    def record(self, topic: str, message) -> None:
        self.writer.write(topic, message, self.now_ns())

    def execute(self, trajectories: dict[str, JointTrajectory], what: str,
                on_feedback: Callable[[str, object], None]) -> None:
        """Run one trajectory per arm, started together; raise unless all succeed."""
        start_ns = self.now_ns() + int(START_DELAY_S * 1e9)
        goals = {}
        for arm, trajectory in trajectories.items():
            trajectory.header.stamp = Time(sec=start_ns // 10**9, nanosec=start_ns % 10**9)
            self.spin_until(lambda a=arm: self.actions[a].server_is_ready(), 30.0,
                            f"{arm} driver")
            goals[arm] = self.actions[arm].send_goal_async(
                ExecuteTrajectory.Goal(trajectory=trajectory),
                feedback_callback=lambda msg, a=arm: on_feedback(a, msg.feedback))
        self.spin_until(lambda: all(g.done() for g in goals.values()), 30.0, f"{what} goals")
        rejected = [arm for arm, goal in goals.items() if not goal.result().accepted]
        if rejected:  # the driver says why on /diagnostics and in its log
            raise TrialFailedError(f"{what}: the driver rejected the goal of the "
                                   f"{', '.join(rejected)} arm (see its log)")
        results = {arm: goal.result().get_result_async() for arm, goal in goals.items()}
        duration = max(conversions.seconds(t.points[-1].time_from_start)
                       for t in trajectories.values())
        self.spin_until(lambda: all(r.done() for r in results.values()), duration + 30.0, what)
        for arm, result in results.items():
            outcome = result.result().result
            self.record(f"/trial/{arm}/result", outcome)
            if outcome.error_code != ExecuteTrajectory.Goal.SUCCESSFUL:
                raise TrialFailedError(f"{what}: {arm} arm: {outcome.error_string} "
                                  f"(error code {outcome.error_code})")

    def close(self) -> None:
        self.end_recording()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def run_trial(session: TrialSession, options: TrialOptions, trial: int, bag: Path,
              log_dir: Path, progress: Progress) -> None:
    """One trial, recorded into ``bag``; the driver lives only for this trial."""
    parameters = options.driver_parameters(trial)
    driver = start_node("mock_raven_node", log_dir, parameters)
    marker = TrialMarker(trial_index=trial, seed=int(parameters["seed"]),
                         note=f"driver_arm={options.driver_arm}")
    try:
        session.begin_recording(bag, options.storage)
        progress.step("starting the driver")
        session.spin_until(lambda: _recording(session.recorder), 30.0, "driver topics")
        marker.event = TrialMarker.EVENT_START
        session.record(MARKER, _stamped(marker, session))
        progress.step("planning")
        request = plan_request(options)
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
        stitch = {"left": solved.left, "right": solved.right}
        progress.step("moving to the start")
        session.execute({arm: move_to_start(t.joint_names, np.array(t.points[0].positions),
                                            session.arms[arm]) for arm, t in stitch.items()},
                        "move to start", lambda arm, fb: None)
        total = conversions.seconds(stitch["left"].points[-1].time_from_start)

        def on_feedback(arm: str, feedback) -> None:
            session.record(f"/trial/{arm}/feedback", feedback)
            progress.fraction(conversions.seconds(feedback.desired.time_from_start) / total)

        progress.step("suturing")
        session.execute(stitch, "stitch", on_feedback)
        marker.event = TrialMarker.EVENT_END
        session.record(MARKER, _stamped(marker, session))
        progress.step("recording the last joint states")
        behind = session.catch_up(session.now_ns())
        if behind:  # an overloaded machine: the bag keeps what arrived, and says so
            progress.note(f"{bag.name}: closed with the recording behind the END on " + ", ".join(
                f"{topic} by {lag:.2f} s" for topic, lag in sorted(behind.items())))
    except (TrialInterruptedError, TrialFailedError) as error:
        if session.writer is not None:
            marker.event = TrialMarker.EVENT_ABORTED
            marker.note += f"; {error}"
            session.record(MARKER, _stamped(marker, session))
        raise
    finally:
        counts = session.end_recording()
        driver.stop()
        progress.note(f"{bag.name}: {sum(counts.values())} messages, "
                      f"{counts.get('/left/measured_js', 0) + counts.get('/right/measured_js', 0)}"
                      f" joint states")


def _recording(recorder: RecorderNode | None) -> bool:
    return recorder is not None and recorder.subscribed_to(("/left/measured_js",
                                                            "/right/measured_js"))


def _stamped(marker: TrialMarker, session: TrialSession) -> TrialMarker:
    marker.header.stamp = session.node.get_clock().now().to_msg()
    marker.header.frame_id = ROBOT_FRAME
    return marker


def run_trials(options: TrialOptions, out: Path, progress: Progress) -> list[Path]:
    """All trials; returns the completed trials' bags. Raises TrialInterruptedError on a signal."""
    out.mkdir(parents=True, exist_ok=True)
    log_dir = out / "logs"
    nodes: list[NodeProcess] = []
    bags: list[Path] = []
    with StopSignals() as signals:
        session = TrialSession(signals)
        try:
            nodes.append(start_node("planner_node", log_dir, options.planner_parameters()))
            nodes.append(start_node("raven_ik_node", log_dir,
                                    {"driver_arm": options.driver_arm}))
            for trial in range(options.trials):
                bag = out / f"trial_{trial:02d}"
                progress.start_trial(trial, options.trials)
                try:
                    run_trial(session, options, trial, bag, log_dir, progress)
                except TrialInterruptedError as error:
                    raise TrialInterruptedError(
                        f"trial {trial} ({bag}) was cut short by {signals.received.name} "
                        f"while {error}; its bag holds everything received until then") from None
                bags.append(bag)
        finally:
            session.close()
            for node in nodes:
                node.stop()
    return bags


def _parser():
    parser = argument_parser("suture_trials", __doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=8, help="number of trials (8, as the paper)")
    parser.add_argument("--out", type=Path, default=Path("trials"), help="output directory")
    parser.add_argument("--seed", type=int, default=1, help="seed of the driver's errors (1)")
    parser.add_argument("--storage", choices=[s.value for s in Storage], default="mcap")
    parser.add_argument("--driver-arm", choices=ARMS, default="right")
    parser.add_argument("--no-noise", action="store_true",
                        help="ideal robot: no sensor noise and no constant joint errors")
    parser.add_argument("--offset-scale", type=float, default=1.0,
                        help="scale of the per-trial constant joint errors (1)")
    parser.add_argument("--angular-speed-deg", type=float, default=30.0,
                        help="nominal needle rotation speed, deg/s (30)")
    parser.add_argument("--no-analysis", action="store_true", help="record only")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    ensure_localhost_discovery()
    args = _parser().parse_args(argv)
    if args.trials < 1:
        print("suture_trials: --trials must be at least 1", file=sys.stderr)
        return 2
    options = TrialOptions(
        trials=args.trials, seed=args.seed, storage=Storage(args.storage),
        driver_arm=args.driver_arm, noise=not args.no_noise,
        joint_offset_std=tuple(args.offset_scale * s for s in TrialOptions.joint_offset_std),
        angular_speed=math.radians(args.angular_speed_deg))
    progress = Progress()
    try:
        bags = run_trials(options, args.out, progress)
    except TrialInterruptedError as error:
        progress.done()
        print(f"suture_trials: interrupted: {error}", file=sys.stderr)
        return 130
    except TrialFailedError as error:
        progress.done()
        print(f"suture_trials: {error}", file=sys.stderr)
        return 1
    progress.done()
    if args.no_analysis:
        return 0
    analysis = analyze_bags(bags)
    paths = write_outputs(analysis, args.out)
    print(analysis.table.to_markdown(), end="")
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The mock Raven II driver as its own process, talked to over DDS (loopback, own domain).

One noise-free driver serves the tests that only command it (``quiet_driver``): before each,
it is brought back to HOME with the e-stop released, and what the client saw of the tests
before is set aside. Tests that kill the driver or start it with other parameters start their
own.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from raven_bridge.robot import joints
from suture_planner.ros.contract import MOCK_RAVEN_PARAMETERS

NAMES = list(joints.joint_names("left"))
HOME = np.array(joints.HOME)
STEP = np.array([0.1, 0.1, 0.005, 0.1, 0.1, 0.1, 0.1])
QUIET = ("noise_std:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",)
TIMEOUT = 20.0


def _start(start_process, *params: str):
    args = ["--ros-args", "-p", "arms:=['left']", "-p", "start_ready:=true"]
    for param in params:
        args += ["-p", param]
    return start_process("mock_raven_node", *args)


def _trajectory(points, names=NAMES):
    """JointTrajectory from (time, positions[, velocities]) tuples."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=list(names))
    for t, *values in points:
        sec = int(t)
        point = JointTrajectoryPoint(
            positions=[float(v) for v in values[0]],
            time_from_start=Duration(sec=sec, nanosec=round((t - sec) * 1e9)),
        )
        if len(values) > 1:
            point.velocities = [float(v) for v in values[1]]
        msg.points.append(point)
    return msg


class Driver:
    """Client side of one running mock_raven_node (left arm)."""

    def __init__(self, ros, process) -> None:
        from crtk_msgs.msg import OperatingState, StringStamped
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.action import ActionClient
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool
        from std_srvs.srv import Trigger
        from suture_msgs.action import ExecuteTrajectory

        from raven_bridge.nodes.driver_status import LATCHED

        self.ros, self.process = ros, process
        self.action = ActionClient(ros.node, ExecuteTrajectory, "left/execute_trajectory")
        self.estop = ros.node.create_client(Trigger, "estop")
        self.reset_client = ros.node.create_client(Trigger, "estop_reset")
        self.servo = ros.node.create_publisher(JointState, "left/servo_jp", 100)
        self.since_ns = 0  # what is stamped before this belongs to an earlier test
        self.was_estopped = False  # an e-stop is remembered (commands from before it refused)
        self.log_offset = 0  # and so does the driver's output before this
        self.state_command = ros.node.create_publisher(StringStamped, "left/state_command", 10)
        self._subscriptions: list = []

        def subscribe(*args) -> None:
            self._subscriptions.append(ros.node.create_subscription(*args))

        self.measured: list = []
        subscribe(JointState, "left/measured_js",
                  lambda m: self._keep_fresh(self.measured, m), 1000)
        self.setpoints: list = []
        subscribe(JointState, "left/setpoint_js",
                  lambda m: self._keep_fresh(self.setpoints, m), 1000)
        self.diagnostics: list = []  # (stamp in ns, status)
        subscribe(
            DiagnosticArray, "/diagnostics",
            lambda msg: self.diagnostics.extend((_ns(msg.header.stamp), s) for s in msg.status),
            1000)
        self.states: list = []
        subscribe(OperatingState, "left/operating_state", self.states.append,
                                     LATCHED)
        self.estop_states: list = []
        subscribe(Bool, "estop_engaged",
                                     lambda msg: self.estop_states.append(msg.data), LATCHED)
        self.feedback: list = []
        assert ros.spin_until(
            lambda: self.action.server_is_ready() and len(self.measured) > 10, TIMEOUT
        ), f"driver not up:\n{process.output()}"

    def close(self) -> None:
        """Take this client's subscriptions, publisher and clients off the shared node."""
        node = self.ros.node
        for subscription in self._subscriptions:
            node.destroy_subscription(subscription)
        for publisher in (self.servo, self.state_command):
            node.destroy_publisher(publisher)
        for client in (self.estop, self.reset_client):
            node.destroy_client(client)
        self.action.destroy()

    def send_goal(self, trajectory):
        """Send a goal; return its goal handle (accepted or not)."""
        from suture_msgs.action import ExecuteTrajectory

        future = self.action.send_goal_async(
            ExecuteTrajectory.Goal(trajectory=trajectory),
            feedback_callback=lambda msg: self.feedback.append(msg.feedback),
        )
        self.ros.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        handle = future.result()
        assert handle is not None, f"no goal response:\n{self.process.output()}"
        return handle

    def send(self, trajectory):
        """Send a goal that must be accepted; return its handle for :meth:`result`."""
        handle = self.send_goal(trajectory)
        assert handle.accepted, self.rejections()
        return handle

    def result(self, handle, timeout: float = TIMEOUT):
        future = handle.get_result_async()
        self.ros.executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f"no result:\n{self.process.output()}"
        return future.result().result

    def run(self, trajectory):
        return self.result(self.send(trajectory))

    def rejections(self, source: str = "") -> list[tuple[str, str]]:
        """(rule, reason) of every rejection reported on /diagnostics since :meth:`reset`."""
        return [(dict((v.key, v.value) for v in s.values)["rule"], s.message)
                for stamp, s in self.diagnostics
                if stamp >= self.since_ns and s.name.endswith(source)]

    def _keep_fresh(self, seen: list, message) -> None:
        """Keep a message stamped since :meth:`reset` (a late delivery of an earlier test's
        message is not taken for this test's)."""
        if _ns(message.header.stamp) >= self.since_ns:
            seen.append(message)

    def output(self) -> str:
        """What the driver printed since :meth:`reset`."""
        return self.process.output()[self.log_offset:]

    def reset(self) -> None:
        """Back to HOME with the e-stop released and no motion under way, for the next test;
        what was seen before is set aside."""
        from suture_msgs.action import ExecuteTrajectory

        if self.estop_states and self.estop_states[-1]:
            self.trigger(self.reset_client)
            self.enable()
        start = self.setpoint()
        duration = max(0.2, float(np.max(np.abs(start - HOME) / joints.VELOCITY_LIMIT)) * 2.0)
        result = self.run(_trajectory([(duration, HOME)]))
        assert result.error_code == ExecuteTrajectory.Goal.SUCCESSFUL, result.error_string
        assert self.ros.spin_until(
            lambda: self.states and not self.states[-1].is_busy, TIMEOUT), "still busy"
        self.since_ns = time.time_ns()
        self.log_offset = len(self.process.output())
        for seen in (self.measured, self.setpoints, self.feedback):
            seen.clear()
        assert self.ros.spin_until(lambda: len(self.measured) > 10, TIMEOUT), "no measured_js"

    def wait_rejections(self, count: int, source: str = "") -> list[tuple[str, str]]:
        self.ros.spin_until(lambda: len(self.rejections(source)) >= count, TIMEOUT)
        return self.rejections(source)

    @staticmethod
    def servo_msg(positions, names=NAMES, age: float = 0.0, **fields):
        """A servo_jp command stamped ``age`` seconds ago."""
        from sensor_msgs.msg import JointState

        msg = JointState(name=list(names), position=[float(v) for v in positions], **fields)
        sec, nanosec = divmod(time.time_ns() - round(age * 1e9), 1_000_000_000)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        return msg

    def command(self, positions, names=NAMES, age: float = 0.0, **fields) -> None:
        """Publish one servo_jp command stamped ``age`` seconds ago."""
        self.servo.publish(self.servo_msg(positions, names, age, **fields))

    def enable(self) -> None:
        """Send enable (after an e-stop reset) and wait for ENABLED."""
        from crtk_msgs.msg import StringStamped

        self.state_command.publish(StringStamped(string="enable"))
        assert self.ros.spin_until(lambda: self.states[-1].state == "ENABLED", TIMEOUT)

    def trigger(self, client) -> None:
        from std_srvs.srv import Trigger

        assert client.wait_for_service(timeout_sec=TIMEOUT)
        assert self.ros.call(client, Trigger.Request(), TIMEOUT).success
        self.was_estopped |= client is self.estop

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        self.ros.spin_until(lambda: time.monotonic() > deadline, seconds + 1.0)

    def position(self) -> np.ndarray:
        """The latest measured_js stamped from now on (a late delivery is not taken for it)."""
        since = time.time_ns()

        def fresh() -> bool:
            stamp = self.measured[-1].header.stamp
            return stamp.sec * 1_000_000_000 + stamp.nanosec >= since

        assert self.ros.spin_until(fresh, TIMEOUT), "no fresh measured_js"
        return np.array(self.measured[-1].position)

    def setpoint(self, after: float = 0.0) -> np.ndarray:
        """The latest setpoint_js stamped at least ``after`` s from now (waits for it, so that
        a late delivery on a loaded machine is not taken for the current setpoint)."""
        since = time.time_ns() + round(after * 1e9)

        def fresh() -> bool:
            stamp = self.setpoints[-1].header.stamp if self.setpoints else None
            return stamp is not None and stamp.sec * 1_000_000_000 + stamp.nanosec >= since

        assert self.ros.spin_until(fresh, TIMEOUT), "no fresh setpoint_js"
        return np.array(self.setpoints[-1].position)

    def positions_during(self, seconds: float, after: float = 0.0) -> np.ndarray:
        """Measured positions stamped from ``after`` s from now for ``seconds`` (by stamp, so
        that messages delivered late on a loaded machine are placed right)."""
        begin = time.time_ns() + round(after * 1e9)
        end = begin + round(seconds * 1e9)

        def stamp(m) -> int:
            return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

        assert self.ros.spin_until(lambda: stamp(self.measured[-1]) > end, TIMEOUT)
        return np.array([m.position for m in self.measured if begin <= stamp(m) <= end])


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class QuietDriverCell:
    """The module's one noise-free driver (it only succeeds once settled within 1e-6 of the
    goal), started when a test first needs it and stopped for a test that starts its own."""

    def __init__(self, ros, start_process) -> None:
        self.ros, self.start_process = ros, start_process
        self.driver: Driver | None = None

    def running(self) -> Driver:
        """The driver, started anew after a test that e-stopped it (a driver remembers its last
        e-stop reset, and refuses commands stamped before it as such)."""
        if self.driver is not None and self.driver.was_estopped:
            self.stop()
        if self.driver is None:
            self.driver = Driver(self.ros, _start(
                self.start_process, *QUIET,
                "goal_tolerance:=[1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6]",
                "servo_timeout:=0.1", "max_goal_points:=200"))
        return self.driver

    def stop(self) -> None:
        """Stop it and wait until it has left the domain."""
        if self.driver is not None:
            self.driver.close()
            assert self.driver.process.stop() == 0, self.driver.process.output()
            self.driver = None
        assert self.ros.spin_until(
            lambda: "mock_raven_node" not in self.ros.node.get_node_names(), TIMEOUT)


@pytest.fixture(scope="module")
def quiet_cell(module_ros, start_module_process) -> QuietDriverCell:
    return QuietDriverCell(module_ros, start_module_process)


@pytest.fixture
def quiet_driver(quiet_cell: QuietDriverCell) -> Driver:
    """The module's quiet driver at HOME, ready, with nothing seen yet."""
    driver = quiet_cell.running()
    driver.reset()
    return driver


@pytest.fixture
def own_driver(quiet_cell: QuietDriverCell) -> None:
    """The domain without the module's driver, for a test that starts (and ends) its own."""
    quiet_cell.stop()


def test_a_valid_trajectory_executes_with_feedback(quiet_driver: Driver) -> None:
    from suture_msgs.action import ExecuteTrajectory

    target = HOME + STEP
    trajectory = _trajectory([(0.15, HOME + STEP / 2, STEP / 0.3), (0.3, target, np.zeros(7))])
    result = quiet_driver.run(trajectory)
    assert result.error_code == ExecuteTrajectory.Goal.SUCCESSFUL, result.error_string
    np.testing.assert_allclose(quiet_driver.position(), target, atol=1e-5)
    feedback = quiet_driver.feedback
    assert len(feedback) >= 5
    assert list(feedback[0].joint_names) == NAMES
    middle = feedback[len(feedback) // 2]
    np.testing.assert_allclose(
        np.subtract(middle.desired.positions, middle.actual.positions),
        middle.error.positions, atol=1e-12,
    )
    # measured_js keeps coming at a high rate (1 kHz nominal; loose bound for a busy machine),
    # counted by stamp, so that a client slow to take them in does not count for the driver.
    assert len(quiet_driver.positions_during(1.0)) > 300


def test_each_bad_goal_is_rejected_at_once_with_its_reason_on_diagnostics(
    quiet_driver: Driver,
) -> None:
    from suture_msgs.action import ExecuteTrajectory as Action

    too_high = HOME.copy()
    too_high[1] = joints.UPPER[1] + 0.05
    fast = HOME.copy()
    fast[0] += 0.5
    old = _trajectory([(0.3, HOME)])
    old.header.stamp.sec = int(time.time()) - 10
    cases = [
        (_trajectory([(0.3, HOME)], names=NAMES[:6]), "INVALID_JOINTS", ["left_jaw2"]),
        (_trajectory([(0.3, HOME)], names=[n.replace("left", "right") for n in NAMES]),
         "INVALID_JOINTS", ["right_shoulder"]),
        (_trajectory([(0.3, HOME), (3.0, too_high)]), "INVALID_GOAL", ["point 1", "left_elbow"]),
        (_trajectory([(0.1, fast)]), "INVALID_GOAL", ["left_shoulder", "limit"]),
        (_trajectory([(0.3, HOME), (0.3, HOME + STEP)]), "INVALID_GOAL",
         ["point 1", "not after point 0"]),
        (_trajectory([]), "INVALID_GOAL", ["no points"]),
        (old, "OLD_HEADER_TIMESTAMP", ["in the past"]),
        (_trajectory([(0.001 * (k + 1), HOME) for k in range(201)]), "INVALID_GOAL",
         ["201 points", "max_goal_points = 200"]),
    ]
    for k, (trajectory, code, words) in enumerate(cases):
        assert not quiet_driver.send_goal(trajectory).accepted, code
        rule, reason = quiet_driver.wait_rejections(k + 1, "execute_trajectory")[k]
        assert rule == code, reason
        for word in words:
            assert word in reason, reason
    assert "left/execute_trajectory refused" in quiet_driver.output()
    result = quiet_driver.run(_trajectory([(0.2, HOME + STEP)]))
    assert result.error_code == Action.Goal.SUCCESSFUL, result.error_string
    assert quiet_driver.process.process.poll() is None


def test_estop_halts_and_cancel_holds(quiet_driver: Driver) -> None:
    from suture_msgs.action import ExecuteTrajectory as Action

    driver = quiet_driver
    handle = driver.send(_trajectory([(6.0, HOME + STEP)]))
    # E-stop part-way through the 6 s step, once the arm has moved a tenth of it (the goal
    # starts after its acceptance, and measured_js reaches this client late, on a loaded
    # machine; the e-stop itself may take a second or more to arrive there).
    assert driver.ros.spin_until(lambda: np.all(
        np.abs(np.array(driver.measured[-1].position) - HOME) > 0.1 * STEP), TIMEOUT)
    driver.trigger(driver.estop)
    result = driver.result(handle)
    assert result.error_code == Action.Goal.ESTOPPED, result.error_string
    still = driver.positions_during(0.3, after=0.05)  # after the measurement latency
    assert len(still) > 50
    np.testing.assert_array_equal(still, np.repeat(still[:1], len(still), axis=0))
    assert np.all(np.abs(still[0] - HOME) > 0.05 * STEP)  # it had moved, and stopped part-way
    reported = len(driver.wait_rejections(1, "execute_trajectory"))  # the aborted goal
    assert not driver.send_goal(_trajectory([(0.5, HOME)])).accepted
    rule, reason = driver.wait_rejections(reported + 1, "execute_trajectory")[-1]
    assert rule == "ESTOPPED" and "estop_reset" in reason

    driver.trigger(driver.reset_client)
    driver.enable()  # the e-stop disabled the arm
    seen = len(driver.feedback)
    first = driver.send(_trajectory([(3.0, HOME)]))
    # Accepted is not yet executing: wait for the first goal's feedback before the second.
    assert driver.ros.spin_until(lambda: len(driver.feedback) > seen, timeout=TIMEOUT)
    assert not driver.send_goal(_trajectory([(3.0, HOME)])).accepted
    rule, reason = driver.wait_rejections(reported + 2, "execute_trajectory")[-1]
    assert rule == "INVALID_GOAL" and "already executing" in reason
    driver.spin(0.2)
    cancel = first.cancel_goal_async()
    driver.ros.executor.spin_until_future_complete(cancel, timeout_sec=TIMEOUT)
    result = driver.result(first)
    assert result.error_code == Action.Goal.CANCELED
    still = driver.positions_during(0.2, after=0.05)
    np.testing.assert_array_equal(still, np.repeat(still[:1], len(still), axis=0))


def test_servo_jp_refuses_every_unsafe_command_and_reports_each(quiet_driver: Driver) -> None:
    driver = quiet_driver
    start = driver.position()
    far = start.copy()
    far[3] += 1.0  # the roll 1 rad away: once jumped the arm by 0.27 rad
    nan_velocity = [0.0, 0.0, 0.0, float("nan"), 0.0, 0.0, 0.0]
    bad = [
        (dict(positions=far), "step", "left_roll"),
        (dict(positions=start, age=0.5), "stale", "old"),
        (dict(positions=start, age=3600.0), "stale", "old"),
        (dict(positions=start, age=-1.0), "future", "future"),
        (dict(positions=[*start, 0.0]), "field_count", "8 positions"),
        (dict(positions=start, velocity=nan_velocity), "not_finite", "left_roll velocity"),
        (dict(positions=start, names=NAMES[:6]), "field_count", "6 names"),
    ]
    for fields, _, _ in bad:  # all within one second: each one is reported all the same
        driver.command(**fields)
    seen = driver.wait_rejections(len(bad), "servo_jp")
    assert [rule for rule, _ in seen] == [rule for _, rule, _ in bad], seen
    for (_, reason), (_, _, word) in zip(seen, bad, strict=True):
        assert word in reason, reason
    driver.spin(0.1)
    np.testing.assert_allclose(driver.position(), start, atol=1e-12)


def test_the_arm_halts_at_the_last_streamed_target(quiet_driver: Driver) -> None:
    driver = quiet_driver
    # A watchdog of 0.3 s: a stream from this test process that a loaded machine delays by
    # more than the default 0.1 s must not be halted before its last command.
    assert _set(driver.ros, "servo_timeout", 0.3).successful
    try:
        start = driver.position()
        direction = np.array([1.0, 0, 0, 0, 0, 0, 0])
        for k in range(30):  # 0.3 s of commands at 100 Hz moving the shoulder at 0.5 rad/s
            driver.command(start + 0.005 * (k + 1) * direction)
            driver.spin(0.01)
        last = start + (0.15 + 0.04) * direction  # the last command: 0.04 rad ahead (0.05)
        driver.command(last)
        seen = len(driver.setpoints)
        # The setpoint reaches the target at 1 rad/s within 40 ms, then holds; the watchdog
        # halts streaming 0.3 s after the last command. (Loose time bounds: a loaded machine.)
        driver.spin(1.0)
        setpoints = np.array([m.position for m in driver.setpoints[seen:]])
        assert np.all(setpoints[:, 0] <= last[0] + 1e-12)
        # Held where the arm is (the tracking lag behind the target is 1e-5 rad by then).
        np.testing.assert_array_equal(setpoints[-20:], np.repeat(setpoints[-1:], 20, axis=0))
        np.testing.assert_allclose(setpoints[-1], last, atol=1e-4)
        still = driver.positions_during(0.2)
        np.testing.assert_allclose(still, np.repeat(still[:1], len(still), axis=0), atol=1e-9)
        np.testing.assert_allclose(still[0], last, atol=1e-4)
        rule, reason = driver.wait_rejections(1, "servo_jp")[-1]
        assert rule == "watchdog" and "holding position" in reason, reason
    finally:
        assert _set(driver.ros, "servo_timeout", 0.1).successful


def test_estop_reset_never_resumes_old_motion(quiet_driver: Driver) -> None:
    from suture_msgs.action import ExecuteTrajectory as Action

    driver = quiet_driver
    assert driver.ros.spin_until(lambda: driver.states and driver.estop_states, TIMEOUT)
    assert driver.states[-1].state == "ENABLED" and driver.states[-1].is_homed
    assert driver.estop_states[-1] is False
    goal = driver.send(_trajectory([(6.0, HOME - STEP)]))  # e-stopped long before its end
    assert driver.ros.spin_until(lambda: driver.states[-1].is_busy, TIMEOUT)
    driver.spin(0.2)
    driver.trigger(driver.estop)
    assert driver.result(goal).error_code == Action.Goal.ESTOPPED
    assert driver.ros.spin_until(lambda: driver.states[-1].state == "DISABLED", TIMEOUT)
    assert driver.estop_states[-1] is True and not driver.states[-1].is_busy
    held = driver.setpoint()
    # A client that kept streaming its own path, from where the arm was to far ahead.
    stream = [held + 0.005 * (k + 1) * np.array([1.0, 0, 0, 1.0, 0, 0, 0]) for k in range(60)]
    for target in stream[:20]:
        driver.command(target)
        driver.spin(0.01)
    stamped_before_reset = driver.servo_msg(stream[21])
    driver.trigger(driver.reset_client)
    driver.spin(0.05)
    assert driver.states[-1].state == "DISABLED"  # the e-stop disabled it: enable again
    driver.enable()
    driver.servo.publish(stamped_before_reset)
    for target in stream[22:]:
        driver.command(target)
        driver.spin(0.01)
    driver.spin(0.1)
    np.testing.assert_array_equal(driver.setpoint(), held)  # the goal did not resume either
    rules = {rule for rule, _ in driver.rejections("servo_jp")}
    assert {"estop", "before_estop", "step"} <= rules, rules
    driver.command(held + 0.01 * np.array([1.0, 0, 0, 0, 0, 0, 0]))  # within one step: moves
    driver.spin(0.2)
    assert driver.setpoint()[0] == pytest.approx(held[0] + 0.01, abs=1e-4)


def test_measured_cp_is_the_fk_of_measured_js(quiet_driver: Driver) -> None:
    from geometry_msgs.msg import PoseStamped
    from scipy.spatial.transform import Rotation

    from raven_bridge.robot.kinematics import RavenArm

    driver, ros = quiet_driver, quiet_driver.ros
    poses: list = []
    subscription = ros.node.create_subscription(PoseStamped, "left/measured_cp", poses.append,
                                                100)
    driver.run(_trajectory([(0.3, HOME + STEP)]))
    assert ros.spin_until(lambda: len(poses) >= 20, TIMEOUT)
    ros.node.destroy_subscription(subscription)
    last_pose_ns = _ns(poses[-1].header.stamp)
    # the measured_js stamped with the last pose has arrived (the 1 kHz stream may lag)
    assert ros.spin_until(lambda: _ns(driver.measured[-1].header.stamp) >= last_pose_ns, TIMEOUT)
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in driver.measured}
    arm = RavenArm("left")
    matched = 0
    for pose in poses:
        joint_state = by_stamp.get((pose.header.stamp.sec, pose.header.stamp.nanosec))
        if joint_state is None:
            continue
        matched += 1
        expected = arm.fk(np.array(joint_state.position))
        p, o = pose.pose.position, pose.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], expected[:3, 3], atol=1e-12)
        rotation = Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix()
        np.testing.assert_allclose(rotation, expected[:3, :3], atol=1e-9)
    assert pose.header.frame_id == "left_base"
    assert matched >= 10, f"{matched} of {len(poses)} poses matched a measured_js stamp"


def _parameter_service(ros, kind, name):
    client = ros.node.create_client(kind, f"/mock_raven_node/{name}")
    assert client.wait_for_service(timeout_sec=TIMEOUT)
    return client


def _set(ros, name: str, value) -> object:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    client = _parameter_service(ros, SetParameters, "set_parameters")
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return ros.call(client, request, TIMEOUT).results[0]


def test_parameters_are_described_and_a_change_is_applied_or_refused(quiet_driver) -> None:
    from rcl_interfaces.srv import DescribeParameters

    driver, ros = quiet_driver, quiet_driver.ros
    client = _parameter_service(ros, DescribeParameters, "describe_parameters")
    names = ["servo_timeout", "sim_rate", "servo_step_limit", "max_goal_points"]
    described = ros.call(client, DescribeParameters.Request(names=names), TIMEOUT).descriptors
    timeout, sim_rate, step, max_points = described
    assert "s" in timeout.description.split(", ")[-1] and not timeout.read_only
    assert timeout.floating_point_range[0].from_value > 0.0
    assert sim_rate.read_only and "Hz" in sim_rate.description
    assert "rad" in step.description and not step.read_only
    assert max_points.integer_range[0].from_value == 1

    assert not _set(ros, "sim_rate", 500.0).successful
    for bad in (-1.0, 0.0):
        assert not _set(ros, "servo_timeout", bad).successful
    refused = _set(ros, "servo_step_limit", [0.1] * 6)
    assert not refused.successful and "7 values" in refused.reason
    assert not _set(ros, "servo_step_limit", [0.1] * 6 + [-0.1]).successful

    try:
        start = driver.position()
        driver.command(start + np.array([0.001, 0, 0, 0, 0, 0, 0]), age=0.3)  # stale at 0.1 s
        assert driver.wait_rejections(1, "servo_jp")[-1][0] == "stale"
        assert _set(ros, "servo_timeout", 1).successful  # an integer literal for a double
        driver.command(start + np.array([0.001, 0, 0, 0, 0, 0, 0]), age=0.3)
        driver.spin(0.15)
        assert driver.setpoint()[0] == pytest.approx(start[0] + 0.001, abs=1e-9)
        assert driver.rejections("servo_jp")[-1][0] == "stale"  # nothing new refused
        # Watchdog at 1 s now: 0.5 s after the command, the arm is still streaming (no halt yet).
        assert len(driver.rejections("servo_jp")) == 1

        big = start + np.array([0.08, 0, 0, 0, 0, 0, 0])
        driver.command(big)
        assert driver.wait_rejections(2, "servo_jp")[-1][0] == "step"
        assert _set(ros, "servo_step_limit", [0.1, 0.05, 0.005, 0.05, 0.05, 0.05, 0.05]).successful
        driver.command(big)
        driver.spin(0.3)
        assert driver.setpoint()[0] == pytest.approx(big[0], abs=1e-9)
    finally:  # the module's driver serves the next test as it was
        assert _set(ros, "servo_timeout", 0.1).successful
        assert _set(ros, "servo_step_limit",
                    list(MOCK_RAVEN_PARAMETERS["servo_step_limit"].default)).successful


def test_a_bad_safety_parameter_stops_the_driver_at_start_up(own_driver, start_process) -> None:
    for param in ("servo_timeout:=-1.0", "servo_step_limit:=[0.05, 0.05]",
                  "servo_step_limit:=[0.05, 0.05, 0.005, 0.05, 0.05, 0.05, 0.0]"):
        process = _start(start_process, param)
        assert process.process.wait(timeout=TIMEOUT) == 2, process.output()
        assert "servo_" in process.output()


def test_sigterm_ends_the_driver_cleanly(own_driver, ros, start_process) -> None:
    import signal

    driver = Driver(ros, _start(start_process))
    driver.process.process.send_signal(signal.SIGTERM)
    assert driver.process.process.wait(timeout=TIMEOUT) == 0, driver.process.output()
    assert "loop:" in driver.process.output()  # the loop stopped and reported, then shutdown


def _real_time_process(driver_pid: int) -> int:
    """The driver's real-time child (multiprocessing's resource tracker is its other child)."""
    from pathlib import Path

    children = Path(f"/proc/{driver_pid}/task/{driver_pid}/children").read_text().split()
    loops = [int(pid) for pid in children
             if b"resource_tracker" not in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert len(loops) == 1, children
    return loops[0]


def _gone(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat") as stat:  # a zombie waiting for its (new) parent counts
        return stat.read().rsplit(")", 1)[1].split()[0] == "Z"


def test_the_loop_runs_in_a_child_that_ends_with_the_driver_even_when_it_is_killed(
        own_driver, ros, start_process) -> None:
    import signal

    driver = Driver(ros, _start(start_process))
    loop = _real_time_process(driver.process.process.pid)
    assert ros.spin_until(lambda: "mock_raven_node_loop" in ros.node.get_node_names(), TIMEOUT)
    driver.process.process.send_signal(signal.SIGKILL)  # no chance to shut its child down
    assert driver.process.process.wait(timeout=TIMEOUT) == -signal.SIGKILL
    deadline = time.monotonic() + TIMEOUT
    while not _gone(loop) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _gone(loop), f"real-time process {loop} outlived the driver"
    gone_ns = time.time_ns()
    driver.spin(0.5)  # what was still on its way arrives; nothing newer
    last = driver.measured[-1].header.stamp
    assert last.sec * 1_000_000_000 + last.nanosec < gone_ns

"""The mock Raven II driver as its own process, talked to over DDS (loopback, own domain)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from raven_bridge.robot import joints

NAMES = list(joints.joint_names("left"))
HOME = np.array(joints.HOME)
STEP = np.array([0.1, 0.1, 0.005, 0.1, 0.1, 0.1, 0.1])
QUIET = ("noise_std:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",)
TIMEOUT = 20.0


def _start(start_process, *params: str):
    args = ["--ros-args", "-p", "arms:=['left']"]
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
        from rclpy.action import ActionClient
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger
        from suture_msgs.action import ExecuteTrajectory

        self.ros, self.process = ros, process
        self.action = ActionClient(ros.node, ExecuteTrajectory, "left/execute_trajectory")
        self.estop = ros.node.create_client(Trigger, "estop")
        self.reset = ros.node.create_client(Trigger, "estop_reset")
        self.servo = ros.node.create_publisher(JointState, "left/servo_jp", 10)
        self.measured: list = []
        ros.node.create_subscription(
            JointState, "left/measured_js", self.measured.append, 1000
        )
        self.feedback: list = []
        assert ros.spin_until(
            lambda: self.action.server_is_ready() and len(self.measured) > 10, TIMEOUT
        ), f"driver not up:\n{process.output()}"

    def send(self, trajectory):
        """Send a goal; return its goal handle (accepted) for :meth:`result`."""
        from suture_msgs.action import ExecuteTrajectory

        future = self.action.send_goal_async(
            ExecuteTrajectory.Goal(trajectory=trajectory),
            feedback_callback=lambda msg: self.feedback.append(msg.feedback),
        )
        self.ros.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        handle = future.result()
        assert handle is not None and handle.accepted
        return handle

    def result(self, handle, timeout: float = TIMEOUT):
        future = handle.get_result_async()
        self.ros.executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f"no result:\n{self.process.output()}"
        return future.result().result

    def run(self, trajectory):
        return self.result(self.send(trajectory))

    def trigger(self, client) -> None:
        from std_srvs.srv import Trigger

        assert client.wait_for_service(timeout_sec=TIMEOUT)
        assert self.ros.call(client, Trigger.Request(), TIMEOUT).success

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        self.ros.spin_until(lambda: time.monotonic() > deadline, seconds + 1.0)

    def position(self) -> np.ndarray:
        return np.array(self.measured[-1].position)

    def positions_during(self, seconds: float) -> np.ndarray:
        start = len(self.measured)
        self.spin(seconds)
        return np.array([m.position for m in self.measured[start:]])


@pytest.fixture
def quiet_driver(ros, start_process) -> Driver:
    """A noise-free driver that only succeeds once settled within 1e-6 of the goal."""
    return Driver(ros, _start(start_process, *QUIET, "goal_tolerance:=[1e-6, 1e-6, 1e-6, "
                                                     "1e-6, 1e-6, 1e-6, 1e-6]",
                              "servo_timeout:=0.1"))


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
    # measured_js keeps coming at a high rate (1 kHz nominal; loose bound for a busy machine).
    count = len(quiet_driver.measured)
    quiet_driver.spin(1.0)
    assert len(quiet_driver.measured) - count > 300


def test_each_bad_goal_aborts_with_its_reason_and_the_driver_carries_on(
    quiet_driver: Driver,
) -> None:
    from suture_msgs.action import ExecuteTrajectory as Action

    goal = Action.Goal
    too_high = HOME.copy()
    too_high[1] = joints.UPPER[1] + 0.05
    fast = HOME.copy()
    fast[0] += 0.5
    cases = [
        (_trajectory([(0.3, HOME)], names=NAMES[:6]), goal.INVALID_JOINTS, ["left_jaw2"]),
        (
            _trajectory([(0.3, HOME)], names=[n.replace("left", "right") for n in NAMES]),
            goal.INVALID_JOINTS, ["right_shoulder"],
        ),
        (_trajectory([(0.3, HOME), (3.0, too_high)]), goal.INVALID_GOAL, ["point 1", "left_elbow"]),
        (_trajectory([(0.1, fast)]), goal.INVALID_GOAL, ["left_shoulder", "limit"]),
        (
            _trajectory([(0.3, HOME), (0.3, HOME + STEP)]), goal.INVALID_GOAL,
            ["point 1", "not after point 0"],
        ),
        (_trajectory([]), goal.INVALID_GOAL, ["no points"]),
    ]
    old = _trajectory([(0.3, HOME)])
    old.header.stamp.sec = int(time.time()) - 10
    cases.append((old, goal.OLD_HEADER_TIMESTAMP, ["in the past"]))
    for trajectory, code, words in cases:
        result = quiet_driver.run(trajectory)
        assert result.error_code == code, result.error_string
        for word in words:
            assert word in result.error_string
    result = quiet_driver.run(_trajectory([(0.2, HOME + STEP)]))
    assert result.error_code == goal.SUCCESSFUL, result.error_string
    assert quiet_driver.process.process.poll() is None


def test_estop_halts_and_cancel_holds(quiet_driver: Driver) -> None:
    from suture_msgs.action import ExecuteTrajectory as Action

    driver = quiet_driver
    handle = driver.send(_trajectory([(1.0, HOME + STEP)]))
    driver.spin(0.3)
    driver.trigger(driver.estop)
    result = driver.result(handle)
    assert result.error_code == Action.Goal.ESTOPPED, result.error_string
    driver.spin(0.05)  # the measurement latency
    still = driver.positions_during(0.3)
    assert len(still) > 50
    np.testing.assert_array_equal(still, np.repeat(still[:1], len(still), axis=0))
    assert np.all(np.abs(still[0] - HOME) > 1e-3)  # it had moved, and stopped part-way
    refused = driver.run(_trajectory([(0.5, HOME)]))
    assert refused.error_code == Action.Goal.ESTOPPED
    assert "estop_reset" in refused.error_string

    driver.trigger(driver.reset)
    seen = len(driver.feedback)
    first = driver.send(_trajectory([(3.0, HOME)]))
    # Accepted is not yet executing: wait for the first goal's feedback before the second.
    assert driver.ros.spin_until(lambda: len(driver.feedback) > seen, timeout=TIMEOUT)
    second = driver.run(_trajectory([(3.0, HOME)]))
    assert second.error_code == Action.Goal.INVALID_GOAL
    assert "already executing" in second.error_string
    driver.spin(0.2)
    cancel = first.cancel_goal_async()
    driver.ros.executor.spin_until_future_complete(cancel, timeout_sec=TIMEOUT)
    result = driver.result(first)
    assert result.error_code == Action.Goal.CANCELED
    driver.spin(0.05)
    still = driver.positions_during(0.2)
    np.testing.assert_array_equal(still, np.repeat(still[:1], len(still), axis=0))


def test_the_servo_watchdog_stops_streamed_motion(quiet_driver: Driver) -> None:
    from sensor_msgs.msg import JointState

    driver = quiet_driver
    start = driver.position()
    for bad in (JointState(name=NAMES[:6], position=list(start[:6])),
                JointState(name=NAMES, position=list(start + 10.0))):
        driver.servo.publish(bad)
    driver.spin(0.1)
    np.testing.assert_allclose(driver.position(), start, atol=1e-12)
    assert "servo_jp ignored" in driver.process.output()
    command = JointState(name=NAMES)
    for k in range(40):  # 0.4 s of commands at 100 Hz moving the shoulder at 0.5 rad/s
        command.position = list(start + np.array([0.005 * (k + 1), 0, 0, 0, 0, 0, 0]))
        driver.servo.publish(command)
        driver.spin(0.01)
    last_command = command.position[0]
    moving = driver.position()
    assert moving[0] - start[0] > 0.1
    driver.spin(0.25)  # 0.1 s timeout + settling (10 ms time constant, 2 ms latency)
    still = driver.positions_during(0.3)
    np.testing.assert_allclose(still, np.repeat(still[:1], len(still), axis=0), atol=1e-9)
    assert still[0][0] <= last_command + 1e-9
    assert "holding position" in driver.process.output()


def test_measured_cp_is_the_fk_of_measured_js(ros, start_process) -> None:
    from geometry_msgs.msg import PoseStamped
    from scipy.spatial.transform import Rotation

    from raven_bridge.robot.kinematics import RavenArm

    driver = Driver(ros, _start(start_process, "state_rate:=100.0"))
    poses: list = []
    ros.node.create_subscription(PoseStamped, "left/measured_cp", poses.append, 100)
    driver.run(_trajectory([(0.3, HOME + STEP)]))
    driver.spin(0.2)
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

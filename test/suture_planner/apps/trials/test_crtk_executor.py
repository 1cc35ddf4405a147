"""--executor crtk against a real mock driver (one for the module): moves, the servo_jp stream,
what stops it (DISABLED, a tracking error, a stalled driver), what makes it wait (PAUSED, an
arm behind its commands), and joint names."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from std_msgs.msg import Header

from raven_bridge.robot.joints import HOME
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.servo_safety import DEFAULT_STEP_LIMIT
from suture_planner.apps.trials import crtk_executor
from suture_planner.apps.trials.outcome import TrialFailedError
from suture_planner.ros import conversions
from suture_planner.ros.crtk_client import CrtkArmClient

TIMEOUT = 20.0
QUIET = "noise_std:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"
BOUND = np.array([0.1, 0.1, 0.01, 0.2, 0.2, 0.2, 0.2])
LEAD = 0.8 * np.array(DEFAULT_STEP_LIMIT)  # the driver's default servo_step_limit


class Arms:
    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("crtk_executor_test", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clients = {arm: CrtkArmClient(self.node, arm, self.spin_until)
                        for arm in ("left", "right")}
        self.during_wait = lambda: None  # run by every wait (to act mid-stream)

    def spin_until(self, done, timeout: float) -> bool:
        from suture_planner.ros.ros_env import spin_until

        def done_and_act() -> bool:
            self.during_wait()
            return done()

        return spin_until(self.executor, done_and_act, timeout, step=0.005)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    from suture_planner.apps.trials.system import spawn

    log_path = tmp_path_factory.mktemp("crtk_executor") / "mock_raven_node.log"
    executable = (Path(__file__).resolve().parents[4] / "install" / "suture_planner" / "lib" /
                  "suture_planner" / "mock_raven_node")
    with open(log_path, "w") as log:
        driver = spawn([str(executable), "--ros-args", "-p", QUIET, "-p", "servo_timeout:=0.5"],
                       stdout=log,
                       stderr=subprocess.STDOUT)
        session = Arms()
        session.driver = driver
        try:
            for client in session.clients.values():
                assert client.connected(TIMEOUT), log_path.read_text()
                assert client.enable(TIMEOUT).ok and client.home(TIMEOUT).ok
            yield session
        finally:
            session.close()
            driver.send_signal(2)
            driver.wait(10)


def _trajectory(arm: str, goal: np.ndarray, seconds: float):
    """A joint trajectory from home to ``goal`` over ``seconds`` (21 samples, linear)."""
    kinematics = RavenArm(arm)
    path = np.linspace(HOME, goal, 21)
    times = np.linspace(0.0, seconds, 21)
    return conversions.joint_trajectory_msg(Header(), kinematics.joint_names, times, path)


def _home_both(arms: Arms) -> None:
    crtk_executor.move_arms(arms.clients, {arm: _trajectory(arm, np.array(HOME), 0.1)
                                           for arm in arms.clients}, "home")


def test_a_move_then_a_stream_reach_the_trajectory_end(arms: Arms) -> None:
    _home_both(arms)
    goal = np.array(HOME) + np.array([0.05, -0.05, 0.005, 0.1, 0.1, 0.05, -0.05])
    trajectories = {arm: _trajectory(arm, goal, 0.5) for arm in arms.clients}
    started = time.monotonic()
    crtk_executor.stream_arms(arms.clients, trajectories, "stream", dict.fromkeys(arms.clients,
                              BOUND), arms.spin_until)
    assert time.monotonic() - started >= 0.5
    arms.spin_until(lambda: False, 0.1)
    for client in arms.clients.values():
        np.testing.assert_allclose(client.measured.position, goal, atol=1e-4)


def test_a_paused_arm_makes_the_stream_wait_and_it_goes_on_after_resume(arms: Arms) -> None:
    _home_both(arms)
    goal = np.array(HOME) + np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    trajectories = {arm: _trajectory(arm, goal, 0.5) for arm in arms.clients}
    left = arms.clients["left"]
    t0 = time.monotonic()
    phases = {"paused": None}

    def act() -> None:
        now = time.monotonic()
        if phases["paused"] is None and now - t0 > 0.2:
            phases["paused"] = now
            left.send_state_command("pause")
        elif phases["paused"] and now - phases["paused"] > 0.5 and "resumed" not in phases:
            phases["resumed"] = now
            left.send_state_command("resume")

    arms.during_wait = act
    try:
        crtk_executor.stream_arms(arms.clients, trajectories, "stream",
                                  dict.fromkeys(arms.clients, BOUND), arms.spin_until)
    finally:
        arms.during_wait = lambda: None
    assert "resumed" in phases
    assert time.monotonic() - t0 > 0.5 + 0.5  # the pause added its time
    arms.spin_until(lambda: False, 0.1)
    np.testing.assert_allclose(left.measured.position, goal, atol=1e-4)


def test_a_disabled_arm_stops_the_stream_with_the_reason(arms: Arms) -> None:
    _home_both(arms)
    goal = np.array(HOME) + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    trajectories = {arm: _trajectory(arm, goal, 1.0) for arm in arms.clients}
    right = arms.clients["right"]
    t0 = time.monotonic()
    arms.during_wait = lambda: (time.monotonic() - t0 > 0.2 and right.state.state == "ENABLED"
                                and right.send_state_command("disable"))
    try:
        with pytest.raises(TrialFailedError, match="stream: the right arm became DISABLED"):
            crtk_executor.stream_arms(arms.clients, trajectories, "stream",
                                      dict.fromkeys(arms.clients, BOUND), arms.spin_until)
    finally:
        arms.during_wait = lambda: None
    assert right.enable(TIMEOUT).ok


def test_a_tracking_error_past_the_bound_stops_the_stream(arms: Arms) -> None:
    """An insertion twice as fast as the joint may go, for longer than the tracking window: the
    driver refuses the commands that run ahead past its step limit, the arm stays behind, and
    the stream stops."""
    _home_both(arms)
    goal = np.array(HOME) + np.array([0.0, 0.0, 0.15, 0.0, 0.0, 0.0, 0.0])  # 0.1 m/s
    trajectories = {arm: _trajectory(arm, goal, 1.5) for arm in arms.clients}
    with pytest.raises(TrialFailedError, match=r"_ins is .* from its commands of the last 1 s "
                                               r"\(tracking bound 0.01\)"):
        crtk_executor.stream_arms(arms.clients, trajectories, "stream",
                                  dict.fromkeys(arms.clients, BOUND), arms.spin_until)


def test_joint_names_other_than_the_ik_models_are_refused_naming_both(arms: Arms) -> None:
    right_names = list(RavenArm("right").joint_names)
    with pytest.raises(TrialFailedError) as refused:
        crtk_executor.check_joint_names("left", arms.clients["left"], right_names)
    message = str(refused.value)
    assert "left_shoulder" in message and "right_shoulder" in message


def test_a_stream_faster_than_the_arm_waits_for_its_setpoint(arms: Arms) -> None:
    """The insertion of the test above, paced by the setpoint: no command is refused as too far
    a step, the arm stays within the tracking bound and arrives, the clock having waited."""
    _home_both(arms)
    goal = np.array(HOME) + np.array([0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.0])  # 0.1 m/s
    trajectories = {arm: _trajectory(arm, goal, 0.4) for arm in arms.clients}
    held = crtk_executor.stream_arms(arms.clients, trajectories, "stream",
                                     dict.fromkeys(arms.clients, BOUND), arms.spin_until,
                                     lead=dict.fromkeys(arms.clients, LEAD))
    assert held > 0.2  # the joint goes at most half as fast as asked: about 0.4 s held
    arms.spin_until(lambda: False, 0.1)
    for client in arms.clients.values():
        np.testing.assert_allclose(client.measured.position, goal, atol=1e-4)


def _driver_processes(pid: int) -> list[int]:
    """The driver's process and its descendants (its real-time loop)."""
    found, frontier = [pid], [pid]
    while frontier:
        parent = frontier.pop()
        children = Path(f"/proc/{parent}/task/{parent}/children").read_text().split()
        found += [int(child) for child in children]
        frontier += [int(child) for child in children]
    return found


def test_a_stalled_driver_holds_the_stream_and_stops_it_after_the_hold_timeout(
        arms: Arms) -> None:
    _home_both(arms)
    goal = np.array(HOME) + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    trajectories = {arm: _trajectory(arm, goal, 2.0) for arm in arms.clients}
    processes = _driver_processes(arms.driver.pid)
    t0 = time.monotonic()
    stalled = []

    def stall() -> None:
        if not stalled and time.monotonic() - t0 > 0.2:
            stalled.append(time.monotonic())
            for pid in processes:
                os.kill(pid, signal.SIGSTOP)

    arms.during_wait = stall
    try:
        with pytest.raises(TrialFailedError, match=r"stream: the (left|right) arm's "
                           r"setpoint_js stayed further than .* behind its commands for 2 s"):
            crtk_executor.stream_arms(arms.clients, trajectories, "stream",
                                      dict.fromkeys(arms.clients, BOUND), arms.spin_until,
                                      lead=dict.fromkeys(arms.clients, LEAD))
    finally:
        arms.during_wait = lambda: None
        for pid in processes:
            os.kill(pid, signal.SIGCONT)
    # Held, not run ahead: the stream stopped within its lead of where the driver stalled.
    assert time.monotonic() - stalled[0] >= crtk_executor.HOLD_TIMEOUT
    assert arms.clients["left"].enable(TIMEOUT).ok

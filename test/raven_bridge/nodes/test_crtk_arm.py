"""The mock Raven II as a CRTK arm: its conformance, tried the way CRTK's Python client works.

One mock_raven_node (left arm, no sensor noise) and one raven_ik_node for the whole module.
The client (:class:`suture_planner.ros.crtk_client.CrtkArmClient`) uses reliable keep-last-10
endpoints, a latched state_command, and move waits that need a busy operating_state stamped
after the command, then an idle one. Tests run in file order and each one first puts the arm
in the state it needs.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from raven_bridge.robot import joints

NAMES = list(joints.joint_names("left"))
HOME = np.array(joints.HOME)
TIMEOUT = 20.0
QUIET = "noise_std:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


class Session:
    """A node of this test process, and the client side of the CRTK arm /left."""

    def __init__(self) -> None:
        import rclpy
        from crtk_msgs.msg import OperatingState, StringStamped
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Empty

        from suture_planner.ros.crtk_client import CRTK_QOS, CrtkArmClient

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("crtk_conformance", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.arm = CrtkArmClient(self.node, "/left", self.spin_until)
        self.states: list = []
        self.node.create_subscription(OperatingState, "/left/operating_state",
                                      self.states.append, CRTK_QOS)
        self.diagnostics: list = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics",
                                      lambda msg: self.diagnostics.extend(msg.status), 1000)
        self.poses: dict[str, list] = {"measured_cp": [], "setpoint_cp": []}
        for topic, store in self.poses.items():
            self.node.create_subscription(PoseStamped, f"/left/{topic}", store.append, CRTK_QOS)
        self.setpoints: list = []
        self.node.create_subscription(JointState, "/left/setpoint_js", self.setpoints.append,
                                      CRTK_QOS)
        self.publishers = {topic: self.node.create_publisher(kind, f"/left/{topic}", CRTK_QOS)
                           for topic, kind in (("servo_jr", JointState), ("move_jr", JointState),
                                               ("servo_cp", PoseStamped),
                                               ("move_cp", PoseStamped), ("hold", Empty),
                                               ("free", Empty))}
        self.raw_state_command = self.node.create_publisher(StringStamped,
                                                            "/left/state_command", CRTK_QOS)

    def spin_until(self, done, timeout: float) -> bool:
        from suture_planner.ros.ros_env import spin_until

        return spin_until(self.executor, done, timeout, step=0.01)

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() > deadline, seconds + 1.0)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    # ------------------------------------------------------------------ helpers
    def state(self) -> tuple[str, bool, bool]:
        s = self.arm.state
        return s.state, s.is_homed, s.is_busy

    def ready(self) -> None:
        """ENABLED, homed, idle (as a user makes it)."""
        if self.state()[0] == "PAUSED":
            self.arm.send_state_command("resume")
            assert self.spin_until(lambda: self.state()[0] == "ENABLED", TIMEOUT)
        if self.state()[:2] != ("ENABLED", True):
            assert self.arm.enable(TIMEOUT).ok, self.state()
            assert self.arm.home(TIMEOUT).ok, self.state()
        assert self.spin_until(lambda: not self.state()[2], TIMEOUT)

    def setpoint(self) -> np.ndarray:
        """The latest setpoint_js stamped from now on."""
        since = time.time_ns()
        assert self.spin_until(lambda: self.setpoints and _stamp_ns(self.setpoints[-1].header)
                               >= since, TIMEOUT), "no fresh setpoint_js"
        return np.array(self.setpoints[-1].position)

    def refusals(self, source: str) -> list[tuple[str, str]]:
        return [(dict((v.key, v.value) for v in s.values)["rule"], s.message)
                for s in self.diagnostics if s.name.endswith(f"left/{source}")]

    def refused(self, source: str, count_before: int) -> tuple[str, str]:
        """The first refusal of ``source`` after ``count_before`` of them."""
        assert self.spin_until(lambda: len(self.refusals(source)) > count_before, TIMEOUT), (
            f"no refusal of {source}")
        return self.refusals(source)[count_before]

    def joint_msg(self, positions, names=NAMES, age: float = 0.0):
        from sensor_msgs.msg import JointState

        msg = JointState(name=list(names), position=[float(v) for v in positions])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
            time.time_ns() - round(age * 1e9), 1_000_000_000)
        return msg

    def pose_msg(self, transform: np.ndarray, frame: str = "left_base"):
        from geometry_msgs.msg import PoseStamped

        from suture_planner.ros.conversions import poses_from_matrices

        msg = PoseStamped(pose=poses_from_matrices(transform)[0])
        msg.header.frame_id = frame
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        return msg


@pytest.fixture(scope="module")
def crtk(tmp_path_factory) -> Session:
    import subprocess

    from suture_planner.apps.trials.system import spawn

    logs = tmp_path_factory.mktemp("crtk_arm")
    processes = []
    for name, args in (("mock_raven_node", ["-p", "arms:=['left']", "-p", QUIET]),
                       ("raven_ik_node", [])):
        log = open(logs / f"{name}.log", "w")  # noqa: SIM115 - closed below
        executable = Path(__file__).resolve().parents[3] / "install" / "suture_planner" / \
            "lib" / "suture_planner" / name
        processes.append((spawn([str(executable), "--ros-args", *args], stdout=log,
                                stderr=subprocess.STDOUT), log))
    session = Session()
    try:
        assert session.arm.connected(TIMEOUT), (logs / "mock_raven_node.log").read_text()
        yield session
    finally:
        session.close()
        for process, log in processes:
            process.send_signal(2)
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            log.close()


# --- the state machine ---------------------------------------------------------------------------

def test_the_arm_starts_disabled_and_not_homed_and_refuses_motion(crtk: Session) -> None:
    assert crtk.state() == ("DISABLED", False, False)
    before = len(crtk.refusals("move_jp"))
    start = crtk.setpoint()
    crtk.arm._move_jp.publish(crtk.joint_msg(HOME + 0.05))
    rule, reason = crtk.refused("move_jp", before)
    assert rule == "state" and "DISABLED" in reason
    before = len(crtk.refusals("servo_jp"))
    crtk.arm.servo_jp(NAMES, start + 0.01)
    rule, reason = crtk.refused("servo_jp", before)
    assert rule == "state"
    np.testing.assert_array_equal(crtk.setpoint(), start)
    assert crtk.state() == ("DISABLED", False, False)


def test_enable_then_home_with_busy_while_it_moves(crtk: Session) -> None:
    assert crtk.arm.enable(TIMEOUT).ok
    assert crtk.state() == ("ENABLED", False, False)
    before = len(crtk.refusals("move_jp"))
    crtk.arm._move_jp.publish(crtk.joint_msg(HOME))
    rule, reason = crtk.refused("move_jp", before)
    assert rule == "state" and "not homed" in reason
    since = time.time_ns()
    assert crtk.arm.home(TIMEOUT).ok
    busy = [s for s in crtk.states if s.is_busy and _stamp_ns(s.header) >= since]
    assert busy and not busy[0].is_homed  # homed only once the home move arrived
    assert crtk.state() == ("ENABLED", True, False)
    np.testing.assert_allclose(crtk.setpoint(), HOME, atol=1e-12)


def test_an_unknown_state_command_changes_nothing(crtk: Session) -> None:
    from crtk_msgs.msg import StringStamped

    crtk.ready()
    before = len(crtk.refusals("state_command"))
    crtk.raw_state_command.publish(StringStamped(string="power_on"))
    _rule, reason = crtk.refused("state_command", before)
    assert "'power_on'" in reason
    assert all(word in reason for word in ("enable", "disable", "home", "unhome", "pause",
                                           "resume"))
    assert crtk.state() == ("ENABLED", True, False)


def test_move_jp_is_busy_until_it_arrives(crtk: Session) -> None:
    crtk.ready()
    goal = HOME.copy()
    goal[0] += 0.05
    since = time.time_ns()
    assert crtk.arm.move_jp(NAMES, goal, TIMEOUT).ok

    def busy_then_idle() -> bool:
        busy = [_stamp_ns(s.header) for s in crtk.states
                if s.is_busy and _stamp_ns(s.header) >= since]
        return bool(busy) and any(not s.is_busy and _stamp_ns(s.header) > busy[0]
                                  for s in crtk.states)

    assert crtk.spin_until(busy_then_idle, TIMEOUT)  # as this second subscriber saw it too
    crtk.spin(0.1)  # the arm closes the lag behind its setpoint (time constant 10 ms)
    np.testing.assert_allclose(np.array(crtk.arm.measured.position), goal, atol=1e-3)


def test_a_move_to_where_the_arm_is_is_busy_then_idle(crtk: Session) -> None:
    """The move ends within a loop period, but a client still sees busy, then idle."""
    crtk.ready()
    for _ in range(3):
        assert crtk.arm.move_jp(NAMES, crtk.setpoint(), TIMEOUT).ok


def test_move_jr_moves_relative_to_the_setpoint(crtk: Session) -> None:
    crtk.ready()
    start = crtk.setpoint()
    step = np.array([-0.05, 0.02, 0.0, 0.1, 0.0, 0.0, 0.0])
    since = time.time_ns()
    crtk.publishers["move_jr"].publish(crtk.joint_msg(step))
    assert crtk.spin_until(lambda: any(s.is_busy and _stamp_ns(s.header) >= since
                                       for s in crtk.states), TIMEOUT)
    assert crtk.spin_until(lambda: not crtk.state()[2], TIMEOUT)
    np.testing.assert_allclose(crtk.setpoint(), start + step, atol=1e-12)


def test_pause_holds_and_refuses_motion_until_resume(crtk: Session) -> None:
    crtk.ready()
    goal = HOME.copy()
    goal[1] += 0.3  # about 0.6 s
    crtk.arm._move_jp.publish(crtk.joint_msg(goal))
    assert crtk.spin_until(lambda: crtk.state()[2], TIMEOUT)
    crtk.arm.send_state_command("pause")
    assert crtk.spin_until(lambda: crtk.state() == ("PAUSED", True, False), TIMEOUT)
    held = crtk.setpoint()
    crtk.spin(0.1)
    np.testing.assert_array_equal(crtk.setpoint(), held)
    assert held[1] < goal[1]
    before = len(crtk.refusals("move_jp"))
    crtk.arm._move_jp.publish(crtk.joint_msg(goal))
    rule, reason = crtk.refused("move_jp", before)
    assert rule == "state" and "PAUSED" in reason
    crtk.arm.send_state_command("resume")
    assert crtk.spin_until(lambda: crtk.state() == ("ENABLED", True, False), TIMEOUT)


def test_unhome_refuses_motion_and_disable_stops_a_move(crtk: Session) -> None:
    crtk.ready()
    crtk.arm.send_state_command("unhome")
    assert crtk.spin_until(lambda: crtk.state() == ("ENABLED", False, False), TIMEOUT)
    before = len(crtk.refusals("move_jp"))
    crtk.arm._move_jp.publish(crtk.joint_msg(HOME))
    assert "not homed" in crtk.refused("move_jp", before)[1]
    assert crtk.arm.home(TIMEOUT).ok
    goal = crtk.setpoint()
    goal[0] += 0.3
    crtk.arm._move_jp.publish(crtk.joint_msg(goal))
    assert crtk.spin_until(lambda: crtk.state()[2], TIMEOUT)
    crtk.arm.send_state_command("disable")
    assert crtk.spin_until(lambda: crtk.state() == ("DISABLED", True, False), TIMEOUT)
    held = crtk.setpoint()
    crtk.spin(0.1)
    np.testing.assert_array_equal(crtk.setpoint(), held)
    assert held[0] < goal[0]


# --- commands ------------------------------------------------------------------------------------

def test_servo_jr_steps_from_the_setpoint(crtk: Session) -> None:
    crtk.ready()
    start = crtk.setpoint()
    step = np.array([0.01, 0.0, 0.001, 0.0, -0.01, 0.0, 0.0])
    crtk.publishers["servo_jr"].publish(crtk.joint_msg(step))
    assert crtk.spin_until(lambda: np.allclose(crtk.setpoint(), start + step, atol=1e-9),
                           TIMEOUT)


@pytest.mark.parametrize(("source", "positions", "rule"), [
    ("servo_jp", [math.nan, 1.5, 0.4, 0.0, 0.0, 0.7, 0.7], "not_finite"),
    ("servo_jp", [0.5, 1.5, 0.4], "field_count"),
    ("servo_jp", [0.5, 1.5, 0.4, 0.0, 0.0, 0.7], "joint_names"),
    ("servo_jp", [0.5, 1.5, 0.9, 0.0, 0.0, 0.7, 0.7], "joint_limits"),
    ("servo_jp", "far", "step"),
    ("move_jp", [0.5, 1.5, 0.4, 0.0, math.inf, 0.7, 0.7], "not_finite"),
    ("move_jp", [0.5, 1.5, 0.4, 0.0, 0.0, 0.7], "field_count"),
    ("move_jp", [2.0, 1.5, 0.4, 0.0, 0.0, 0.7, 0.7], "joint_limits"),
    ("move_jp", "stale", "stale"),
    ("move_jr", [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0], "joint_limits"),
])
def test_a_bad_command_is_refused_and_changes_nothing(crtk: Session, source, positions,
                                                      rule) -> None:
    crtk.ready()
    crtk.spin(0.15)  # a stream before has ended: the watchdog holds the arm where it is
    start = crtk.setpoint()
    age = 0.0
    if positions == "far":
        positions = start + np.array([0.2, 0, 0, 0, 0, 0, 0])
    elif positions == "stale":
        positions, age = start, 1.5
    names = [] if rule == "field_count" else NAMES[:len(positions)]
    msg = crtk.joint_msg(positions, names, age)
    publisher = crtk.arm._servo_jp if source == "servo_jp" else (
        crtk.arm._move_jp if source == "move_jp" else crtk.publishers[source])
    before = len(crtk.refusals(source))
    publisher.publish(msg)
    got, reason = crtk.refused(source, before)
    assert got == rule, reason
    crtk.spin(0.05)
    np.testing.assert_array_equal(crtk.setpoint(), start)
    assert crtk.state() == ("ENABLED", True, False)


def test_move_cp_reaches_a_pose_and_refuses_one_out_of_reach(crtk: Session) -> None:
    from raven_bridge.robot.kinematics import RavenArm

    crtk.ready()
    arm = RavenArm("left")
    goal = HOME + np.array([0.1, -0.1, 0.02, 0.2, 0.1, 0.0, 0.0])
    since = time.time_ns()
    crtk.publishers["move_cp"].publish(crtk.pose_msg(arm.fk(goal)))
    assert crtk.spin_until(lambda: any(s.is_busy and _stamp_ns(s.header) >= since
                                       for s in crtk.states), TIMEOUT)
    assert crtk.spin_until(lambda: not crtk.state()[2], TIMEOUT)
    reached = arm.fk(crtk.setpoint())
    np.testing.assert_allclose(reached[:3, 3], arm.fk(goal)[:3, 3], atol=1e-6)
    far = arm.fk(goal)
    far[:3, 3] *= 10.0  # metres away from the remote centre
    before = len(crtk.refusals("move_cp"))
    crtk.publishers["move_cp"].publish(crtk.pose_msg(far))
    rule, reason = crtk.refused("move_cp", before)
    assert rule == "unreachable" and "IK" in reason
    wrong_frame = crtk.pose_msg(arm.fk(goal), frame="raven_base")
    before = len(crtk.refusals("servo_cp"))
    crtk.publishers["servo_cp"].publish(wrong_frame)
    rule, reason = crtk.refused("servo_cp", before)
    assert rule == "frame" and "left_base" in reason


def test_servo_cp_follows_a_small_step(crtk: Session) -> None:
    from raven_bridge.robot.kinematics import RavenArm

    crtk.ready()
    arm = RavenArm("left")
    start = crtk.setpoint()
    target = arm.fk(start)
    target[:3, 3] += [0.001, 0.0, 0.0]
    crtk.publishers["servo_cp"].publish(crtk.pose_msg(target))
    assert crtk.spin_until(lambda: np.allclose(arm.fk(crtk.setpoint())[:3, 3], target[:3, 3],
                                               atol=1e-6), TIMEOUT)


def test_hold_stops_a_move_and_the_arm_stays_enabled(crtk: Session) -> None:
    from std_msgs.msg import Empty

    crtk.ready()
    goal = crtk.setpoint()
    goal[0] -= 0.3
    crtk.arm._move_jp.publish(crtk.joint_msg(goal))
    assert crtk.spin_until(lambda: crtk.state()[2], TIMEOUT)
    crtk.publishers["hold"].publish(Empty())
    assert crtk.spin_until(lambda: crtk.state() == ("ENABLED", True, False), TIMEOUT)
    held = crtk.setpoint()
    crtk.spin(0.1)
    np.testing.assert_array_equal(crtk.setpoint(), held)


# --- what the arm shows --------------------------------------------------------------------------

def test_frames_are_the_arm_base_and_units_are_si(crtk: Session) -> None:
    crtk.spin(0.05)
    for topic, poses in crtk.poses.items():
        assert poses and poses[-1].header.frame_id == "left_base", topic
        p = poses[-1].pose.position
        assert 0.0 < math.dist((0, 0, 0), (p.x, p.y, p.z)) < 0.6, (topic, p)  # metres
    assert crtk.arm.state.header.frame_id == "left_base"
    assert 0.23 <= crtk.arm.measured.position[2] <= 0.56  # the insertion in m


def test_measured_js_comes_at_1_khz_and_the_state_at_a_steady_rate(crtk: Session) -> None:
    crtk.ready()
    count = len(crtk.states)
    stamps = []
    crtk.node.create_subscription(type(crtk.arm.measured), "/left/measured_js",
                                  lambda msg: stamps.append(_stamp_ns(msg.header)), 1000)
    # A new subscription is discovered first: wait until it has 1.2 s of stamps.
    assert crtk.spin_until(lambda: len(stamps) > 2 and (max(stamps) - min(stamps)) > 1.2e9,
                           TIMEOUT)
    # Published every loop period (1 ms); a late wake-up on a loaded machine publishes once for
    # the periods it caught up with, so only "well above the 100 Hz state rate" is asserted
    # here (bench/crtk_conformance.py measures the rate).
    span = (max(stamps) - min(stamps)) * 1e-9
    assert span > 1.0 and len(stamps) / span > 200.0
    assert len(crtk.states) > count  # republished without a change


def test_qos_matches_the_crtk_clients(crtk: Session) -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    (state,) = crtk.node.get_publishers_info_by_topic("/left/operating_state")
    assert state.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert state.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    for topic in ("measured_js", "setpoint_js", "measured_cp", "setpoint_cp"):
        (info,) = crtk.node.get_publishers_info_by_topic(f"/left/{topic}")
        assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE, topic
    for topic in ("state_command", "servo_jp", "servo_jr", "move_jp", "move_jr", "servo_cp",
                  "move_cp", "hold", "free"):
        subscribers = crtk.node.get_subscriptions_info_by_topic(f"/left/{topic}")
        assert [s.qos_profile.reliability for s in subscribers
                if s.node_name == "mock_raven_node_loop"] == [ReliabilityPolicy.RELIABLE], topic
    # The client's latched state_command reaches the arm (a transient-local writer matches a
    # volatile reader), and no command of an earlier client is replayed to it.
    assert crtk.node.count_subscribers("/left/state_command") >= 1


def test_forward_and_inverse_kinematics_services(crtk: Session) -> None:
    from crtk_msgs.srv import QueryForwardKinematics, QueryInverseKinematics

    fk = crtk.node.create_client(QueryForwardKinematics, "/left/forward_kinematics")
    ik = crtk.node.create_client(QueryInverseKinematics, "/left/inverse_kinematics")
    for client in (fk, ik):
        assert client.wait_for_service(timeout_sec=TIMEOUT)

    def call(client, request):
        future = client.call_async(request)
        assert crtk.spin_until(future.done, TIMEOUT)
        return future.result()

    q = HOME + np.array([0.1, 0.05, 0.01, 0.3, -0.2, 0.0, 0.0])
    forward = call(fk, QueryForwardKinematics.Request(jp=q.tolist()))
    assert forward.result, forward.message
    inverse = call(ik, QueryInverseKinematics.Request(cp=forward.cp, jp=HOME.tolist()))
    assert inverse.result, inverse.message
    np.testing.assert_allclose(inverse.jp, q, atol=1e-6)
    bad = call(fk, QueryForwardKinematics.Request(jp=[0.1, 0.2]))
    assert not bad.result and "jp" in bad.message
    forward.cp.position.z += 5.0
    far = call(ik, QueryInverseKinematics.Request(cp=forward.cp))
    assert not far.result and "no solution" in far.message


# --- last: the e-stop (commands stamped before it are refused from then on) -------------

def test_the_estop_disables_and_enable_waits_for_the_reset(crtk: Session) -> None:
    from std_srvs.srv import Trigger

    crtk.ready()
    estop = crtk.node.create_client(Trigger, "/estop")
    reset = crtk.node.create_client(Trigger, "/estop_reset")
    for client in (estop, reset):
        assert client.wait_for_service(timeout_sec=TIMEOUT)

    def call(client) -> None:
        future = client.call_async(Trigger.Request())
        assert crtk.spin_until(future.done, TIMEOUT) and future.result().success

    call(estop)
    assert crtk.spin_until(lambda: crtk.state()[0] == "DISABLED", TIMEOUT)
    before = len(crtk.refusals("state_command"))
    crtk.arm.send_state_command("enable")
    assert "e-stop" in crtk.refused("state_command", before)[1]
    assert crtk.state()[0] == "DISABLED"
    call(reset)
    assert crtk.arm.enable(TIMEOUT).ok


def test_the_grasp_device_moves_only_the_opening(crtk: Session) -> None:
    from sensor_msgs.msg import JointState

    from raven_bridge.robot.joints import grasp_opening, grasp_yaw
    from suture_planner.ros.crtk_client import CRTK_QOS

    crtk.ready()
    grasp_states: list = []
    crtk.node.create_subscription(JointState, "/left/jaw/measured_js", grasp_states.append,
                                  CRTK_QOS)
    move, servo = (crtk.node.create_publisher(JointState, f"/left/jaw/{kind}", CRTK_QOS)
                   for kind in ("move_jp", "servo_jp"))
    start = crtk.setpoint()
    opening = grasp_opening(start[5], start[6]) + 0.2
    since = time.time_ns()
    move.publish(crtk.joint_msg([opening], names=["left_grasp"]))
    assert crtk.spin_until(lambda: any(s.is_busy and _stamp_ns(s.header) >= since
                                       for s in crtk.states), TIMEOUT)
    assert crtk.spin_until(lambda: not crtk.state()[2], TIMEOUT)
    moved = crtk.setpoint()
    np.testing.assert_allclose(moved[:5], start[:5], atol=1e-12)  # the other joints stay
    assert grasp_opening(moved[5], moved[6]) == pytest.approx(opening, abs=1e-9)
    assert grasp_yaw(moved[5], moved[6]) == pytest.approx(grasp_yaw(start[5], start[6]),
                                                          abs=1e-9)
    assert crtk.spin_until(lambda: grasp_states and _stamp_ns(grasp_states[-1].header) > since
                           and abs(grasp_states[-1].position[0] - opening) < 1e-3, TIMEOUT)
    assert list(grasp_states[-1].name) == ["left_grasp"]
    # servo_jp: a streamed opening, under the arm's step limit.
    count = len(crtk.refusals("jaw/servo_jp"))
    servo.publish(crtk.joint_msg([opening - 0.04], names=["left_grasp"]))
    # (within the watchdog's hold, 0.1 s after it, which puts the setpoint where the arm is)
    assert crtk.spin_until(lambda: abs(grasp_opening(*crtk.setpoint()[5:]) - (opening - 0.04))
                           < 1e-4, TIMEOUT)
    servo.publish(crtk.joint_msg([opening + 1.0], names=["left_grasp"]))
    assert crtk.refused("jaw/servo_jp", count)[0] == "step"
    servo.publish(crtk.joint_msg([opening, 0.0], names=["left_grasp", "left_jaw1"]))
    rule, reason = crtk.refused("jaw/servo_jp", count + 1)
    assert rule == "names" and "left_grasp" in reason
    # Not moved by the refused ones (the watchdog's hold, 0.1 s after the last accepted one,
    # puts the setpoint where the arm is: micro-radians behind it).
    assert grasp_opening(*crtk.setpoint()[5:]) == pytest.approx(opening - 0.04, abs=1e-4)

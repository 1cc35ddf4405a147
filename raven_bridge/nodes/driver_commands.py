"""The CRTK commands of each mock arm, in the driver's real-time process.

Per arm, under its namespace (the arm's name or parameter crtk_namespaces; docs/crtk.md), every
subscription reliable and volatile (depth
:data:`~suture_planner.ros.contract.COMMAND_QOS_DEPTH`):

* ``state_command`` (crtk_msgs/StringStamped): enable, disable, home, unhome, pause, resume
  (:mod:`raven_bridge.robot.crtk_state`); ``home`` moves to the home pose (busy meanwhile);
* ``servo_jp`` / ``servo_jr`` (sensor_msgs/JointState): a streamed target, absolute or relative
  to the setpoint, under the rules of :mod:`raven_bridge.robot.servo_safety`;
* ``move_jp`` / ``move_jr`` (sensor_msgs/JointState): a goal reached on an interpolated move
  within the speed and acceleration limits (:mod:`raven_bridge.robot.joint_moves`), busy from
  the command until arrival;
* ``servo_cp`` / ``move_cp`` (geometry_msgs/PoseStamped, the tool in ``<arm>_base``, m): the
  same through the Raven II IK, seeded with the setpoint; refused when out of reach;
* ``hold`` and ``free`` (std_msgs/Empty): stop where the arm is. The simulated arm has no
  gravity and nobody pushes it, so ``free`` holds too;
* the grasp device, under ``<namespace>/<grasp_namespace>/`` (``jaw``, or the Raven's
  ``grasp1``): ``servo_jp`` / ``move_jp`` of its one joint ``<arm>_grasp``, the opening
  jaw1 + jaw2 (rad). The jaws take that opening at the arm's grasp yaw; the other joints keep
  the target they had, and the command then follows the arm's own servo_jp / move_jp rules.

Motion is refused unless the arm is ENABLED and homed, not e-stopped, the loop runs and no
move or goal runs; a streamed command stamped before the last move, hold or stopping state
command was accepted is refused as ``superseded`` (a command that was late on the way must not
undo a later one); each refusal goes to /diagnostics with its rule and reason.
"""

from __future__ import annotations

import re
import time
from collections import deque

import numpy as np
from crtk_msgs.msg import StringStamped
from geometry_msgs.msg import PoseStamped
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty

from raven_bridge.nodes.driver_loop import DriverArm
from raven_bridge.robot.crtk_state import Action
from raven_bridge.robot.joint_moves import joint_move
from raven_bridge.robot.joints import grasp_joint_name, with_grasp_opening
from raven_bridge.robot.kinematics import RavenArm
from raven_bridge.robot.servo_safety import (
    ServoCommand,
    ServoRejectedError,
    check_move_command,
    check_servo_command,
)
from raven_bridge.robot.trajectory_checks import ErrorCode
from suture_planner.ros import contract

QUATERNION_TOLERANCE = 1e-6
"""Largest | |q| - 1 | of a Cartesian command's orientation."""


NAMESPACE_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def crtk_namespaces(values: dict) -> dict[str, str]:
    """Arm -> the namespace of its CRTK topics (parameter crtk_namespaces); ValueError names
    the parameter and the reason."""
    names = list(values["crtk_namespaces"])
    arms = list(values["arms"])
    if names == [""]:
        return {arm: arm for arm in arms}
    if len(names) != len(arms) or len(set(names)) != len(names) or not all(
            NAMESPACE_PATTERN.fullmatch(name) for name in names):
        raise ValueError(f"parameter crtk_namespaces: needs one distinct name (a letter, then "
                         f"letters, digits or _) per arm {arms}, or [''], got {names}")
    return dict(zip(arms, names, strict=True))


def grasp_namespace(values: dict) -> str:
    """The grasp device's namespace under each arm's (parameter grasp_namespace); ValueError
    names the parameter and the reason."""
    name = values["grasp_namespace"]
    if not NAMESPACE_PATTERN.fullmatch(name):
        raise ValueError(f"parameter grasp_namespace: needs a name (a letter, then letters, "
                         f"digits or _), got {name!r}")
    return name


def _seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def pose_matrix(msg: PoseStamped) -> np.ndarray:
    """The 4x4 transform of a PoseStamped (m), or ServoRejectedError naming the bad field."""
    p, o = msg.pose.position, msg.pose.orientation
    values = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w], dtype=float)
    if not np.all(np.isfinite(values)):
        raise ServoRejectedError("not_finite", f"pose has a non-finite value: {values.tolist()}")
    norm = float(np.linalg.norm(values[3:]))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise ServoRejectedError("quaternion", f"pose.orientation has norm {norm:.9g}, not 1")
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_quat(values[3:]).as_matrix()
    transform[:3, 3] = values[:3]
    return transform


class CrtkCommands:
    """The command subscriptions of every arm of a :class:`~raven_bridge.nodes.
    driver_realtime.RealtimeNode` and the moves they start."""

    def __init__(self, node) -> None:
        self._node = node
        self._moves: dict[str, str] = {}
        """Arm -> the command whose move runs (home, move_jp, ...)."""
        self._started: set[str] = set()
        """Arms whose move started since their operating state was last published: it is
        published busy once however short the move (a client waits for that busy)."""
        self._ended: deque[tuple[str, str, str]] = deque(maxlen=100)
        """(arm, command, reason) of moves that ended short, for the status timer to report."""
        self._superseded_at = dict.fromkeys(node.arms, 0.0)
        """Arm -> when (system time, s) its last move, hold or stopping state command was
        accepted: streamed commands stamped before are refused."""
        self._ik = {name: RavenArm(name) for name in node.arms}  # this thread's own scratch
        depth = contract.COMMAND_QOS_DEPTH
        for name, arm in node.arms.items():
            def subscribe(kind, topic, callback, arm=arm, namespace=node.namespaces[name]):
                node.create_subscription(kind, f"{namespace}/{topic}",
                                         lambda msg: callback(arm, msg), depth)

            subscribe(StringStamped, contract.STATE_COMMAND_TOPIC, self.on_state_command)
            subscribe(JointState, "servo_jp", lambda a, m: node.on_servo(a, m))
            subscribe(JointState, "servo_jr", lambda a, m: node.on_servo(a, m, relative=True))
            subscribe(JointState, "move_jp", lambda a, m: self.on_move(a, m, "move_jp"))
            subscribe(JointState, "move_jr", lambda a, m: self.on_move(a, m, "move_jr"))
            subscribe(PoseStamped, "servo_cp", lambda a, m: self.on_cartesian(a, m, "servo_cp"))
            subscribe(PoseStamped, "move_cp", lambda a, m: self.on_cartesian(a, m, "move_cp"))
            subscribe(Empty, contract.HOLD_TOPIC, lambda a, m: self.on_hold(a, "hold"))
            subscribe(Empty, contract.FREE_TOPIC, lambda a, m: self.on_hold(a, "free"))
            for kind in ("servo_jp", "move_jp"):
                subscribe(JointState, f"{node.grasp_namespace}/{kind}",
                          lambda a, m, k=kind: self.on_grasp(a, m, k))

    # ------------------------------------------------------------------ state
    def on_state_command(self, arm: DriverArm, msg: StringStamped) -> None:
        node, word = self._node, msg.string
        with node.lock:
            state = node.crtk[arm.name]
            if node.loop.failure:
                state.fault()
            if word == "home" and arm.sim.busy:
                result = None
                reason = "home refused: the arm executes a move or trajectory; send hold first"
            else:
                result = state.command(word, arm.sim.estopped)
                reason = result.reason
            if result is not None and result.ok:
                if result.action is Action.STOP:
                    self._stop(arm, f"the arm was sent {word}")
                elif result.action is Action.HOME:
                    self._start_move(arm, arm.kinematics.home, "home")
        node.publish_states()
        if result is None or not result.ok:
            node.status.refuse(arm.name, contract.STATE_COMMAND_TOPIC, "state_command", reason)
        else:
            node.get_logger().info(f"{arm.name}: {word} -> {state.state.value}, homed "
                                   f"{state.homed}")

    # ------------------------------------------------------------------ moves
    def on_move(self, arm: DriverArm, msg: JointState, source: str) -> None:
        node = self._node
        command = ServoCommand(list(msg.name), msg.position, msg.velocity, msg.effort,
                               _seconds(msg.header.stamp))
        try:
            with node.lock:
                refusal = node.motion_refusal(arm, streamed=False)
                if refusal is not None:
                    raise refusal
                goal = check_move_command(command, arm.limits, arm.sim.setpoint, time.time(),
                                          node.estopped_at, relative=source == "move_jr")
                self._start_move(arm, goal, source)
        except ServoRejectedError as error:
            node.status.refuse(arm.name, source, error.rule, str(error))
            return
        node.publish_states()

    def on_cartesian(self, arm: DriverArm, msg: PoseStamped, source: str) -> None:
        """servo_cp / move_cp: the tool pose in the arm's base frame, through the IK."""
        node = self._node
        try:
            frame = msg.header.frame_id
            base = contract.ARM_BASE_FRAMES[arm.name]
            if frame not in ("", base):
                raise ServoRejectedError("frame", f"header.frame_id is {frame!r}; {source} "
                                                  f"takes poses in {base!r}")
            target = pose_matrix(msg)
            with node.lock:
                seed = arm.sim.setpoint.copy()
            solved = self._ik[arm.name].ik(target, q_seed=seed)
            if not solved.ok:
                raise ServoRejectedError("unreachable", f"no IK solution ({solved.reason.value}, "
                                                        f"{solved.position_error * 1e3:.3g} mm "
                                                        "from the pose)")
            command = ServoCommand([], solved.q, [], [], _seconds(msg.header.stamp))
            with node.lock:
                refusal = node.motion_refusal(arm, streamed=source == "servo_cp")
                if refusal is not None:
                    raise refusal
                if source == "servo_cp":
                    arm.sim.servo(check_servo_command(
                        command, arm.limits, arm.servo_limits, arm.sim.setpoint, time.time(),
                        node.estopped_at))
                else:
                    self._start_move(arm, check_move_command(
                        command, arm.limits, arm.sim.setpoint, time.time(), node.estopped_at),
                        source)
        except ServoRejectedError as error:
            node.status.refuse(arm.name, source, error.rule, str(error))
            return
        node.publish_states()

    def on_grasp(self, arm: DriverArm, msg: JointState, kind: str) -> None:
        """The grasp device's servo_jp / move_jp: the arm's command with only the jaws moved."""
        node = self._node
        source = f"{node.grasp_namespace}/{kind}"
        joint = grasp_joint_name(arm.name)
        if list(msg.name) != [joint] or len(msg.position) != 1:
            node.status.refuse(arm.name, source, "names", f"takes one joint [{joint!r}], got "
                               f"name {list(msg.name)} and {len(msg.position)} positions")
            return
        with node.lock:
            target = arm.sim.servo_target if kind == "servo_jp" else arm.sim.setpoint
        command = JointState(header=msg.header, name=list(arm.kinematics.joint_names),
                             position=with_grasp_opening(target, msg.position[0]).tolist())
        if kind == "servo_jp":
            node.on_servo(arm, command, source=source)
        else:
            self.on_move(arm, command, source)

    def on_hold(self, arm: DriverArm, source: str) -> None:
        """hold / free: stop any move, stream or goal; the arm stays where it is."""
        with self._node.lock:
            self._stop(arm, f"the arm was sent {source}")
        self._node.publish_states()

    def superseded_at(self, arm: str) -> float:
        """When the arm's last move, hold or stopping state command was accepted (s)."""
        return self._superseded_at[arm]

    def _start_move(self, arm: DriverArm, goal: np.ndarray, source: str) -> None:
        """Start the interpolated move to ``goal`` (under the lock)."""
        self._superseded_at[arm.name] = time.time()
        kinematics = arm.kinematics
        arm.sim.start_path(joint_move(arm.sim.setpoint, goal, kinematics.velocity_limit,
                                      kinematics.acceleration_limit))
        self._moves[arm.name] = source
        self._started.add(arm.name)
        self._node.states.write(arm.name, arm.sim)

    def take_started(self, arm: str) -> bool:
        """Whether a move of ``arm`` started since the last call (under the lock)."""
        started = arm in self._started
        self._started.discard(arm)
        return started

    def _stop(self, arm: DriverArm, why: str) -> None:
        """Hold ``arm`` where it is; a running goal ends CANCELED with ``why`` (under the lock)."""
        self._superseded_at[arm.name] = time.time()
        self._moves.pop(arm.name, None)
        arm.sim.stop(ErrorCode.CANCELED, why)
        self._node.states.write(arm.name, arm.sim)

    def end_moves(self) -> None:
        """Notice moves that ended (under the lock, after each loop step): a home move that
        arrived homes the arm."""
        for name in [name for name in self._moves if not self._node.arms[name].sim.busy]:
            source = self._moves.pop(name)
            outcome = self._node.arms[name].sim.outcome
            success = outcome is None or outcome.code is ErrorCode.SUCCESSFUL
            if source == "home":
                self._node.crtk[name].homing_ended(success)
            if not success:
                self._ended.append((name, source, outcome.message))

    def cancel_moves(self) -> None:
        """Forget every running move (the e-stop has halted the arms; under the lock)."""
        self._moves.clear()

    def report_ended(self) -> None:
        """Report moves that ended short on /diagnostics (outside the lock)."""
        while self._ended:
            name, source, reason = self._ended.popleft()
            self._node.status.refuse(name, source, "move_failed", reason)

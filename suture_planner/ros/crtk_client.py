"""A client of one CRTK arm, written the way CRTK's Python client works (docs/crtk.md).

Reliable keep-last-10 publishers and subscribers, a latched (transient local) state command,
and waits that need evidence: ``enable`` waits for ENABLED, ``home`` for homed and not busy, a
move for a busy ``operating_state`` stamped after the command and then for one not busy. The
client never spins by itself: every wait takes the caller's ``spin_until(done, timeout)``, so
the trial runner keeps its own executor, signals and watched processes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from crtk_msgs.msg import OperatingState, StringStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

#: The CRTK client's defaults: reliable, keep last 10.
CRTK_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
#: Its state_command publisher: latched.
CRTK_LATCHED_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)

HOME_QUIET_NS = 1_000_000_000
"""An arm homed and idle this long (ns) after ``home`` with no busy seen counts as homed."""

#: For measured_js: the newest sample only.
LATEST_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE)

SpinUntil = Callable[[Callable[[], bool], float], bool]
"""spin_until(done, timeout): spin until done() (True) or the timeout (False)."""


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _now_msg(msg) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)


@dataclass
class MoveWait:
    """The evidence a move has run: busy seen after ``sent_ns``, then idle."""

    sent_ns: int
    busy_seen: bool = False
    done: bool = False

    def observe(self, state: OperatingState) -> None:
        if state.is_busy and _stamp_ns(state.header) >= self.sent_ns:
            self.busy_seen = True
        elif self.busy_seen and not state.is_busy:
            self.done = True


@dataclass(frozen=True)
class ArmCommandResult:
    """The project's result convention for a command and its wait."""

    ok: bool
    reason: str = ""


class CrtkArmClient:
    """Topics of the CRTK arm in ``namespace`` (e.g. ``/left``, ``/PSM1``) on ``node``."""

    def __init__(self, node, namespace: str, spin_until: SpinUntil) -> None:
        self.namespace = "/" + namespace.strip("/")
        self._spin_until = spin_until
        self.state: OperatingState | None = None
        self.measured: JointState | None = None
        self.setpoint: JointState | None = None
        self._waits: list[MoveWait] = []

        def topic(name: str) -> str:
            return f"{self.namespace}/{name}"

        self._state_command = node.create_publisher(StringStamped, topic("state_command"),
                                                    CRTK_LATCHED_QOS)
        self._servo_jp = node.create_publisher(JointState, topic("servo_jp"), CRTK_QOS)
        self._move_jp = node.create_publisher(JointState, topic("move_jp"), CRTK_QOS)
        node.create_subscription(OperatingState, topic("operating_state"), self._on_state,
                                 CRTK_QOS)
        # Only the latest measurement matters here: keep last 1, so that a busy client takes
        # the newest instead of working through a backlog of a 1 kHz stream.
        node.create_subscription(JointState, topic("measured_js"), self._on_measured,
                                 LATEST_QOS)
        node.create_subscription(JointState, topic("setpoint_js"), self._on_setpoint,
                                 LATEST_QOS)

    def _on_state(self, msg: OperatingState) -> None:
        self.state = msg
        for wait in self._waits:
            wait.observe(msg)

    def _on_measured(self, msg: JointState) -> None:
        self.measured = msg

    def _on_setpoint(self, msg: JointState) -> None:
        self.setpoint = msg

    @property
    def joint_names(self) -> list[str]:
        """The names the arm's measured_js carries ([] before the first one)."""
        return list(self.measured.name) if self.measured is not None else []

    def connected(self, timeout: float) -> bool:
        """True once operating_state and measured_js have arrived."""
        return self._spin_until(lambda: self.state is not None and self.measured is not None,
                                timeout)

    # ------------------------------------------------------------------ state
    def send_state_command(self, word: str) -> None:
        msg = StringStamped(string=word)
        _now_msg(msg)
        self._state_command.publish(msg)

    def enable(self, timeout: float) -> ArmCommandResult:
        """Enable and wait for ENABLED."""
        self.send_state_command("enable")
        if self._spin_until(lambda: self.state is not None and self.state.state == "ENABLED",
                            timeout):
            return ArmCommandResult(True)
        return ArmCommandResult(False, f"{self.namespace}: not ENABLED {timeout:g} s after "
                                       f"enable ({self._describe()})")

    def home(self, timeout: float) -> ArmCommandResult:
        """Home and wait for homed and not busy."""
        self.send_state_command("home")
        wait = MoveWait(time.time_ns())
        self._waits.append(wait)
        try:
            # The home move seen (busy, then idle), or an arm that does not move when already
            # homed: homed and idle a while after the command.
            def homed() -> bool:
                state = self.state
                quiet = time.time_ns() - wait.sent_ns > HOME_QUIET_NS and not wait.busy_seen
                return (state is not None and state.is_homed and not state.is_busy
                        and (wait.done or quiet))
            if self._spin_until(homed, timeout):
                return ArmCommandResult(True)
        finally:
            self._waits.remove(wait)
        return ArmCommandResult(False, f"{self.namespace}: not homed {timeout:g} s after home "
                                       f"({self._describe()})")

    def _describe(self) -> str:
        if self.state is None:
            return "no operating_state received"
        return (f"state {self.state.state}, homed {self.state.is_homed}, busy "
                f"{self.state.is_busy}")

    # ------------------------------------------------------------------ motion
    def servo_jp(self, names: Sequence[str], positions: np.ndarray) -> None:
        msg = JointState(name=list(names), position=[float(v) for v in positions])
        _now_msg(msg)
        self._servo_jp.publish(msg)

    def move_jp(self, names: Sequence[str], positions: np.ndarray,
                timeout: float) -> ArmCommandResult:
        """Send a move_jp and wait for busy, then idle."""
        wait = MoveWait(time.time_ns())
        self._waits.append(wait)
        try:
            msg = JointState(name=list(names), position=[float(v) for v in positions])
            _now_msg(msg)
            wait.sent_ns = _stamp_ns(msg.header)
            self._move_jp.publish(msg)
            if not self._spin_until(lambda: wait.busy_seen, min(timeout, 5.0)):
                return ArmCommandResult(False, f"{self.namespace}: move_jp not started (no busy "
                                               f"operating_state; {self._describe()})")
            if not self._spin_until(lambda: wait.done, timeout):
                return ArmCommandResult(False, f"{self.namespace}: move_jp not done within "
                                               f"{timeout:g} s")
        finally:
            self._waits.remove(wait)
        return ArmCommandResult(True)

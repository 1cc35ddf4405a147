"""What the mock driver lets others see: each arm's operating state, the e-stop, rejections.

* ``<arm>/operating_state`` (crtk_msgs/OperatingState, latched): CRTK's state, is_homed and
  is_busy, published whenever one of them changes, and at a steady low rate;
* ``/estop_engaged`` (std_msgs/Bool, latched): true while the e-stop holds the arms;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): one WARN status per refused command or
  goal, with the arm, the source (servo_jp, execute_trajectory), the rule and the reason, and
  an ERROR status when the control loop fails.

The driver's two processes both report: goal refusals come from goal handling
(:class:`Diagnostics`), the rest from the real-time process (:class:`DriverStatus`), both
under the driver's node name.
"""

from __future__ import annotations

import time

from crtk_msgs.msg import OperatingState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Bool

from suture_planner.ros.contract import (
    DIAGNOSTICS_TOPIC,
    ESTOP_STATE_TOPIC,
    LATCHED_QOS,
    OPERATING_STATE_TOPIC,
    arm_topic,
)

LATCHED = LATCHED_QOS
"""Late subscribers get the last state (subscribe with the same QoS)."""


def _stamp(header, ns: int) -> None:
    header.stamp.sec, header.stamp.nanosec = divmod(ns, 1_000_000_000)


class Diagnostics:
    """Every refusal on /diagnostics under the driver's name, and in the log (rate-limited)."""

    def __init__(self, node, driver_name: str) -> None:
        self._node, self._driver_name = node, driver_name
        self._diagnostics = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 100)

    def report(self, arm: str, source: str, rule: str, reason: str,
               level: bytes = DiagnosticStatus.WARN) -> None:
        """One status on /diagnostics: ``mock_raven_node: <arm>/<source>``, the rule, why."""
        status = DiagnosticStatus(
            level=level, name=f"{self._driver_name}: {arm}/{source}", message=reason,
            hardware_id=arm, values=[KeyValue(key="rule", value=rule)],
        )
        array = DiagnosticArray(status=[status])
        _stamp(array.header, time.time_ns())
        self._diagnostics.publish(array)

    def refuse(self, arm: str, source: str, rule: str, reason: str) -> None:
        """A refusal: every one on /diagnostics, and in the log (rate-limited there)."""
        self.report(arm, source, rule, reason)
        self._node.get_logger().warning(f"{arm}/{source} refused ({rule}): {reason}",
                                        throttle_duration_sec=1.0)


class DriverStatus(Diagnostics):
    """Publishers of the driver's state (only on change), and its refusals."""

    def __init__(self, node, namespaces: dict[str, str], driver_name: str) -> None:
        """``namespaces``: arm -> the namespace of its CRTK topics."""
        super().__init__(node, driver_name)
        self._state_publishers = {
            arm: node.create_publisher(OperatingState,
                                       arm_topic(namespace, OPERATING_STATE_TOPIC), LATCHED)
            for arm, namespace in namespaces.items()
        }
        self._estop_publisher = node.create_publisher(Bool, ESTOP_STATE_TOPIC, LATCHED)
        self._last_state: dict[str, tuple] = {}
        self._last_estop: bool | None = None

    def update_arm(self, arm: str, state: str, is_homed: bool, is_busy: bool,
                   force: bool = False) -> None:
        """Publish the arm's operating state if it differs from the last one published (or
        ``force``); the caller serialises the calls."""
        key = (state, is_homed, is_busy)
        if self._last_state.get(arm) == key and not force:
            return
        self._last_state[arm] = key
        msg = OperatingState(state=state, is_homed=is_homed, is_busy=is_busy)
        msg.header.frame_id = f"{arm}_base"
        _stamp(msg.header, time.time_ns())
        self._state_publishers[arm].publish(msg)

    def update_estop(self, engaged: bool) -> None:
        if engaged != self._last_estop:
            self._last_estop = engaged
            self._estop_publisher.publish(Bool(data=engaged))

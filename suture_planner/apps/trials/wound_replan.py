"""``suture_trials --wound FILE --replan``: the closed loop of a wound trial.

With ``--replan`` the runner plans the wound in-process (the same code and parameters as
planner_node's ``/plan_wound``: :func:`answer_wound_request`), because it replans from the
planner's own objects. After each stitch, its achieved entry and exit points are measured from
the measured joint states (the runner's own subscription to both arms' ``measured_js``, carried
through the forward kinematics as ``suture_analyze`` does: :func:`measured_needle`), and
:func:`~suture_planner.core.replan.replan_remaining` replans the stitches left: the next one a
spacing from where this one landed, every one aimed against the bias seen so far. Each replan
is recorded on ``/trial/wound_replan`` (a PlanWound response: the remaining stitches, the
reason in ``message``) before the next stitch starts. See docs/wound.md, "Closed loop".
"""

from __future__ import annotations

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from suture_msgs.srv import PlanWound

from raven_bridge.robot.joints import ARMS
from suture_planner.apps.trials.analyze import TrialRecord, measured_needle
from suture_planner.apps.trials.joint_states import joint_order
from suture_planner.core.replan import Replan, StitchMeasurement, measure_stitch
from suture_planner.core.wound_planner import StitchPlan
from suture_planner.ros import contract, conversions
from suture_planner.ros.planner_service import settings_from_parameters
from suture_planner.ros.wound_service import WoundPlanner

REPLAN_TOPIC = contract.TRIAL_WOUND_REPLAN_TOPIC


def in_process_planner(planner_parameters: dict[str, object]) -> WoundPlanner:
    """The wound planner as planner_node runs it with these parameters (the rest default)."""
    values = contract.defaults(contract.PLANNER_PARAMETERS)
    values.update(planner_parameters)
    return WoundPlanner.from_settings(settings_from_parameters(values))


class JointBuffer:
    """Both arms' measured joint states while it is on (times s, positions in arm order)."""

    def __init__(self, node) -> None:
        self._samples: dict[str, list[tuple[float, np.ndarray]]] = {arm: [] for arm in ARMS}
        self._order: dict[str, np.ndarray] = {}
        self.active = False
        self._node = node
        qos = QoSProfile(depth=contract.STATE_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self._subscriptions = [
            node.create_subscription(JointState, contract.MEASURED_JS_TOPICS[arm],
                                     self._receiver(arm), qos) for arm in ARMS]

    def _receiver(self, arm: str):
        def receive(message: JointState) -> None:
            if not self.active:
                return
            if arm not in self._order:
                self._order[arm] = joint_order(message.name, arm, f"{arm} measured_js")
            stamp = message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec
            self._samples[arm].append((stamp, np.asarray(message.position)[self._order[arm]]))
        return receive

    def start(self) -> None:
        for samples in self._samples.values():
            samples.clear()
        self.active = True

    def close(self) -> None:
        """End the subscriptions (the node outlives the trial)."""
        self.active = False
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)

    def latest(self) -> float:
        """Stamp (s) of the oldest arm's latest sample (0 if an arm has none)."""
        return min((s[-1][0] if s else 0.0) for s in self._samples.values())

    def joints(self, start: float, end: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each arm's (times, positions) stamped within [start, end] (s)."""
        joints = {}
        for arm, samples in self._samples.items():
            kept = [(t, q) for t, q in samples if start <= t <= end]
            joints[arm] = (np.array([t for t, _ in kept]),
                           np.array([q for _, q in kept]).reshape(-1, 7))
        return joints


def measure_executed(stitch: StitchPlan, single, answer, solved, driver_arm: str,
                     joints: dict[str, tuple[np.ndarray, np.ndarray]]) -> StitchMeasurement:
    """Where an executed stitch landed, from its measured joints (the analysis' kinematics)."""
    record = TrialRecord(f"stitch {stitch.index}", single, answer, solved, driver_arm, joints)
    needle = measured_needle(record)
    in_base = conversions.to_mm_transform(needle.poses)
    tips = in_base[:, :3, 3] + needle.planned.needle_radius_mm * in_base[:, :3, 0]
    return measure_stitch(stitch, tips)


def replan_response(replan: Replan, stamp) -> PlanWound.Response:
    """A replan as the PlanWound response it records: the remaining stitches, the reason."""
    result = replan.plan
    header = Header(stamp=stamp, frame_id=result.frame_id)
    response = PlanWound.Response(success=result.success, message=replan.plan.message,
                                  cost=float(result.cost), direction=int(result.direction))
    if result.needle is not None:
        response.needle = conversions.needle_to_msg(result.needle)
    response.stitches = [conversions.stitch_plan_to_msg(s, header) for s in result.stitches]
    return response

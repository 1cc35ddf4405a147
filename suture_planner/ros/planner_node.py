"""planner_node: serves /plan_suture and publishes the latest plan for RViz.

A thin adapter: ROS parameters become :class:`PlannerSettings`, requests are answered by
:func:`answer_plan_request`, and the latest plan is published latched (transient local) as the
needle tip's nav_msgs/Path and a visualization_msgs/MarkerArray. Building and sending those takes
~25 ms in rclpy, so it waits until the service has been idle for a moment (at most a second
under a stream of requests): RViz output never delays the next plan.
"""

from __future__ import annotations

import sys
import time

from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header
from suture_msgs.srv import PlanSuture, PlanWound
from visualization_msgs.msg import MarkerArray

from suture_planner.ros import contract
from suture_planner.ros.planner_service import (
    PlanOutcome,
    answer_plan_request,
    settings_from_parameters,
)
from suture_planner.ros.ros_env import answer_safely, declare_validated_parameters, run_node
from suture_planner.ros.visualization import plan_markers, tip_path, wound_estimate_markers
from suture_planner.ros.wound_service import WoundPlanner, answer_wound_request

#: RViz output goes out once no request has arrived for IDLE_S, or MAX_DELAY_S after its plan.
VISUALISATION_IDLE_S = 0.05
VISUALISATION_MAX_DELAY_S = 1.0
VISUALISATION_CHECK_S = 0.025
#: Requests queued for the service: the default of 10 drops requests when more clients than
#: that call at once (the client then waits out its timeout), so room for many.
SERVICE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class PlannerNode(Node):
    """The /plan_suture service with latched RViz output of the latest plan."""

    def __init__(self) -> None:
        super().__init__("planner_node")
        self.settings = declare_validated_parameters(
            self, contract.PLANNER_PARAMETERS, settings_from_parameters, self._use_settings)
        self.path_publisher = self.create_publisher(Path, contract.TIP_PATH_TOPIC,
                                                    contract.LATCHED_QOS)
        self.marker_publisher = self.create_publisher(MarkerArray, contract.PLAN_MARKERS_TOPIC,
                                                      contract.LATCHED_QOS)
        self.create_service(PlanSuture, contract.PLAN_SUTURE_SERVICE, self._serve,
                            qos_profile=SERVICE_QOS)
        self.wound_planner = WoundPlanner.from_settings(self.settings)
        self.create_service(PlanWound, contract.PLAN_WOUND_SERVICE, self._serve_wound)
        # RViz output is built after the response has gone out, not on the request's clock.
        self._unpublished: tuple[PlanOutcome, Header] | None = None
        self._first_unpublished = self._last_request = time.monotonic()
        # Runs only while a plan waits for its RViz output: an idle node does not wake up.
        self._visualisation_timer = self.create_timer(VISUALISATION_CHECK_S,
                                                      self._publish_latest_plan)
        self._visualisation_timer.cancel()
        self.get_logger().info(
            f"serving {contract.PLAN_SUTURE_SERVICE} and {contract.PLAN_WOUND_SERVICE} with "
            f"{len(self.settings.catalog)} catalogue needles; plans in "
            f"{self.settings.default_frame} unless a request names a frame")

    def _use_settings(self, settings) -> None:
        self.settings = settings
        if hasattr(self, "wound_planner"):
            self.wound_planner = WoundPlanner.from_settings(settings)

    def _serve_wound(self, request: PlanWound.Request, _response) -> PlanWound.Response:
        stamp = self.get_clock().now().to_msg()
        answer, outcome = answer_safely(
            self.get_logger(), lambda: answer_wound_request(request, self.wound_planner, stamp),
            lambda reason: (PlanWound.Response(success=False, message=reason), None))
        if outcome is not None and outcome.estimate is not None:
            header = Header(stamp=stamp, frame_id=outcome.estimate.frame_id)
            self.marker_publisher.publish(wound_estimate_markers(outcome.estimate, header))
        if answer.success:  # (rclpy: one log call site, one severity)
            self.get_logger().info(f"{contract.PLAN_WOUND_SERVICE}: {answer.message}")
        else:
            self.get_logger().warning(f"{contract.PLAN_WOUND_SERVICE} not executable: "
                                      f"{answer.message}")
        return answer

    def _serve(self, request: PlanSuture.Request, _response) -> PlanSuture.Response:
        stamp = self.get_clock().now().to_msg()
        answer, outcome = answer_safely(
            self.get_logger(), lambda: answer_plan_request(request, self.settings, stamp),
            lambda reason: (PlanSuture.Response(success=False, message=reason), None))
        self._last_request = time.monotonic()  # idle time counts from the answer
        if outcome is None:
            self.get_logger().warning(f"plan request refused: {answer.message}")
            return answer
        self.get_logger().info(answer.message)
        if self._unpublished is None:
            self._first_unpublished = time.monotonic()
            self._visualisation_timer.reset()
        self._unpublished = (outcome, Header(stamp=stamp, frame_id=outcome.frame_id))
        return answer

    def _publish_latest_plan(self) -> None:
        """Publish the latest plan's RViz output once the service is idle (or it is overdue)."""
        now = time.monotonic()
        if (now - self._last_request < VISUALISATION_IDLE_S
                and now - self._first_unpublished < VISUALISATION_MAX_DELAY_S):
            return
        outcome, header = self._unpublished
        self._unpublished = None
        self._visualisation_timer.cancel()  # until the next plan
        self.path_publisher.publish(tip_path(outcome, header))
        self.marker_publisher.publish(plan_markers(outcome, header))


def main(argv: list[str] | None = None) -> int:
    return run_node(
        "planner_node",
        "Serve suture_msgs/srv/PlanSuture on /plan_suture: the optimal needle, its centre, the\n"
        "predicted suture parameters and the needle/instrument pose trajectory. Parameters are\n"
        "documented in config/planner.yaml (--ros-args --params-file config/planner.yaml).",
        PlannerNode,
        argv,
    )


if __name__ == "__main__":
    sys.exit(main())

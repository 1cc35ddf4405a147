"""What the planner node does with a PlanWound request, apart from ROS plumbing.

The wound is planned in-process with the robot model and predicted under the node's error
model (:func:`plan_wound_with_uncertainty`; ``robust`` for the robust choice); a malformed request
becomes ``success=False`` with a message naming the field, and a wound the robot cannot serve
is answered with the reasons per stitch. Nothing published carries an empty frame_id: an empty
wound frame means the robot base (``raven_base``), the only frame planned in (no tf lookup).
"""

from __future__ import annotations

from dataclasses import dataclass

from std_msgs.msg import Header
from suture_msgs.srv import PlanWound

from suture_planner.core.errors import InvalidInputError, SuturePlannerError
from suture_planner.core.reachability import RobotCell
from suture_planner.core.workcell import ROBOT_FRAME
from suture_planner.core.wound_planner import WoundPlan
from suture_planner.core.wound_robust import plan_wound_with_uncertainty
from suture_planner.ros import conversions
from suture_planner.ros.planner_service import PlannerSettings, request_weights_and_limits

MODES = {PlanWound.Request.MODE_CATALOG: "catalog",
         PlanWound.Request.MODE_CONTINUOUS: "continuous"}


@dataclass
class WoundPlanner:
    """The node's settings and its robot model (built once: loading it takes time)."""

    settings: PlannerSettings
    cell: RobotCell

    @classmethod
    def from_settings(cls, settings: PlannerSettings) -> WoundPlanner:
        return cls(settings, RobotCell(settings.reach))


def answer_wound_request(request: PlanWound.Request, planner: WoundPlanner, stamp
                         ) -> tuple[PlanWound.Response, WoundPlan | None]:
    """Plan the requested wound; never raises for a bad request."""
    response = PlanWound.Response()
    try:
        result = _plan(request, planner)
    except (SuturePlannerError, ValueError) as error:
        response.success = False
        response.message = f"invalid request: {error}"
        return response, None
    header = Header(stamp=stamp, frame_id=result.frame_id)
    response.success = result.success
    response.message = result.message
    if result.needle is not None:
        response.needle = conversions.needle_to_msg(result.needle)
    response.stitches = [conversions.stitch_plan_to_msg(s, header) for s in result.stitches]
    response.cost = float(result.cost)
    response.direction = int(result.direction)
    conversions.wound_prediction_to_msg(result, response)
    return response, result


def _plan(request: PlanWound.Request, planner: WoundPlanner) -> WoundPlan:
    if request.mode not in MODES:
        raise InvalidInputError("mode", f"must be MODE_CATALOG (0) or MODE_CONTINUOUS (1), "
                                        f"got {request.mode}")
    frame_id = request.wound.header.frame_id
    if frame_id not in ("", ROBOT_FRAME):
        raise InvalidInputError("wound.header.frame_id", f"unknown frame {frame_id!r}: the "
                                f"planner plans in {ROBOT_FRAME!r} (no tf lookup)")
    wound = conversions.wound_from_msg(request.wound)
    settings = planner.settings
    weights, constraints = request_weights_and_limits(request, settings)
    if not request.robust and (request.min_success or request.whole_wound):
        raise InvalidInputError("robust", "min_success and whole_wound apply to robust "
                                          "requests only: set robust, or leave them 0/false")
    with conversions.field_prefix("request"):
        return plan_wound_with_uncertainty(
            wound, weights=weights, constraints=constraints, mode=MODES[request.mode],
            catalog=settings.catalog, needle_names=list(request.needle_names) or None,
            cell=planner.cell, trajectory_options=settings.trajectory,
            error_model=settings.error_model, robust=request.robust,
            min_success=request.min_success or settings.min_success,
            scope="wound" if request.whole_wound else "stitch")

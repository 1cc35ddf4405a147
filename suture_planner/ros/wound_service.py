"""What the planner node does with a PlanWound request, apart from ROS plumbing.

The wound is planned in-process with the robot model and predicted under the node's error
model (:func:`plan_wound_with_uncertainty`; ``robust`` for the robust choice); a malformed request
becomes ``success=False`` with a message naming the field, and a wound the robot cannot serve
is answered with the reasons per stitch. With ``use_cloud`` the wound is first read from the
request's PointCloud2 (:func:`estimate_wound`); a cloud holding no wound is refused with the
reason, and the answer carries the wound read, its edges and its uncertainty. Nothing
published carries an empty frame_id: an empty wound frame means the robot base
(``raven_base``), the only frame planned in (no tf lookup).
"""

from __future__ import annotations

from dataclasses import dataclass

from std_msgs.msg import Header
from suture_msgs.srv import PlanWound

from suture_planner.core.errors import InvalidInputError, SuturePlannerError
from suture_planner.core.perception.wound_estimate import WoundEstimate, estimate_wound
from suture_planner.core.reachability import RobotCell
from suture_planner.core.workcell import ROBOT_FRAME
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import WoundPlan
from suture_planner.core.wound_robust import plan_wound_with_uncertainty
from suture_planner.ros import conversions, point_clouds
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


@dataclass(frozen=True)
class WoundAnswer:
    """What a PlanWound request gave: the plan, and the wound read from the cloud if any."""

    plan: WoundPlan
    estimate: WoundEstimate | None


def answer_wound_request(request: PlanWound.Request, planner: WoundPlanner, stamp
                         ) -> tuple[PlanWound.Response, WoundAnswer | None]:
    """Plan the requested wound; never raises for a bad request."""
    response = PlanWound.Response()
    try:
        wound, estimate = _wound(request)
        result = _plan(request, wound, planner, estimate)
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
    response.wound = conversions.wound_to_msg(wound)
    if estimate is not None:
        response.entry_edge = conversions.points_to_msg(estimate.entry_edge_mm)
        response.exit_edge = conversions.points_to_msg(estimate.exit_edge_mm)
        response.tissue_angle_std = estimate.tissue_angle_std
        response.wound_width_std = float(conversions.metres(estimate.wound_width_std_mm))
        response.line_rms = float(conversions.metres(estimate.line_rms_mm))
    return response, WoundAnswer(result, estimate)


def _frame(frame_id: str, field: str) -> str:
    if frame_id not in ("", ROBOT_FRAME):
        raise InvalidInputError(field, f"unknown frame {frame_id!r}: the planner plans in "
                                       f"{ROBOT_FRAME!r} (no tf lookup)")
    return frame_id or ROBOT_FRAME


def _wound(request: PlanWound.Request) -> tuple[Wound, WoundEstimate | None]:
    """The request's wound, or the one read from its cloud."""
    if not request.use_cloud:
        _frame(request.wound.header.frame_id, "wound.header.frame_id")
        return conversions.wound_from_msg(request.wound), None
    frame_id = _frame(request.cloud.header.frame_id, "cloud.header.frame_id")
    points = conversions.cloud_to_mm(point_clouds.cloud_from_msg(request.cloud, "cloud"))
    sent = request.cloud.width * request.cloud.height
    if sent and not len(points):
        raise InvalidInputError("cloud", f"no finite point: all {sent} are NaN or infinite")
    estimate = estimate_wound(points, frame_id, **conversions.cloud_wound_choices(request.wound))
    if not estimate.ok:
        raise InvalidInputError("cloud", f"no wound: {estimate.reason}")
    return estimate.wound, estimate


def _plan(request: PlanWound.Request, wound: Wound, planner: WoundPlanner,
          estimate: WoundEstimate | None) -> WoundPlan:
    """The wound planned and predicted; a wound read from a cloud brings its measured
    uncertainty into the prediction's tissue terms."""
    if request.mode not in MODES:
        raise InvalidInputError("mode", f"must be MODE_CATALOG (0) or MODE_CONTINUOUS (1), "
                                        f"got {request.mode}")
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
            scope="wound" if request.whole_wound else "stitch",
            tissue=estimate.uncertainty() if estimate is not None else None)

"""What the planner node does with a PlanSuture request, apart from ROS plumbing.

``PlannerSettings`` is the node's configuration (from its ROS parameters, SI) in model units;
``answer_plan_request`` turns a request into a fully filled response. Nothing here raises on a
bad request: every problem becomes ``success=False`` with a message naming the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from std_msgs.msg import Header
from suture_msgs.srv import PlanSuture

from suture_planner.core import validation
from suture_planner.core.catalog import NeedleSpec, load_catalog
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import InvalidInputError, SuturePlannerError
from suture_planner.core.model import PlanningConstraints, SearchDomain, SutureWeights
from suture_planner.core.optimizer import PlanResult, plan
from suture_planner.core.reachability import ReachOptions
from suture_planner.core.robust import check_min_success
from suture_planner.core.trajectory import (
    NeedleTrajectory,
    TrajectoryOptions,
    generate_needle_trajectory,
)
from suture_planner.core.workcell import ROBOT_FRAME, default_wound_pose
from suture_planner.ros import contract, conversions

# ROS parameters of the planner node and their defaults (SI: m, rad, s): see the contract.
PARAMETER_DEFAULTS: dict[str, Any] = contract.defaults(contract.PLANNER_PARAMETERS)

#: Trajectory parameters (SI) with their unit and TrajectoryOptions field (model units).
_TRAJECTORY_FIELDS = {
    "trajectory.angle_step": ("rad", "angle_step", 1.0),
    "trajectory.angular_speed": ("rad/s", "angular_speed", 1.0),
    "trajectory.approach_distance": ("m", "approach_distance_mm", conversions.MM_PER_M),
    "trajectory.approach_speed": ("m/s", "approach_speed_mm_s", conversions.MM_PER_M),
    "trajectory.retreat_distance": ("m", "retreat_distance_mm", conversions.MM_PER_M),
    "trajectory.handoff_dwell": ("s", "handoff_dwell_s", 1.0),
}

#: The request fields that decide each kinematic constraint, to name in a refusal.
CONSTRAINT_FIELDS = {"grasp_switching": "constraints.min_grasp_length",
                     "bite_clearance": "constraints.tissue_clearance",
                     "extraction_clearance": "constraints.tissue_clearance"}
TISSUE_FIELDS = "tissue.tissue_angle, tissue.entry_exit_distance, tissue.wound_width"

MODES = {PlanSuture.Request.MODE_CATALOG: "catalog",
         PlanSuture.Request.MODE_CONTINUOUS: "continuous"}


@dataclass(frozen=True)
class PlannerSettings:
    """The planner node's configuration in model units (mm, rad, s)."""

    catalog: tuple[NeedleSpec, ...]
    domain: SearchDomain
    weights: SutureWeights
    constraints: PlanningConstraints
    trajectory: TrajectoryOptions
    default_frame: str = contract.ROBOT_FRAME
    """Frame of a request whose wound frame names none, and so of its plan."""
    reach: ReachOptions = field(default_factory=ReachOptions)
    """Joint margins of /plan_wound's in-process IK."""
    error_model: ErrorModel = field(default_factory=ErrorModel)
    min_success: float = 0.95


def settings_from_parameters(values: Mapping[str, Any]) -> PlannerSettings:
    """Validate parameter values (SI, checked as given) into settings; InvalidInputError names
    the parameter."""
    mm = conversions.mm

    def group(prefix: str) -> dict[str, Any]:
        return {key.split(".", 1)[1]: value for key, value in values.items()
                if key.startswith(prefix + ".")}

    if not values["default_frame"]:
        raise InvalidInputError("default_frame", "must name a frame, got ''")
    with conversions.field_prefix("catalog_file"):
        catalog = load_catalog(values["catalog_file"] or None)
    diameters = {name: validation.length_in_metres(f"search.{name}", value)
                 for name, value in group("search").items()}
    with conversions.field_prefix("search"):
        domain = SearchDomain(**{name: mm(value) for name, value in diameters.items()})
    with conversions.field_prefix("default_weights"):
        weights = SutureWeights(**group("default_weights"))
    lengths = {name: validation.length_in_metres(f"default_constraints.{name}", value,
                                                 allow_zero=True)
               for name, value in group("default_constraints").items()}
    with conversions.field_prefix("default_constraints"):
        constraints = PlanningConstraints(**{k: mm(v) for k, v in lengths.items()})
    options = {option: scale * validation.positive(name, values[name], unit)
               for name, (unit, option, scale) in _TRAJECTORY_FIELDS.items()}
    try:
        trajectory = TrajectoryOptions(**options)
    except ValueError as error:
        raise InvalidInputError("trajectory", str(error)) from error
    try:
        reach = ReachOptions(revolute_margin=values["reach.revolute_margin"],
                             insertion_margin_mm=mm(values["reach.insertion_margin"]))
    except ValueError as error:
        raise InvalidInputError("reach", str(error)) from error
    error_model = conversions.error_model_from_parameters(values)
    with conversions.field_prefix("error_model"):
        min_success = check_min_success(values["error_model.min_success"])
    return PlannerSettings(catalog, domain, weights, constraints, trajectory,
                           values["default_frame"], reach=reach, error_model=error_model,
                           min_success=min_success)


@dataclass(frozen=True)
class PlanOutcome:
    """A successful plan with what it was planned in, for the node's visualisation."""

    result: PlanResult
    trajectory: NeedleTrajectory
    wound_pose_m: np.ndarray
    frame_id: str


def answer_plan_request(
    request: PlanSuture.Request, settings: PlannerSettings, stamp
) -> tuple[PlanSuture.Response, PlanOutcome | None]:
    """Plan the requested stitch; never raises for a bad request."""
    response = PlanSuture.Response()
    try:
        outcome = _plan(request, settings, stamp, response)
    except (SuturePlannerError, ValueError) as error:
        response.success = False
        response.message = f"invalid request: {error}"
        return response, None
    return response, outcome


def request_weights_and_limits(request: Any, settings: PlannerSettings
                               ) -> tuple[SutureWeights, PlanningConstraints]:
    """A request's weights and instrument limits (mm), or the node's when it asks for them
    (``use_node_defaults``): PlanSuture and PlanWound alike."""
    if request.use_node_defaults:
        return settings.weights, settings.constraints
    return (conversions.weights_from_msg(request.weights),
            conversions.constraints_from_msg(request.constraints))


def _plan(request: PlanSuture.Request, settings: PlannerSettings, stamp,
          response: PlanSuture.Response) -> PlanOutcome | None:
    if request.mode not in MODES:
        raise InvalidInputError("mode", f"must be MODE_CATALOG (0) or MODE_CONTINUOUS (1), "
                                        f"got {request.mode}")
    tissue, wound_pose = conversions.tissue_from_msg(request.tissue)
    frame_id = request.tissue.wound_frame.header.frame_id
    if not frame_id:  # an empty wound frame: the default frame, and in raven_base the work
        frame_id = settings.default_frame  # cell's default wound pose
        if frame_id == ROBOT_FRAME:
            wound_pose = default_wound_pose()
    weights, constraints = request_weights_and_limits(request, settings)
    with conversions.field_prefix("request"):
        result = plan(tissue, weights=weights, constraints=constraints,
                      mode=MODES[request.mode], catalog=settings.catalog,
                      needle_names=list(request.needle_names) or None, domain=settings.domain,
                      robust=request.robust, error_model=settings.error_model,
                      min_success=request.min_success or settings.min_success)
    if not result.feasible:
        response.success = False
        response.message = _infeasible_message(request, result)
        return None

    trajectory = generate_needle_trajectory(result, settings.trajectory)
    header = Header(stamp=stamp, frame_id=frame_id)
    response.success = True
    response.message = result.message
    response.needle = conversions.needle_to_msg(result.needle)
    response.center = conversions.center_to_msg(result.center_mm)
    response.predicted = conversions.parameters_to_msg(result.parameters, result.grasp_length_mm)
    response.cost = float(result.cost)
    response.active_constraints = list(result.active_constraints)
    response.alternatives = [conversions.needle_to_msg(a.needle) for a in result.alternatives]
    response.alternative_costs = [float(a.cost) for a in result.alternatives]
    response.trajectory = conversions.trajectory_to_msg(trajectory, wound_pose, header)
    conversions.prediction_to_msg(result.prediction, response)
    response.robust_reached = bool(result.robust is not None and result.robust.reached)
    return PlanOutcome(result, trajectory, wound_pose, header.frame_id)


def _infeasible_message(request: PlanSuture.Request, result: PlanResult) -> str:
    """Why no plan exists, naming the request fields behind the most eliminating constraints."""
    worst = sorted(result.eliminated_by, key=lambda name: -result.eliminated_by[name])[:3]
    fields = [TISSUE_FIELDS, *dict.fromkeys(CONSTRAINT_FIELDS[name] for name in worst
                                            if name in CONSTRAINT_FIELDS)]
    if request.use_node_defaults:
        fields = [f.replace("constraints.", "the node's default_constraints.") for f in fields]
    if request.needle_names and request.mode == PlanSuture.Request.MODE_CATALOG:
        fields.append("needle_names")
    return f"no feasible plan; fields to change: {'; '.join(fields)} ({result.message})"

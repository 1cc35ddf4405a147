"""The one place where ROS messages meet the planner core, and SI meets the model's units.

ROS messages carry SI units (m, rad, s); the planner core works in mm and rad. Every conversion
between the two happens here, through :data:`MM_PER_M`, so no other module scales lengths.
Errors raised while reading a message name the message field (``tissue.wound_width``).
"""

from __future__ import annotations

import contextlib
from array import array
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Vector3
from scipy.spatial.transform import Rotation
from std_msgs.msg import Header
from suture_msgs.msg import Needle, PlanningConstraints, SutureParameters, SutureWeights
from suture_msgs.msg import NeedleTrajectory as NeedleTrajectoryMsg
from suture_msgs.msg import StitchPlan as StitchPlanMsg
from suture_msgs.msg import TissueGeometry as TissueGeometryMsg
from suture_msgs.msg import Wound as WoundMsg
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from suture_planner.core import model, validation
from suture_planner.core.catalog import NeedleSpec
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.trajectory import NeedleTrajectory, Phase
from suture_planner.core.wound import DEFAULT_FRAME, Wound

if TYPE_CHECKING:  # the planner pulls in the robot model, which only wound answers need
    from suture_planner.core.perception.wound_estimate import WoundEstimate
    from suture_planner.core.wound_planner import StitchPlan

MM_PER_M = 1000.0


def mm(metres: float) -> float:
    """Metres to millimetres."""
    return float(metres) * MM_PER_M


def metres(millimetres: float | np.ndarray) -> float | np.ndarray:
    """Millimetres to metres."""
    return np.asarray(millimetres, dtype=float) / MM_PER_M


@contextlib.contextmanager
def field_prefix(prefix: str) -> Iterator[None]:
    """Prefix the field of any InvalidInputError raised inside with the message field name."""
    try:
        yield
    except InvalidInputError as error:
        field = error.field if error.field == prefix else f"{prefix}.{error.field}"
        raise InvalidInputError(field, error.reason) from error


# --- poses -------------------------------------------------------------------------------------

def pose_to_matrix(pose: Pose, field: str = "pose") -> np.ndarray:
    """A geometry_msgs/Pose (m) as a 4x4 transform (m); rejects non-finite or zero quaternions."""
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    p = np.array([pose.position.x, pose.position.y, pose.position.z])
    if not np.all(np.isfinite(p)):
        raise InvalidInputError(f"{field}.position", f"must be finite, got {p.tolist()}")
    scale = np.max(np.abs(q))  # scaled first: a norm of 1e200 or 1e-200 must not overflow
    if not np.isfinite(scale) or scale == 0.0:
        raise InvalidInputError(
            f"{field}.orientation", f"must be a non-zero finite quaternion, got {q.tolist()}"
        )
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(q / scale).as_matrix()
    matrix[:3, 3] = p
    return matrix


def poses_from_matrices(matrices: np.ndarray) -> list[Pose]:
    """(N, 4, 4) transforms (m) as geometry_msgs/Pose messages."""
    matrices = np.asarray(matrices, dtype=float).reshape(-1, 4, 4)
    quaternions = Rotation.from_matrix(matrices[:, :3, :3]).as_quat()
    poses = []
    for translation, q in zip(matrices[:, :3, 3].tolist(), quaternions.tolist(), strict=True):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = translation
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
        poses.append(pose)
    return poses


def pack_poses(matrices: np.ndarray) -> array:
    """(N, 4, 4) transforms (m) as a packed pose array: x y z qx qy qz qw per sample."""
    matrices = np.asarray(matrices, dtype=float).reshape(-1, 4, 4)
    packed = np.hstack([matrices[:, :3, 3], Rotation.from_matrix(matrices[:, :3, :3]).as_quat()])
    return array("d", packed.tobytes())


def unpack_poses(packed, field: str = "poses") -> np.ndarray:
    """A packed pose array (x y z qx qy qz qw per sample, m) as (N, 4, 4) transforms (m).

    Rejects a length that is not a multiple of 7, non-finite values and zero quaternions,
    naming the first bad sample (``needle_poses[12]``).
    """
    values = np.asarray(packed, dtype=float)
    size = NeedleTrajectoryMsg.POSE_SIZE
    if values.ndim != 1 or values.size % size:
        raise InvalidInputError(field, f"must hold {size} values per pose (x y z qx qy qz qw), "
                                       f"got {values.size} values")
    rows = values.reshape(-1, size)
    norms = np.linalg.norm(rows[:, 3:], axis=1)
    bad = np.flatnonzero(~np.all(np.isfinite(rows), axis=1) | ~(norms >= 1e-9))
    if bad.size:
        k = int(bad[0])
        raise InvalidInputError(f"{field}[{k}]", "must be a finite position and a non-zero "
                                                 f"finite quaternion, got {rows[k].tolist()}")
    matrices = np.zeros((len(rows), 4, 4))
    matrices[:, :3, :3] = Rotation.from_quat(rows[:, 3:] / norms[:, None]).as_matrix()
    matrices[:, :3, 3] = rows[:, :3]
    matrices[:, 3, 3] = 1.0
    return matrices


def to_mm_transform(transform_m: np.ndarray) -> np.ndarray:
    """A 4x4 transform with its translation in metres, as one in millimetres."""
    scaled = np.array(transform_m, dtype=float)
    scaled[..., :3, 3] *= MM_PER_M
    return scaled


def to_m_transform(transform_mm: np.ndarray) -> np.ndarray:
    """A (..., 4, 4) transform with its translation in millimetres, as one in metres."""
    scaled = np.array(transform_mm, dtype=float)
    scaled[..., :3, 3] /= MM_PER_M
    return scaled


# --- request side: messages to model objects -------------------------------------------------

def tissue_from_msg(msg: TissueGeometryMsg) -> tuple[model.TissueGeometry, np.ndarray]:
    """The tissue geometry (mm) and the wound frame's pose in its parent frame (4x4, m).

    Lengths are checked in metres, as sent, before they are converted (see validation)."""
    l_io = validation.length_in_metres("tissue.entry_exit_distance", msg.entry_exit_distance)
    w_w = validation.length_in_metres("tissue.wound_width", msg.wound_width)
    if w_w >= l_io:
        raise InvalidInputError("tissue.wound_width", f"must be smaller than "
                                f"tissue.entry_exit_distance ({l_io:g} m), got {w_w:g} m")
    depth = validation.length_in_metres("tissue.desired_depth", msg.desired_depth,
                                        allow_zero=True)
    with field_prefix("tissue"):
        tissue = model.TissueGeometry(tissue_angle=msg.tissue_angle, entry_exit_distance=mm(l_io),
                                      wound_width=mm(w_w), desired_depth=mm(depth) or None)
    wound_pose = pose_to_matrix(msg.wound_frame.pose, "tissue.wound_frame.pose")
    return tissue, wound_pose


def weights_from_msg(msg: SutureWeights) -> model.SutureWeights:
    with field_prefix("weights"):
        return model.SutureWeights(
            entry_angle=msg.entry_angle, entry_error=msg.entry_error, depth=msg.depth,
            symmetry=msg.symmetry, exit_angle=msg.exit_angle, exit_error=msg.exit_error,
        )


def constraints_from_msg(msg: PlanningConstraints, field: str = "constraints"
                         ) -> model.PlanningConstraints:
    """Planning constraints (m, checked as sent) in mm."""
    lengths = {name: mm(validation.length_in_metres(f"{field}.{name}", getattr(msg, name),
                                                    allow_zero=True))
               for name in ("min_grasp_length", "tissue_clearance")}
    with field_prefix(field):
        return model.PlanningConstraints(**lengths)


def parameters_from_msg(msg: SutureParameters) -> model.SutureParameters:
    """A suture_msgs/SutureParameters (m, rad) as model parameters (mm, rad)."""
    return model.SutureParameters(
        beta_in=msg.entry_angle, e_in=mm(msg.entry_error), d_h=mm(msg.depth),
        s_n=mm(msg.symmetry), beta_out=msg.exit_angle, e_out=mm(msg.exit_error))


#: Error-model fields carried in metres by ROS parameters (the others are rad, or joints).
_ERROR_MODEL_LENGTHS = ("entry_exit_distance_std", "wound_width_std", "wound_position_std",
                        "grasp_position_std")


def error_model_from_parameters(values: dict[str, Any]) -> ErrorModel:
    """An error model (mm, rad) from ``error_model.*`` parameter values (SI: m, rad)."""
    fields = {key.split(".", 1)[1]: value for key, value in values.items()
              if key.startswith("error_model.") and key.count(".") == 1}
    fields = {k: v for k, v in fields.items() if k.endswith("_std")}
    with field_prefix("error_model"):
        for name in _ERROR_MODEL_LENGTHS:
            if name in fields:
                fields[name] = _scaled_std(name, fields[name], MM_PER_M)
        return ErrorModel.from_mapping(fields)


def error_model_to_parameters(error_model: ErrorModel) -> dict[str, Any]:
    """``error_model.*`` parameter values (SI) of an error model."""
    values = {}
    for name, value in error_model.as_dict().items():
        scale = 1.0 / MM_PER_M if name in _ERROR_MODEL_LENGTHS else 1.0
        values[f"error_model.{name}"] = (list(value) if isinstance(value, list)
                                         else float(value) * scale)
    return values


def _scaled_std(name: str, value: Any, scale: float) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(name, f"must be a number, got {value!r}")
    return float(value) * scale


def prediction_to_msg(prediction, response) -> None:
    """Fill a PlanSuture response's prediction fields (SI) from a Prediction (mm, rad)."""
    std = prediction.std
    response.success_probability = float(prediction.success_probability)
    response.success_probability_first_order = float(
        prediction.first_order.success_probability)
    response.predicted_std = SutureParameters(
        entry_angle=float(std.beta_in), entry_error=float(metres(std.e_in)),
        depth=float(metres(std.d_h)), symmetry=float(metres(std.s_n)),
        exit_angle=float(std.beta_out), exit_error=float(metres(std.e_out)),
        grasp_length=float(metres(prediction.handoff_length_std)))
    response.constraint_names = list(prediction.constraint_probability)
    response.constraint_probabilities = [float(p) for p in
                                         prediction.constraint_probability.values()]


# --- console side: model objects to request messages ------------------------------------------

def tissue_to_msg(tissue: model.TissueGeometry, wound_pose_m: np.ndarray, frame_id: str
                  ) -> TissueGeometryMsg:
    """Tissue geometry (mm) and the wound frame (4x4, m, in ``frame_id``) as a message."""
    msg = TissueGeometryMsg(
        tissue_angle=float(tissue.tissue_angle),
        entry_exit_distance=float(metres(tissue.entry_exit_distance)),
        wound_width=float(metres(tissue.wound_width)),
        desired_depth=float(metres(tissue.desired_depth or 0.0)),
    )
    msg.wound_frame.header.frame_id = frame_id
    msg.wound_frame.pose = poses_from_matrices(wound_pose_m)[0]
    return msg


def weights_to_msg(weights: model.SutureWeights) -> SutureWeights:
    return SutureWeights(**{name: float(getattr(weights, name))
                            for name in weights.__dataclass_fields__})


def constraints_to_msg(constraints: model.PlanningConstraints) -> PlanningConstraints:
    return PlanningConstraints(min_grasp_length=float(metres(constraints.min_grasp_length)),
                               tissue_clearance=float(metres(constraints.tissue_clearance)))


def message_to_dict(msg: Any) -> Any:
    """Any ROS message as plain Python types (for YAML/JSON), field by field."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: message_to_dict(getattr(msg, name))
                for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [message_to_dict(item) for item in msg]
    if isinstance(msg, bytes):
        return list(msg)
    return msg


# --- response side: model objects to messages ------------------------------------------------

def needle_to_msg(needle: NeedleSpec) -> Needle:
    return Needle(
        name=needle.name,
        manufacturer=needle.manufacturer or "",
        shape=float(needle.shape),
        diameter=float(metres(needle.diameter_mm)),
        arc_length=float(metres(needle.arc_length_mm)),
        point_type=needle.point_type or "",
        body_type=needle.body_type or "",
    )


def center_to_msg(center_mm: np.ndarray) -> Point:
    """Needle centre (s0, l0) in the suture plane as a wound-frame point (x, 0, z), m."""
    s0, l0 = metres(center_mm).tolist()
    return Point(x=s0, y=0.0, z=l0)


def parameters_to_msg(parameters: model.SutureParameters, grasp_length_mm: float
                      ) -> SutureParameters:
    return SutureParameters(
        entry_angle=float(parameters.beta_in),
        entry_error=float(metres(parameters.e_in)),
        depth=float(metres(parameters.d_h)),
        symmetry=float(metres(parameters.s_n)),
        exit_angle=float(parameters.beta_out),
        exit_error=float(metres(parameters.e_out)),
        grasp_length=float(metres(grasp_length_mm)),
    )


def duration(seconds: float) -> Duration:
    nanoseconds = round(float(seconds) * 1e9)
    return Duration(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def joint_trajectory_msg(header: Header, names, times: np.ndarray, q: np.ndarray
                         ) -> JointTrajectory:
    """Joint positions (N, n) at times (N,) as a trajectory_msgs/JointTrajectory."""
    trajectory = JointTrajectory(header=header, joint_names=list(names))
    trajectory.points = [
        JointTrajectoryPoint(positions=row, time_from_start=duration(t))
        for t, row in zip(np.asarray(times).tolist(), np.asarray(q).tolist(), strict=True)
    ]
    return trajectory


def seconds(time_from_start: Duration) -> float:
    """A builtin_interfaces/Duration in seconds."""
    return time_from_start.sec + 1e-9 * time_from_start.nanosec


def trajectory_to_msg(
    trajectory: NeedleTrajectory, wound_pose_m: np.ndarray, header
) -> NeedleTrajectoryMsg:
    """A wound-frame trajectory (mm) as a NeedleTrajectory message in the wound's parent (m)."""

    def in_parent(poses_mm: np.ndarray) -> array:
        return pack_poses(wound_pose_m @ to_m_transform(poses_mm))

    msg = NeedleTrajectoryMsg()
    msg.header = header
    msg.wound_pose = poses_from_matrices(wound_pose_m)[0]
    msg.time_from_start = array("d", np.asarray(trajectory.times, dtype=float).tobytes())
    msg.rotation_angle = array("d", np.asarray(trajectory.rotation_angle, dtype=float).tobytes())
    msg.phase = array("B", np.asarray(trajectory.phase, dtype=np.uint8).tobytes())
    msg.driver_grasping = np.asarray(trajectory.driver_grasping, dtype=bool).tolist()
    msg.receiver_grasping = np.asarray(trajectory.receiver_grasping, dtype=bool).tolist()
    msg.needle_poses = in_parent(trajectory.needle_poses)
    msg.driver_grasp_poses = in_parent(trajectory.driver_grasp_poses)
    msg.receiver_grasp_poses = in_parent(trajectory.receiver_grasp_poses)
    return msg


@dataclass(frozen=True)
class NeedleTrajectoryArrays:
    """A NeedleTrajectory message as arrays: SI units, poses (N, 4, 4) in ``frame_id``."""

    frame_id: str
    wound_pose: np.ndarray
    times: np.ndarray
    rotation_angle: np.ndarray
    phase: np.ndarray
    driver_grasping: np.ndarray
    receiver_grasping: np.ndarray
    needle_poses: np.ndarray
    driver_grasp_poses: np.ndarray
    receiver_grasp_poses: np.ndarray

    def __len__(self) -> int:
        return len(self.times)


def trajectory_from_msg(msg: NeedleTrajectoryMsg, field: str = "trajectory"
                        ) -> NeedleTrajectoryArrays:
    """Read a NeedleTrajectory message; every per-sample array must have the same N >= 2.

    Raises InvalidInputError naming the field (``trajectory.phase``) on a length mismatch, a bad
    pose or times that do not strictly increase.
    """
    with field_prefix(field):
        poses = {name: unpack_poses(getattr(msg, name), name)
                 for name in ("needle_poses", "driver_grasp_poses", "receiver_grasp_poses")}
        n = len(poses["needle_poses"])
        if n < 2:
            raise InvalidInputError("needle_poses", f"needs at least 2 samples, got {n}")
        for name in ("time_from_start", "rotation_angle", "phase", "driver_grasping",
                     "receiver_grasping", "driver_grasp_poses", "receiver_grasp_poses"):
            count = len(poses[name]) if name in poses else len(getattr(msg, name))
            if count != n:
                raise InvalidInputError(name, f"has {count} entries for {n} needle poses")
        times = np.asarray(msg.time_from_start, dtype=float)
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise InvalidInputError("time_from_start", "must be finite and strictly increase")
        phase = np.asarray(msg.phase, dtype=np.uint8)
        if (unknown := np.flatnonzero(phase > max(Phase))).size:
            k = int(unknown[0])
            raise InvalidInputError(f"phase[{k}]", f"must be a PHASE_* value (0-{int(max(Phase))}),"
                                                   f" got {int(phase[k])}")
        arrays = NeedleTrajectoryArrays(
            frame_id=msg.header.frame_id,
            wound_pose=pose_to_matrix(msg.wound_pose, "wound_pose"),
            times=times,
            rotation_angle=np.asarray(msg.rotation_angle, dtype=float),
            phase=phase,
            driver_grasping=np.asarray(msg.driver_grasping, dtype=bool),
            receiver_grasping=np.asarray(msg.receiver_grasping, dtype=bool),
            **poses,
        )
    return arrays


# --- wounds ------------------------------------------------------------------------------------

WOUND_KEYS = ("frame_id", "points", "normal", "tissue_angle", "entry_exit_distance",
              "wound_width", "spacing", "count", "end_margin")
#: Keys a wound read from a cloud adds (suture-wound): accepted in a wound file, not planned.
ESTIMATE_KEYS = ("edges", "uncertainty")


def _scalar_or_list(value: Any) -> Any:
    return list(value) if isinstance(value, (list, tuple)) else value


def wound_from_mapping(values: Any, field: str = "wound") -> Wound:
    """A wound description in SI (a YAML/JSON mapping with :data:`WOUND_KEYS`) as a Wound (mm).

    Raises InvalidInputError naming the key (``wound.spacing``).
    """
    with field_prefix(field):
        if not isinstance(values, dict):
            raise InvalidInputError("", f"must be a mapping of {', '.join(WOUND_KEYS)}")
        unknown = sorted(set(values) - set(WOUND_KEYS) - set(ESTIMATE_KEYS))
        if unknown:
            raise InvalidInputError(unknown[0], f"unknown key; expected {', '.join(WOUND_KEYS)}")
        for key in ("points", "normal", "tissue_angle", "entry_exit_distance", "wound_width"):
            if key not in values:
                raise InvalidInputError(key, "is missing")
        arrays = {key: _numbers(key, values[key]) for key in
                  ("points", "normal", "tissue_angle", "entry_exit_distance", "wound_width")}
        points, normal, angle = arrays["points"], arrays["normal"], arrays["tissue_angle"]
        lengths = arrays
        count = values.get("count")
        spacing = values.get("spacing")
        return Wound(
            points_mm=points * MM_PER_M, normal=normal, tissue_angle=angle,
            entry_exit_distance_mm=lengths["entry_exit_distance"] * MM_PER_M,
            wound_width_mm=lengths["wound_width"] * MM_PER_M,
            spacing_mm=None if spacing is None else _number("spacing", spacing) * MM_PER_M,
            count=count, end_margin_mm=_number("end_margin", values.get("end_margin", 0.0))
            * MM_PER_M, frame_id=values.get("frame_id") or DEFAULT_FRAME)


def _numbers(field: str, value: Any) -> np.ndarray:
    try:
        return np.asarray(_scalar_or_list(value), dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(field, f"must be numbers, got {value!r}") from None


def _number(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(field, f"must be a number, got {value!r}")
    return float(value)


def wound_from_msg(msg: WoundMsg, field: str = "wound") -> Wound:
    """A suture_msgs/Wound (SI) as a Wound (mm); InvalidInputError names the field."""
    with field_prefix(field):
        if msg.spacing != 0.0 and msg.count != 0:
            raise InvalidInputError("spacing", "give spacing or count, not both (the other 0)")
        spacing = None if msg.count else msg.spacing
        if spacing is not None and not spacing > 0.0:
            raise InvalidInputError("spacing", f"must be > 0 (or give count), got {spacing!r}")
        points = np.array([[p.x, p.y, p.z] for p in msg.points], dtype=float).reshape(-1, 3)
        normal = np.array([[v.x, v.y, v.z] for v in msg.normal], dtype=float).reshape(-1, 3)
        if len(normal) == 1:
            normal = normal[0]
        return Wound(
            points_mm=points * MM_PER_M, normal=normal,
            tissue_angle=_one_or_all(msg.tissue_angle),
            entry_exit_distance_mm=_one_or_all(msg.entry_exit_distance) * MM_PER_M,
            wound_width_mm=_one_or_all(msg.wound_width) * MM_PER_M,
            spacing_mm=None if spacing is None else spacing * MM_PER_M,
            count=int(msg.count) or None, end_margin_mm=mm(msg.end_margin),
            frame_id=msg.header.frame_id or DEFAULT_FRAME)


def _one_or_all(values) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    return array[0] if array.size == 1 else array


def wound_to_msg(wound: Wound) -> WoundMsg:
    """A Wound (mm) as a suture_msgs/Wound (SI)."""
    points = metres(wound.points_mm)
    msg = WoundMsg(
        points=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in points],
        normal=[Vector3(x=float(x), y=float(y), z=float(z)) for x, y, z in wound.normal],
        tissue_angle=[float(v) for v in wound.tissue_angle],
        entry_exit_distance=[float(v) for v in metres(wound.entry_exit_distance_mm)],
        wound_width=[float(v) for v in metres(wound.wound_width_mm)],
        spacing=float(metres(wound.spacing_mm or 0.0)), count=wound.count or 0,
        end_margin=float(metres(wound.end_margin_mm)))
    msg.header.frame_id = wound.frame_id
    return msg


def std_to_msg(std) -> SutureParameters:
    """Predicted std of the six parameters (mm, rad) as SutureParameters (SI; grasp_length 0)."""
    return SutureParameters(
        entry_angle=float(std.beta_in), entry_error=float(metres(std.e_in)),
        depth=float(metres(std.d_h)), symmetry=float(metres(std.s_n)),
        exit_angle=float(std.beta_out), exit_error=float(metres(std.e_out)))


def wound_prediction_to_msg(plan, response) -> None:
    """Fill a PlanWound response's prediction fields (SI), and each stitch's, from a wound
    plan's joint prediction (mm, rad); nothing without one."""
    prediction = plan.prediction
    if prediction is None:
        return
    response.success_probability = float(prediction.success_probability)
    response.spacing_std = [float(metres(v)) for v in prediction.spacing_std]
    response.robust_reached = bool(plan.robust is not None and plan.robust.reached)
    for msg, stitch in zip(response.stitches, prediction.stitches, strict=True):
        msg.success_probability = float(stitch.success_probability)
        if stitch.std is not None:
            msg.predicted_std = std_to_msg(stitch.std)
        msg.constraint_names = list(stitch.constraint_probability)
        msg.constraint_probabilities = [float(v) for v in
                                        stitch.constraint_probability.values()]


def stitch_plan_to_msg(stitch: StitchPlan, header) -> StitchPlanMsg:
    """One planned stitch (mm, in the wound's frame) as a suture_msgs/StitchPlan (SI)."""
    frame_m = to_m_transform(stitch.frame)
    msg = StitchPlanMsg(
        index=stitch.index, arc_position=float(metres(stitch.site.arc_mm)),
        frame=poses_from_matrices(frame_m)[0], feasible=stitch.feasible,
        reachable=stitch.reachable, reason=stitch.reason, driver_arm=stitch.driver_arm,
        driver_grasp_roll=float(stitch.driver_grasp.roll),
        driver_grasp_flipped=stitch.driver_grasp.flipped,
        receiver_grasp_roll=float(stitch.receiver_grasp.roll),
        receiver_grasp_flipped=stitch.receiver_grasp.flipped,
        cost=float(stitch.model.cost))
    if stitch.model.needle is not None:
        msg.center = center_to_msg(stitch.model.center_mm)
        msg.predicted = parameters_to_msg(stitch.model.parameters, stitch.model.grasp_length_mm)
    if stitch.trajectory is not None:
        msg.trajectory = trajectory_to_msg(stitch.trajectory, frame_m, header)
    return msg


def cloud_to_mm(points_m: np.ndarray) -> np.ndarray:
    """A point cloud (N, 3) in metres as millimetres, for the estimator."""
    return np.asarray(points_m, dtype=float) * MM_PER_M


def wound_estimate_to_mapping(estimate: WoundEstimate) -> dict[str, Any]:
    """A wound read from a cloud as the wound file's keys (SI, docs/wound.md) plus ``edges``
    (the measured entry and exit edges) and ``uncertainty``, which :func:`wound_from_mapping`
    accepts and leaves out (:data:`ESTIMATE_KEYS`)."""
    wound = estimate.wound
    mapping: dict[str, Any] = {
        "frame_id": wound.frame_id,
        "points": (wound.points_mm / MM_PER_M).tolist(),
        "normal": wound.normal.tolist(),
        "tissue_angle": np.asarray(wound.tissue_angle).tolist(),
        "entry_exit_distance": float(np.asarray(wound.entry_exit_distance_mm)[0]) / MM_PER_M,
        "wound_width": (np.asarray(wound.wound_width_mm) / MM_PER_M).tolist(),
    }
    if wound.count is not None:
        mapping["count"] = wound.count
    else:
        mapping["spacing"] = wound.spacing_mm / MM_PER_M
    mapping["end_margin"] = wound.end_margin_mm / MM_PER_M
    mapping["edges"] = {"entry": (estimate.entry_edge_mm / MM_PER_M).tolist(),
                        "exit": (estimate.exit_edge_mm / MM_PER_M).tolist()}
    mapping["uncertainty"] = {"tissue_angle_std": estimate.tissue_angle_std,
                              "wound_width_std": estimate.wound_width_std_mm / MM_PER_M,
                              "line_rms": estimate.line_rms_mm / MM_PER_M}
    return mapping


def points_to_msg(points_mm: np.ndarray) -> list[Point]:
    """Points (N, 3) in mm as geometry_msgs/Point in m."""
    return [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in metres(points_mm)]


#: The surgeon's defaults when a wound is read from a cloud (m): the paper's l_io, 6 mm apart.
CLOUD_DEFAULT_ENTRY_EXIT_DISTANCE_M = 0.016
CLOUD_DEFAULT_SPACING_M = 0.006


def cloud_wound_choices(msg: WoundMsg, field: str = "wound") -> dict[str, Any]:
    """The surgeon's choices of a Wound message, for a wound read from a cloud: keyword
    arguments of ``estimate_wound`` (mm); InvalidInputError names a bad field."""
    with field_prefix(field):
        distances = list(msg.entry_exit_distance)
        l_io = distances[0] if distances and distances[0] else CLOUD_DEFAULT_ENTRY_EXIT_DISTANCE_M
        validation.positive("entry_exit_distance", l_io, "m")
        if msg.spacing != 0.0 and msg.count != 0:
            raise InvalidInputError("spacing", "give spacing or count, not both (the other 0)")
        spacing = None if msg.count else (msg.spacing or CLOUD_DEFAULT_SPACING_M)
        if spacing is not None and not spacing > 0.0:
            raise InvalidInputError("spacing", f"must be > 0 (or give count), got {spacing!r}")
        return {"entry_exit_distance_mm": l_io * MM_PER_M,
                "spacing_mm": None if spacing is None else spacing * MM_PER_M,
                "count": int(msg.count) or None,
                "end_margin_mm": _number("end_margin", msg.end_margin) * MM_PER_M}

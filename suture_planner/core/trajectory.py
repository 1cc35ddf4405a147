"""Time-stamped SE(3) trajectory of the fixed-centre needle motion (no ROS).

From a suture plan (needle, needle centre, actual entry/exit points) this module builds the
poses of the needle and of the two instruments' grasp frames through the phases APPROACH, BITE,
DRIVE, HANDOFF, EXTRACTION and RELEASE. Everything is in the **wound frame** and in the
planner's units (mm, rad, s); `in_parent_frame` moves a trajectory into another frame (e.g. the
robot frame). The frames, the grasp offsets and the rotation sense are defined in
docs/trajectory.md; in short:

* Wound frame W: origin at the wound centre, x_W toward the entry side, z_W out of the tissue.
  The suture plane is W's x-z plane: suture-plane point (x, y) is W point (x, 0, y).
* Needle frame N: origin at the needle centre, z_N = y_W (the rotation axis), x_N from the centre
  to the tip, y_N = z_N x x_N (the tip's direction of travel). The needle turns by
  psi about z_N (right hand); psi = 0 when the tip touches the actual entry point.
* Grasp frame G (one per instrument, Raven frame-6 convention): origin on the needle's centreline,
  z_G = needle tangent toward the tip (jaw hinge axis), x_G = z_N (jaw bisector, pivot to tips),
  y_G = radial, outward from the needle centre (jaw closing direction).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import Protocol

import numpy as np

from suture_planner.core.errors import InvalidInputError

_ON_CIRCLE_TOLERANCE_MM = 1e-6


class Phase(IntEnum):
    """Trajectory phases; the numbers are the ones the ROS message carries."""

    APPROACH = 0
    BITE = 1
    DRIVE = 2
    HANDOFF = 3
    EXTRACTION = 4
    RELEASE = 5


class NeedleLike(Protocol):
    """The needle attributes the trajectory needs."""

    @property
    def radius_mm(self) -> float: ...

    @property
    def arc_angle(self) -> float: ...


class ConstraintsLike(Protocol):
    """The planning constraints the trajectory needs."""

    @property
    def min_grasp_length(self) -> float: ...


class PlanLike(Protocol):
    """The parts of a suture plan (e.g. `PlanResult`) the trajectory is built from.

    Points are (x, y) in the suture plane, mm; `needle` is None for an infeasible plan.
    """

    @property
    def needle(self) -> NeedleLike | None: ...

    @property
    def center_mm(self) -> np.ndarray: ...

    @property
    def entry_point_mm(self) -> np.ndarray: ...

    @property
    def exit_point_mm(self) -> np.ndarray: ...

    @property
    def constraints(self) -> ConstraintsLike: ...


def _is_finite(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _require_positive(field: str, value: float) -> None:
    if not (_is_finite(value) and value > 0):
        raise InvalidInputError(field, f"must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class TrajectoryOptions:
    """Sampling, timing and grasp settings (rad, rad/s, mm, mm/s, s).

    `angle_step` is the largest needle rotation between samples; translations and dwells are
    sampled at the matching time step `angle_step / angular_speed`. Grasp offsets are arc
    lengths: the driver's from the needle tail, the receiver's from the tip; `None` means half of
    the plan's `min_grasp_length` (l_ins).
    """

    angle_step: float = math.radians(1.0)
    angular_speed: float = math.radians(10.0)
    approach_distance_mm: float = 10.0
    approach_speed_mm_s: float = 5.0
    retreat_distance_mm: float = 10.0
    handoff_dwell_s: float = 2.0
    driver_grasp_offset_mm: float | None = None
    receiver_grasp_offset_mm: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "angle_step",
            "angular_speed",
            "approach_distance_mm",
            "approach_speed_mm_s",
            "retreat_distance_mm",
            "handoff_dwell_s",
        ):
            _require_positive(name, getattr(self, name))
        if self.angle_step > math.pi / 4:
            raise InvalidInputError(
                "angle_step", f"must be at most pi/4 rad, got {self.angle_step!r}"
            )
        for name in ("driver_grasp_offset_mm", "receiver_grasp_offset_mm"):
            value = getattr(self, name)
            if value is not None and not (_is_finite(value) and value >= 0):
                raise InvalidInputError(
                    name, f"must be None or a finite number >= 0, got {value!r}"
                )

    @property
    def time_step(self) -> float:
        """Nominal time between samples, s."""
        return self.angle_step / self.angular_speed


@dataclass(frozen=True)
class NeedleTrajectory:
    """Sampled needle and grasp poses; poses are (N, 4, 4) homogeneous transforms, mm.

    `rotation_angle` is psi (rad), `phase` holds `Phase` values. A grasp pose is the pose the
    instrument's grasp frame must have: attached to the needle while that instrument grasps,
    otherwise held at its hand-off pose (see docs/trajectory.md). `tip_exit_angle` and
    `handoff_angle` are the psi at which the tip reaches the exit point and the hand-off starts;
    the grasp arcs are measured from the tip.
    """

    times: np.ndarray
    rotation_angle: np.ndarray
    phase: np.ndarray
    needle_poses: np.ndarray
    driver_grasp_poses: np.ndarray
    receiver_grasp_poses: np.ndarray
    driver_grasping: np.ndarray
    receiver_grasping: np.ndarray
    needle_radius_mm: float
    needle_arc_angle: float
    tip_exit_angle: float
    handoff_angle: float
    driver_grasp_arc_mm: float
    receiver_grasp_arc_mm: float

    def __len__(self) -> int:
        return len(self.times)

    def needle_point_positions(self, arc_from_tip_mm: float) -> np.ndarray:
        """Positions (N, 3) of the needle point `arc_from_tip_mm` back from the tip."""
        local = _arc_point_in_needle_frame(self.needle_radius_mm, arc_from_tip_mm)
        return self.needle_poses[:, :3, :3] @ local + self.needle_poses[:, :3, 3]

    def tip_positions(self) -> np.ndarray:
        """Needle tip positions (N, 3)."""
        return self.needle_point_positions(0.0)

    def tail_positions(self) -> np.ndarray:
        """Needle tail (swage end) positions (N, 3)."""
        return self.needle_point_positions(self.needle_radius_mm * self.needle_arc_angle)

    def phase_slices(self) -> dict[Phase, slice]:
        """Index range of each phase, in phase order."""
        return {
            phase: slice(int(indices[0]), int(indices[-1]) + 1)
            for phase in Phase
            if (indices := np.flatnonzero(self.phase == phase)).size
        }


def _arc_point_in_needle_frame(radius_mm: float, arc_from_tip_mm: float) -> np.ndarray:
    angle = -arc_from_tip_mm / radius_mm
    return np.array([radius_mm * math.cos(angle), radius_mm * math.sin(angle), 0.0])


def needle_to_grasp_transform(radius_mm: float, arc_from_tip_mm: float) -> np.ndarray:
    """Constant pose (4, 4) of a grasp frame in the needle frame, `arc_from_tip_mm` from the tip.

    Columns of the rotation: x_G = z_N, y_G = outward radial, z_G = tangent toward the tip.
    """
    angle = -arc_from_tip_mm / radius_mm
    radial = np.array([math.cos(angle), math.sin(angle), 0.0])
    tangent_to_tip = np.array([-math.sin(angle), math.cos(angle), 0.0])
    transform = np.eye(4)
    transform[:3, 0] = (0.0, 0.0, 1.0)
    transform[:3, 1] = radial
    transform[:3, 2] = tangent_to_tip
    transform[:3, 3] = radius_mm * radial
    return transform


def _needle_poses(
    center_w: np.ndarray, bite_tip_angle: float, psi: np.ndarray, lift_mm: np.ndarray
) -> np.ndarray:
    """Needle poses (N, 4, 4) in W for rotation angles psi and lifts of the centre along z_W.

    `bite_tip_angle` is the tip's polar angle about the centre at psi = 0, measured in the
    suture plane from x_W toward z_W; the tip's angle decreases as psi grows.
    """
    tip_angle = bite_tip_angle - psi
    cos_a, sin_a = np.cos(tip_angle), np.sin(tip_angle)
    poses = np.zeros((psi.size, 4, 4))
    poses[:, 0, 0], poses[:, 2, 0] = cos_a, sin_a  # x_N: centre to tip
    poses[:, 0, 1], poses[:, 2, 1] = sin_a, -cos_a  # y_N = z_N x x_N: tip's travel
    poses[:, 1, 2] = 1.0  # z_N = y_W
    poses[:, :3, 3] = center_w
    poses[:, 2, 3] += lift_mm
    poses[:, 3, 3] = 1.0
    return poses


def _angles_after(start: float, stop: float, max_step: float) -> np.ndarray:
    """Evenly spaced angles in (start, stop], at most `max_step` apart; none if stop == start."""
    count = math.ceil((stop - start) / max_step - 1e-9)
    return np.linspace(start, stop, count + 1)[1:]


def _fractions(duration: float, time_step: float, minimum: int = 1) -> np.ndarray:
    """Fractions k/n, k = 1..n, with n such that duration/n <= time_step."""
    count = max(minimum, math.ceil(duration / time_step - 1e-9))
    return np.arange(1, count + 1) / count


def _polar_angle(point: np.ndarray, center: np.ndarray) -> float:
    return math.atan2(point[1] - center[1], point[0] - center[0])


def _check_on_circle(name: str, point: np.ndarray, center: np.ndarray, radius: float) -> None:
    off = abs(float(np.hypot(*(point - center))) - radius)
    if off > _ON_CIRCLE_TOLERANCE_MM:
        raise InvalidInputError(name, f"not on the needle circle (off by {off:.3g} mm)")


@dataclass(frozen=True)
class _StitchAngles:
    """The needle and the rotation angles of one stitch, checked for a fixed-centre motion."""

    radius: float
    arc_angle: float
    min_grasp: float
    center: np.ndarray  # (x, y) in the suture plane, mm
    bite_tip_angle: float  # polar angle of the tip at psi = 0
    tip_exit_angle: float  # psi when the tip reaches the exit point
    handoff_angle: float  # psi when the hand-off starts
    final_angle: float  # psi when the tail leaves the exit point

    @property
    def tail_free_at_handoff(self) -> float:
        """Needle length outside the entry side at hand-off, mm (negative: inside)."""
        return self.radius * (self.arc_angle - self.tip_exit_angle) - self.min_grasp


def _needle_of(plan: PlanLike) -> tuple[float, float, float]:
    """Radius, arc angle and min_grasp_length of the plan, validated."""
    needle = plan.needle
    if needle is None:
        raise InvalidInputError("needle", "the plan has no needle (no feasible plan was found)")
    _require_positive("needle.radius_mm", needle.radius_mm)
    arc_angle = needle.arc_angle
    if not (_is_finite(arc_angle) and 0 < arc_angle < 2 * math.pi):
        raise InvalidInputError("needle.arc_angle", f"must be in (0, 2 pi), got {arc_angle!r}")
    min_grasp = plan.constraints.min_grasp_length
    if not (_is_finite(min_grasp) and min_grasp >= 0):
        raise InvalidInputError(
            "constraints.min_grasp_length", f"must be a finite number >= 0, got {min_grasp!r}"
        )
    return float(needle.radius_mm), float(arc_angle), float(min_grasp)


def _stitch_angles(plan: PlanLike) -> _StitchAngles:
    """The stitch's angles; refuses points off the needle and motions that cannot be made."""
    radius, arc_angle, min_grasp = _needle_of(plan)
    center = np.asarray(plan.center_mm, dtype=float)
    entry = np.asarray(plan.entry_point_mm, dtype=float)
    exit_ = np.asarray(plan.exit_point_mm, dtype=float)
    _check_on_circle("entry_point_mm", entry, center, radius)
    _check_on_circle("exit_point_mm", exit_, center, radius)
    bite_tip_angle = _polar_angle(entry, center)
    tip_exit_angle = (bite_tip_angle - _polar_angle(exit_, center)) % (2 * math.pi)
    if tip_exit_angle == 0:
        raise InvalidInputError("exit_point_mm", "coincides with the entry point")
    angles = _StitchAngles(radius, arc_angle, min_grasp, center, bite_tip_angle, tip_exit_angle,
                           tip_exit_angle + min_grasp / radius, tip_exit_angle + arc_angle)
    if angles.final_angle > 2 * math.pi:
        raise InvalidInputError(
            "plan",
            "the tip would re-enter the tissue at the entry point before the tail leaves "
            "the exit point (needle arc plus arc in tissue exceeds a full turn)",
        )
    if angles.tail_free_at_handoff < 0:
        raise InvalidInputError(
            "plan",
            f"needle too short to hand off; the tail would be {-angles.tail_free_at_handoff:.3g}"
            f" mm inside the tissue when the tip is out by min_grasp_length = {min_grasp} mm",
        )
    return angles


def _grasp_offsets(options: TrajectoryOptions, angles: _StitchAngles) -> tuple[float, float]:
    """Driver's grasp arc from the tail and receiver's from the tip (mm), both outside the
    tissue at the hand-off."""
    driver_offset = _grasp_offset(options.driver_grasp_offset_mm, angles.min_grasp)
    receiver_offset = _grasp_offset(options.receiver_grasp_offset_mm, angles.min_grasp)
    if driver_offset > angles.tail_free_at_handoff:
        raise InvalidInputError(
            "driver_grasp_offset_mm",
            f"{driver_offset} mm from the tail is inside the tissue at hand-off; "
            f"at most {angles.tail_free_at_handoff:.3g} mm for this plan",
        )
    if receiver_offset > angles.min_grasp:
        raise InvalidInputError(
            "receiver_grasp_offset_mm",
            f"{receiver_offset} mm from the tip is inside the tissue at hand-off; "
            f"at most min_grasp_length = {angles.min_grasp} mm",
        )
    return driver_offset, receiver_offset


def generate_needle_trajectory(
    plan: PlanLike, options: TrajectoryOptions | None = None
) -> NeedleTrajectory:
    """Build the fixed-centre needle trajectory of `plan` in the wound frame.

    Raises InvalidInputError naming the offending field if the plan's points do not lie on its
    needle, the needle cannot be handed off or extracted about a fixed centre, or a grasp offset
    would put a grasp inside the tissue.
    """
    options = options or TrajectoryOptions()
    angles = _stitch_angles(plan)
    driver_offset, receiver_offset = _grasp_offsets(options, angles)
    samples = _sample(options, angles.tip_exit_angle, angles.handoff_angle, angles.final_angle)
    receiver_grasping = samples.phase >= Phase.HANDOFF
    center_w = np.array([angles.center[0], 0.0, angles.center[1]])
    needle_poses = _needle_poses(center_w, angles.bite_tip_angle, samples.psi, samples.lift)
    handoff_needle_pose = _needle_poses(
        center_w, angles.bite_tip_angle, np.array([angles.handoff_angle]), np.zeros(1)
    )[0]
    driver_arc = angles.radius * angles.arc_angle - driver_offset

    def grasp_poses(arc_from_tip: float, grasping: np.ndarray) -> np.ndarray:
        offset = needle_to_grasp_transform(angles.radius, arc_from_tip)
        held = handoff_needle_pose @ offset
        return np.where(grasping[:, None, None], needle_poses @ offset, held)

    return NeedleTrajectory(
        times=samples.times,
        rotation_angle=samples.psi,
        phase=samples.phase,
        needle_poses=needle_poses,
        driver_grasp_poses=grasp_poses(driver_arc, samples.driver_grasping),
        receiver_grasp_poses=grasp_poses(receiver_offset, receiver_grasping),
        driver_grasping=samples.driver_grasping,
        receiver_grasping=receiver_grasping,
        needle_radius_mm=angles.radius,
        needle_arc_angle=angles.arc_angle,
        tip_exit_angle=angles.tip_exit_angle,
        handoff_angle=angles.handoff_angle,
        driver_grasp_arc_mm=driver_arc,
        receiver_grasp_arc_mm=receiver_offset,
    )


def in_parent_frame(
    trajectory: NeedleTrajectory, parent_from_wound: np.ndarray
) -> NeedleTrajectory:
    """The same trajectory with every pose expressed in a parent frame (e.g. the robot frame).

    `parent_from_wound` (4, 4) is the wound frame's pose in the parent frame, translation in mm
    like the trajectory (convert lengths to metres only afterwards, for ROS).
    """
    transform = np.asarray(parent_from_wound, dtype=float)
    rotation = transform[:3, :3] if transform.shape == (4, 4) else None
    if (
        rotation is None
        or not np.all(np.isfinite(transform))
        or not np.allclose(transform[3], (0.0, 0.0, 0.0, 1.0))
        or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
        or np.linalg.det(rotation) < 0
    ):
        raise InvalidInputError(
            "parent_from_wound", "must be a finite 4x4 rigid transform (rotation, no scale)"
        )
    return replace(
        trajectory,
        needle_poses=transform @ trajectory.needle_poses,
        driver_grasp_poses=transform @ trajectory.driver_grasp_poses,
        receiver_grasp_poses=transform @ trajectory.receiver_grasp_poses,
    )


def _grasp_offset(configured: float | None, min_grasp: float) -> float:
    return min_grasp / 2 if configured is None else float(configured)


@dataclass(frozen=True)
class _Samples:
    """Per-sample rotation psi, time, phase, centre lift along z_W and driver-grasp flag."""

    psi: np.ndarray
    times: np.ndarray
    phase: np.ndarray
    lift: np.ndarray
    driver_grasping: np.ndarray

    @classmethod
    def join(cls, segments: list[tuple[Phase, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
             ) -> _Samples:
        """Concatenate (phase, psi, time, lift, driver grasping) segments in order."""
        phase = np.concatenate([np.full(psi.size, int(name)) for name, psi, *_ in segments])
        psi, times, lift, grasping = (
            np.concatenate([segment[column] for segment in segments]) for column in range(1, 5)
        )
        return cls(psi, times, phase, lift, grasping)


def _segment(phase: Phase, psi: np.ndarray, times: np.ndarray, lift: np.ndarray | None = None,
             driver_grasping: bool | np.ndarray = True
             ) -> tuple[Phase, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One phase's samples; no lift and a constant driver grasp unless given."""
    lift = np.zeros_like(psi) if lift is None else lift
    grasping = np.broadcast_to(np.asarray(driver_grasping, dtype=bool), psi.shape)
    return phase, psi, times, lift, grasping


def _sample(
    options: TrajectoryOptions, tip_exit_angle: float, handoff_angle: float, final_angle: float
) -> _Samples:
    """The samples of every phase.

    Every phase starts one sample after the previous one ends, so times strictly increase; the
    rotation phases include their end angle, and DRIVE includes the tip-exit angle.
    """
    time_step = options.time_step
    speed = options.angular_speed
    approach_time = options.approach_distance_mm / options.approach_speed_mm_s
    retreat_time = options.retreat_distance_mm / options.approach_speed_mm_s

    # Fractions of the approach still to go: 1, ..., > 0 (the bite sample is the 0).
    approach_left = 1.0 - np.concatenate(([0.0], _fractions(approach_time, time_step)[:-1]))
    drive = np.concatenate((_angles_after(0.0, tip_exit_angle, options.angle_step),
                            _angles_after(tip_exit_angle, handoff_angle, options.angle_step)))
    handoff_done = _fractions(options.handoff_dwell_s, time_step, minimum=2)
    extraction = _angles_after(handoff_angle, final_angle, options.angle_step)
    retreat_done = _fractions(retreat_time, time_step)

    bite_time = approach_time
    handoff_start = bite_time + handoff_angle / speed
    extraction_start = handoff_start + options.handoff_dwell_s
    release_start = extraction_start + (final_angle - handoff_angle) / speed
    # The driver lets go halfway through the hand-off dwell, after the receiver has closed at
    # its start.
    return _Samples.join([
        _segment(Phase.APPROACH, np.zeros_like(approach_left),
                 approach_time * (1.0 - approach_left),
                 options.approach_distance_mm * approach_left),
        _segment(Phase.BITE, np.zeros(1), np.array([bite_time])),
        _segment(Phase.DRIVE, drive, bite_time + drive / speed),
        _segment(Phase.HANDOFF, np.full_like(handoff_done, handoff_angle),
                 handoff_start + options.handoff_dwell_s * handoff_done,
                 driver_grasping=handoff_done <= 0.5),
        _segment(Phase.EXTRACTION, extraction,
                 extraction_start + (extraction - handoff_angle) / speed,
                 driver_grasping=False),
        _segment(Phase.RELEASE, np.full_like(retreat_done, final_angle),
                 release_start + retreat_time * retreat_done,
                 options.retreat_distance_mm * retreat_done, driver_grasping=False),
    ])

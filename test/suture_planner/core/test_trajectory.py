"""Tests of the fixed-centre needle trajectory (suture_planner.core.trajectory).

Plans are plain dataclasses built from a geometry: feasibility and the actual entry/exit points
come from the planner's model (suture_planner.core.model); the flat-tissue case is checked against
hand-computed angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from suture_planner.core import optimizer
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import (
    PlanningConstraints,
    TissueGeometry,
    entry_exit_points,
    evaluate,
)
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.core.trajectory import (
    NeedleTrajectory,
    Phase,
    TrajectoryOptions,
    generate_needle_trajectory,
    in_parent_frame,
    needle_to_grasp_transform,
)

TOL = 1e-9


@dataclass(frozen=True)
class FakeNeedle:
    radius_mm: float
    arc_angle: float


@dataclass(frozen=True)
class FakePlan:
    needle: FakeNeedle
    center_mm: np.ndarray
    entry_point_mm: np.ndarray
    exit_point_mm: np.ndarray
    constraints: PlanningConstraints


@dataclass(frozen=True)
class Case:
    """A suture geometry and the plan built from it; `surfaces` are (point, air-side normal)."""

    plan: FakePlan
    surfaces: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    arc_in_tissue: float


def build_case(
    gamma: float,
    l_io: float,
    w_w: float,
    shape: float,
    d_c: float,
    s0: float,
    l0: float,
    l_ins: float,
    h_ti: float = 0.0,
) -> Case | None:
    """The plan of this geometry (points from the planner's model), or None if infeasible."""
    tissue = TissueGeometry(gamma, l_io, w_w)
    constraints = PlanningConstraints(l_ins, h_ti)
    evaluation = evaluate(tissue, constraints, s0, l0, d_c, shape)
    if min(float(margin) for margin in evaluation.margins.values()) < 0:
        return None
    entry, exit_ = entry_exit_points(
        tissue, float(evaluation.entry_offset), float(evaluation.exit_offset)
    )
    radius, arc_angle = d_c / 2, 2 * math.pi * shape
    plan = FakePlan(FakeNeedle(radius, arc_angle), np.array([s0, l0]), entry, exit_, constraints)
    entry_surface, exit_surface = tissue.surfaces()
    surfaces = ((entry_surface.desired, entry_surface.normal),
                (exit_surface.desired, exit_surface.normal))
    # The model's l_g = r (arc - theta) / 2 gives the central angle theta of the arc in tissue.
    arc_in_tissue = arc_angle - 2 * float(evaluation.grasp_length) / radius
    return Case(plan, surfaces, arc_in_tissue)


def paper_case() -> Case:
    """Table I: gamma = 4 pi/5, l_io = 16, w_w = 5.5, CTX (48 mm, 1/2 circle), s0 = 0, l0 = 7.97."""
    case = build_case(PAPER_TISSUE.tissue_angle, PAPER_TISSUE.entry_exit_distance,
                      PAPER_TISSUE.wound_width, 0.5, 48 / (math.pi / 2), 0.0, 7.97, 10.0, 8.0)
    assert case is not None
    return case


def flat_case() -> Case:
    """Flat tissue, half-circle needle of radius 10 with its centre 5 mm above the surface."""
    case = build_case(math.pi, 16.0, 4.0, 0.5, 20.0, 0.0, 5.0, 4.0)
    assert case is not None
    return case


@st.composite
def feasible_cases(draw: st.DrawFn) -> Case:
    l_io = draw(st.floats(8.0, 25.0))
    d_c = draw(st.floats(10.0, 77.0))
    case = build_case(
        gamma=draw(st.floats(0.6 * math.pi, math.pi)),
        l_io=l_io,
        w_w=draw(st.floats(0.1, 0.5)) * l_io,
        shape=draw(st.sampled_from([1 / 4, 3 / 8, 1 / 2, 5 / 8])),
        d_c=d_c,
        s0=draw(st.floats(-l_io / 4, l_io / 4)),
        l0=draw(st.floats(-d_c / 4, d_c / 2)),
        l_ins=draw(st.floats(2.0, 10.0)),
        h_ti=draw(st.floats(0.0, 8.0)),
    )
    assume(case is not None)
    assert case is not None
    return case


def assert_close(actual: object, desired: object, atol: float = TOL) -> None:
    """Element-wise equality up to round-off, also for values near zero."""
    np.testing.assert_allclose(actual, desired, rtol=1e-9, atol=atol)


def in_plane(points_w: np.ndarray) -> np.ndarray:
    """Wound-frame points (..., 3) as suture-plane points (..., 2)."""
    return points_w[..., [0, 2]]


def outside_tissue(case: Case, points_w: np.ndarray) -> np.ndarray:
    """True where a point is on the air side of at least one tissue surface line."""
    points = in_plane(points_w)
    distances = [(points - origin) @ normal for origin, normal in case.surfaces]
    return np.maximum(*distances) >= -1e-9


def inverse(poses: np.ndarray) -> np.ndarray:
    result = np.zeros_like(poses)
    rotation_t = np.swapaxes(poses[..., :3, :3], -1, -2)
    result[..., :3, :3] = rotation_t
    result[..., :3, 3] = -(rotation_t @ poses[..., :3, 3, None])[..., 0]
    result[..., 3, 3] = 1.0
    return result


FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])


# --- options ---------------------------------------------------------------------------------


def test_default_options_sample_one_degree_at_the_nominal_time_step() -> None:
    options = TrajectoryOptions()
    assert options.angle_step == pytest.approx(math.radians(1))
    assert options.time_step == pytest.approx(options.angle_step / options.angular_speed)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("angle_step", 0.0),
        ("angle_step", 1.0),
        ("angular_speed", -1.0),
        ("approach_distance_mm", math.nan),
        ("approach_speed_mm_s", 0.0),
        ("retreat_distance_mm", -2.0),
        ("handoff_dwell_s", math.inf),
        ("driver_grasp_offset_mm", -0.1),
        ("receiver_grasp_offset_mm", math.nan),
    ],
)
def test_invalid_options_name_the_field(field: str, value: float) -> None:
    with pytest.raises(InvalidInputError) as raised:
        TrajectoryOptions(**{field: value})
    assert raised.value.field == field


# --- hand-computed cases ---------------------------------------------------------------------


def test_flat_tissue_angles_and_bite_pose_match_hand_computation() -> None:
    trajectory = generate_needle_trajectory(flat_case().plan)
    # Centre 5 mm above the surface, r = 10: entry and exit at -30 and -150 degrees.
    assert trajectory.tip_exit_angle == pytest.approx(2 * math.pi / 3)
    assert trajectory.handoff_angle == pytest.approx(2 * math.pi / 3 + 4.0 / 10.0)
    assert trajectory.rotation_angle[-1] == pytest.approx(2 * math.pi / 3 + math.pi)
    bite = trajectory.needle_poses[trajectory.phase == Phase.BITE][0]
    expected_x = np.array([math.cos(-math.pi / 6), 0.0, math.sin(-math.pi / 6)])
    assert_close(bite[:3, 0], expected_x)
    assert_close(bite[:3, 2], [0.0, 1.0, 0.0])
    assert_close(bite[:3, 3], [0.0, 0.0, 5.0])
    assert_close(bite[:3, :3] @ [10.0, 0, 0] + bite[:3, 3], [5 * 3**0.5, 0, 0])


def test_paper_case_hand_off_leaves_min_grasp_length_on_both_sides() -> None:
    case = paper_case()
    trajectory = generate_needle_trajectory(case.plan)
    radius = case.plan.needle.radius_mm
    assert trajectory.tip_exit_angle == pytest.approx(case.arc_in_tissue)
    # The switching constraint is active for this plan: l_g = 10 mm on each side.
    grasp_length = (48.0 - radius * trajectory.tip_exit_angle) / 2
    assert grasp_length == pytest.approx(10.0, abs=0.05)
    at_handoff = trajectory.phase == Phase.HANDOFF
    tip_out = radius * (trajectory.rotation_angle[at_handoff] - trajectory.tip_exit_angle)
    assert_close(tip_out, 10.0)
    assert trajectory.driver_grasp_arc_mm == pytest.approx(48.0 - 5.0)
    assert trajectory.receiver_grasp_arc_mm == pytest.approx(5.0)


def test_tip_moves_from_the_entry_side_down_into_the_tissue() -> None:
    trajectory = generate_needle_trajectory(paper_case().plan)
    drive = trajectory.phase_slices()[Phase.DRIVE]
    tips = trajectory.tip_positions()[drive]
    assert np.all(np.diff(tips[:, 0]) < 0)
    first_step = tips[0] - trajectory.tip_positions()[trajectory.phase == Phase.BITE][0]
    assert first_step[2] < 0
    # y_N is the tip's direction of travel.
    bite = trajectory.needle_poses[trajectory.phase == Phase.BITE][0]
    assert first_step @ bite[:3, 1] == pytest.approx(np.linalg.norm(first_step), rel=1e-3)


# --- properties over random feasible geometries -----------------------------------------------


@FAST
@given(feasible_cases())
def test_needle_centre_stays_fixed_while_the_needle_is_in_tissue(case: Case) -> None:
    trajectory = generate_needle_trajectory(case.plan)
    fixed = (trajectory.phase >= Phase.BITE) & (trajectory.phase <= Phase.EXTRACTION)
    centre_w = np.array([case.plan.center_mm[0], 0.0, case.plan.center_mm[1]])
    assert_close(trajectory.needle_poses[fixed, :3, 3], centre_w[None].repeat(fixed.sum(), 0))
    rotations = trajectory.needle_poses[:, :3, :3]
    assert_close(
        rotations @ np.swapaxes(rotations, 1, 2), np.eye(3)[None].repeat(len(trajectory), 0)
    )
    assert_close(np.linalg.det(rotations), 1.0)
    assert_close(rotations[:, :, 2], [[0.0, 1.0, 0.0]] * len(trajectory))


@FAST
@given(feasible_cases())
def test_tip_passes_through_the_actual_entry_and_exit_points(case: Case) -> None:
    trajectory = generate_needle_trajectory(case.plan)
    tips = in_plane(trajectory.tip_positions())
    tails = in_plane(trajectory.tail_positions())
    assert_close(tips[trajectory.phase == Phase.BITE][0], case.plan.entry_point_mm)
    drive = trajectory.phase == Phase.DRIVE
    distance_to_exit = np.hypot(*(tips[drive] - case.plan.exit_point_mm).T)
    assert distance_to_exit.min() < 1e-9
    assert_close(trajectory.rotation_angle[drive][distance_to_exit.argmin()], case.arc_in_tissue)
    last_extraction = np.flatnonzero(trajectory.phase == Phase.EXTRACTION)[-1]
    assert_close(tails[last_extraction], case.plan.exit_point_mm)


@FAST
@given(feasible_cases())
def test_phases_are_ordered_contiguous_and_finely_sampled(case: Case) -> None:
    options = TrajectoryOptions()
    trajectory = generate_needle_trajectory(case.plan, options)
    slices = trajectory.phase_slices()
    assert list(slices) == list(Phase)
    assert slices[Phase.APPROACH].start == 0
    assert slices[Phase.RELEASE].stop == len(trajectory)
    for before, after in zip(list(slices.values()), list(slices.values())[1:], strict=False):
        assert before.stop == after.start
    assert slices[Phase.BITE].stop - slices[Phase.BITE].start == 1
    assert np.all(np.diff(trajectory.times) > 0)
    assert np.all(np.diff(trajectory.rotation_angle) >= 0)
    assert np.diff(trajectory.rotation_angle).max() <= options.angle_step + TOL
    centre_steps = np.linalg.norm(np.diff(trajectory.needle_poses[:, :3, 3], axis=0), axis=1)
    assert centre_steps.max() <= options.approach_speed_mm_s * options.time_step + TOL
    # Rotation phases advance at the nominal angular speed.
    for phase in (Phase.DRIVE, Phase.EXTRACTION):
        section = slice(slices[phase].start - 1, slices[phase].stop)
        assert_close(
            np.diff(trajectory.rotation_angle[section]) / np.diff(trajectory.times[section]),
            options.angular_speed,
        )


@FAST
@given(feasible_cases())
def test_grasp_points_stay_on_the_needle_outside_the_tissue(case: Case) -> None:
    trajectory = generate_needle_trajectory(case.plan)
    radius = case.plan.needle.radius_mm
    needle_length = radius * case.plan.needle.arc_angle
    for poses, grasping, arc in (
        (trajectory.driver_grasp_poses, trajectory.driver_grasping, trajectory.driver_grasp_arc_mm),
        (
            trajectory.receiver_grasp_poses,
            trajectory.receiver_grasping,
            trajectory.receiver_grasp_arc_mm,
        ),
    ):
        assert 0 <= arc <= needle_length
        held = poses[grasping]
        in_needle = inverse(trajectory.needle_poses[grasping]) @ held
        assert_close(in_needle, in_needle[:1].repeat(len(held), 0))
        assert_close(in_needle[0], needle_to_grasp_transform(radius, arc))
        assert np.all(outside_tissue(case, held[:, :3, 3]))
    # Someone holds the needle at every sample; both hold it during part of the hand-off.
    assert np.all(trajectory.driver_grasping | trajectory.receiver_grasping)
    both = trajectory.driver_grasping & trajectory.receiver_grasping
    assert both.any()
    assert np.all(trajectory.phase[both] == Phase.HANDOFF)


@FAST
@given(feasible_cases())
def test_whole_needle_is_out_of_tissue_during_approach_and_release(case: Case) -> None:
    trajectory = generate_needle_trajectory(case.plan)
    length = case.plan.needle.radius_mm * case.plan.needle.arc_angle
    slices = trajectory.phase_slices()
    # Up to the bite, and after the tail has left the exit point (last extraction sample on).
    indices = np.r_[
        slices[Phase.APPROACH].start : slices[Phase.BITE].stop,
        slices[Phase.EXTRACTION].stop - 1 : len(trajectory),
    ]
    for arc in np.linspace(0.0, length, 25):
        points = trajectory.needle_point_positions(arc)[indices]
        assert np.all(outside_tissue(case, points))


# --- frames, hand-off bookkeeping, composition -----------------------------------------------


def test_grasp_frame_axes_follow_the_documented_convention() -> None:
    radius, arc = 15.0, 7.0
    offset = needle_to_grasp_transform(radius, arc)
    angle = -arc / radius
    radial = np.array([math.cos(angle), math.sin(angle), 0.0])
    assert_close(offset[:3, 3], radius * radial)
    assert_close(offset[:3, 0], [0.0, 0.0, 1.0])
    assert_close(offset[:3, 1], radial)
    # z_G points along the needle toward the tip (decreasing arc from the tip).
    closer_to_tip = needle_to_grasp_transform(radius, arc - 1e-4)[:3, 3]
    direction = (closer_to_tip - offset[:3, 3]) / np.linalg.norm(closer_to_tip - offset[:3, 3])
    assert_close(offset[:3, 2], direction, atol=1e-4)
    assert np.linalg.det(offset[:3, :3]) == pytest.approx(1.0)


def test_hand_off_flags_and_held_poses() -> None:
    trajectory = generate_needle_trajectory(paper_case().plan)
    slices = trajectory.phase_slices()
    handoff = slices[Phase.HANDOFF]
    assert not trajectory.receiver_grasping[: handoff.start].any()
    assert trajectory.receiver_grasping[handoff.start :].all()
    assert trajectory.driver_grasping[: handoff.start + 1].all()
    assert not trajectory.driver_grasping[handoff.stop - 1 :].any()
    # Free instruments hold their hand-off pose: the receiver before, the driver after.
    hand_off_pose = trajectory.receiver_grasp_poses[handoff.start]
    assert_close(
        trajectory.receiver_grasp_poses[: handoff.start],
        np.broadcast_to(hand_off_pose, (handoff.start, 4, 4)),
    )
    released = ~trajectory.driver_grasping
    assert_close(
        trajectory.driver_grasp_poses[released],
        np.broadcast_to(trajectory.driver_grasp_poses[handoff.start], (released.sum(), 4, 4)),
    )


def test_approach_and_release_translate_along_wound_z() -> None:
    options = TrajectoryOptions(approach_distance_mm=6.0, retreat_distance_mm=4.0)
    trajectory = generate_needle_trajectory(flat_case().plan, options)
    slices = trajectory.phase_slices()
    poses = trajectory.needle_poses
    bite = poses[slices[Phase.BITE].start]
    approach = poses[slices[Phase.APPROACH]]
    assert_close(approach[:, :3, :3], np.broadcast_to(bite[:3, :3], approach[:, :3, :3].shape))
    assert_close(approach[0, :3, 3] - bite[:3, 3], [0.0, 0.0, 6.0])
    end_of_extraction = poses[slices[Phase.EXTRACTION].stop - 1]
    assert_close(poses[-1, :3, :3], end_of_extraction[:3, :3])
    assert_close(poses[-1, :3, 3] - end_of_extraction[:3, 3], [0.0, 0.0, 4.0])
    assert_close(trajectory.times[slices[Phase.APPROACH]][[0, -1]], [0.0, 6.0 / 5.0 * (1 - 1 / 12)])


def test_timing_scales_with_angular_speed_and_angle_step_sets_resolution() -> None:
    plan = paper_case().plan
    slow = generate_needle_trajectory(plan, TrajectoryOptions(angular_speed=0.1))
    fast = generate_needle_trajectory(plan, TrajectoryOptions(angular_speed=0.2))
    rotating = slow.phase_slices()[Phase.DRIVE]
    drive_time = slow.times[rotating.stop - 1] - slow.times[rotating.start - 1]
    assert drive_time == pytest.approx(slow.handoff_angle / 0.1)
    fast_drive = fast.phase_slices()[Phase.DRIVE]
    assert fast.times[fast_drive.stop - 1] - fast.times[fast_drive.start - 1] == pytest.approx(
        drive_time / 2
    )
    coarse = generate_needle_trajectory(plan, TrajectoryOptions(angle_step=math.radians(5)))
    fine_count = np.count_nonzero(slow.phase == Phase.DRIVE)
    coarse_count = np.count_nonzero(coarse.phase == Phase.DRIVE)
    assert coarse_count < fine_count / 4


def test_in_parent_frame_composes_every_pose() -> None:
    trajectory = generate_needle_trajectory(flat_case().plan)
    angle = 0.7
    parent_from_wound = np.eye(4)
    parent_from_wound[:3, :3] = [
        [math.cos(angle), -math.sin(angle), 0.0],
        [math.sin(angle), math.cos(angle), 0.0],
        [0.0, 0.0, 1.0],
    ]
    parent_from_wound[:3, 3] = [100.0, -20.0, 50.0]
    moved = in_parent_frame(trajectory, parent_from_wound)
    assert isinstance(moved, NeedleTrajectory)
    assert_close(
        moved.tip_positions(),
        trajectory.tip_positions() @ parent_from_wound[:3, :3].T + parent_from_wound[:3, 3],
    )
    for name in ("needle_poses", "driver_grasp_poses", "receiver_grasp_poses"):
        assert_close(getattr(moved, name), parent_from_wound @ getattr(trajectory, name))
    np.testing.assert_array_equal(moved.times, trajectory.times)
    for invalid in (2 * parent_from_wound, np.eye(3)):
        with pytest.raises(InvalidInputError) as raised:
            in_parent_frame(trajectory, invalid)
        assert raised.value.field == "parent_from_wound"


# --- rejected plans --------------------------------------------------------------------------


def test_point_off_the_needle_circle_is_rejected() -> None:
    plan = flat_case().plan
    moved = FakePlan(
        plan.needle,
        plan.center_mm,
        plan.entry_point_mm + np.array([0.5, 0.0]),
        plan.exit_point_mm,
        plan.constraints,
    )
    with pytest.raises(InvalidInputError) as raised:
        generate_needle_trajectory(moved)
    assert raised.value.field == "entry_point_mm"


def test_needle_too_short_for_the_hand_off_is_rejected() -> None:
    plan = flat_case().plan
    long_grasp = FakePlan(
        plan.needle,
        plan.center_mm,
        plan.entry_point_mm,
        plan.exit_point_mm,
        PlanningConstraints(min_grasp_length=11.0),  # only pi/3 * 10 = 10.5 mm is out of tissue
    )
    with pytest.raises(InvalidInputError, match="too short to hand off"):
        generate_needle_trajectory(long_grasp)


def test_tip_reentering_before_the_tail_leaves_is_rejected() -> None:
    # Centre on flat tissue: half a turn in tissue, plus a 5/8 needle, is more than a full turn.
    five_eighths = FakePlan(
        FakeNeedle(10.0, 2 * math.pi * 5 / 8),
        np.zeros(2),
        np.array([10.0, 0.0]),
        np.array([-10.0, 0.0]),
        PlanningConstraints(2.0),
    )
    with pytest.raises(InvalidInputError, match="re-enter"):
        generate_needle_trajectory(five_eighths)


@pytest.mark.parametrize(
    ("field", "value"), [("driver_grasp_offset_mm", 6.6), ("receiver_grasp_offset_mm", 4.1)]
)
def test_grasp_offsets_that_would_grasp_in_tissue_are_rejected(field: str, value: float) -> None:
    # Flat case: 10.47 mm of needle lies outside the tissue at hand-off, 4 mm on the tip side.
    generate_needle_trajectory(flat_case().plan, TrajectoryOptions(**{field: value - 0.2}))
    with pytest.raises(InvalidInputError) as raised:
        generate_needle_trajectory(flat_case().plan, TrajectoryOptions(**{field: value}))
    assert raised.value.field == field


def test_zero_min_grasp_length_hands_off_as_the_tip_exits() -> None:
    case = build_case(math.pi, 16.0, 4.0, 0.5, 20.0, 0.0, 5.0, 0.0)
    assert case is not None
    trajectory = generate_needle_trajectory(case.plan)
    assert trajectory.handoff_angle == trajectory.tip_exit_angle
    assert np.all(np.diff(trajectory.times) > 0)
    assert trajectory.receiver_grasp_arc_mm == 0.0


def test_planner_result_is_accepted_and_matches_its_grasp_length() -> None:
    tissue = PAPER_TISSUE
    result = optimizer.plan(tissue, constraints=PlanningConstraints(10.0, 8.0))
    assert result.needle is not None
    trajectory = generate_needle_trajectory(result)
    radius = result.needle.radius_mm
    grasp_length = (result.needle.arc_length_mm - radius * trajectory.tip_exit_angle) / 2
    assert grasp_length == pytest.approx(result.grasp_length_mm, abs=1e-9)
    bite_tip = in_plane(trajectory.tip_positions()[trajectory.phase == Phase.BITE][0])
    assert_close(bite_tip, result.entry_point_mm)


def test_infeasible_planner_result_is_rejected() -> None:
    tissue = PAPER_TISSUE
    result = optimizer.plan(tissue, constraints=PlanningConstraints(100.0, 8.0))
    assert not result.feasible
    with pytest.raises(InvalidInputError) as raised:
        generate_needle_trajectory(result)
    assert raised.value.field == "needle"

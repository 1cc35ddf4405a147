"""RViz output of a plan: the needle tip path and markers of the suture plane; and of a wound
read from a cloud: its fitted surfaces, edges and line.

Geometry comes from the plan in the wound frame (mm) and is moved into the wound's parent
frame (m) through :mod:`suture_planner.ros.conversions`, like every other message.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from suture_planner.core.perception.wound_estimate import WoundEstimate
from suture_planner.core.trajectory import Phase
from suture_planner.ros import conversions
from suture_planner.ros.planner_service import PlanOutcome

NAMESPACE = "suture_plan"


def tip_path(outcome: PlanOutcome, header: Header) -> Path:
    """The needle tip over the whole trajectory, in the wound's parent frame."""
    tips_mm = outcome.trajectory.tip_positions()
    poses = outcome.trajectory.needle_poses.copy()
    poses[:, :3, 3] = tips_mm
    path = Path(header=header)
    for pose in conversions.poses_from_matrices(outcome.wound_pose_m @
                                                conversions.to_m_transform(poses)):
        path.poses.append(PoseStamped(header=header, pose=pose))
    return path


def _suture_plane_points(outcome: PlanOutcome, points_xy_mm: np.ndarray) -> list[Point]:
    """Suture-plane points (x, y) in mm as wound-parent points in m."""
    points_xy_mm = np.atleast_2d(points_xy_mm)
    wound_frame = np.column_stack([points_xy_mm[:, 0], np.zeros(len(points_xy_mm)),
                                   points_xy_mm[:, 1], np.ones(len(points_xy_mm))])
    wound_frame[:, :3] = conversions.metres(wound_frame[:, :3])
    parent = (outcome.wound_pose_m @ wound_frame.T).T
    return [Point(x=x, y=y, z=z) for x, y, z in parent[:, :3].tolist()]


def _marker(header: Header, marker_id: int, kind: int, rgba: tuple[float, float, float, float],
            points: list[Point], width_m: float) -> Marker:
    marker = Marker(header=header, ns=NAMESPACE, id=marker_id, type=kind, action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = width_m
    marker.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    marker.points = points
    return marker


def plan_markers(outcome: PlanOutcome, header: Header) -> MarkerArray:
    """Tissue surfaces, wound gap, needle arc at the bite, desired and actual entry/exit."""
    tissue = outcome.result.tissue
    overhang = 0.25 * tissue.entry_exit_distance
    entry_surface, exit_surface = (s.polyline(overhang) for s in tissue.surfaces())
    entry_edge, exit_edge = tissue.edges()
    below = np.array([0.0, tissue.entry_exit_distance])
    wound = np.stack([entry_edge, entry_edge - below, exit_edge - below, exit_edge])
    trajectory = outcome.trajectory
    bite = int(np.flatnonzero(trajectory.phase == Phase.BITE)[0])
    arc_lengths = np.linspace(0.0, trajectory.needle_radius_mm * trajectory.needle_arc_angle, 60)
    arc_xy = np.array([trajectory.needle_point_positions(s)[bite, [0, 2]] for s in arc_lengths])
    desired = tissue.desired_points()
    actual = np.vstack([outcome.result.entry_point_mm, outcome.result.exit_point_mm])

    tissue_rgba = (0.9, 0.6, 0.6, 1.0)
    markers = [
        _marker(header, 0, Marker.LINE_STRIP, tissue_rgba,
                _suture_plane_points(outcome, entry_surface), 0.0005),
        _marker(header, 1, Marker.LINE_STRIP, tissue_rgba,
                _suture_plane_points(outcome, exit_surface), 0.0005),
        _marker(header, 2, Marker.LINE_STRIP, (0.6, 0.1, 0.1, 1.0),
                _suture_plane_points(outcome, wound), 0.0003),
        _marker(header, 3, Marker.LINE_STRIP, (0.8, 0.8, 0.85, 1.0),
                _suture_plane_points(outcome, arc_xy), 0.0006),
        _marker(header, 4, Marker.SPHERE_LIST, (0.1, 0.4, 1.0, 1.0),
                _suture_plane_points(outcome, desired), 0.0012),
        _marker(header, 5, Marker.SPHERE_LIST, (0.1, 0.8, 0.2, 1.0),
                _suture_plane_points(outcome, actual), 0.0012),
    ]
    return MarkerArray(markers=markers)


#: Marker namespace of a wound read from a cloud.
CLOUD_NAMESPACE = "wound_from_cloud"


def wound_estimate_markers(estimate: WoundEstimate, header: Header) -> MarkerArray:
    """A wound read from a cloud: its two fitted surfaces (triangles, from each edge to the
    desired point), its entry and exit edges and the stitch line (the wound's points)."""
    markers = []
    for marker_id, strip in enumerate(estimate.surfaces_mm):
        near, far = strip[:, 0], strip[:, 1]
        triangles = np.stack([near[:-1], far[:-1], far[1:], near[:-1], far[1:], near[1:]],
                             axis=1).reshape(-1, 3)
        markers.append(_marker(header, marker_id, Marker.TRIANGLE_LIST, (0.9, 0.6, 0.5, 0.5),
                               conversions.points_to_msg(triangles), 1.0))
    for marker_id, (points, rgba, width) in enumerate(
            ((estimate.entry_edge_mm, (0.9, 0.1, 0.1, 1.0), 0.0004),
             (estimate.exit_edge_mm, (0.1, 0.3, 0.9, 1.0), 0.0004),
             (estimate.wound.points_mm, (0.1, 0.1, 0.1, 1.0), 0.0006)), start=2):
        markers.append(_marker(header, marker_id, Marker.LINE_STRIP, rgba,
                               conversions.points_to_msg(points), width))
    for marker in markers:
        marker.ns = CLOUD_NAMESPACE
    return MarkerArray(markers=markers)

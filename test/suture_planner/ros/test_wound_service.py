"""/plan_wound on planner_node (the installed executable, its own OS process), over DDS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point, Vector3
from suture_msgs.srv import PlanSuture, PlanWound

from suture_planner.core.paper import PAPER_CONSTRAINTS
from suture_planner.core.workcell import default_wound_pose
from suture_planner.ros import conversions

POSE = default_wound_pose()


def wound_request(**changes) -> PlanWound.Request:
    """A straight 24 mm wound through the work cell's wound pose, 4 stitches 6 mm apart."""
    centre, along, normal = POSE[:3, 3], POSE[:3, 1], POSE[:3, 2]
    request = PlanWound.Request(constraints=conversions.constraints_to_msg(PAPER_CONSTRAINTS))
    wound = request.wound
    wound.header.frame_id = "raven_base"
    wound.points = [Point(x=float(x), y=float(y), z=float(z))
                    for x, y, z in (centre - 0.012 * along, centre + 0.012 * along)]
    wound.normal = [Vector3(x=float(normal[0]), y=float(normal[1]), z=float(normal[2]))]
    wound.tissue_angle = [4 * math.pi / 5]
    wound.entry_exit_distance = [0.016]
    wound.wound_width = [0.0055]
    wound.spacing = 0.006
    wound.end_margin = 0.003
    for name, value in changes.items():
        setattr(wound, name, value)
    return request


@pytest.fixture(scope="module")
def planner(start_module_process, module_ros):
    """One planner_node for the module's tests, which only ask it for plans."""
    node = start_module_process("planner_node")
    client = module_ros.node.create_client(PlanWound, "/plan_wound")
    assert client.wait_for_service(timeout_sec=30.0), node.output()
    return node, client, module_ros


def test_a_work_cell_wound_is_planned_with_every_stitch_executable(planner):
    _, client, ros = planner
    response = ros.call(client, wound_request(), timeout=60.0)
    assert response.success, response.message
    assert response.needle.name and response.direction in (1, -1)
    assert len(response.stitches) == 4
    arcs = sorted(s.arc_position for s in response.stitches)
    np.testing.assert_allclose(arcs, [0.003, 0.009, 0.015, 0.021], atol=1e-9)
    for stitch in response.stitches:
        assert stitch.feasible and stitch.reachable and stitch.reason == ""
        assert stitch.driver_arm in ("left", "right")
        trajectory = conversions.trajectory_from_msg(stitch.trajectory)
        assert trajectory.frame_id == "raven_base"
        assert len(trajectory) > 100
        # The stitch's frame is its wound frame: the needle centre sits on its x-z plane.
        frame = conversions.pose_to_matrix(stitch.frame)
        centre_in_frame = np.linalg.inv(frame) @ trajectory.needle_poses[0][:, 3]
        assert abs(centre_in_frame[1]) < 1e-9
        assert centre_in_frame[0] == pytest.approx(stitch.center.x, abs=1e-9)
    assert response.cost == pytest.approx(sum(s.cost for s in response.stitches))


BAD_WOUNDS = [
    ("fewer than 2 points", dict(points=[Point(x=0.05, y=0.0, z=-0.13)]), "wound.points"),
    ("NaN", dict(points=[Point(x=0.05, y=0.0, z=-0.13), Point(x=math.nan, y=0.0, z=-0.13)]),
     "wound.points[1]"),
    ("zero normal", dict(normal=[Vector3()]), "wound.normal"),
    ("normal along the line", dict(normal=[Vector3(x=float(POSE[0, 1]), y=float(POSE[1, 1]),
                                                   z=float(POSE[2, 1]))]), "wound.normal"),
    ("spacing 0", dict(spacing=0.0), "wound.spacing"),
    ("negative spacing", dict(spacing=-0.004), "wound.spacing"),
    ("longer than 0.2 m", dict(points=[Point(x=0.05, y=-0.15, z=-0.13),
                                       Point(x=0.05, y=0.15, z=-0.13)]), "wound.points"),
]


def test_bad_wounds_are_refused_naming_the_field_and_the_node_stays_up(planner):
    node, client, ros = planner
    for what, changes, field in BAD_WOUNDS:
        response = ros.call(client, wound_request(**changes))
        assert not response.success, what
        assert field in response.message, (what, response.message)
        assert response.stitches == []
    unknown = wound_request()
    unknown.wound.header.frame_id = "camera"
    response = ros.call(client, unknown)
    assert not response.success and "wound.header.frame_id" in response.message
    assert "camera" in response.message
    assert node.process.poll() is None
    good = ros.call(client, wound_request(count=1, spacing=0.0), timeout=60.0)
    assert good is not None and good.success, node.output()


def test_plan_suture_with_an_empty_wound_frame_plans_at_the_work_cell_pose(planner):
    _, _, ros = planner
    client = ros.node.create_client(PlanSuture, "/plan_suture")
    assert client.wait_for_service(timeout_sec=30.0)
    request = PlanSuture.Request()
    request.tissue.tissue_angle = 4 * math.pi / 5
    request.tissue.entry_exit_distance = 0.016
    request.tissue.wound_width = 0.0055
    response = ros.call(client, request)
    assert response.success, response.message
    trajectory = conversions.trajectory_from_msg(response.trajectory)
    assert trajectory.frame_id == "raven_base"
    np.testing.assert_allclose(trajectory.wound_pose, POSE, atol=1e-9)

"""/plan_wound from a PointCloud2: the wound read from the cloud is planned, the same plan as
its estimate sent as a wound; clouds without a wound are refused and the node stays up."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from std_msgs.msg import Header
from suture_msgs.srv import PlanWound

from suture_planner.core.paper import PAPER_CONSTRAINTS
from suture_planner.core.perception.phantom import PhantomSpec, make_phantom
from suture_planner.core.perception.wound_estimate import estimate_wound
from suture_planner.ros import conversions
from suture_planner.ros.point_clouds import cloud_to_msg


def _conftest():
    """The repository's conftest module (its process and ROS session helpers)."""
    return next(m for m in list(sys.modules.values())
                if hasattr(m, "RosSession") and hasattr(m, "RunningProcess"))


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    helpers = _conftest()
    log = tmp_path_factory.mktemp("planner") / "planner_node.log"
    node = helpers.RunningProcess([str(helpers.installed_executable("planner_node"))], log)
    session = helpers.RosSession("cloud_test_client")
    client = session.node.create_client(PlanWound, "/plan_wound")
    try:
        assert client.wait_for_service(timeout_sec=30.0), node.output()
        yield node, client, session
    finally:
        session.close()
        node.stop()


@pytest.fixture(scope="module")
def phantom():
    return make_phantom(PhantomSpec(point_count=30_000, seed=5))


def _request(cloud_msg) -> PlanWound.Request:
    request = PlanWound.Request(constraints=conversions.constraints_to_msg(PAPER_CONSTRAINTS),
                                use_cloud=True, cloud=cloud_msg)
    request.wound.entry_exit_distance = [0.016]
    request.wound.spacing = 0.006
    return request


def test_a_cloud_gives_the_plan_of_its_estimate(planner, phantom):
    _, client, ros = planner
    points_m = phantom.points_mm / 1000.0
    from_cloud = ros.call(client, _request(cloud_to_msg(points_m, Header(frame_id="raven_base"),
                                                        "f4")), timeout=60.0)
    assert from_cloud.success, from_cloud.message
    assert len(from_cloud.entry_edge) == len(from_cloud.wound.points) >= 5
    assert 0 < from_cloud.tissue_angle_std < 0.05 and 0 < from_cloud.line_rms < 3e-4
    # The same cloud estimated here (float32, as sent) and planned as a wound.
    sent = points_m.astype(np.float32).astype(float) * 1000.0
    estimate = estimate_wound(sent, "raven_base", 16.0, spacing_mm=6.0)
    wound_request = PlanWound.Request(
        constraints=conversions.constraints_to_msg(PAPER_CONSTRAINTS),
        wound=conversions.wound_to_msg(estimate.wound))
    as_wound = ros.call(client, wound_request, timeout=60.0)
    assert as_wound.success, as_wound.message
    assert as_wound.needle.name == from_cloud.needle.name
    assert as_wound.direction == from_cloud.direction
    assert len(as_wound.stitches) == len(from_cloud.stitches)
    for a, b in zip(as_wound.stitches, from_cloud.stitches, strict=True):
        assert a.arc_position == pytest.approx(b.arc_position, abs=1e-9)
        assert a.cost == pytest.approx(b.cost, rel=1e-9)
        assert a.driver_arm == b.driver_arm


def _flat_cloud(count: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.column_stack((rng.uniform(-0.01, 0.01, (count, 2)), np.zeros(count)))


@pytest.mark.parametrize(("points", "frame", "words"), [
    (np.zeros((0, 3)), "raven_base", "empty"),
    (np.full((1000, 3), np.nan), "raven_base", "all 1000 are NaN"),
    (_flat_cloud(100), "raven_base", "too few points"),
    (_flat_cloud(5000), "raven_base", "no gap"),
    (_flat_cloud(5000), "camera_optical", "cloud.header.frame_id"),
])
def test_clouds_without_a_wound_are_refused_and_the_node_stays_up(planner, points, frame,
                                                                    words):
    node, client, ros = planner
    response = ros.call(client, _request(cloud_to_msg(points, Header(frame_id=frame))))
    assert response is not None and not response.success
    assert words in response.message and "cloud" in response.message
    assert node.process.poll() is None

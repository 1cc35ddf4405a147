"""/plan_wound answers how sure it is: the wound's and every stitch's prediction, robust too.

One planner_node (the installed executable, its own OS process) serves the whole module.
"""

from __future__ import annotations

import math
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from geometry_msgs.msg import Point, Vector3
from suture_msgs.srv import PlanWound

from suture_planner.core.model import CONSTRAINT_NAMES
from suture_planner.core.paper import PAPER_CONSTRAINTS
from suture_planner.core.workcell import default_wound_pose
from suture_planner.ros import conversions

POSE = default_wound_pose()


def wound_request(**changes) -> PlanWound.Request:
    """The straight 24 mm wound through the work cell's pose, 4 stitches 6 mm apart."""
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
        setattr(request, name, value)
    return request


@pytest.fixture(scope="module")
def planner(tmp_path_factory) -> Iterator:
    """One planner_node for the module, and a client node in this process."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from suture_planner.apps.trials.system import spawn
    from suture_planner.ros.ros_env import call_with_retries, spin_until

    executable = Path(get_package_prefix("suture_planner")) / "lib" / "suture_planner" / \
        "planner_node"
    log_path = tmp_path_factory.mktemp("planner") / "planner_node.log"
    with open(log_path, "w") as log:
        process = spawn([str(executable)], stdout=log, stderr=subprocess.STDOUT)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("test_wound_prediction", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def call(request, timeout: float):
        return call_with_retries(client, request, lambda done, seconds: spin_until(
            executor, done, seconds), timeout, 3)

    try:
        client = node.create_client(PlanWound, "/plan_wound")
        assert client.wait_for_service(timeout_sec=30.0), log_path.read_text()
        yield call
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def test_the_answer_carries_the_wounds_and_every_stitchs_prediction_in_si(planner):
    response = planner(wound_request(), timeout=60.0)
    assert response.success, response.message
    assert 0.0 < response.success_probability < 1.0
    assert len(response.spacing_std) == 3
    assert all(0.0 < v < 0.002 for v in response.spacing_std)  # metres, not mm
    assert not response.robust_reached
    for stitch in response.stitches:
        assert 0.0 < stitch.success_probability < 1.0
        assert list(stitch.constraint_names) == list(CONSTRAINT_NAMES)
        assert len(stitch.constraint_probabilities) == len(CONSTRAINT_NAMES)
        assert 0.0 < stitch.predicted_std.entry_error < 0.005  # metres
        assert 0.0 < stitch.predicted_std.entry_angle < 0.2  # rad
    # The stitches share the tissue measurement: the wound is not their product.
    product = math.prod(s.success_probability for s in response.stitches)
    assert response.success_probability > product


def test_a_robust_request_reaches_the_asked_probability_at_every_stitch(planner):
    nominal = planner(wound_request(), timeout=60.0)
    robust = planner(wound_request(robust=True, min_success=0.9), timeout=120.0)
    assert robust.success and robust.robust_reached, robust.message
    assert all(s.success_probability >= 0.9 for s in robust.stitches)
    assert [s.center.z for s in robust.stitches] != [s.center.z for s in nominal.stitches]
    whole = planner(wound_request(robust=True, min_success=0.9, whole_wound=True),
                    timeout=120.0)
    assert whole.robust_reached and whole.success_probability >= 0.9, whole.message


@pytest.mark.parametrize(("changes", "named"), [
    (dict(robust=True, min_success=1.0), "min_success"),
    (dict(robust=True, min_success=-0.5), "min_success"),
    (dict(min_success=0.9), "robust"),
    (dict(whole_wound=True), "robust"),
    (dict(robust=True, mode=PlanWound.Request.MODE_CONTINUOUS), "catalogue"),
])
def test_a_request_it_cannot_honour_is_refused_naming_the_field(planner, changes, named):
    response = planner(wound_request(**changes), timeout=60.0)
    assert not response.success
    assert named in response.message

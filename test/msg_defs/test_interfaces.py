"""suture_msgs over real DDS: two OS processes exchange a PlanSuture request and response."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest
from suture_msgs.srv import PlanSuture

# A second process serving /interface_check: it answers from the request's own fields, so the
# test sees that every nested field crossed the wire in both directions.
ECHO_SERVER = textwrap.dedent(
    """
    import rclpy
    from suture_msgs.srv import PlanSuture

    def answer(request, response):
        response.success = True
        response.message = ",".join(request.needle_names)
        response.cost = request.tissue.entry_exit_distance / request.tissue.wound_width
        response.center.x = request.tissue.wound_frame.pose.position.x
        response.predicted.depth = request.constraints.min_grasp_length
        response.needle.name = request.tissue.wound_frame.header.frame_id
        response.trajectory.rotation_angle = [request.weights.depth, float(request.mode)]
        return response

    rclpy.init()
    node = rclpy.create_node("interface_echo_server")
    node.create_service(PlanSuture, "/interface_check", answer)
    print("serving", flush=True)
    rclpy.spin(node)
    """
)


def test_plan_suture_round_trip_between_two_processes(start_process, ros):
    server = start_process([sys.executable, "-c", ECHO_SERVER])
    client = ros.node.create_client(PlanSuture, "/interface_check")
    assert client.wait_for_service(timeout_sec=20.0), server.output()

    request = PlanSuture.Request()
    request.tissue.entry_exit_distance = 0.016
    request.tissue.wound_width = 0.0055
    request.tissue.wound_frame.header.frame_id = "raven_base"
    request.tissue.wound_frame.pose.position.x = 0.123
    request.constraints.min_grasp_length = 0.011
    request.weights.depth = 2.5
    request.mode = PlanSuture.Request.MODE_CONTINUOUS
    request.needle_names = ["CTX", "CT-1"]

    response = ros.call(client, request, timeout=20.0)

    assert response is not None, server.output()
    assert response.success
    assert response.message == "CTX,CT-1"
    assert response.cost == 0.016 / 0.0055
    assert response.center.x == 0.123
    assert response.predicted.depth == 0.011
    assert response.needle.name == "raven_base"
    assert list(response.trajectory.rotation_angle) == [2.5, 1.0]
    assert server.process.poll() is None, "the server died"


def test_defaults_carry_the_documented_si_values():
    request = PlanSuture.Request()
    assert request.weights.entry_angle == 1.0 and request.weights.exit_error == 1.0
    assert request.constraints.min_grasp_length == 0.010
    assert request.constraints.tissue_clearance == 0.008
    assert request.mode == PlanSuture.Request.MODE_CATALOG


# --- the interface files as `ros2 interface show` prints them -----------------------------------

INTERFACE_FILES = sorted(
    path for kind in ("msg", "srv", "action")
    for path in (Path(__file__).resolve().parents[2] / "msg_defs" / kind).glob(f"*.{kind}"))
SEPARATORS = ("---",)


def _parsed(line: str):
    from rosidl_adapter.parser import parse_message_string

    return parse_message_string("suture_msgs", "Check", line)


def _shown_without_comments(path: Path) -> list[str]:
    """The lines `ros2 interface show` prints for a nested type: comment lines, blank lines and
    trailing comments dropped, exactly by the rule of ros2interface's show verb."""
    shown = []
    for line in path.read_text().splitlines():
        if line in SEPARATORS:
            shown.append(line)
            continue
        spec = _parsed(line)
        if not line.strip() or spec.annotations["comment"]:
            continue
        shown.append(line)
    return shown


def test_there_are_interface_files():
    assert {p.name for p in INTERFACE_FILES} >= {"NeedleTrajectory.msg", "PlanSuture.srv",
                                                   "ExecuteTrajectory.action"}


@pytest.mark.parametrize("path", INTERFACE_FILES, ids=lambda p: p.name)
def test_nested_show_prints_no_stray_comment_marks(path):
    stray = [line for line in _shown_without_comments(path) if line.lstrip().startswith("#")]
    assert not stray, f"{path.name}: lines shown as bare '#' when nested: {stray}"


@pytest.mark.parametrize("path", INTERFACE_FILES, ids=lambda p: p.name)
def test_every_field_and_constant_carries_a_comment(path):
    """A field or constant has a trailing comment or a comment line right above it."""
    uncommented = []
    previous_is_comment = False
    for line in path.read_text().splitlines():
        spec = None if line in SEPARATORS or not line.strip() else _parsed(line)
        entries = [] if spec is None else [*spec.fields, *spec.constants]
        for entry in entries:
            if not previous_is_comment and not entry.annotations.get("comment"):
                uncommented.append(entry.name)
        previous_is_comment = spec is not None and bool(spec.annotations["comment"]) and \
            not entries
    assert not uncommented, f"{path.name}: no comment for {uncommented}"

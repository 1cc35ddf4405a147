"""planner_node as its own OS process (the installed executable), talked to over DDS."""

from __future__ import annotations

import itertools
import math
import threading
import time

import numpy as np
import pytest
from nav_msgs.msg import Path
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from suture_msgs.msg import NeedleTrajectory
from suture_msgs.srv import PlanSuture
from visualization_msgs.msg import MarkerArray

from suture_planner import plan
from suture_planner.core.paper import PAPER_TISSUE
from suture_planner.ros.contract import PLANNER_PARAMETERS
from suture_planner.ros.conversions import metres

PAPER = {"tissue_angle": PAPER_TISSUE.tissue_angle,
         "entry_exit_distance": metres(PAPER_TISSUE.entry_exit_distance),
         "wound_width": metres(PAPER_TISSUE.wound_width)}


def paper_request(**tissue_overrides) -> PlanSuture.Request:
    request = PlanSuture.Request()
    for name, value in {**PAPER, **tissue_overrides}.items():
        setattr(request.tissue, name, value)
    request.tissue.wound_frame.header.frame_id = "raven_base"
    request.tissue.wound_frame.pose.position.z = 0.05
    return request


@pytest.fixture(scope="module")
def ros(module_ros):
    """One client node for the module, beside its one planner_node."""
    return module_ros


@pytest.fixture(scope="module")
def planner(start_module_process, ros):
    """One planner_node for the module's tests; a test that changes a parameter puts it
    back."""
    node = start_module_process("planner_node")
    client = ros.node.create_client(PlanSuture, "/plan_suture")
    assert client.wait_for_service(timeout_sec=30.0), node.output()
    return node, client


def assert_paper_plan(response: PlanSuture.Response) -> None:
    expected = plan(PAPER_TISSUE)
    assert response.success, response.message
    assert "CTX" in response.needle.name
    assert response.needle.shape == 0.5
    assert response.needle.diameter == pytest.approx(0.048 / (math.pi / 2))
    assert response.cost == pytest.approx(expected.cost)
    assert response.center.z == pytest.approx(expected.center_mm[1] / 1000)
    assert response.predicted.entry_angle == pytest.approx(expected.parameters.beta_in)
    assert response.predicted.depth == pytest.approx(expected.parameters.d_h / 1000)
    assert response.predicted.grasp_length >= 0.010 - 1e-6
    assert len(response.alternatives) == len(response.alternative_costs) > 0
    assert list(response.alternative_costs) == sorted(response.alternative_costs)


def test_paper_case_returns_ctx_and_a_full_trajectory(planner, ros):
    node, client = planner
    response = ros.call(client, paper_request())
    assert response is not None, node.output()
    assert_paper_plan(response)
    trajectory = response.trajectory
    n = len(trajectory.time_from_start)
    assert n > 100
    assert trajectory.header.frame_id == "raven_base"
    for field in ("rotation_angle", "phase", "driver_grasping", "receiver_grasping"):
        assert len(getattr(trajectory, field)) == n, field
    for field in ("needle_poses", "driver_grasp_poses", "receiver_grasp_poses"):
        assert len(getattr(trajectory, field)) == NeedleTrajectory.POSE_SIZE * n, field
    assert set(trajectory.phase) == set(range(6))
    assert list(trajectory.phase) == sorted(trajectory.phase)
    assert all(b > a for a, b in itertools.pairwise(trajectory.time_from_start))
    # The needle centre stays fixed during the rotation phases, in the robot frame (m).
    needle = np.reshape(trajectory.needle_poses, (n, NeedleTrajectory.POSE_SIZE))
    rotating = [i for i, p in enumerate(trajectory.phase)
                if p in (NeedleTrajectory.PHASE_DRIVE, NeedleTrajectory.PHASE_EXTRACTION)]
    centres = {(round(needle[i, 0], 9), round(needle[i, 2], 9)) for i in rotating}
    assert centres == {(round(response.center.x, 9), round(0.05 + response.center.z, 9))}


def invalid_requests() -> list[tuple[str, PlanSuture.Request]]:
    """At least 20 bad requests, each with the field its message must name."""
    cases: list[tuple[str, PlanSuture.Request]] = []

    def case(field, **tissue):
        request = paper_request(**tissue)
        cases.append((field, request))
        return request

    case("tissue_angle", tissue_angle=0.0)
    case("tissue_angle", tissue_angle=-1.0)
    case("tissue_angle", tissue_angle=3.5)
    case("tissue_angle", tissue_angle=math.nan)
    case("tissue_angle", tissue_angle=math.inf)
    case("entry_exit_distance", entry_exit_distance=0.0)
    case("entry_exit_distance", entry_exit_distance=-0.016)
    case("entry_exit_distance", entry_exit_distance=math.nan)
    case("wound_width", wound_width=0.0)
    case("wound_width", wound_width=-0.001)
    case("wound_width", wound_width=0.016)
    case("wound_width", wound_width=0.03)
    case("desired_depth", desired_depth=-0.002)
    case("desired_depth", desired_depth=math.inf)
    case("orientation").tissue.wound_frame.pose.orientation.w = 0.0
    case("orientation").tissue.wound_frame.pose.orientation.x = math.nan
    case("position").tissue.wound_frame.pose.position.y = math.inf
    case("entry_angle").weights.entry_angle = -1.0
    case("depth").weights.depth = math.nan
    zero = case("weights")
    for name in ("entry_angle", "entry_error", "depth", "symmetry", "exit_angle", "exit_error"):
        setattr(zero.weights, name, 0.0)
    case("min_grasp_length").constraints.min_grasp_length = -0.01
    case("tissue_clearance").constraints.tissue_clearance = math.nan
    case("mode").mode = 7
    case("needle_names").needle_names = ["No Such Needle 9000"]
    too_sure = case("min_success")
    too_sure.robust, too_sure.min_success = True, 1.5
    return cases


def test_invalid_requests_are_refused_with_the_field_named_and_the_node_keeps_serving(
        planner, ros):
    node, client = planner
    cases = invalid_requests()
    assert len(cases) >= 20
    for field, request in cases:
        response = ros.call(client, request)
        assert response is not None, f"no answer for bad {field}: {node.output()}"
        assert not response.success, field
        assert field in response.message, (field, response.message)
    assert node.process.poll() is None, node.output()
    assert_paper_plan(ros.call(client, paper_request()))


def test_four_clients_at_once_all_get_correct_answers(planner, ros):
    _, client = planner
    clients = [client] + [ros.node.create_client(PlanSuture, "/plan_suture") for _ in range(3)]
    for extra in clients[1:]:
        assert extra.wait_for_service(timeout_sec=10.0)
    futures = [c.call_async(paper_request()) for c in clients]
    assert ros.spin_until(lambda: all(f.done() for f in futures), timeout=60.0)
    for future in futures:
        assert_paper_plan(future.result())


def test_latched_path_and_markers_reach_a_late_subscriber(planner, ros):
    _, client = planner
    response = ros.call(client, paper_request())
    assert response.success
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
    received: dict[str, object] = {}
    done = threading.Event()

    def keep(name):
        def callback(msg):
            received[name] = msg
            if len(received) == 2:
                done.set()
        return callback

    ros.node.create_subscription(Path, "/planned_tip_path", keep("path"), latched)
    ros.node.create_subscription(MarkerArray, "/plan_markers", keep("markers"), latched)
    assert ros.spin_until(done.is_set, timeout=30.0), received.keys()
    path, markers = received["path"], received["markers"]
    assert path.header.frame_id == "raven_base"
    assert len(path.poses) == len(response.trajectory.time_from_start)
    assert len(markers.markers) >= 6
    assert all(m.header.frame_id == "raven_base" for m in markers.markers)


def test_a_stream_of_requests_does_not_hold_back_the_rviz_output(planner, ros):
    """RViz output waits for an idle service, but at most about a second."""
    _, client = planner
    paths = []
    ros.node.create_subscription(Path, "/planned_tip_path", paths.append, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 3.0
    calls = 0
    while time.monotonic() < deadline:  # back to back: the node is never idle for 50 ms
        assert ros.call(client, paper_request()).success
        calls += 1
    assert paths, f"no tip path published during {calls} back-to-back calls over 3 s"


def test_invalid_parameters_are_refused_with_a_reason(start_process, planner, ros):
    bad_start = start_process("planner_node", "--ros-args", "-p", "search.diameter_min:=-0.01")
    assert bad_start.process.wait(timeout=30) == 2
    assert "search.diameter_min" in bad_start.output()

    node, plan_client = planner
    client = ros.node.create_client(SetParameters, "/planner_node/set_parameters")
    assert client.wait_for_service(timeout_sec=30.0), node.output()

    def set_angle_step(value: float):
        return ros.call(client, SetParameters.Request(parameters=[
            Parameter("trajectory.angle_step", Parameter.Type.DOUBLE, value).to_parameter_msg(),
        ])).results[0]

    refused = ros.call(client, SetParameters.Request(parameters=[
        Parameter("catalog_file", Parameter.Type.STRING, "/no/such.csv").to_parameter_msg(),
    ]))
    assert not refused.results[0].successful
    assert "catalog_file" in refused.results[0].reason
    try:
        assert set_angle_step(0.05).successful
        coarse = ros.call(plan_client, paper_request())
        assert coarse.success and abs(coarse.trajectory.rotation_angle[-1]
                                      - coarse.trajectory.rotation_angle[-2]) <= 0.05 + 1e-9
    finally:
        assert set_angle_step(PLANNER_PARAMETERS["trajectory.angle_step"].default).successful
    assert node.process.poll() is None


def test_plans_carry_their_prediction_and_a_robust_request_reaches_min_success(planner, ros):
    node, client = planner
    nominal = ros.call(client, paper_request())
    assert nominal is not None, node.output()
    assert 0.3 <= nominal.success_probability <= 0.7 and not nominal.robust_reached
    assert nominal.predicted_std.entry_error > 0.0 and nominal.predicted_std.entry_angle > 0.0
    assert nominal.predicted_std.entry_error < 0.005  # m: a few tenths of a mm, not metres
    probability = dict(zip(nominal.constraint_names, nominal.constraint_probabilities,
                           strict=True))
    assert probability["grasp_switching"] == pytest.approx(nominal.success_probability)
    request = paper_request()
    request.robust = True  # min_success 0: the node's default, 0.95
    robust = ros.call(client, request)
    assert robust.success and robust.robust_reached, robust.message
    assert robust.success_probability >= 0.95
    assert robust.cost > nominal.cost
    assert robust.predicted.grasp_length > nominal.predicted.grasp_length


def test_a_bad_error_model_parameter_is_refused_naming_it(start_process, ros):
    bad_start = start_process("planner_node", "--ros-args", "-p",
                              "error_model.grasp_angle_std:=-0.1")
    assert bad_start.process.wait(timeout=30) == 2
    assert "error_model.grasp_angle_std" in bad_start.output()


def test_errors_speak_the_message_units_and_millimetres_get_a_hint(planner, ros):
    _, client = planner
    negative = ros.call(client, paper_request(wound_width=-0.0055))
    assert not negative.success
    assert "tissue.wound_width: must be > 0 m, got -0.0055 m" in negative.message
    in_mm = ros.call(client, paper_request(entry_exit_distance=16.0, wound_width=5.5))
    assert not in_mm.success
    assert "tissue.entry_exit_distance" in in_mm.message and "millimetres" in in_mm.message
    assert "0.016 m" in in_mm.message


def test_an_empty_frame_id_plans_in_raven_base_and_nothing_goes_out_without_a_frame(planner,
                                                                                    ros):
    _, client = planner
    request = paper_request()
    request.tissue.wound_frame.header.frame_id = ""
    response = ros.call(client, request)
    assert response.success, response.message
    assert response.trajectory.header.frame_id == "raven_base"
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
    received = {}
    ros.node.create_subscription(Path, "/planned_tip_path",
                                 lambda m: received.setdefault("path", m), latched)
    ros.node.create_subscription(MarkerArray, "/plan_markers",
                                 lambda m: received.setdefault("markers", m), latched)
    assert ros.spin_until(lambda: len(received) == 2, timeout=30.0)
    assert received["path"].header.frame_id == "raven_base"
    assert all(p.header.frame_id == "raven_base" for p in received["path"].poses)
    assert all(m.header.frame_id == "raven_base" for m in received["markers"].markers)


def test_parameters_are_described_with_units_and_ranges_and_take_integers(start_process, ros):
    """A planner of its own (an integer given at start-up), named apart from the module's."""
    from rcl_interfaces.srv import DescribeParameters, GetParameters

    node = start_process("planner_node", "--ros-args", "-r", "__node:=planner_node_integers",
                         "-p", "trajectory.handoff_dwell:=3")
    describe = ros.node.create_client(DescribeParameters,
                                      "/planner_node_integers/describe_parameters")
    assert describe.wait_for_service(timeout_sec=30.0), node.output()
    names = ["search.diameter_min", "trajectory.angular_speed", "default_frame"]
    descriptors = ros.call(describe, DescribeParameters.Request(names=names)).descriptors
    assert "[m]" in descriptors[0].description
    assert descriptors[0].floating_point_range[0].to_value > 0.0
    assert "[rad/s]" in descriptors[1].description
    assert "frame" in descriptors[2].description
    setter = ros.node.create_client(SetParameters, "/planner_node_integers/set_parameters")
    assert setter.wait_for_service(timeout_sec=30.0)
    answer = ros.call(setter, SetParameters.Request(parameters=[
        Parameter("trajectory.approach_speed", Parameter.Type.INTEGER, 0).to_parameter_msg()]))
    assert not answer.results[0].successful  # 0 m/s: refused, in the parameter's unit
    assert "trajectory.approach_speed: must be > 0 m/s, got 0 m/s" in answer.results[0].reason
    answer = ros.call(setter, SetParameters.Request(parameters=[
        Parameter("trajectory.handoff_dwell", Parameter.Type.INTEGER, 1).to_parameter_msg()]))
    assert answer.results[0].successful, answer.results[0].reason
    getter = ros.node.create_client(GetParameters, "/planner_node_integers/get_parameters")
    assert getter.wait_for_service(timeout_sec=30.0)
    value = ros.call(getter, GetParameters.Request(names=["trajectory.handoff_dwell"])).values[0]
    assert value.double_value == 1.0  # stored as the double it stands for

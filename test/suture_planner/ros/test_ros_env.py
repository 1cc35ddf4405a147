"""ros_env: a service answer that raises becomes a failure response, and the error is named."""

import signal
import time

import pytest
from rclpy.logging import get_logger

from suture_planner.ros.ros_env import answer_safely, ensure_localhost_discovery


def test_an_exception_while_answering_becomes_a_named_failure():
    def broken():
        raise IndexError("phase 9 is not a phase")

    answer = answer_safely(get_logger("test_ros_env"), broken, lambda reason: ("failed", reason))
    assert answer[0] == "failed"
    assert "IndexError: phase 9 is not a phase" in answer[1] and "log" in answer[1]
    assert answer_safely(get_logger("test_ros_env"), lambda: "fine", lambda r: r) == "fine"


def test_discovery_defaults_to_localhost_but_keeps_a_deliberate_setting():
    environ = {}
    assert ensure_localhost_discovery(environ) == "LOCALHOST"
    assert ensure_localhost_discovery({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}) == "SUBNET"


def test_a_service_slower_than_one_attempt_is_still_heard(ros):
    """Each attempt's window is timeout / attempts; an earlier request's answer still counts."""
    from std_srvs.srv import Trigger

    from suture_planner.ros.ros_env import call_with_retries

    calls = []

    def slow(_request, response):
        calls.append(time.monotonic())
        time.sleep(0.6)
        response.success, response.message = True, f"answer {len(calls)}"
        return response

    ros.node.create_service(Trigger, "/slow_trigger", slow)
    client = ros.node.create_client(Trigger, "/slow_trigger")
    assert client.wait_for_service(timeout_sec=10.0)
    answer = call_with_retries(client, Trigger.Request(), lambda done, seconds: ros.spin_until(
        done, timeout=seconds), timeout=1.2, attempts=3)
    assert answer is not None and answer.success, calls
    assert answer.message == "answer 1"


# --- every node executable ends cleanly on SIGINT and on SIGTERM ---------------------------------

def _ready(ros, executable: str):
    """A predicate: the executable's main interface is up."""
    from std_srvs.srv import Trigger
    from suture_msgs.srv import PlanSuture, SolveTrajectoryIK

    from suture_planner.ros import contract

    kind, name = {"planner_node": (PlanSuture, contract.PLAN_SUTURE_SERVICE),
                  "raven_ik_node": (SolveTrajectoryIK, contract.SOLVE_IK_SERVICE),
                  "mock_raven_node": (Trigger, contract.ESTOP_RESET_SERVICE)}[executable]
    client = ros.node.create_client(kind, name)
    if executable != "mock_raven_node":
        return client.service_is_ready
    from sensor_msgs.msg import JointState

    samples = []  # the driver loop runs once measured_js comes
    ros.node.create_subscription(JointState, contract.MEASURED_JS_TOPICS["left"],
                                 samples.append, 10)
    return lambda: client.service_is_ready() and bool(samples)


@pytest.mark.parametrize(("executable", "signum"), [
    ("planner_node", signal.SIGINT), ("planner_node", signal.SIGTERM),  # ros_env.run_node
    ("raven_ik_node", signal.SIGTERM),                                  # ros_env.run_node
    ("mock_raven_node", signal.SIGINT), ("mock_raven_node", signal.SIGTERM),  # its own loop
])
def test_a_node_ends_with_status_0_on_sigint_and_sigterm(start_process, ros, executable, signum):
    node = start_process(executable)
    ready = _ready(ros, executable)
    started = {"planner_node": "serving", "raven_ik_node": "serving",
               "mock_raven_node": "mock Raven II"}[executable]  # logged once set up
    assert ros.spin_until(lambda: ready() and started in node.output(), timeout=60.0), \
        node.output()
    assert node.stop(timeout=20.0, signum=signum) == 0, node.output()
    if executable == "mock_raven_node":  # the driver loop was stopped on the way out
        assert "loop:" in node.output(), node.output()


def test_a_double_parameter_takes_an_integer_at_start_and_at_run_time(ros):
    """Plain defaults and contract specs alike: 3 for a double is 3.0, stored as a double."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from suture_planner.ros.contract import ParameterSpec
    from suture_planner.ros.ros_env import declare_validated_parameters

    node = Node("integer_check", context=ros.context, parameter_overrides=[
        Parameter("plain", value=3), Parameter("described", value=[1, 2])])
    try:
        seen = []
        built = declare_validated_parameters(
            node, {"plain": 1.0, "described": ParameterSpec([0.5, 0.5], "two lengths [m]")},
            lambda values: dict(values), seen.append)
        assert built == {"plain": 3.0, "described": [1.0, 2.0]}
        assert all(isinstance(v, float) for v in [built["plain"], *built["described"]])
        result = node.set_parameters([Parameter("plain", value=4)])[0]
        assert result.successful, result.reason
        assert node.get_parameter("plain").value == 4.0 and seen[-1]["plain"] == 4.0
        assert node.get_parameter("plain").type_ == Parameter.Type.DOUBLE
    finally:
        node.destroy_node()

"""suture_console against a running planner_node, both as their own processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest
from suture_msgs.srv import PlanSuture

from suture_planner.core.paper import PAPER_NEEDLE
from test.conftest import installed_executable


def console(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(installed_executable("suture_console")), *args],
                          capture_output=True, text=True, timeout=timeout, env=os.environ.copy())


@pytest.fixture(scope="class")
def planner(start_module_process, module_ros):
    """One planner_node for a class of tests, stopped after them (the tests after the class
    need a domain without it)."""
    node = start_module_process("planner_node")
    client = module_ros.node.create_client(PlanSuture, "/plan_suture")
    assert client.wait_for_service(timeout_sec=30.0), node.output()
    yield node
    assert node.stop() == 0, node.output()


class TestAgainstARunningPlanner:
    """The console's answers from one running planner_node."""

    def test_paper_case_report_and_saved_response(self, planner, tmp_path):
        saved = tmp_path / "plan.json"
        result = console("--save", str(saved))
        assert result.returncode == 0, result.stderr
        assert PAPER_NEEDLE in result.stdout
        assert "Active constraints: grasp_switching" in result.stdout
        for name in ("beta_in", "e_in", "d_h", "s_n", "beta_out", "e_out"):
            assert name in result.stdout
        response = json.loads(saved.read_text())
        assert response["success"] is True
        assert response["needle"]["name"] == PAPER_NEEDLE
        samples = len(response["trajectory"]["time_from_start"])
        assert samples > 100 and len(response["trajectory"]["needle_poses"]) == 7 * samples
        assert response["predicted"]["grasp_length"] == pytest.approx(0.010, abs=1e-4)

    def test_yaml_config_and_refusal_exit_status(self, planner, tmp_path):
        config = tmp_path / "stitch.yaml"
        config.write_text("tissue_angle_deg: 150\nentry_exit_distance: 14\nwound_width: 4\n"
                          "needle: [No Such Needle]\n")
        result = console("--config", str(config))
        assert result.returncode == 1, result.stdout + result.stderr
        assert "needle_names" in result.stdout and "No Such Needle" in result.stdout

    def test_invalid_input_and_timeout(self, planner):
        result = console("--wound-width", "20")
        assert result.returncode == 2
        assert "wound_width" in result.stderr
        result = console("--service", "/no_such_planner", "--timeout", "1")
        assert result.returncode == 3
        assert "/no_such_planner" in result.stderr


def frozen_planner(start_process, ros):
    """A planner_node that was answering and is now stopped (SIGSTOP): seen, but silent."""
    node = start_process("planner_node")
    client = ros.node.create_client(PlanSuture, "/plan_suture")
    assert client.wait_for_service(timeout_sec=30.0), node.output()
    node.process.send_signal(signal.SIGSTOP)
    return node


def test_a_planner_killed_and_restarted_while_the_console_waits(start_process, ros, tmp_path):
    first = frozen_planner(start_process, ros)
    log = tmp_path / "console_stderr.log"
    with log.open("w") as stderr_file:
        waiting = subprocess.Popen(
            [str(installed_executable("suture_console")), "--timeout", "120"],
            stdout=subprocess.PIPE, stderr=stderr_file, text=True)
    assert ros.spin_until(lambda: "waiting for /plan_suture" in log.read_text(), timeout=60.0)
    first.process.kill()
    start_process("planner_node")
    stdout, _ = waiting.communicate(timeout=150)
    stderr = log.read_text()
    assert waiting.returncode == 0, stderr
    assert PAPER_NEEDLE in stdout
    # A frozen participant does not answer discovery: the new console never saw the first one
    assert "waiting for /plan_suture" in stderr
    assert "/plan_suture is there" in stderr or "/plan_suture is back" in stderr


def test_a_silent_planner_is_waited_for_a_bounded_time(start_process, ros):
    planner = frozen_planner(start_process, ros)
    started = time.monotonic()
    result = console("--timeout", "6")
    assert result.returncode == 3
    assert "/plan_suture service within 6 s" in result.stderr
    assert time.monotonic() - started < 30
    planner.process.kill()


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_waiting_console_ends_cleanly_on_a_signal(ros, stop):
    """No planner on the domain: the console waits, and a signal ends it with status 0 and one
    line, not a traceback."""
    waiting = subprocess.Popen([str(installed_executable("suture_console")), "--timeout", "120"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert ros.spin_until(lambda: "suture_console" in ros.node.get_node_names(), timeout=60.0)
    waiting.send_signal(stop)
    _, stderr = waiting.communicate(timeout=30)
    assert waiting.returncode == 0, stderr
    assert "interrupted before the planner answered" in stderr
    assert "Traceback" not in stderr


# --- every suture_console flag reaches the request field its name says (in process) -------------

def _request(*flags: str) -> PlanSuture.Request:
    from suture_planner.apps.cli import problem_from_args
    from suture_planner.apps.console import _parser, build_request, wound_pose_from_args

    args = _parser().parse_args(list(flags))
    return build_request(problem_from_args(args), wound_pose_from_args(args.wound_pose),
                         args.frame, args.use_node_defaults)


def _fields(request: PlanSuture.Request) -> dict:
    from suture_planner.ros.conversions import message_to_dict

    def flat(tree, prefix=""):
        out = {}
        for key, value in tree.items():
            out.update(flat(value, f"{prefix}{key}.") if isinstance(value, dict)
                       else {f"{prefix}{key}": value})
        return out

    return flat(message_to_dict(request))


CONSOLE_FLAGS = [
    (["--tissue-angle", "2.6"], {"tissue.tissue_angle": 2.6}),
    (["--entry-exit-distance", "18"], {"tissue.entry_exit_distance": 0.018}),
    (["--wound-width", "5"], {"tissue.wound_width": 0.005}),
    (["--depth", "7"], {"tissue.desired_depth": 0.007}),
    (["--depth-weight", "3"], {"weights.depth": 3.0}),
    (["--exit-error-weight", "2"], {"weights.exit_error": 2.0}),
    (["--min-grasp-length", "9"], {"constraints.min_grasp_length": 0.009}),
    (["--tissue-clearance", "7"], {"constraints.tissue_clearance": 0.007}),
    (["--mode", "continuous"], {"mode": PlanSuture.Request.MODE_CONTINUOUS}),
    (["--needle", "Covidien C-17"], {"needle_names": ["Covidien C-17"]}),
    (["--frame", "left_base"], {"tissue.wound_frame.header.frame_id": "left_base"}),
    (["--wound-pose", "0.01", "0.02", "0.03", "0", "0", "0", "1"],
     {"tissue.wound_frame.pose.position.x": 0.01, "tissue.wound_frame.pose.position.y": 0.02,
      "tissue.wound_frame.pose.position.z": 0.03, "tissue.wound_frame.pose.orientation.x": 0.0,
      "tissue.wound_frame.pose.orientation.y": 0.0, "tissue.wound_frame.pose.orientation.z": 0.0,
      "tissue.wound_frame.pose.orientation.w": 1.0}),
    (["--use-node-defaults"], {"use_node_defaults": True}),
]


@pytest.mark.parametrize(("flags", "changed"), CONSOLE_FLAGS, ids=lambda v: " ".join(v)
                         if isinstance(v, list) else "")
def test_each_console_flag_alone_changes_only_its_request_field(flags, changed):
    default, request = _fields(_request()), _fields(_request(*flags))
    assert {k for k in request if request[k] != default[k]} <= set(changed)
    for key, value in changed.items():
        expected = pytest.approx(value) if isinstance(value, float) else value
        assert request[key] == expected, key

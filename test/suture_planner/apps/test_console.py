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


@pytest.fixture
def planner(start_process, ros):
    node = start_process("planner_node")
    client = ros.node.create_client(PlanSuture, "/plan_suture")
    assert client.wait_for_service(timeout_sec=30.0), node.output()
    return node


def test_paper_case_report_and_saved_response(planner, tmp_path):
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


def test_yaml_config_and_refusal_exit_status(planner, tmp_path):
    config = tmp_path / "stitch.yaml"
    config.write_text("tissue_angle_deg: 150\nentry_exit_distance: 14\nwound_width: 4\n"
                      "needle: [No Such Needle]\n")
    result = console("--config", str(config))
    assert result.returncode == 1, result.stdout + result.stderr
    assert "needle_names" in result.stdout and "No Such Needle" in result.stdout


def test_invalid_input_and_timeout(planner):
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


def test_a_planner_killed_and_restarted_while_the_console_waits(start_process, ros):
    first = frozen_planner(start_process, ros)
    waiting = subprocess.Popen([str(installed_executable("suture_console")), "--timeout", "120"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert ros.spin_until(lambda: "suture_console" in ros.node.get_node_names(), timeout=60.0)
    ros.spin_until(lambda: False, timeout=5.0)  # it waits
    first.process.kill()
    start_process("planner_node")
    stdout, stderr = waiting.communicate(timeout=150)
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

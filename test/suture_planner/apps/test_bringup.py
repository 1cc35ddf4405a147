"""suture_bringup, composed and separate: all three nodes answer over DDS, Ctrl-C stops all."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from rclpy.action import ActionClient
from suture_msgs.action import ExecuteTrajectory
from suture_msgs.msg import TissueGeometry
from suture_msgs.srv import PlanSuture, SolveTrajectoryIK

from test.conftest import installed_executable


def node_children(parent: int) -> set[int]:
    """Process ids of the installed node executables that ``parent`` started."""
    listing = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(parent)],
                             capture_output=True, text=True).stdout
    return {int(line.split()[0]) for line in listing.splitlines()
            if any(str(installed_executable(name)) in line
                   for name in ("planner_node", "raven_ik_node", "mock_raven_node"))}


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize("mode", [[], ["--separate"]], ids=["composed", "separate"])
def test_bringup_serves_planner_ik_and_driver(start_process, ros, mode):
    bringup = start_process("suture_bringup", *mode)
    planner = ros.node.create_client(PlanSuture, "/plan_suture")
    ik = ros.node.create_client(SolveTrajectoryIK, "/solve_trajectory_ik")
    driver = ActionClient(ros.node, ExecuteTrajectory, "/left/execute_trajectory")
    assert ros.spin_until(lambda: planner.service_is_ready() and ik.service_is_ready()
                          and driver.server_is_ready(), timeout=60.0), bringup.output()
    assert len(node_children(bringup.process.pid)) == (3 if mode else 0)
    response = ros.call(planner, PlanSuture.Request(tissue=TissueGeometry(
        tissue_angle=2.5, entry_exit_distance=0.016, wound_width=0.0055)))
    assert response is not None and response.success, response
    children = node_children(bringup.process.pid)
    assert bringup.stop() == 0, bringup.output()
    assert not any(alive(pid) for pid in children), "node processes outlived suture_bringup"


@pytest.mark.parametrize("ending", [signal.SIGTERM, signal.SIGKILL], ids=["sigterm", "sigkill"])
def test_separate_nodes_end_with_the_bringup_however_it_ends(ros, ending):
    """No orphans: a killed launcher's driver would answer the next run's goals."""
    bringup = subprocess.Popen([str(installed_executable("suture_bringup")), "--separate"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert ros.spin_until(lambda: len(node_children(bringup.pid)) == 3, timeout=60.0)
        children = node_children(bringup.pid)
        bringup.send_signal(ending)
        bringup.wait(timeout=60)
        assert ros.spin_until(lambda: not any(alive(pid) for pid in children), timeout=15.0), (
            "node processes outlived suture_bringup")
    finally:
        if bringup.poll() is None:
            bringup.kill()


@pytest.mark.parametrize("mode", [[], ["--separate"]], ids=["composed", "separate"])
def test_sigterm_stops_bringup_and_its_nodes_with_status_0(start_process, ros, mode):
    """ros2 launch and service managers send SIGTERM: it ends bringup as Ctrl-C does."""
    bringup = start_process("suture_bringup", *mode)
    driver = ActionClient(ros.node, ExecuteTrajectory, "/right/execute_trajectory")
    assert ros.spin_until(driver.server_is_ready, timeout=60.0), bringup.output()
    children = node_children(bringup.process.pid)
    assert bringup.stop(timeout=30.0, signum=signal.SIGTERM) == 0, bringup.output()
    assert not any(alive(pid) for pid in children), "node processes outlived suture_bringup"

"""Which nodes of this package a domain holds: the filter, and a real look at a domain."""

from __future__ import annotations

import os

from suture_planner.ros.graph import package_nodes, package_nodes_on_domain


def test_only_this_packages_nodes_are_named():
    names = ["/planner_node", "/ns/mock_raven_node", "/test_client", "/talker",
             "/suture_trials_recorder_trial_00", "/my_planner_node"]
    assert package_nodes(names) == ["/ns/mock_raven_node", "/planner_node",
                                    "/suture_trials_recorder_trial_00"]


def test_the_test_domain_is_empty_until_a_planner_node_runs(start_process):
    domain_id = int(os.environ["ROS_DOMAIN_ID"])
    assert package_nodes_on_domain(domain_id) == []  # conftest checked it, and nothing started
    planner = start_process("planner_node")
    found = []
    for _ in range(20):
        found = package_nodes_on_domain(domain_id)
        if found:
            break
    assert found == ["/planner_node"], planner.output()

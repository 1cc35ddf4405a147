"""Which nodes of this package a domain holds: the filter, and a real look at a domain."""

from __future__ import annotations

from suture_planner.ros.graph import package_nodes, package_nodes_on_domain


def test_only_this_packages_nodes_are_named():
    names = ["/planner_node", "/ns/mock_raven_node", "/test_client", "/talker",
             "/suture_trials_recorder_trial_00", "/my_planner_node"]
    assert package_nodes(names) == ["/ns/mock_raven_node", "/planner_node",
                                    "/suture_trials_recorder_trial_00"]


def test_a_domain_is_empty_until_a_planner_node_runs(start_process, own_domain_id,
                                                    monkeypatch):
    """On a domain of the test's own (the run's domain may still show a participant that an
    earlier test killed, until its lease ends)."""
    assert package_nodes_on_domain(own_domain_id) == []  # conftest checked it
    monkeypatch.setenv("ROS_DOMAIN_ID", str(own_domain_id))
    planner = start_process("planner_node")
    found = []
    for _ in range(20):
        found = package_nodes_on_domain(own_domain_id)
        if found:
            break
    assert found == ["/planner_node"], planner.output()

"""The Raven II's ROS nodes, raven_ik_node and mock_raven_node: thin
adapters of raven_bridge.robot."""

"""ROS adapters of the planner: message conversion (the one SI <-> mm place), node helpers, nodes.

Imports the science layers below it; never the applications above (docs/architecture.md).
"""
